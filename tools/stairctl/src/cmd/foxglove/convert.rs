//! The robot's messages as Foxglove's own types, for the live view: pure functions of a sample and
//! the clock offset, so every one is tested without a server.
//!
//! Foxglove's panels draw in wall-clock time (a live 3D panel looks transforms up at the time it
//! shows), so the `timestamp` of every message here is the sample's monotonic stamp moved onto the
//! real-time clock. The monotonic stamps themselves travel on the raw JSON channels, in the header.

use estimator::quat::JplQuat;
use foxglove::messages::{
    Color, CubePrimitive, FrameTransform, LaserScan as FgLaserScan, Log, Pose, Quaternion, RawImage,
    SceneEntity, SceneUpdate, Timestamp, Vector3, log::Level,
};
use shm_types::{AttitudeEstimate, CameraFrame, FRAME_HEIGHT, FRAME_WIDTH, LASER_BEAMS, LaserScan};
use stairsim::scenario::StaircaseParams;

use crate::cmd::record::codec::Rejected;

/// The coordinate frames the sensors' messages are drawn in.
pub const CAMERA_FRAME_ID: &str = "camera";
pub const LASER_FRAME_ID: &str = "laser";

/// The fixed frame: the staircase (x up the flight, y left, z up; origin at the foot of the first
/// riser on the centre line), the frame the estimator's attitude is relative to.
pub const STAIRS_FRAME_ID: &str = "stairs";
/// The robot's body, at its centre of rotation.
pub const BODY_FRAME_ID: &str = "base_link";

/// Where the monotonic clock of the set sits on the real-time clock: `unix = monotonic + offset`,
/// taken once when the view starts (both clocks advance alike; NTP steps are not followed).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ClockOffset {
    pub unix_minus_monotonic_ns: i128,
}

impl ClockOffset {
    pub fn new(monotonic_ns: u64, unix_ns: u128) -> Self {
        Self {
            unix_minus_monotonic_ns: unix_ns as i128 - i128::from(monotonic_ns),
        }
    }

    /// Both clocks read now.
    pub fn now() -> Self {
        let unix_ns = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap_or_default()
            .as_nanos();
        Self::new(stair_runtime::clock::monotonic_ns(), unix_ns)
    }

    /// The MCAP metadata record that carries the offset, so a reader can put a recording's
    /// wall-clock log times back on the set's monotonic clock (the payloads' stamps).
    pub const METADATA_NAME: &'static str = "stair.clock";
    const METADATA_KEY: &'static str = "unix_minus_monotonic_ns";

    pub fn metadata(&self) -> std::collections::BTreeMap<String, String> {
        [(
            Self::METADATA_KEY.to_string(),
            self.unix_minus_monotonic_ns.to_string(),
        )]
        .into()
    }

    /// The offset from that record, `None` when it does not hold one.
    pub fn from_metadata(m: &std::collections::BTreeMap<String, String>) -> Option<Self> {
        Some(Self {
            unix_minus_monotonic_ns: m.get(Self::METADATA_KEY)?.parse().ok()?,
        })
    }

    /// The real time of monotonic instant `t_ns`, ns since the Unix epoch (0 before it).
    pub fn unix_ns(&self, t_ns: u64) -> u64 {
        (i128::from(t_ns) + self.unix_minus_monotonic_ns).clamp(0, i128::from(u64::MAX)) as u64
    }

    /// The same instant as Foxglove's `Time` (its seconds are 32-bit: good to 2106).
    pub fn timestamp(&self, t_ns: u64) -> Timestamp {
        let ns = self.unix_ns(t_ns);
        let sec = u32::try_from(ns / 1_000_000_000).unwrap_or(u32::MAX);
        Timestamp::new(sec, (ns % 1_000_000_000) as u32)
    }
}

fn identity_pose() -> Pose {
    Pose {
        position: Some(Vector3::default()),
        orientation: Some(Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }),
    }
}

/// A scan as `foxglove.LaserScan` in the laser's frame, ranges in metres. A beam with no echo, or
/// beyond the scanner's reported maximum, is +inf: Foxglove draws nothing there, and no range is
/// invented.
pub fn laser_scan(scan: &LaserScan, acquired_ns: u64, clock: &ClockOffset) -> Result<FgLaserScan, Rejected> {
    let n = scan.count as usize;
    if n == 0 || n > LASER_BEAMS {
        return Err(Rejected::BeamCount);
    }
    if !scan.start_angle_rad.is_finite() || !scan.resolution_rad.is_finite() {
        return Err(Rejected::ScanGeometry);
    }
    let ranges = scan.ranges_mm[..n]
        .iter()
        .map(|&mm| {
            if mm == LaserScan::NO_ECHO_MM || mm > scan.max_range_mm {
                f64::INFINITY
            } else {
                f64::from(mm) / 1000.0
            }
        })
        .collect();
    let start = f64::from(scan.start_angle_rad);
    Ok(FgLaserScan {
        timestamp: Some(clock.timestamp(acquired_ns)),
        frame_id: LASER_FRAME_ID.into(),
        pose: Some(identity_pose()),
        start_angle: start,
        end_angle: start + f64::from(scan.resolution_rad) * (n - 1) as f64,
        ranges,
        intensities: Vec::new(),
    })
}

/// A mono8 frame as `foxglove.RawImage`, stamped with its exposure (acquisition) time.
pub fn raw_image(frame: &CameraFrame, acquired_ns: u64, clock: &ClockOffset) -> Result<RawImage, Rejected> {
    let (w, h) = (frame.width as usize, frame.height as usize);
    if w == 0 || h == 0 || w > FRAME_WIDTH || h > FRAME_HEIGHT {
        return Err(Rejected::FrameSize);
    }
    Ok(RawImage {
        timestamp: Some(clock.timestamp(acquired_ns)),
        frame_id: CAMERA_FRAME_ID.into(),
        width: frame.width,
        height: frame.height,
        encoding: "mono8".into(),
        step: frame.width,
        data: frame.pixels[..w * h].to_vec().into(),
    })
}

/// The body in the staircase frame: the estimator's attitude, placed at `position_m` (the
/// simulator's truth when the world is simulated; the robot itself estimates no position, so on a
/// robot the body turns about the origin).
///
/// The estimator's JPL quaternion `^B_S q` has the same four numbers as the Hamilton rotation from
/// body to staircase (see `estimator::quat`), which is what a transform from parent `stairs` to
/// child `base_link` holds. `None` for a quaternion that is not finite.
pub fn body_transform(
    attitude: &AttitudeEstimate,
    position_m: [f64; 3],
    t_ns: u64,
    clock: &ClockOffset,
) -> Option<FrameTransform> {
    let [x, y, z, w] = attitude.q_jpl;
    let q = JplQuat::new(x, y, z, w);
    if !q.is_finite() || q.norm() < 0.5 {
        return None;
    }
    let h = q.normalized().to_hamilton_global_from_local();
    Some(FrameTransform {
        timestamp: Some(clock.timestamp(t_ns)),
        parent_frame_id: STAIRS_FRAME_ID.into(),
        child_frame_id: BODY_FRAME_ID.into(),
        translation: Some(Vector3 {
            x: position_m[0],
            y: position_m[1],
            z: position_m[2],
        }),
        rotation: Some(Quaternion {
            x: h.i,
            y: h.j,
            z: h.k,
            w: h.w,
        }),
    })
}

/// The sensors on the body, fixed: the laser and the camera are drawn at the body's origin (their
/// mounting offsets are not in the robot's configuration the view reads).
pub fn sensor_transforms(t_ns: u64, clock: &ClockOffset) -> Vec<FrameTransform> {
    [LASER_FRAME_ID, CAMERA_FRAME_ID]
        .into_iter()
        .map(|child| FrameTransform {
            timestamp: Some(clock.timestamp(t_ns)),
            parent_frame_id: BODY_FRAME_ID.into(),
            child_frame_id: child.into(),
            translation: Some(Vector3::default()),
            rotation: identity_pose().orientation,
        })
        .collect()
}

fn cube(centre: [f64; 3], size: [f64; 3], color: Color) -> CubePrimitive {
    CubePrimitive {
        pose: Some(Pose {
            position: Some(Vector3 {
                x: centre[0],
                y: centre[1],
                z: centre[2],
            }),
            ..identity_pose()
        }),
        size: Some(Vector3 {
            x: size[0],
            y: size[1],
            z: size[2],
        }),
        color: Some(color),
    }
}

/// The staircase as built (the scenario's), for the 3D panel: one box per step (floor to tread),
/// the landing and the two side walls, in the staircase frame, as a `SceneUpdate` of one entity,
/// `staircase`, replacing any drawn before.
pub fn staircase_scene(g: &StaircaseParams, t_ns: u64, clock: &ClockOffset) -> SceneUpdate {
    let concrete = Color {
        r: 0.62,
        g: 0.60,
        b: 0.56,
        a: 1.0,
    };
    let wall = Color {
        r: 0.85,
        g: 0.85,
        b: 0.80,
        a: 0.25,
    };
    let steps = g.steps.max(1);
    let mut cubes: Vec<CubePrimitive> = (1..steps)
        .map(|i| {
            // Riser i stands at x = (i-1) run; its tread runs one run on to riser i+1.
            let x0 = f64::from(i - 1) * g.run_m;
            let z = f64::from(i) * g.rise_m;
            cube(
                [x0 + g.run_m / 2.0, 0.0, z / 2.0],
                [g.run_m, g.width_m, z],
                concrete,
            )
        })
        .collect();
    let last_x = f64::from(steps - 1) * g.run_m;
    let landing_z = f64::from(steps) * g.rise_m;
    cubes.push(cube(
        [last_x + g.landing_depth_m / 2.0, 0.0, landing_z / 2.0],
        [g.landing_depth_m, g.width_m, landing_z],
        concrete,
    ));
    let (x_start, x_end) = (-g.approach_length_m, last_x + g.landing_depth_m);
    let wall_z = landing_z + g.wall_height_m;
    for side in [1.0, -1.0] {
        cubes.push(cube(
            [
                (x_start + x_end) / 2.0,
                side * (g.width_m / 2.0 + 0.05),
                wall_z / 2.0,
            ],
            [x_end - x_start, 0.1, wall_z],
            wall,
        ));
    }
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![SceneEntity {
            timestamp: Some(clock.timestamp(t_ns)),
            frame_id: STAIRS_FRAME_ID.into(),
            id: "staircase".into(),
            frame_locked: true,
            cubes,
            ..SceneEntity::default()
        }],
    }
}

/// One event of the set as `foxglove.Log`.
pub fn log(level: Level, name: &str, message: String, t_ns: u64, clock: &ClockOffset) -> Log {
    Log {
        timestamp: Some(clock.timestamp(t_ns)),
        level: level as i32,
        message,
        name: name.into(),
        file: String::new(),
        line: 0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shm_types::Message;

    const CLOCK: ClockOffset = ClockOffset {
        unix_minus_monotonic_ns: 1_700_000_000_000_000_000,
    };

    #[test]
    fn stamps_move_onto_the_real_time_clock() {
        let ts = CLOCK.timestamp(2_500_000_001);
        assert_eq!((ts.sec(), ts.nsec()), (1_700_000_002, 500_000_001));
        let c = ClockOffset::new(10, 5);
        assert_eq!(c.unix_ns(3), 0, "before the epoch clamps, never wraps");
        assert_eq!(ClockOffset::from_metadata(&CLOCK.metadata()), Some(CLOCK));
        assert_eq!(ClockOffset::from_metadata(&Default::default()), None);
    }

    #[test]
    fn scan_ranges_in_metres_and_no_echo_as_infinity() {
        let mut s = LaserScan::zeroed();
        s.count = 3;
        s.start_angle_rad = -std::f32::consts::FRAC_PI_2;
        s.resolution_rad = std::f32::consts::FRAC_PI_2;
        s.max_range_mm = 8000;
        s.ranges_mm[..3].copy_from_slice(&[1500, LaserScan::NO_ECHO_MM, 8100]);
        let v = laser_scan(&s, 0, &CLOCK).unwrap();
        assert_eq!(v.ranges[0], 1.5);
        assert!(v.ranges[1].is_infinite() && v.ranges[2].is_infinite());
        assert!((v.end_angle - std::f64::consts::FRAC_PI_2).abs() < 1e-6);
        assert_eq!(v.frame_id, LASER_FRAME_ID);
        s.count = (LASER_BEAMS + 1) as u16;
        assert_eq!(laser_scan(&s, 0, &CLOCK), Err(Rejected::BeamCount));
        s.count = 3;
        s.resolution_rad = f32::NAN;
        assert_eq!(laser_scan(&s, 0, &CLOCK), Err(Rejected::ScanGeometry));
    }

    #[test]
    fn frame_becomes_mono8_of_its_own_pixels() {
        let mut f = CameraFrame::zeroed();
        f.width = 2;
        f.height = 2;
        f.pixels[..4].copy_from_slice(&[0, 1, 2, 255]);
        let v = raw_image(&f, 0, &CLOCK).unwrap();
        assert_eq!((v.encoding.as_str(), v.step), ("mono8", 2));
        assert_eq!(&v.data[..], &[0, 1, 2, 255]);
        f.height = 0;
        assert_eq!(raw_image(&f, 0, &CLOCK), Err(Rejected::FrameSize));
    }

    /// The transform carries the body's axes into the staircase frame: a robot turned 30 deg left
    /// and pitched 20 deg nose-up has its forward axis pointing left of x and up.
    #[test]
    fn transform_turns_the_body_as_the_estimate_says() {
        let (yaw, pitch) = (30f64.to_radians(), 20f64.to_radians());
        let q = JplQuat::from_yaw_pitch_roll(yaw, pitch, 0.0);
        let att = AttitudeEstimate {
            q_jpl: [q.v.x, q.v.y, q.v.z, q.w],
            ..AttitudeEstimate::zeroed()
        };
        let tf = body_transform(&att, [1.0, 0.0, 0.5], 0, &CLOCK).unwrap();
        assert_eq!(
            (tf.parent_frame_id.as_str(), tf.child_frame_id.as_str()),
            (STAIRS_FRAME_ID, BODY_FRAME_ID)
        );
        let r = tf.rotation.unwrap();
        let rot = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(r.w, r.x, r.y, r.z));
        let fwd = rot * nalgebra::Vector3::x();
        assert!((fwd.z - pitch.sin()).abs() < 1e-9, "{fwd:?}");
        assert!((fwd.y.atan2(fwd.x) - yaw).abs() < 1e-9, "{fwd:?}");
        let bad = AttitudeEstimate {
            q_jpl: [f64::NAN, 0.0, 0.0, 1.0],
            ..AttitudeEstimate::zeroed()
        };
        assert!(body_transform(&bad, [0.0; 3], 0, &CLOCK).is_none());
    }

    #[test]
    fn staircase_has_a_box_per_step_a_landing_and_two_walls() {
        let g = StaircaseParams {
            rise_m: 0.18,
            run_m: 0.28,
            width_m: 1.2,
            steps: 5,
            landing_depth_m: 1.5,
            approach_length_m: 2.0,
            wall_height_m: 1.0,
        };
        let scene = staircase_scene(&g, 0, &CLOCK);
        let cubes = &scene.entities[0].cubes;
        assert_eq!(cubes.len(), 4 + 1 + 2);
        // The first step's top is the first nosing's height, its front the first riser.
        let first = cubes[0].pose.unwrap().position.unwrap();
        let size = cubes[0].size.unwrap();
        assert!((first.z + size.z / 2.0 - 0.18).abs() < 1e-12);
        assert!((first.x - size.x / 2.0).abs() < 1e-12);
        let landing = cubes[4].size.unwrap();
        assert!((landing.z - 0.90).abs() < 1e-12);
    }
}
