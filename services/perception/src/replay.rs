//! Replay of a recorded log through the laser algorithm (`stairctl replay laser`).
//!
//! The library does the work and stays clock-free: the caller pushes scans one at a time (timing the
//! pushes if it wants to) and then hands the elapsed time to the summary. The report serialises
//! to the JSON the CLI prints with `--json`: `{"scans": [{"index", "heading_deg", "d_left_m",
//! "d_right_m", "segments"}...], "summary": {...}}`, where `segments` is the number of line segments
//! found in the scan.

use std::collections::BTreeMap;

use serde::Serialize;

use crate::carmen::{CarmenScan, MalformedLine};
use crate::laser::{LaserParams, LaserReject, ScanGeometry, WallExtractor};

/// Why a replayed scan gave no heading.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
pub enum ReplayReject {
    /// The log line itself could not be read.
    Malformed(MalformedLine),
    /// The laser algorithm refused the scan.
    Laser(LaserReject),
}

impl ReplayReject {
    /// Stable snake_case name for summaries.
    pub fn name(self) -> &'static str {
        match self {
            Self::Malformed(_) => "malformed_line",
            Self::Laser(r) => r.name(),
        }
    }
}

impl std::fmt::Display for ReplayReject {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Malformed(m) => write!(f, "malformed line: {m}"),
            Self::Laser(r) => write!(f, "{r}"),
        }
    }
}

/// One scan of the replay.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScanRecord {
    /// Index among the log's FLASER lines, from 0.
    pub index: usize,
    /// Heading relative to the walls (CCW positive, mod 90 deg in [-45, 45)), `None` without observation.
    pub heading_deg: Option<f64>,
    pub d_left_m: Option<f64>,
    pub d_right_m: Option<f64>,
    /// Line segments found.
    pub segments: usize,
    /// Why there is no heading (shown in the table; not part of the JSON record).
    #[serde(skip)]
    pub reject: Option<ReplayReject>,
    /// Heading standard deviation, deg (table only).
    #[serde(skip)]
    pub heading_sigma_deg: Option<f64>,
}

/// Totals of a replay.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ReplaySummary {
    pub scans: usize,
    /// Scans with a heading.
    pub observed: usize,
    /// Scans with both walls (d_L and d_R).
    pub both_walls: usize,
    /// Scans without a heading, by reason.
    pub no_observation: BTreeMap<&'static str, usize>,
    /// Wall-clock time of the algorithm over all scans, as measured by the caller.
    pub elapsed_s: Option<f64>,
    /// `elapsed_s` per scan, microseconds.
    pub time_per_scan_us: Option<f64>,
}

impl ReplaySummary {
    /// Record the caller's measurement of the time the scans took.
    pub fn set_elapsed(&mut self, elapsed_s: f64) {
        self.elapsed_s = Some(elapsed_s);
        self.time_per_scan_us = (self.scans > 0).then(|| elapsed_s * 1e6 / self.scans as f64);
    }
}

/// The whole replay.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ReplayReport {
    pub scans: Vec<ScanRecord>,
    pub summary: ReplaySummary,
}

/// Replays scans one at a time; extractors are made per beam layout on first use.
#[derive(Debug)]
pub struct LaserReplay {
    params: LaserParams,
    max_range_m: f64,
    extractors: Vec<(u64, WallExtractor)>,
    report: ReplayReport,
}

impl LaserReplay {
    /// `max_range_m`: readings at or beyond it are treated as no echo (the replay sees the log as a
    /// scanner of that range would; the laser sits at the robot's centre, so distances are from it).
    pub fn new(params: LaserParams, max_range_m: f64) -> Self {
        Self {
            params,
            max_range_m,
            extractors: Vec::new(),
            report: ReplayReport::default(),
        }
    }

    /// Run one scan through the algorithm and record it.
    pub fn push(&mut self, scan: &CarmenScan) {
        let record = match &scan.data {
            Err(m) => rejected(scan.index, ReplayReject::Malformed(*m)),
            Ok(data) => {
                let key = data.resolution_deg.to_bits();
                let at = match self.extractors.iter().position(|(k, _)| *k == key) {
                    Some(i) => i,
                    None => {
                        let geometry = ScanGeometry {
                            resolution_deg: data.resolution_deg,
                            max_range_m: self.max_range_m,
                            mount_forward_m: 0.0,
                        };
                        self.extractors
                            .push((key, WallExtractor::new(self.params.clone(), geometry)));
                        self.extractors.len() - 1
                    }
                };
                match self.extractors[at].1.observe_seq(&data.ranges, scan.index as u64) {
                    Ok(w) => ScanRecord {
                        index: scan.index,
                        heading_deg: Some(w.heading_rad.to_degrees()),
                        d_left_m: w.d_left_m,
                        d_right_m: w.d_right_m,
                        segments: w.segments.len(),
                        reject: None,
                        heading_sigma_deg: Some(w.heading_variance_rad2.sqrt().to_degrees()),
                    },
                    Err(e) => rejected(scan.index, ReplayReject::Laser(e.reason)),
                }
            }
        };
        let s = &mut self.report.summary;
        s.scans += 1;
        match record.reject {
            None => s.observed += 1,
            Some(r) => *s.no_observation.entry(r.name()).or_default() += 1,
        }
        if record.d_left_m.is_some() && record.d_right_m.is_some() {
            s.both_walls += 1;
        }
        self.report.scans.push(record);
    }

    /// The report so far.
    pub fn finish(self) -> ReplayReport {
        self.report
    }
}

fn rejected(index: usize, reject: ReplayReject) -> ScanRecord {
    ScanRecord {
        index,
        heading_deg: None,
        d_left_m: None,
        d_right_m: None,
        segments: 0,
        reject: Some(reject),
        heading_sigma_deg: None,
    }
}

/// Replay every scan of a log (no timing).
pub fn replay_scans(scans: &[CarmenScan], params: &LaserParams, max_range_m: f64) -> ReplayReport {
    let mut replay = LaserReplay::new(params.clone(), max_range_m);
    for s in scans {
        replay.push(s);
    }
    replay.finish()
}
