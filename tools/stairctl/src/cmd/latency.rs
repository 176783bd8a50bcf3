//! `stairctl latency [--watch] [--json] [--hlog FILE]`: the latency histograms of every process,
//! merged from their live snapshots.

use std::path::PathBuf;
use std::time::Duration;

use hdrhistogram::Histogram;
use shm_types::topics;

use super::observe::{collect, observer};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// How long to listen for snapshots, ms (at least one snapshot period).
    #[arg(long, default_value_t = 1500)]
    window_ms: u64,
    /// Refresh every window until Ctrl-C.
    #[arg(long)]
    watch: bool,
    #[arg(long)]
    json: bool,
    /// Also write the histograms as a standard HdrHistogram interval log.
    #[arg(long)]
    hlog: Option<PathBuf>,
    #[arg(long)]
    config: Option<PathBuf>,
    #[command(flatten)]
    remote: super::remote::RemoteArgs,
}

pub use stair_telemetry::latency::{LatencyBook, Latest, Percentiles, Row, rows};

/// One entry per histogram and process instance, with its window, in order of window start
/// (readers of interval logs expect ascending timestamps).
fn entries(book: &LatencyBook) -> Vec<HlogEntry<'_>> {
    let mut v: Vec<HlogEntry<'_>> = book
        .instances()
        .flat_map(|((process, kind, channel), by_instance)| {
            by_instance.values().map(move |i| HlogEntry {
                tag: format!("{process}/{kind}/{channel}").replace([' ', ',', '='], "_"),
                since_ns: i.since_ns,
                taken_ns: i.taken_ns,
                histogram: &i.histogram,
            })
        })
        .collect();
    v.sort_by(|a, b| (a.since_ns, &a.tag).cmp(&(b.since_ns, &b.tag)));
    v
}
#[derive(Debug)]
struct HlogEntry<'a> {
    tag: String,
    since_ns: u64,
    taken_ns: u64,
    histogram: &'a Histogram<u64>,
}

/// One instant on both clocks: the set's monotonic clock, on which the snapshots' windows are
/// stamped, and the real-time clock an interval log's `StartTime` is written in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ClockPair {
    pub monotonic_ns: u64,
    pub unix: Duration,
}

impl ClockPair {
    pub fn now() -> Self {
        Self {
            monotonic_ns: stair_runtime::clock::monotonic_ns(),
            unix: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .unwrap_or_default(),
        }
    }

    /// The real time of monotonic instant `t_ns` (at or before this pair).
    fn unix_of(&self, t_ns: u64) -> Duration {
        self.unix
            .saturating_sub(Duration::from_nanos(self.monotonic_ns.saturating_sub(t_ns)))
    }
}

pub fn run(args: Args) -> anyhow::Result<()> {
    if let Some(robot) = args.remote.remote.clone() {
        anyhow::ensure!(
            !args.watch && args.hlog.is_none(),
            "--remote gives the merged percentiles once; --watch and --hlog need this machine's set"
        );
        let body = super::remote::fetch(&args.remote, &robot, |k| k.latency())?;
        let report: stair_telemetry::LatencyReport = serde_json::from_slice(&body)?;
        if args.json {
            println!("{}", serde_json::to_string(&report)?);
        } else {
            print_table(&report.histograms);
        }
        return Ok(());
    }
    let rt = observer(args.config.as_deref(), "latency")?;
    let sub = rt.subscriber(&topics::LATENCY, None)?;
    let mut book = LatencyBook::default();
    loop {
        collect(&sub, Duration::from_millis(args.window_ms), |s| book.add(s))?;
        let report = book.report();
        if args.json {
            println!("{}", serde_json::to_string(&report)?);
        } else {
            print_table(&report.histograms);
        }
        if let Some(path) = &args.hlog {
            write_hlog(path, &book)?;
        }
        if !args.watch {
            return Ok(());
        }
    }
}

pub fn print_table(rows: &[Row]) {
    if rows.is_empty() {
        println!("no latency snapshots (is the set running under this prefix?)");
        return;
    }
    println!(
        "{:<14} {:<10} {:<26} {:>9} {:>9} {:>9} {:>9} {:>9}",
        "process", "kind", "channel", "count", "p50 us", "p99 us", "p99.9 us", "max us"
    );
    for r in rows {
        println!(
            "{:<14} {:<10} {:<26} {:>9} {:>9.1} {:>9.1} {:>9.1} {:>9.1}",
            r.process,
            r.kind,
            r.channel,
            r.percentiles.count,
            r.percentiles.p50_us,
            r.percentiles.p99_us,
            r.percentiles.p999_us,
            r.percentiles.max_us
        );
    }
}

/// One interval-log entry per histogram and process instance, tagged `process/kind/channel`,
/// readable by HdrHistogram's standard tools (HistogramLogAnalyzer, hdr-plot, HdrHistogram_py).
///
/// Each entry is the instance's cumulative histogram with the window it covers: from the
/// histogram's creation (`since_ns`) to its newest snapshot (`taken_ns`), so adding the entries of
/// one tag gives the merged histogram. The header carries `#[StartTime]` and `#[BaseTime]`, both
/// the earliest window's start in seconds since the epoch (whole milliseconds, as the log's
/// timestamps are written), and every entry's timestamp is its start relative to `BaseTime`.
pub fn write_hlog(path: &std::path::Path, book: &LatencyBook) -> anyhow::Result<()> {
    let mut file = std::io::BufWriter::new(std::fs::File::create(path)?);
    write_hlog_to(&mut file, book, ClockPair::now())?;
    use std::io::Write;
    file.flush()?;
    Ok(())
}

/// [`write_hlog`] into any writer, with the clocks read at `now`.
fn write_hlog_to(out: &mut impl std::io::Write, book: &LatencyBook, now: ClockPair) -> anyhow::Result<()> {
    use hdrhistogram::serialization::V2DeflateSerializer;
    use hdrhistogram::serialization::interval_log::{IntervalLogWriterBuilder, Tag};
    let entries = entries(book);
    let first = entries.first().map_or(now.monotonic_ns, |e| e.since_ns);
    let base = Duration::from_millis(now.unix_of(first).as_millis() as u64);
    let mut serializer = V2DeflateSerializer::new();
    let mut builder = IntervalLogWriterBuilder::new();
    builder
        .add_comment("stairctl latency: cumulative histograms (ns), one per process instance")
        .with_start_time(std::time::UNIX_EPOCH + base)
        .with_base_time(std::time::UNIX_EPOCH + base)
        .with_max_value_divisor(1_000.0);
    let mut writer = builder.begin_log_with(out, &mut serializer)?;
    for e in &entries {
        let tag = Tag::new(&e.tag).ok_or_else(|| anyhow::anyhow!("bad hlog tag {}", e.tag))?;
        let start = now.unix_of(e.since_ns).saturating_sub(base);
        let length = Duration::from_nanos(e.taken_ns - e.since_ns);
        writer.write_histogram(e.histogram, start, length, Some(tag))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use std::path::{Path, PathBuf};
    use std::process::Command;

    use shm_types::{LatencyKind, LatencySnapshot};
    use stair_runtime::Telemetry;

    use super::*;

    /// A snapshot of `values` as process `process` (started at `started_ns`) publishes it, covering
    /// `since_ns..taken_ns`.
    fn snapshot(
        process: &str,
        started_ns: u64,
        values: &[u64],
        since_ns: u64,
        taken_ns: u64,
    ) -> LatencySnapshot {
        let mut t = Telemetry::new(process, started_ns);
        let h = t.histogram(LatencyKind::HOP, "sensors/gyro");
        for &v in values {
            t.record(h, v);
        }
        let mut out = None;
        t.snapshots(taken_ns, |s| out = Some(*s));
        let mut s = out.expect("one histogram with data");
        s.since_ns = since_ns;
        s
    }

    const S: u64 = 1_000_000_000;

    /// Two instances of the estimator (a restart) and a controller, with their windows.
    fn book() -> LatencyBook {
        let mut book = LatencyBook::default();
        let a: Vec<u64> = (1..=1000).map(|i| i * 1_000).collect();
        let b: Vec<u64> = (1..=500).map(|i| i * 10_000).collect();
        let c: Vec<u64> = (1..=2000).map(|i| 5_000 + i).collect();
        book.add(&snapshot("estimator", 100 * S, &a, 100 * S + S / 2, 130 * S));
        book.add(&snapshot("estimator", 131 * S, &b, 131 * S + S / 4, 150 * S));
        book.add(&snapshot("controller", 101 * S, &c, 101 * S, 150 * S));
        book
    }

    /// 2026-12-17T00:00:00Z, on the monotonic clock's 200 s.
    const NOW: ClockPair = ClockPair {
        monotonic_ns: 200 * S,
        unix: Duration::from_secs(1_797_465_600),
    };

    #[test]
    fn each_entry_has_its_real_window_after_a_start_time_header() {
        let mut out = Vec::new();
        write_hlog_to(&mut out, &book(), NOW).unwrap();
        let text = String::from_utf8(out).unwrap();
        // The earliest window starts at monotonic 100.5 s, 99.5 s before NOW.
        let start = 1_797_465_600.0 - 99.5;
        assert!(text.contains(&format!("#[StartTime: {start:.3} ")), "{text}");
        assert!(text.contains(&format!("#[BaseTime: {start:.3} ")), "{text}");
        let lines: Vec<&str> = text.lines().filter(|l| l.starts_with("Tag=")).collect();
        let fields: Vec<(&str, &str, &str)> = lines
            .iter()
            .map(|l| {
                let f: Vec<&str> = l.split(',').collect();
                (f[0], f[1], f[2])
            })
            .collect();
        assert_eq!(
            fields,
            [
                ("Tag=estimator/hop/sensors/gyro", "0.000", "29.500"),
                ("Tag=controller/hop/sensors/gyro", "0.500", "49.000"),
                ("Tag=estimator/hop/sensors/gyro", "30.750", "18.750"),
            ]
        );
    }

    /// A Python with PyPI `hdrhistogram` (HdrHistogram_py), in a venv under target/ made on first
    /// use; `None` (the test says it is skipped) where Python or the package index is unreachable.
    fn python_hdrh() -> Option<PathBuf> {
        let venv = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target/pyenv/hdrh");
        let python = venv.join("bin/python");
        let usable = |py: &Path| {
            Command::new(py)
                .args(["-c", "import hdrh.log"])
                .output()
                .is_ok_and(|o| o.status.success())
        };
        if usable(&python) {
            return Some(python);
        }
        let made = Command::new("python3")
            .args(["-m", "venv"])
            .arg(&venv)
            .output()
            .is_ok_and(|o| o.status.success());
        let installed = made
            && Command::new(venv.join("bin/pip"))
                .args([
                    "install",
                    "--quiet",
                    "--timeout",
                    "30",
                    "--retries",
                    "1",
                    "hdrhistogram",
                ])
                .output()
                .is_ok_and(|o| o.status.success());
        (installed && usable(&python)).then_some(python)
    }

    /// What an independent reader finds in the log: HdrHistogram_py's `HistogramLogReader`.
    const READER: &str = r#"
import json, sys
from hdrh.histogram import HdrHistogram
from hdrh.log import HistogramLogReader
reader = HistogramLogReader(sys.argv[1], HdrHistogram(1, 10_000_000_000, 3))
while True:
    h = reader.get_next_interval_histogram()
    if h is None:
        break
    print(json.dumps({
        "tag": h.get_tag(),
        "start_s": h.get_start_time_stamp() / 1000.0,
        "end_s": h.get_end_time_stamp() / 1000.0,
        "count": h.get_total_count(),
        "p50": h.get_value_at_percentile(50),
        "p99": h.get_value_at_percentile(99),
        "max": h.get_max_value(),
    }))
print(json.dumps({"start_time_s": reader.get_start_time_sec()}))
"#;

    #[test]
    fn hdrhistogram_py_reads_the_windows_counts_and_percentiles() {
        let Some(python) = python_hdrh() else {
            eprintln!("skipped: no Python with PyPI hdrhistogram (python3 -m venv or pip unavailable)");
            return;
        };
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("latency.hlog");
        let book = book();
        let mut file = std::fs::File::create(&path).unwrap();
        write_hlog_to(&mut file, &book, NOW).unwrap();
        drop(file);
        let out = Command::new(python)
            .arg("-c")
            .arg(READER)
            .arg(&path)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let read: Vec<serde_json::Value> = String::from_utf8(out.stdout)
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        let unix0 = NOW.unix.as_secs_f64() - 200.0;
        assert_eq!(read.last().unwrap()["start_time_s"].as_f64(), Some(unix0 + 100.5));
        let entries = entries(&book);
        assert_eq!(read.len() - 1, entries.len());
        for (r, e) in read.iter().zip(&entries) {
            let near = |key: &str, want: f64| {
                let got = r[key].as_f64().unwrap();
                assert!((got - want).abs() < 1e-3, "{}: {key} {got} != {want}", e.tag);
            };
            assert_eq!(r["tag"], e.tag.as_str());
            near("start_s", unix0 + e.since_ns as f64 / 1e9);
            near("end_s", unix0 + e.taken_ns as f64 / 1e9);
            assert_eq!(r["count"].as_u64(), Some(e.histogram.len()), "{}", e.tag);
            for (key, q) in [("p50", 0.5), ("p99", 0.99)] {
                let want = e.histogram.value_at_quantile(q) as f64;
                let got = r[key].as_f64().unwrap();
                // Both report a value of the same bucket: equal within the 3 significant figures.
                assert!(
                    (got - want).abs() <= want * 1e-3,
                    "{}: {key} {got} != {want}",
                    e.tag
                );
            }
            let max = e.histogram.max() as f64;
            assert!(
                (r["max"].as_f64().unwrap() - max).abs() <= max * 1e-3,
                "{}",
                e.tag
            );
        }
    }
}
