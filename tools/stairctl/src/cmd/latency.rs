//! `stairctl latency [--watch] [--json] [--hlog FILE]`: the latency histograms of every process,
//! merged from their live snapshots.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Duration;

use hdrhistogram::Histogram;
use serde::Serialize;
use shm_types::topics;
use stair_runtime::LatencySummary;
use stair_runtime::telemetry::decode_snapshot;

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
}

/// (process, kind, channel) -> the newest cumulative histogram.
pub type Latest = BTreeMap<(String, &'static str, String), Histogram<u64>>;

#[derive(Debug, Serialize)]
struct Row {
    process: String,
    kind: &'static str,
    channel: String,
    count: u64,
    p50_us: f64,
    p99_us: f64,
    p999_us: f64,
    max_us: f64,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let rt = observer(args.config.as_deref(), "latency")?;
    let sub = rt.subscriber(&topics::LATENCY, None)?;
    let mut latest = Latest::new();
    let mut undecodable = 0u64;
    loop {
        collect(
            &sub,
            Duration::from_millis(args.window_ms),
            |s| match decode_snapshot(s) {
                Ok(h) => {
                    latest.insert(
                        (
                            s.process.as_str().into(),
                            s.kind.name(),
                            s.channel.as_str().into(),
                        ),
                        h,
                    );
                }
                Err(_) => undecodable += 1,
            },
        )?;
        let rows = rows(&latest);
        if args.json {
            println!(
                "{}",
                serde_json::to_string(
                    &serde_json::json!({ "histograms": rows, "undecodable": undecodable })
                )?
            );
        } else {
            print_table(&rows);
        }
        if let Some(path) = &args.hlog {
            write_hlog(path, &latest)?;
        }
        if !args.watch {
            return Ok(());
        }
    }
}

fn rows(latest: &Latest) -> Vec<Row> {
    latest
        .iter()
        .map(|((process, kind, channel), h)| {
            let s = LatencySummary::of(h);
            Row {
                process: process.clone(),
                kind,
                channel: channel.clone(),
                count: s.count,
                p50_us: s.p50_us,
                p99_us: s.p99_us,
                p999_us: s.p999_us,
                max_us: s.max_us,
            }
        })
        .collect()
}

fn print_table(rows: &[Row]) {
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
            r.process, r.kind, r.channel, r.count, r.p50_us, r.p99_us, r.p999_us, r.max_us
        );
    }
}

/// One interval-log entry per histogram, tagged `process/kind/channel`, readable by HdrHistogram's
/// standard tools (HistogramLogAnalyzer, hdr-plot).
pub fn write_hlog(path: &std::path::Path, latest: &Latest) -> anyhow::Result<()> {
    use hdrhistogram::serialization::V2DeflateSerializer;
    use hdrhistogram::serialization::interval_log::{IntervalLogWriterBuilder, Tag};
    let mut file = std::io::BufWriter::new(std::fs::File::create(path)?);
    let mut serializer = V2DeflateSerializer::new();
    let mut writer = IntervalLogWriterBuilder::new()
        .with_max_value_divisor(1_000.0)
        .begin_log_with(&mut file, &mut serializer)?;
    for ((process, kind, channel), h) in latest {
        let tag = format!("{process}/{kind}/{channel}").replace([' ', ',', '='], "_");
        let tag = Tag::new(&tag).ok_or_else(|| anyhow::anyhow!("bad hlog tag {tag}"))?;
        writer.write_histogram(h, Duration::ZERO, Duration::from_secs(1), Some(tag))?;
    }
    Ok(())
}
