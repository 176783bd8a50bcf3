//! `stairctl status [--json]`: every process of the set, from its heartbeats.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Duration;

use serde::Serialize;
use shm_types::{Heartbeat, SourceId, topics};
use stair_config::processes::ProcessSet;
use stair_runtime::clock;

use super::observe::{collect, observer};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// How long to listen for heartbeats, ms (rates need two heartbeats of each process).
    #[arg(long, default_value_t = 400)]
    window_ms: u64,
    #[arg(long)]
    json: bool,
    /// Refresh a live table in place until Ctrl-C, like top: a process whose heartbeat is late (past
    /// its heartbeat_deadline_ms in processes.toml) or whose restarts grew is highlighted.
    #[arg(long, conflicts_with = "json")]
    watch: bool,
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

/// Per process: first and last heartbeat seen in a window, with their publish times.
type Seen = BTreeMap<String, (Heartbeat, u64, Heartbeat, u64)>;

pub fn run(args: Args) -> anyhow::Result<()> {
    let rt = observer(args.config.as_deref(), "status")?;
    let sub = rt.subscriber(&topics::HEARTBEAT, None)?;
    let window = Duration::from_millis(args.window_ms);
    if args.watch {
        return watch(&sub, window, &deadlines(args.config.as_deref()));
    }
    let rows = rows(&listen(&sub, window)?, clock::monotonic_ns());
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
    // Late heartbeats are marked here too; restarts need a watch to have grown.
    let late = alerts(&rows, &deadlines(args.config.as_deref()), &BTreeMap::new());
    print!(
        "{}",
        table(&rows, &late, std::io::IsTerminal::is_terminal(&std::io::stdout()))
    );
    Ok(())
}

/// Every heartbeat of `window`.
fn listen(sub: &stair_runtime::Subscriber<Heartbeat>, window: Duration) -> anyhow::Result<Seen> {
    let mut seen = Seen::new();
    collect(sub, window, |s| {
        let t = s.header().published_ns;
        seen.entry(s.process.as_str().to_string())
            .and_modify(|e| (e.2, e.3) = (**s, t))
            .or_insert((**s, t, **s, t));
    })?;
    Ok(seen)
}

/// The rows of the processes seen, at `now` (CLOCK_MONOTONIC ns).
fn rows(seen: &Seen, now: u64) -> Vec<ProcessStatus> {
    let restarts = supervisor_restarts(seen);
    let names: BTreeMap<u32, String> = seen.keys().map(|n| (SourceId::of(n).0, n.clone())).collect();
    seen.iter()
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
        .collect()
}

/// Why a row is highlighted in `--watch`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Alert {
    /// No heartbeat for longer than the process's deadline.
    Late,
    /// Restarted since the watch began (by this many).
    Restarted(u64),
}

impl Alert {
    fn text(self) -> String {
        match self {
            Self::Late => "LATE".into(),
            Self::Restarted(n) => format!("RESTARTED +{n}"),
        }
    }
}

/// The table as text; rows with an alert carry it in the last column and, with `colour`, in
/// reverse red.
fn table(rows: &[ProcessStatus], alerts: &BTreeMap<String, Alert>, colour: bool) -> String {
    use std::fmt::Write;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{:<14} {:>7} {:<6} {:<9} {:>8} {:>8} {:>9} {:>9} {:>8} {:>8} {:>7}  alert",
        "process",
        "pid",
        "cores",
        "state",
        "restarts",
        "hb ms",
        "in/s",
        "out/s",
        "rejected",
        "missed",
        "lost"
    );
    for r in rows {
        let cores = r
            .cores
            .iter()
            .map(ToString::to_string)
            .collect::<Vec<_>>()
            .join(",");
        let alert = alerts.get(&r.name).copied();
        let line = format!(
            "{:<14} {:>7} {:<6} {:<9} {:>8} {:>8.1} {:>9.1} {:>9.1} {:>8} {:>8} {:>7}  {}",
            r.name,
            r.pid,
            if cores.is_empty() { "-".into() } else { cores },
            r.state,
            r.restarts,
            r.heartbeat_age_ms,
            r.rate_in_hz,
            r.rate_out_hz,
            r.rejected,
            r.deadline_misses,
            r.losses.iter().map(|l| l.lost).sum::<u64>(),
            alert.map(Alert::text).unwrap_or_default()
        );
        match (alert, colour) {
            (Some(_), true) => {
                let _ = writeln!(out, "\x1b[1;7;31m{}\x1b[0m", line.trim_end());
            }
            _ => {
                let _ = writeln!(out, "{}", line.trim_end());
            }
        }
    }
    let lost: Vec<(&str, &Loss)> = rows
        .iter()
        .flat_map(|r| r.losses.iter().map(|l| (r.name.as_str(), l)))
        .collect();
    if !lost.is_empty() {
        let _ = writeln!(out);
        let _ = writeln!(
            out,
            "{:<14} {:<26} {:<14} {:>10}",
            "lost by", "topic", "publisher", "samples"
        );
        for (process, l) in lost {
            let _ = writeln!(
                out,
                "{:<14} {:<26} {:<14} {:>10}",
                process, l.topic, l.publisher, l.lost
            );
        }
    }
    out
}

/// Each process's heartbeat deadline from the set's processes.toml; processes it does not list
/// (the simulator, tools) get three heartbeat periods.
#[derive(Debug)]
struct Deadlines {
    by_process: BTreeMap<String, f64>,
    default_ms: f64,
}

fn deadlines(config: Option<&std::path::Path>) -> Deadlines {
    let set: Option<ProcessSet> = stair_config::ConfigDir::discover(config)
        .ok()
        .and_then(|d| d.load("processes.toml").ok());
    let Some(set) = set else {
        // The set's file did not load (status still works from heartbeats): the project's
        // heartbeat period, 50 ms, three times.
        return Deadlines {
            by_process: BTreeMap::new(),
            default_ms: 150.0,
        };
    };
    Deadlines {
        by_process: set
            .processes
            .iter()
            .map(|p| (p.name.clone(), p.heartbeat_deadline_ms as f64))
            .collect(),
        default_ms: 3.0 * set.runtime.heartbeat_period_ms as f64,
    }
}

/// The alerts of `rows`: late against `deadlines`, restarted against the restarts at `baseline`.
fn alerts(
    rows: &[ProcessStatus],
    deadlines: &Deadlines,
    baseline: &BTreeMap<String, u64>,
) -> BTreeMap<String, Alert> {
    rows.iter()
        .filter_map(|r| {
            let deadline = deadlines
                .by_process
                .get(&r.name)
                .copied()
                .unwrap_or(deadlines.default_ms);
            let grew = r
                .restarts
                .saturating_sub(baseline.get(&r.name).copied().unwrap_or(r.restarts));
            let alert = if r.heartbeat_age_ms > deadline {
                Some(Alert::Late)
            } else if grew > 0 {
                Some(Alert::Restarted(grew))
            } else {
                None
            };
            alert.map(|a| (r.name.clone(), a))
        })
        .collect()
}

/// `--watch`: the table redrawn in place every window until Ctrl-C. A process that falls silent
/// keeps its last row, its heartbeat age growing, so it shows as late instead of vanishing.
fn watch(
    sub: &stair_runtime::Subscriber<Heartbeat>,
    window: Duration,
    deadlines: &Deadlines,
) -> anyhow::Result<()> {
    use iceoryx2_bb_posix::signal::SignalHandler;
    use std::io::{IsTerminal, Write};
    let colour = std::io::stdout().is_terminal();
    let mut last: Seen = Seen::new();
    let mut baseline: Option<BTreeMap<String, u64>> = None;
    let mut out = std::io::stdout();
    // The alternate screen, as top uses: the shell's screen comes back on exit.
    write!(out, "\x1b[?1049h\x1b[?25l")?;
    let result = (|| -> anyhow::Result<()> {
        while !SignalHandler::termination_requested() {
            for (name, e) in listen(sub, window)? {
                last.insert(name, e);
            }
            let rows = rows(&last, clock::monotonic_ns());
            let base =
                baseline.get_or_insert_with(|| rows.iter().map(|r| (r.name.clone(), r.restarts)).collect());
            for r in &rows {
                base.entry(r.name.clone()).or_insert(r.restarts);
            }
            let alerts = alerts(&rows, deadlines, base);
            let title = format!(
                "stairctl status --watch: {} processes, {} alert(s); Ctrl-C ends",
                rows.len(),
                alerts.len()
            );
            write!(out, "\x1b[H\x1b[2J{title}\n\n{}", table(&rows, &alerts, colour))?;
            out.flush()?;
        }
        Ok(())
    })();
    write!(out, "\x1b[?25h\x1b[?1049l")?;
    out.flush()?;
    result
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

#[cfg(test)]
mod tests {
    use super::*;

    fn row(name: &str, age_ms: f64, restarts: u64) -> ProcessStatus {
        ProcessStatus {
            name: name.into(),
            pid: 42,
            cores: vec![1],
            state: "active",
            restarts,
            heartbeat_age_ms: age_ms,
            rate_in_hz: 1000.0,
            rate_out_hz: 200.0,
            rejected: 0,
            deadline_misses: 0,
            counters: BTreeMap::new(),
            losses: Vec::new(),
        }
    }

    #[test]
    fn late_heartbeats_and_grown_restarts_are_alerts() {
        let deadlines = Deadlines {
            by_process: [("estimator".to_string(), 150.0)].into(),
            default_ms: 300.0,
        };
        let rows = [
            row("estimator", 151.0, 0),
            row("controller", 20.0, 2),
            row("stairsim", 299.0, 0),
            row("perception", 10.0, 1),
        ];
        let baseline: BTreeMap<String, u64> =
            [("controller".to_string(), 1), ("perception".to_string(), 1)].into();
        let a = alerts(&rows, &deadlines, &baseline);
        assert_eq!(a.get("estimator"), Some(&Alert::Late));
        assert_eq!(a.get("controller"), Some(&Alert::Restarted(1)));
        assert_eq!(a.get("stairsim"), None, "within the default deadline");
        assert_eq!(a.get("perception"), None, "restarts did not grow");
    }

    #[test]
    fn the_table_marks_alerts_in_words_and_in_colour_on_a_terminal() {
        let rows = [row("estimator", 500.0, 0), row("controller", 5.0, 0)];
        let alerts: BTreeMap<String, Alert> = [("estimator".to_string(), Alert::Late)].into();
        let plain = table(&rows, &alerts, false);
        assert!(!plain.contains('\x1b'));
        let est = plain.lines().find(|l| l.starts_with("estimator")).unwrap();
        assert!(est.ends_with("LATE"), "{est}");
        let coloured = table(&rows, &alerts, true);
        let est = coloured.lines().find(|l| l.contains("estimator")).unwrap();
        assert!(
            est.starts_with("\x1b[1;7;31m") && est.ends_with("\x1b[0m"),
            "{est:?}"
        );
        let ctl = coloured.lines().find(|l| l.contains("controller")).unwrap();
        assert!(!ctl.contains('\x1b'), "{ctl:?}");
    }
}
