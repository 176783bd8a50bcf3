//! [`PerceptionTask`]: the perception process's whole behaviour as plain code, between the sensor
//! messages it receives and the observations it publishes.
//!
//! Each observation is published derived from its source sample (its acquisition and origin
//! times), so the estimator fuses it at the time it was taken. A scan or frame with no observation
//! in it is still published, as NO_OBSERVATION with its reason, so the consumers know the sensor is
//! alive and what it could not see. The process (`main.rs`), the simulator's fast mode
//! (`tools/stair_eval`) and `stairctl replay run` call these same methods on the same messages.

use shm_types::{CameraFrame, LaserScan, LaserWalls, Message, ObservationStatus, VisionEdges};
use stair_config::robot::RobotModel;

use crate::PerceptionParams;
use crate::laser::{LaserOutcome, ScanGeometry, WallExtractor};
use crate::vision::{CameraModel, StairEdgeDetector, VisionOutcome};

/// Why a sample was refused: the name it is counted under in the heartbeat.
pub type Refused = &'static str;

/// An observation to publish, with the reason it saw nothing (counted under that name) if so.
#[derive(Debug, Clone, Copy)]
pub struct Observed<M> {
    pub message: M,
    pub nothing_seen: Option<&'static str>,
}

/// The perception process between its ports.
#[derive(Debug)]
pub struct PerceptionTask {
    laser: WallExtractor,
    vision: StairEdgeDetector,
    ranges: Vec<f64>,
    /// perception.toml `[process]`: scans used at all, frames' least spacing (their rate's period
    /// less half a camera period, the slack for the frames' own jitter).
    use_laser: bool,
    frame_spacing_ns: u64,
    last_frame_ns: Option<u64>,
}

impl PerceptionTask {
    pub fn new(robot: &RobotModel, params: &PerceptionParams) -> Self {
        Self {
            laser: WallExtractor::new(
                params.laser.clone(),
                ScanGeometry::from_robot(&robot.sensors.laser),
            ),
            vision: StairEdgeDetector::new(
                CameraModel::from_robot(&robot.sensors.camera),
                params.vision.clone(),
            ),
            ranges: Vec::with_capacity(shm_types::LASER_BEAMS),
            use_laser: params.process.laser,
            frame_spacing_ns: (1e9
                * (1.0 / params.process.vision_rate_hz - 0.5 / robot.sensors.camera.rate_hz))
                .max(0.0) as u64,
            last_frame_ns: None,
        }
    }

    /// Whether a frame captured at `captured_ns` is processed at the configured vision rate
    /// (asking takes it: the next is due a period later). The simulator asks before rendering one.
    pub fn frame_due(&mut self, captured_ns: u64) -> bool {
        if self
            .last_frame_ns
            .is_some_and(|last| captured_ns < last.saturating_add(self.frame_spacing_ns))
        {
            return false;
        }
        self.last_frame_ns = Some(captured_ns);
        true
    }

    /// A laser scan: the walls' heading, the distances to the side walls and the wall ahead;
    /// `None` when the process uses no laser. The header's sequence number seeds the extractor's
    /// random sampling, so a replay draws alike.
    pub fn on_scan(&mut self, scan: &LaserScan, seq: u64) -> Result<Option<Observed<LaserWalls>>, Refused> {
        if !self.use_laser {
            return Ok(None);
        }
        scan_ranges(scan, &mut self.ranges).ok_or("scan_malformed")?;
        let outcome = self.laser.observe_seq(&self.ranges, seq);
        Ok(Some(Observed {
            message: walls_message(&outcome),
            nothing_seen: outcome.as_ref().err().map(|no| no.reason.name()),
        }))
    }

    /// A camera frame captured at `captured_ns`: the stair edges' heading and the centre ratio from
    /// the walls' contacts; `None` for a frame skipped for the vision rate.
    pub fn on_frame(
        &mut self,
        frame: &CameraFrame,
        captured_ns: u64,
    ) -> Result<Option<Observed<VisionEdges>>, Refused> {
        if frame.width as usize != shm_types::FRAME_WIDTH || frame.height as usize != shm_types::FRAME_HEIGHT
        {
            return Err("frame_malformed");
        }
        if !self.frame_due(captured_ns) {
            return Ok(None);
        }
        Ok(Some(self.observe_frame(frame)))
    }

    /// A frame already found due ([`PerceptionTask::frame_due`]).
    pub fn observe_frame(&mut self, frame: &CameraFrame) -> Observed<VisionEdges> {
        let outcome = self.vision.observe(&frame.pixels);
        Observed {
            message: edges_message(&outcome),
            nothing_seen: outcome.as_ref().err().map(|no| no.reason.name()),
        }
    }
}

/// The scan's ranges in metres (no-echo stays at its 8.191 m value: the library treats readings at
/// or beyond the maximum range as no echo); `None` for a scan whose beam count is impossible.
fn scan_ranges(scan: &LaserScan, out: &mut Vec<f64>) -> Option<()> {
    let n = usize::from(scan.count);
    if n == 0 || n > scan.ranges_mm.len() {
        return None;
    }
    out.clear();
    out.extend(scan.ranges_mm[..n].iter().map(|&mm| f64::from(mm) / 1000.0));
    Some(())
}

fn walls_message(outcome: &LaserOutcome) -> LaserWalls {
    let mut m = LaserWalls::zeroed();
    match outcome {
        Ok(w) => {
            m.heading_rad = w.heading_rad;
            m.heading_var_rad2 = w.heading_variance_rad2;
            m.d_left_m = w.d_left_m.unwrap_or(0.0);
            m.d_right_m = w.d_right_m.unwrap_or(0.0);
            m.wall_ahead_m = w.wall_ahead_m().unwrap_or(0.0);
            m.segments = w.segments.len().min(usize::from(u16::MAX)) as u16;
            m.status = if w.centre_ratio().is_some() {
                ObservationStatus::OK
            } else {
                ObservationStatus::HEADING_ONLY
            };
        }
        Err(no) => {
            m.status = ObservationStatus::NO_OBSERVATION;
            m.reason = no.reason as u8 + 1;
        }
    }
    m
}

fn edges_message(outcome: &VisionOutcome) -> VisionEdges {
    let mut m = VisionEdges::zeroed();
    match outcome {
        Ok(e) => {
            m.heading_rad = e.heading_rad;
            m.heading_var_rad2 = e.heading_variance_rad2;
            m.merit = e.merit;
            m.d_ratio = e.centre_ratio().unwrap_or(0.0);
            m.edges = e.edges.len().min(usize::from(u16::MAX)) as u16;
            m.status = if e.centre_ratio().is_some() {
                ObservationStatus::OK
            } else {
                ObservationStatus::HEADING_ONLY
            };
        }
        Err(no) => {
            m.status = ObservationStatus::NO_OBSERVATION;
            m.reason = no.reason as u8 + 1;
        }
    }
    m
}
