//! `stairctl status [--json]`: every process of the set, from its heartbeats.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Duration;

use serde::Serialize;
use shm_types::{Heartbeat, SourceId, topics};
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
    /// Samples this process's subscribers lost, by topic and publisher.
    losses: Vec<Loss>,
}

/// The samples one process lost of one topic from one publisher.
#[derive(Debug, Serialize)]
struct Loss {
    topic: String,
    /// The publishing process's name (`#` and the source id in hex when no heartbeat names it).
    publisher: String,
    lost: u64,
}

/// The losses a heartbeat reports, the publishers named after the processes seen.
fn losses(hb: &Heartbeat, names: &BTreeMap<u32, String>) -> Vec<Loss> {
    let mut rows: Vec<Loss> = hb
        .losses
        .iter()
        .filter(|l| !l.topic.is_empty())
        .map(|l| Loss {
            topic: l.topic.as_str().to_string(),
            publisher: names
                .get(&l.source.0)
                .cloned()
                .unwrap_or_else(|| format!("#{:08x}", l.source.0)),
            lost: l.lost,
        })
        .collect();
    // Pairs beyond the heartbeat's table are only in the total; show them as such, not as nothing.
    let total = hb
        .counters
        .iter()
        .find(|c| c.name.as_str() == "samples_lost")
        .map_or(0, |c| c.value);
    let listed: u64 = rows.iter().map(|l| l.lost).sum();
    if total > listed {
        rows.push(Loss {
            topic: "(other)".into(),
            publisher: "(other)".into(),
            lost: total - listed,
        });
    }
    rows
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
    let names: BTreeMap<u32, String> = seen.keys().map(|n| (SourceId::of(n).0, n.clone())).collect();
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
                losses: losses(last, &names),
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
    let lost: Vec<(&str, &Loss)> = rows
        .iter()
        .flat_map(|r| r.losses.iter().map(|l| (r.name.as_str(), l)))
        .collect();
    if !lost.is_empty() {
        println!();
        println!(
            "{:<14} {:<26} {:<14} {:>10}",
            "lost by", "topic", "publisher", "samples"
        );
        for (process, l) in lost {
            println!(
                "{:<14} {:<26} {:<14} {:>10}",
                process, l.topic, l.publisher, l.lost
            );
        }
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
