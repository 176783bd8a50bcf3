//! `stairctl status [--json]`: every process of the set, from its heartbeats.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Duration;

use shm_types::{Heartbeat, topics};
use stair_config::processes::ProcessSet;
use stair_runtime::clock;
use stair_telemetry::{HeartbeatWindow, Loss, ProcessStatus, StatusReport};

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
    #[command(flatten)]
    remote: super::remote::RemoteArgs,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    if let Some(robot) = args.remote.remote.clone() {
        anyhow::ensure!(
            !args.watch,
            "--watch is for this machine's set; --remote asks once"
        );
        let body = super::remote::fetch(&args.remote, &robot, |k| k.status())?;
        let report: StatusReport = serde_json::from_slice(&body)?;
        return print_report(report, &args);
    }
    let rt = observer(args.config.as_deref(), "status")?;
    let sub = rt.subscriber(&topics::HEARTBEAT, None)?;
    let window = Duration::from_millis(args.window_ms);
    if args.watch {
        return watch(&sub, window, &deadlines(args.config.as_deref()));
    }
    let report = listen(&sub, window)?.report(clock::monotonic_ns());
    print_report(report, &args)
}

/// The report as JSON or as the table, alike for this machine's set and a remote one.
fn print_report(report: StatusReport, args: &Args) -> anyhow::Result<()> {
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    let rows = report.processes;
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
fn listen(sub: &stair_runtime::Subscriber<Heartbeat>, window: Duration) -> anyhow::Result<HeartbeatWindow> {
    let mut seen = HeartbeatWindow::default();
    collect(sub, window, |s| seen.observe(s, s.header().published_ns))?;
    Ok(seen)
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
    let mut last = HeartbeatWindow::default();
    let mut baseline: Option<BTreeMap<String, u64>> = None;
    let mut out = std::io::stdout();
    // The alternate screen, as top uses: the shell's screen comes back on exit.
    write!(out, "\x1b[?1049h\x1b[?25l")?;
    let result = (|| -> anyhow::Result<()> {
        while !SignalHandler::termination_requested() {
            last.update(listen(sub, window)?);
            let rows = last.report(clock::monotonic_ns()).processes;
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

#[cfg(test)]
mod tests {
    use super::*;

    fn row(name: &str, age_ms: f64, restarts: u64) -> ProcessStatus {
        ProcessStatus {
            name: name.into(),
            pid: 42,
            cores: vec![1],
            state: "active".into(),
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
