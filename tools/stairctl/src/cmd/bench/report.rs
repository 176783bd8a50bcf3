//! The bench's results: per payload, bare and runtime percentiles and their ratio.

use serde::Serialize;
use stair_runtime::LatencySummary;

use crate::cmd::latency::Percentiles;

#[derive(Debug, Serialize)]
pub struct Ratio {
    pub p50: f64,
    pub p99: f64,
}

#[derive(Debug, Serialize)]
pub struct PayloadResult {
    pub payload_bytes: usize,
    pub bare: Percentiles,
    pub runtime: Percentiles,
    pub ratio: Ratio,
}

impl PayloadResult {
    pub fn new(payload_bytes: usize, bare: LatencySummary, runtime: LatencySummary) -> Self {
        Self {
            payload_bytes,
            ratio: Ratio {
                p50: runtime.p50_us / bare.p50_us,
                p99: runtime.p99_us / bare.p99_us,
            },
            bare: bare.into(),
            runtime: runtime.into(),
        }
    }
}

#[derive(Debug, Serialize)]
pub struct Setup {
    pub publisher_core: Option<usize>,
    pub subscriber_core: Option<usize>,
    pub interval_us: u64,
    pub rounds: usize,
    pub cores_online: usize,
}

#[derive(Debug, Serialize)]
pub struct IpcReport {
    pub small: PayloadResult,
    pub frame: PayloadResult,
    pub setup: Setup,
}

impl IpcReport {
    pub fn print_table(&self) {
        println!(
            "one-way latency, publish -> WaitSet wake-up -> receive, two processes (publisher core {}, subscriber core {})",
            core_label(self.setup.publisher_core),
            core_label(self.setup.subscriber_core)
        );
        println!(
            "{:<8} {:<8} {:>8} {:>10} {:>10} {:>10} {:>10}",
            "payload", "path", "count", "p50 us", "p99 us", "p99.9 us", "max us"
        );
        for (name, r) in [("small", &self.small), ("frame", &self.frame)] {
            for (path, p) in [("bare", &r.bare), ("runtime", &r.runtime)] {
                println!(
                    "{:<8} {:<8} {:>8} {:>10.1} {:>10.1} {:>10.1} {:>10.1}",
                    name, path, p.count, p.p50_us, p.p99_us, p.p999_us, p.max_us
                );
            }
            println!(
                "{:<8} {:<8} runtime/bare: p50 {:.3}, p99 {:.3}  ({} B payload)",
                "", "ratio", r.ratio.p50, r.ratio.p99, r.payload_bytes
            );
        }
    }
}

fn core_label(c: Option<usize>) -> String {
    c.map_or_else(|| "any".into(), |c| c.to_string())
}
