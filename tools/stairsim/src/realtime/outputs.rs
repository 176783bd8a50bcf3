//! The files a realtime run leaves behind: the metrics (JSON) and the truth series (CSV), and the
//! summary on stderr.
//!
//! Metrics JSON: one object with the [`ClimbReport`] fields (`outcome` as a string such as
//! `"ReachedTop"`, `seed`, `duration_s`, `ascent_time_s`, `flight_length_m`, `v_eff_cm_s`,
//! `theta_rms_deg`, `ln_dl_dr_rms`, `max_abs_heading_deg`, `wall_contacts`, `landing_speed_m_s`;
//! `null` where the climb did not get far enough), then `realtime`: the loop's counters
//! ([`RealtimeStats`]).
//!
//! Truth CSV: header [`TRUTH_CSV_HEADER`], one row per truth period (and the final instant);
//! angles in degrees, `phase` as its name (`shm_types::SimPhase::name`), the drive commands in
//! drive velocity counts.

use std::io::Write;
use std::path::Path;

use serde::Serialize;
use shm_types::SimPhase;

use super::world::{LoopStats, TruthRecord};
use crate::metrics::ClimbReport;

/// The CSV's header line.
pub const TRUTH_CSV_HEADER: &str = "t_s,x_m,y_m,heading_deg,pitch_deg,roll_deg,speed_m_s,d_left_m,d_right_m,\
                                    phase,wall_contacts,left_cmd_counts,right_cmd_counts";

/// The realtime loop's figures.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct RealtimeStats {
    #[serde(flatten)]
    pub loop_stats: LoopStats,
    /// Fault requests applied, refused, and faults that ended by their duration.
    pub faults_applied: u64,
    pub faults_rejected: u64,
    pub faults_expired: u64,
    pub frames_published: u64,
    pub truth_published: u64,
    /// Wall-clock time from start to end, s.
    pub wall_time_s: f64,
    /// CPU time of the process (user + system) over the run, s.
    pub cpu_time_s: f64,
}

/// The metrics file's content.
#[derive(Debug, Clone, Serialize)]
pub struct MetricsFile {
    /// The Table 1 metrics, the same report fast mode gives (flattened: one flat JSON object).
    #[serde(flatten)]
    pub report: ClimbReport,
    pub realtime: RealtimeStats,
}

impl MetricsFile {
    pub fn new(report: ClimbReport, realtime: RealtimeStats) -> Self {
        Self { report, realtime }
    }

    pub fn write(&self, path: &Path) -> std::io::Result<()> {
        let json = serde_json::to_string_pretty(self).map_err(std::io::Error::other)?;
        std::fs::write(path, json + "\n")
    }

    /// The human summary printed to stderr.
    pub fn summary(&self) -> String {
        let opt = |v: Option<f64>, unit: &str| v.map_or("-".to_string(), |v| format!("{v:.2}{unit}"));
        let (r, s) = (&self.report, &self.realtime);
        format!(
            "stairsim: {:?} after {:.1} s (seed {})\n  ascent {}  V_eff {}  theta_RMS {}  RMS ln(dL/dR) {}  \
             max |theta| {:.1} deg  wall contacts {}  landing speed {}\n  realtime: {} steps, {} overruns \
             ({:.3} s slipped, at most {} steps per wake), faults {} applied / {} refused / {} expired, \
             {} frames, {} truth samples, wall {:.1} s, cpu {:.1} s",
            r.outcome,
            r.duration_s,
            r.seed,
            opt(r.ascent_time_s, " s"),
            opt(r.v_eff_cm_s, " cm/s"),
            opt(r.theta_rms_deg, " deg"),
            opt(r.ln_dl_dr_rms, ""),
            r.max_abs_heading_deg,
            r.wall_contacts,
            opt(r.landing_speed_m_s, " m/s"),
            s.loop_stats.steps,
            s.loop_stats.overruns,
            s.loop_stats.slipped_s,
            s.loop_stats.max_steps_per_wake,
            s.faults_applied,
            s.faults_rejected,
            s.faults_expired,
            s.frames_published,
            s.truth_published,
            s.wall_time_s,
            s.cpu_time_s,
        )
    }
}

/// One CSV row (no newline).
pub fn truth_csv_row(r: &TruthRecord) -> String {
    let t = &r.truth;
    format!(
        "{:.3},{:.4},{:.4},{:.3},{:.3},{:.3},{:.4},{:.4},{:.4},{},{},{},{}",
        t.t,
        t.x,
        t.y,
        t.heading.to_degrees(),
        t.pitch.to_degrees(),
        t.roll.to_degrees(),
        t.speed,
        t.d_left,
        t.d_right,
        SimPhase::name(t.phase.code()),
        t.wall_contacts,
        r.motor_command_counts[0],
        r.motor_command_counts[1],
    )
}

/// Write the truth series as CSV.
pub fn write_truth_csv(path: &Path, series: &[TruthRecord]) -> std::io::Result<()> {
    let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(w, "{TRUTH_CSV_HEADER}")?;
    for r in series {
        writeln!(w, "{}", truth_csv_row(r))?;
    }
    w.flush()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::truth::Truth;
    use crate::vehicle::Phase;

    #[test]
    fn the_header_names_every_column_of_a_row() {
        let truth = Truth {
            t: 1.5,
            x: 0.25,
            y: -0.1,
            z: 0.0,
            heading: 0.1,
            yaw_zyx: 0.1,
            yaw_rate: 0.0,
            pitch: 0.5,
            roll: 0.0,
            speed: 0.3,
            d_left: 0.6,
            d_right: 0.4,
            phase: Phase::Flight,
            progress: 0.1,
            arm: 0.0,
            track_speed: [0.3; 2],
            wall_contacts: 2,
        };
        let row = truth_csv_row(&TruthRecord {
            truth,
            motor_command_counts: [700, -5],
            at_ns: 0,
        });
        assert_eq!(row.split(',').count(), TRUTH_CSV_HEADER.split(',').count());
        assert!(row.starts_with("1.500,0.2500,-0.1000,5.730,28.648,"), "{row}");
        assert!(row.ends_with(",flight,2,700,-5"), "{row}");
    }

    #[test]
    fn the_outcome_is_a_string_in_the_json() {
        let report = crate::metrics::MetricAccumulator::new(2.0).report(
            crate::metrics::Outcome::ReachedTop,
            3,
            10.0,
            2.5,
        );
        let json = serde_json::to_value(MetricsFile::new(report, RealtimeStats::default())).unwrap();
        assert_eq!(json["outcome"], "ReachedTop");
        assert_eq!(json["realtime"]["steps"], 0);
        assert!(json["ascent_time_s"].is_null());
        assert!(json.get("truth").is_none());
    }
}
