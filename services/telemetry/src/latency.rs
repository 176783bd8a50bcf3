//! The latency histograms of every process, merged from their live snapshots.

use std::collections::BTreeMap;

use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};
use shm_types::LatencySnapshot;
use stair_runtime::LatencySummary;
use stair_runtime::telemetry::decode_snapshot;

/// (process, kind, channel) -> the cumulative histogram.
pub type Latest = BTreeMap<(String, &'static str, String), Histogram<u64>>;

/// The newest snapshot of every histogram of every process instance, merged over instances: a
/// restarted process starts its histograms from zero (a new `started_ns`), and what its previous
/// instance measured still counts.
#[derive(Debug, Default)]
pub struct LatencyBook {
    instances: BTreeMap<(String, &'static str, String), BTreeMap<u64, Instance>>,
    /// Snapshots whose histogram did not decode (counted, left out).
    pub undecodable: u64,
}

/// One process instance's cumulative histogram and the window it covers (CLOCK_MONOTONIC ns of the
/// set: world time under a real-time factor).
#[derive(Debug, Clone)]
pub struct Instance {
    pub histogram: Histogram<u64>,
    pub since_ns: u64,
    pub taken_ns: u64,
}

impl LatencyBook {
    pub fn add(&mut self, s: &LatencySnapshot) {
        match decode_snapshot(s) {
            Ok(histogram) => {
                self.instances
                    .entry((
                        s.process.as_str().into(),
                        s.kind.name(),
                        s.channel.as_str().into(),
                    ))
                    .or_default()
                    .insert(
                        s.started_ns,
                        Instance {
                            histogram,
                            since_ns: s.since_ns.min(s.taken_ns),
                            taken_ns: s.taken_ns,
                        },
                    );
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
                let mut sum = it.next()?.histogram.clone();
                for i in it {
                    // Same bounds and precision in every process (telemetry::new_histogram), so
                    // adding cannot fail; a histogram that somehow does is left out, not guessed.
                    sum.add(&i.histogram).ok()?;
                }
                Some((key.clone(), sum))
            })
            .collect()
    }

    /// Every (process, kind, channel) with its instances by start time.
    pub fn instances(
        &self,
    ) -> impl Iterator<Item = (&(String, &'static str, String), &BTreeMap<u64, Instance>)> {
        self.instances.iter()
    }

    /// The object `stairctl latency --json` prints and the link serves at `stair/<robot>/latency`.
    pub fn report(&self) -> LatencyReport {
        LatencyReport {
            histograms: rows(&self.merged()),
            undecodable: self.undecodable,
        }
    }
}

/// The merged histograms as rows of percentiles.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LatencyReport {
    pub histograms: Vec<Row>,
    pub undecodable: u64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row {
    pub process: String,
    pub kind: String,
    pub channel: String,
    #[serde(flatten)]
    pub percentiles: Percentiles,
}

/// Count and percentiles of one histogram, µs: how every tool reports a latency.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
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

pub fn rows(latest: &Latest) -> Vec<Row> {
    latest
        .iter()
        .map(|((process, kind, channel), h)| Row {
            process: process.clone(),
            kind: kind.to_string(),
            channel: channel.clone(),
            percentiles: LatencySummary::of(h).into(),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use shm_types::LatencyKind;
    use stair_runtime::Telemetry;

    use super::*;

    fn snapshot(process: &str, started_ns: u64, values: &[u64]) -> LatencySnapshot {
        let mut t = Telemetry::new(process, started_ns);
        let h = t.histogram(LatencyKind::HOP, "sensors/gyro");
        for &v in values {
            t.record(h, v);
        }
        let mut out = None;
        t.snapshots(started_ns + 1, |s| out = Some(*s));
        out.expect("one histogram with data")
    }

    #[test]
    fn a_restarted_process_adds_to_what_its_previous_instance_measured() {
        let mut book = LatencyBook::default();
        book.add(&snapshot("estimator", 1, &[1_000; 10]));
        book.add(&snapshot("estimator", 2, &[2_000; 30]));
        let mut garbled = snapshot("estimator", 3, &[1]);
        garbled.encoded[..8].fill(0xff);
        book.add(&garbled);
        let report = book.report();
        assert_eq!(report.undecodable, 1);
        let [row] = report.histograms.as_slice() else {
            panic!("{report:?}")
        };
        assert_eq!((row.kind.as_str(), row.percentiles.count), ("hop", 40));
        assert!((row.percentiles.p50_us - 2.0).abs() < 0.01, "{row:?}");
        let json = serde_json::to_string(&report).unwrap();
        assert_eq!(serde_json::from_str::<LatencyReport>(&json).unwrap(), report);
    }
}
