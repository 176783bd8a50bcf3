//! `stairctl latency [--watch] [--json] [--hlog FILE]`: the latency histograms of every process,
//! merged from their live snapshots.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Duration;

use hdrhistogram::Histogram;
use serde::Serialize;
use shm_types::{LatencySnapshot, topics};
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

/// (process, kind, channel) -> the cumulative histogram.
pub type Latest = BTreeMap<(String, &'static str, String), Histogram<u64>>;

/// The newest snapshot of every histogram of every process instance, merged over instances: a
/// restarted process starts its histograms from zero (a new `started_ns`), and what its previous
/// instance measured still counts.
#[derive(Debug, Default)]
pub struct LatencyBook {
    instances: BTreeMap<(String, &'static str, String), BTreeMap<u64, Histogram<u64>>>,
    pub undecodable: u64,
}

impl LatencyBook {
    pub fn add(&mut self, s: &LatencySnapshot) {
        match decode_snapshot(s) {
            Ok(h) => {
                self.instances
                    .entry((
                        s.process.as_str().into(),
                        s.kind.name(),
                        s.channel.as_str().into(),
                    ))
                    .or_default()
                    .insert(s.started_ns, h);
            }
            Err(_) => self.undecodable += 1,
        }
    }

    /// Every histogram, its instances added together.
    pub fn merged(&self) -> Latest {
        self.instances
            .iter()
            .filter_map(|(key, by_instance)| {
                let mut it = by_instance.values();
                let mut sum = it.next()?.clone();
                for h in it {
                    // Same bounds and precision in every process (telemetry::new_histogram), so
                    // adding cannot fail; a histogram that somehow does is left out, not guessed.
                    sum.add(h).ok()?;
                }
                Some((key.clone(), sum))
            })
            .collect()
    }
}

#[derive(Debug, Serialize)]
pub struct Row {
    pub process: String,
    pub kind: &'static str,
    pub channel: String,
    #[serde(flatten)]
    pub percentiles: Percentiles,
}

/// Count and percentiles of one histogram, µs: how every tool reports a latency.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Percentiles {
    pub count: u64,
    pub p50_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
}

impl From<LatencySummary> for Percentiles {
    fn from(s: LatencySummary) -> Self {
        Self {
            count: s.count,
            p50_us: s.p50_us,
            p99_us: s.p99_us,
            p999_us: s.p999_us,
            max_us: s.max_us,
        }
    }
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let rt = observer(args.config.as_deref(), "latency")?;
    let sub = rt.subscriber(&topics::LATENCY, None)?;
    let mut book = LatencyBook::default();
    loop {
        collect(&sub, Duration::from_millis(args.window_ms), |s| book.add(s))?;
        let latest = book.merged();
        let undecodable = book.undecodable;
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

pub fn rows(latest: &Latest) -> Vec<Row> {
    latest
        .iter()
        .map(|((process, kind, channel), h)| Row {
            process: process.clone(),
            kind,
            channel: channel.clone(),
            percentiles: LatencySummary::of(h).into(),
        })
        .collect()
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
