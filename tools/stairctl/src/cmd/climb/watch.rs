//! Watching a climb from outside the set: ground truth for progress, the estimator's and the
//! perception's outputs for the plots, heartbeats for restarts, latency snapshots for the table.
//!
//! Everything is put on the simulator's clock: a truth sample carries both its simulated time and
//! the monotonic time of that instant, and every other sample is placed by its origin time (when the
//! sensor sample behind it was taken), so the plots show each estimate where it belongs.

use std::collections::{BTreeMap, BTreeSet};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use shm_types::{
    AttitudeEstimate, Heartbeat, LaserWalls, LatencySnapshot, SimPhase, SimTruth, TrackCommand, VisionEdges,
    topics,
};
use stair_runtime::{Received, Runtime, Subscriber};

use super::accuracy::{EstimatePoint, EstimatorErrors, Scorer, TruthPoint};
use crate::cmd::latency::LatencyBook;

/// A process's cost while the robot climbed (see [`Watch::resources`]).
#[derive(Debug, Clone, serde::Serialize)]
pub struct ClimbResources {
    pub wait_strategy: &'static str,
    pub memory_locked: bool,
    /// % of one core.
    pub cpu_percent: f64,
    pub page_faults: u64,
    /// Allocations while handling input data beyond iceoryx2's one per loaned sample; `None`
    /// where the binary does not count them.
    pub hot_path_allocations: Option<u64>,
    /// Samples published while handling input data (each one allocation inside iceoryx2 0.10).
    pub hot_path_loans: u64,
    /// Every allocation of the event loop's thread (heartbeats, snapshots, the WaitSet included).
    pub loop_allocations: Option<u64>,
    /// Moves a spinner made in its core's round while the robot climbed (`turn_moves`).
    pub turn_moves: u64,
}

/// The robot counts as moving above this ground speed (m/s): the start of a plan's clock.
const MOVING_M_S: f64 = 0.05;

/// The subscribers of a climb watch and what they have seen so far.
pub struct Watch {
    truth: Subscriber<SimTruth>,
    attitude: Subscriber<AttitudeEstimate>,
    laser: Subscriber<LaserWalls>,
    vision: Subscriber<VisionEdges>,
    commands: Subscriber<TrackCommand>,
    heartbeats: Subscriber<Heartbeat>,
    snapshots: Subscriber<LatencySnapshot>,
    estimate_csv: BufWriter<File>,
    observations_csv: BufWriter<File>,
    commands_csv: BufWriter<File>,
    /// Simulated time minus monotonic time, s (from the newest truth sample).
    sim_offset_s: Option<f64>,
    pub last_truth: Option<SimTruth>,
    /// Monotonic ns of the first truth sample in which the robot moved.
    pub moving_since_ns: Option<u64>,
    /// Monotonic ns of the newest track command (its publication).
    pub last_command_ns: Option<u64>,
    /// Every pid each process heartbeated under, in order of appearance.
    pub pids: BTreeMap<String, Vec<u32>>,
    pub latest_heartbeat: BTreeMap<String, Heartbeat>,
    /// Each process's heartbeat when the robot first moved, and when that was: the start of the
    /// steady state its resource usage is judged over.
    pub heartbeat_when_moving: Option<(BTreeMap<String, Heartbeat>, std::time::Instant)>,
    /// When the newest heartbeat arrived.
    latest_heartbeat_at: Option<std::time::Instant>,
    pub latency: LatencyBook,
    /// The estimator against the truth over the ascent (`accuracy`).
    scorer: Scorer,
}

/// What one poll of the watch saw, for the chaos timeline.
#[derive(Debug, Default)]
pub struct Seen {
    /// (monotonic ns, motor command counts left/right) of every truth sample.
    pub truth: Vec<(u64, [i32; 2])>,
    /// (process, new pid, monotonic ns): a process heartbeating under a pid not seen before.
    pub new_pids: Vec<(String, u32, u64)>,
}

impl Watch {
    pub fn new(rt: &Runtime, run_dir: &Path) -> anyhow::Result<Self> {
        let csv = |name: &str, header: &str| -> anyhow::Result<BufWriter<File>> {
            let mut w = BufWriter::new(File::create(run_dir.join(name))?);
            writeln!(w, "{header}")?;
            Ok(w)
        };
        Ok(Self {
            truth: rt.subscriber(&topics::SIM_TRUTH, None)?,
            attitude: rt.subscriber(&topics::ATTITUDE, None)?,
            laser: rt.subscriber(&topics::LASER_WALLS, None)?,
            vision: rt.subscriber(&topics::VISION_EDGES, None)?,
            commands: rt.subscriber(&topics::TRACK_COMMAND, None)?,
            heartbeats: rt.subscriber(&topics::HEARTBEAT, None)?,
            snapshots: rt.subscriber(&topics::LATENCY, None)?,
            estimate_csv: csv("estimate.csv", "t_s,heading_deg,pitch_deg,roll_deg,status")?,
            observations_csv: csv("observations.csv", "t_s,source,heading_deg,ln_dl_dr")?,
            commands_csv: csv("commands.csv", "t_s,left_m_s,right_m_s,arm_deg,mode,phase")?,
            sim_offset_s: None,
            last_truth: None,
            moving_since_ns: None,
            last_command_ns: None,
            pids: BTreeMap::new(),
            latest_heartbeat: BTreeMap::new(),
            heartbeat_when_moving: None,
            latest_heartbeat_at: None,
            latency: LatencyBook::default(),
            scorer: Scorer::default(),
        })
    }

    fn sim_time(&self, monotonic_ns: u64) -> Option<f64> {
        self.sim_offset_s.map(|o| monotonic_ns as f64 / 1e9 + o)
    }

    /// Drain every subscriber once.
    pub fn poll(&mut self) -> anyhow::Result<Seen> {
        let mut seen = Seen::default();
        while let Some(s) = self.truth.receive()? {
            let ns = s.header().acquired_ns;
            self.sim_offset_s = Some(s.t_s - ns as f64 / 1e9);
            if self.moving_since_ns.is_none() && s.speed_m_s.abs() > MOVING_M_S {
                self.moving_since_ns = Some(ns);
            }
            seen.truth.push((ns, s.motor_command_counts));
            self.scorer.add_truth(TruthPoint {
                t_s: s.t_s,
                heading_rad: s.heading_rad,
                pitch_rad: s.pitch_rad,
                roll_rad: s.roll_rad,
                in_ascent: s.progress_m >= 0.0
                    && (s.phase == SimPhase::MOUNTING || s.phase == SimPhase::FLIGHT),
            });
            self.last_truth = Some(*s);
        }
        while let Some(s) = self.attitude.receive()? {
            if let Some(t) = self.sim_time(origin(&s)) {
                self.scorer.add_estimate(EstimatePoint {
                    t_s: t,
                    heading_rad: s.heading_rad,
                    pitch_rad: s.pitch_rad,
                    roll_rad: s.roll_rad,
                });
                writeln!(
                    self.estimate_csv,
                    "{t:.4},{:.4},{:.4},{:.4},{}",
                    s.heading_rad.to_degrees(),
                    s.pitch_rad.to_degrees(),
                    s.roll_rad.to_degrees(),
                    s.status.0
                )?;
            }
        }
        while let Some(s) = self.laser.receive()? {
            if s.status.has_heading()
                && let Some(t) = self.sim_time(origin(&s))
            {
                let ln = if s.status == shm_types::ObservationStatus::OK {
                    format!("{:.5}", (s.d_left_m / s.d_right_m).ln())
                } else {
                    String::new()
                };
                writeln!(
                    self.observations_csv,
                    "{t:.4},laser,{:.4},{ln}",
                    s.heading_rad.to_degrees()
                )?;
            }
        }
        while let Some(s) = self.vision.receive()? {
            if s.status.has_heading()
                && let Some(t) = self.sim_time(origin(&s))
            {
                let ln = if s.status == shm_types::ObservationStatus::OK && s.d_ratio > 0.0 {
                    format!("{:.5}", s.d_ratio.ln())
                } else {
                    String::new()
                };
                writeln!(
                    self.observations_csv,
                    "{t:.4},vision,{:.4},{ln}",
                    s.heading_rad.to_degrees()
                )?;
            }
        }
        while let Some(s) = self.commands.receive()? {
            self.last_command_ns = Some(s.header().published_ns);
            if let Some(t) = self.sim_time(origin(&s)) {
                writeln!(
                    self.commands_csv,
                    "{t:.4},{:.4},{:.4},{:.2},{},{}",
                    s.left_m_s,
                    s.right_m_s,
                    s.arm_angle_rad.to_degrees(),
                    s.mode.0,
                    s.phase
                )?;
            }
        }
        while let Some(s) = self.heartbeats.receive()? {
            let name = s.process.as_str().to_string();
            let pids = self.pids.entry(name.clone()).or_default();
            if !pids.contains(&s.pid) {
                pids.push(s.pid);
                seen.new_pids.push((name.clone(), s.pid, s.header().published_ns));
            }
            self.latest_heartbeat.insert(name, *s);
            self.latest_heartbeat_at = Some(std::time::Instant::now());
        }
        while let Some(s) = self.snapshots.receive()? {
            self.latency.add(&s);
        }
        if self.moving_since_ns.is_some() && self.heartbeat_when_moving.is_none() {
            let at = self
                .latest_heartbeat
                .iter()
                .map(|(name, hb)| (name.clone(), *hb))
                .collect();
            self.heartbeat_when_moving = Some((at, std::time::Instant::now()));
        }
        Ok(seen)
    }

    /// What each process cost while the robot climbed: from its heartbeat when the robot first
    /// moved to its newest one (a process restarted in between is left out: its counters began
    /// again).
    pub fn resources(&self) -> BTreeMap<String, ClimbResources> {
        let Some((at, since)) = &self.heartbeat_when_moving else {
            return BTreeMap::new();
        };
        let until = self.latest_heartbeat_at.unwrap_or_else(std::time::Instant::now);
        let wall_ns = until.saturating_duration_since(*since).as_nanos().max(1) as f64;
        self.latest_heartbeat
            .iter()
            .filter_map(|(name, now)| {
                let then = at.get(name)?;
                (then.pid == now.pid).then(|| {
                    let (a, b) = (&then.resources, &now.resources);
                    let counted = b.allocations_counted == 1;
                    (
                        name.clone(),
                        ClimbResources {
                            wait_strategy: b.wait_strategy_name(),
                            memory_locked: b.memory_locked == 1,
                            cpu_percent: b.cpu_ns.saturating_sub(a.cpu_ns) as f64 / wall_ns * 100.0,
                            page_faults: (b.page_faults_minor + b.page_faults_major)
                                .saturating_sub(a.page_faults_minor + a.page_faults_major),
                            hot_path_allocations: counted
                                .then(|| b.hot_path_allocations.saturating_sub(a.hot_path_allocations)),
                            hot_path_loans: b.hot_path_loans.saturating_sub(a.hot_path_loans),
                            loop_allocations: counted
                                .then(|| b.loop_allocations.saturating_sub(a.loop_allocations)),
                            turn_moves: now
                                .counter("turn_moves")
                                .saturating_sub(then.counter("turn_moves")),
                        },
                    )
                })
            })
            .collect()
    }

    /// Restarts per process: the pids it heartbeated under, less one (this survives a restarted
    /// supervisor, whose own counters start again from zero).
    pub fn restarts(&self) -> BTreeMap<String, u64> {
        self.pids
            .iter()
            .map(|(name, pids)| {
                let distinct: BTreeSet<_> = pids.iter().collect();
                (name.clone(), distinct.len().saturating_sub(1) as u64)
            })
            .collect()
    }

    /// The estimator's error RMS over the ascent so far (`None`: nothing compared).
    pub fn estimator_errors(&self) -> Option<EstimatorErrors> {
        self.scorer.finish()
    }

    pub fn finish(mut self) -> anyhow::Result<LatencyBook> {
        self.estimate_csv.flush()?;
        self.observations_csv.flush()?;
        self.commands_csv.flush()?;
        Ok(self.latency)
    }
}

/// When the sensor sample behind `s` was taken (its acquisition time where no origin is set).
fn origin<T: shm_types::Message>(s: &Received<T>) -> u64 {
    let h = s.header();
    if h.origin_ns != 0 {
        h.origin_ns
    } else {
        h.acquired_ns
    }
}
