//! The climb's summary: the simulator's Table 1 metrics, restarts, latency per hop and end to end,
//! the control period's jitter, and what each injected fault did.

use std::collections::BTreeMap;

use hdrhistogram::Histogram;
use serde::Serialize;
use stair_runtime::LatencySummary;

use crate::cmd::chaos::timeline::EventRecord;
use crate::cmd::latency::{Latest, Percentiles};

/// The control period: its median and how far intervals stray from it.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct PeriodJitter {
    pub count: u64,
    pub median_ms: f64,
    /// The 99th percentile of |interval - median|, bounded from the histogram's 1st and 99th
    /// percentiles.
    pub jitter_p99_ms: f64,
    pub jitter_max_ms: f64,
}

impl PeriodJitter {
    pub fn of(h: &Histogram<u64>) -> Self {
        let ms = |ns: u64| ns as f64 / 1e6;
        let median = ms(h.value_at_quantile(0.5));
        let p1 = ms(h.value_at_quantile(0.01));
        let p99 = ms(h.value_at_quantile(0.99));
        Self {
            count: h.len(),
            median_ms: median,
            jitter_p99_ms: (p99 - median).max(median - p1),
            jitter_max_ms: (ms(h.max()) - median).max(median - ms(h.min())),
        }
    }
}

/// Latency per hop (`"<topic> -> <process>"`), `loop` (sensor acquisition to the CAN write, at the
/// actuator gate), processing time per process and output, and the control period.
#[derive(Debug, Default, Serialize)]
pub struct LatencyReport {
    pub hops: BTreeMap<String, Percentiles>,
    pub processing: BTreeMap<String, Percentiles>,
    /// What each publish cost its publisher (send and notification), `"<process>: <topic>"`.
    pub notify: BTreeMap<String, Percentiles>,
    /// Publication to the wake-up that received it, per hop (`"<topic> -> <process>"`): a hop
    /// less this is the subscriber's dispatch and receive.
    pub wake: BTreeMap<String, Percentiles>,
    pub control_period: Option<PeriodJitter>,
}

impl LatencyReport {
    pub fn of(latest: &Latest) -> Self {
        let mut r = Self::default();
        for ((process, kind, channel), h) in latest {
            let p = Percentiles::from(LatencySummary::of(h));
            match *kind {
                "hop" => {
                    r.hops.insert(format!("{channel} -> {process}"), p);
                }
                "loop" => {
                    r.hops.insert("loop".into(), p);
                }
                "processing" => {
                    r.processing.insert(format!("{process}: {channel}"), p);
                }
                "notify" => {
                    r.notify.insert(format!("{process}: {channel}"), p);
                }
                "wake" => {
                    r.wake.insert(format!("{channel} -> {process}"), p);
                }
                "period" if process == "controller" => r.control_period = Some(PeriodJitter::of(h)),
                _ => {}
            }
        }
        r
    }
}

/// summary.json.
#[derive(Debug, Serialize)]
pub struct Summary {
    /// "completed" when the robot reached the top and stopped; else the simulator's outcome.
    pub outcome: String,
    pub seed: u64,
    pub algorithm: super::launch::ClimbAlgorithm,
    pub v_eff_cm_s: Option<f64>,
    pub theta_rms_deg: Option<f64>,
    pub ln_dl_dr_rms: Option<f64>,
    pub ascent_time_s: Option<f64>,
    pub wall_contacts: Option<u64>,
    pub landing_speed_m_s: Option<f64>,
    /// The estimator's body-plane heading, pitch and roll error RMS over the ascent, against the
    /// simulator's truth (`accuracy`); `None` when it published nothing during the ascent.
    pub estimator: Option<super::accuracy::EstimatorErrors>,
    /// Restarts per process (pids each heartbeated under, less one).
    pub restarts: BTreeMap<String, u64>,
    /// Per process, while the robot climbed: CPU, page faults, allocations, how it waits.
    pub resources: BTreeMap<String, super::watch::ClimbResources>,
    /// Per hop and `loop`, each with count and percentiles.
    pub latency: BTreeMap<String, Percentiles>,
    pub processing: BTreeMap<String, Percentiles>,
    pub notify: BTreeMap<String, Percentiles>,
    pub wake: BTreeMap<String, Percentiles>,
    pub control_period: Option<PeriodJitter>,
    pub chaos: Vec<EventRecord>,
    /// The iceoryx2 namespace the run used.
    pub prefix: String,
    pub wall_time_s: f64,
    /// World seconds per machine second (`--real-time-factor`; 1: real time).
    pub real_time_factor: f64,
    /// The simulator's own metrics file, as written.
    pub simulator: serde_json::Value,
}

/// The outcome as the summary spells it: the simulator's `ReachedTop` is "completed"; others in
/// snake case ("tipped", "stuck", "left_flight", "timed_out", ...); "no_simulator_metrics" when
/// the simulator wrote none.
pub fn outcome_name(sim: &serde_json::Value) -> String {
    let Some(o) = sim.get("outcome").and_then(|o| o.as_str()) else {
        return "no_simulator_metrics".into();
    };
    if o == "ReachedTop" {
        return "completed".into();
    }
    let mut out = String::new();
    for (i, c) in o.chars().enumerate() {
        if c.is_uppercase() && i > 0 {
            out.push('_');
        }
        out.extend(c.to_lowercase());
    }
    out
}

/// The climb's metrics and latency as the terminal shows them.
pub fn print(s: &Summary) {
    let f = |v: Option<f64>, d: usize| v.map_or("-".to_string(), |v| format!("{v:.d$}"));
    println!("outcome            {}", s.outcome);
    println!("V_eff              {} cm/s", f(s.v_eff_cm_s, 2));
    println!("theta_RMS          {} deg", f(s.theta_rms_deg, 2));
    println!("RMS ln(dL/dR)      {}", f(s.ln_dl_dr_rms, 3));
    println!("ascent time        {} s", f(s.ascent_time_s, 2));
    println!("landing speed      {} m/s", f(s.landing_speed_m_s, 2));
    println!(
        "wall contacts      {}",
        s.wall_contacts.map_or("-".into(), |w| w.to_string())
    );
    match &s.estimator {
        Some(e) => println!(
            "estimator error    heading {:.2} deg, pitch {:.2} deg, roll {:.2} deg RMS over the ascent ({} estimates)",
            e.heading_rms_deg, e.pitch_rms_deg, e.roll_rms_deg, e.comparisons
        ),
        None => println!("estimator error    -"),
    }
    let restarted: Vec<String> = s
        .restarts
        .iter()
        .filter(|(_, n)| **n > 0)
        .map(|(k, n)| format!("{k} {n}"))
        .collect();
    println!(
        "restarts           {}",
        if restarted.is_empty() {
            "none".into()
        } else {
            restarted.join(", ")
        }
    );
    println!();
    println!(
        "{:<40} {:>8} {:>9} {:>9} {:>9} {:>9}",
        "latency", "count", "p50 us", "p99 us", "p99.9 us", "max us"
    );
    for (name, p) in &s.latency {
        println!(
            "{:<40} {:>8} {:>9.1} {:>9.1} {:>9.1} {:>9.1}",
            name, p.count, p.p50_us, p.p99_us, p.p999_us, p.max_us
        );
    }
    if let Some(j) = &s.control_period {
        println!(
            "control period     median {:.2} ms, jitter p99 {:.3} ms, max {:.3} ms ({} periods)",
            j.median_ms, j.jitter_p99_ms, j.jitter_max_ms, j.count
        );
    }
    for e in &s.chaos {
        let ms = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.0} ms"));
        println!(
            "fault {:<28} tracks stopped {:>8}  restarted {:>8}  resumed {:>8}{}",
            e.what,
            ms(e.tracks_stopped_ms),
            ms(e.restarted_ms),
            ms(e.resumed_ms),
            e.error
                .as_deref()
                .map(|x| format!("  FAILED: {x}"))
                .unwrap_or_default()
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outcomes_are_named_as_the_summary_promises() {
        let o = |s: &str| outcome_name(&serde_json::json!({ "outcome": s }));
        assert_eq!(o("ReachedTop"), "completed");
        assert_eq!(o("LeftFlight"), "left_flight");
        assert_eq!(o("TimedOut"), "timed_out");
        assert_eq!(outcome_name(&serde_json::json!({})), "no_simulator_metrics");
    }

    #[test]
    fn jitter_is_measured_around_the_median_period() {
        let mut h = stair_runtime::telemetry::new_histogram();
        for _ in 0..990 {
            h.record(35_000_000).unwrap();
        }
        for _ in 0..10 {
            h.record(37_000_000).unwrap();
        }
        let j = PeriodJitter::of(&h);
        assert!((j.median_ms - 35.0).abs() < 0.05, "{j:?}");
        assert!(j.jitter_p99_ms < 0.05, "{j:?}");
        assert!((j.jitter_max_ms - 2.0).abs() < 0.05, "{j:?}");
    }
}
