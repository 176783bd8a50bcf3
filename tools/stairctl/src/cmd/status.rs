//! `stairctl status [--json]`: every process of the set, from its heartbeats.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Duration;

use serde::Serialize;
use shm_types::{Heartbeat, topics};
use stair_runtime::clock;

use super::observe::{collect, observer};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// How long to listen for heartbeats, ms (rates need two heartbeats of each process).
    #[arg(long, default_value_t = 400)]
    window_ms: u64,
    #[arg(long)]
    json: bool,
    #[arg(long)]
    config: Option<PathBuf>,
}

#[derive(Debug, Serialize)]
struct ProcessStatus {
    name: String,
    pid: u32,
    cores: Vec<usize>,
    state: &'static str,
    restarts: u64,
    heartbeat_age_ms: f64,
    rate_in_hz: f64,
    rate_out_hz: f64,
    rejected: u64,
    deadline_misses: u64,
    counters: BTreeMap<String, u64>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let rt = observer(args.config.as_deref(), "status")?;
    let sub = rt.subscriber(&topics::HEARTBEAT, None)?;
    // Per process: first and last heartbeat seen, with their publish times.
    let mut seen: BTreeMap<String, (Heartbeat, u64, Heartbeat, u64)> = BTreeMap::new();
    collect(&sub, Duration::from_millis(args.window_ms), |s| {
        let t = s.header().published_ns;
        seen.entry(s.process.as_str().to_string())
            .and_modify(|e| (e.2, e.3) = (**s, t))
            .or_insert((**s, t, **s, t));
    })?;
    let now = clock::monotonic_ns();
    let restarts = supervisor_restarts(&seen);
    let rows: Vec<ProcessStatus> = seen
        .iter()
        .map(|(name, (first, t0, last, t1))| {
            let dt = (t1 - t0) as f64 / 1e9;
            let rate = |a: u64, b: u64| if dt > 0.0 { (b - a) as f64 / dt } else { 0.0 };
            ProcessStatus {
                name: name.clone(),
                pid: last.pid,
                cores: (0..64).filter(|c| last.core_mask & (1 << c) != 0).collect(),
                state: last.state.name(),
                restarts: restarts.get(name).copied().unwrap_or(0),
                heartbeat_age_ms: now.saturating_sub(*t1) as f64 / 1e6,
                rate_in_hz: rate(first.samples_in, last.samples_in),
                rate_out_hz: rate(first.samples_out, last.samples_out),
                rejected: last.rejected,
                deadline_misses: last.deadline_misses,
                counters: last
                    .counters
                    .iter()
                    .filter(|c| !c.name.is_empty())
                    .map(|c| (c.name.as_str().to_string(), c.value))
                    .collect(),
            }
        })
        .collect();
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({ "processes": rows }))?
        );
        return Ok(());
    }
    if rows.is_empty() {
        println!(
            "no process of the set is running (no heartbeat in {} ms)",
            args.window_ms
        );
        return Ok(());
    }
    println!(
        "{:<14} {:>7} {:<6} {:<9} {:>8} {:>8} {:>9} {:>9} {:>8} {:>8}",
        "process", "pid", "cores", "state", "restarts", "hb ms", "in/s", "out/s", "rejected", "missed"
    );
    for r in &rows {
        let cores = r
            .cores
            .iter()
            .map(ToString::to_string)
            .collect::<Vec<_>>()
            .join(",");
        println!(
            "{:<14} {:>7} {:<6} {:<9} {:>8} {:>8.1} {:>9.1} {:>9.1} {:>8} {:>8}",
            r.name,
            r.pid,
            if cores.is_empty() { "-".into() } else { cores },
            r.state,
            r.restarts,
            r.heartbeat_age_ms,
            r.rate_in_hz,
            r.rate_out_hz,
            r.rejected,
            r.deadline_misses
        );
    }
    Ok(())
}

/// The supervisor reports restarts as counters named `restart:<process>` in its own heartbeat.
fn supervisor_restarts(seen: &BTreeMap<String, (Heartbeat, u64, Heartbeat, u64)>) -> BTreeMap<String, u64> {
    seen.get("supervisor")
        .map(|(_, _, hb, _)| {
            hb.counters
                .iter()
                .filter_map(|c| Some((c.name.as_str().strip_prefix("restart:")?.to_string(), c.value)))
                .collect()
        })
        .unwrap_or_default()
}
