//! The estimator process for real: it converges on gyro, tilt and laser-heading samples, publishes
//! only once activated, carries the gyro sample's times, and a SIGKILLed estimator restarted with
//! gyros alone resumes warm from its shared-memory checkpoint instead of starting over.

use std::time::{Duration, Instant};

use shm_types::{
    EstimatorStatus, FixedName, GyroSample, LaserWalls, LifecycleCommand, LifecycleRequest, Message,
    ObservationStatus, TiltSample, topics,
};
use stair_runtime::{Publisher, Runtime, RuntimeOptions, Stamp, Subscriber, clock};
use system_tests::{Namespace, binary, eventually};

/// The robot resting on the paper's flight (26.6 deg) with a heading of 3 deg in the flight's plane.
const ALPHA_DEG: f64 = 26.565;
const HEADING_DEG: f64 = 3.0;

fn tilt_truth() -> (f64, f64) {
    let (a, h) = (ALPHA_DEG.to_radians(), HEADING_DEG.to_radians());
    ((h.cos() * a.sin()).asin(), (-h.sin() * a.sin()).atan2(a.cos()))
}

struct Sensors {
    gyro: Publisher<GyroSample>,
    tilt: Publisher<TiltSample>,
    walls: Publisher<LaserWalls>,
    lifecycle: Publisher<LifecycleRequest>,
    attitude: Subscriber<shm_types::AttitudeEstimate>,
    request_id: u64,
}

impl Sensors {
    fn new(rt: &Runtime) -> Self {
        Self {
            gyro: rt.publisher(&topics::GYRO).unwrap(),
            tilt: rt.publisher(&topics::TILT).unwrap(),
            walls: rt.publisher(&topics::LASER_WALLS).unwrap(),
            lifecycle: rt.publisher(&topics::LIFECYCLE_REQUEST).unwrap(),
            attitude: rt.subscriber(&topics::ATTITUDE, None).unwrap(),
            request_id: 0,
        }
    }

    /// Send ACTIVATE; `again` repeats the last request (same id), as the supervisor does until it is
    /// answered: a request sent before the process's lifecycle subscriber exists is never seen.
    fn activate(&mut self, again: bool) {
        if !again {
            self.request_id += 1;
        }
        let mut r = LifecycleRequest::zeroed();
        r.target = FixedName::new("estimator");
        r.request_id = self.request_id;
        r.command = LifecycleCommand::ACTIVATE;
        self.lifecycle
            .send(Stamp::sensor(clock::monotonic_ns()), &r)
            .unwrap();
    }

    /// Run the sensors for `duration` at their rates (gyro 200 Hz, tilt 8 Hz, laser 5 Hz), activating
    /// the estimator after `activate_after`; returns every estimate received.
    fn run(
        &mut self,
        duration: Duration,
        activate_after: Duration,
        absolute: bool,
    ) -> Vec<(shm_types::AttitudeEstimate, shm_types::Header)> {
        let (pitch, roll) = tilt_truth();
        let start = Instant::now();
        let mut got = Vec::new();
        let mut activated: Option<Instant> = None;
        let mut k = 0u64;
        while start.elapsed() < duration {
            let now = clock::monotonic_ns();
            let bias = [0.004, -0.003, 0.002];
            let g = GyroSample {
                rates_rad_s: bias,
                board_seq: k as u32,
                flags: 0,
            };
            self.gyro.send(Stamp::sensor(now), &g).unwrap();
            if absolute && k.is_multiple_of(25) {
                let t = TiltSample {
                    pitch_rad: pitch,
                    roll_rad: roll,
                    valid: 1,
                    ..TiltSample::default()
                };
                self.tilt.send(Stamp::sensor(now), &t).unwrap();
            }
            if absolute && k.is_multiple_of(40) {
                let w = LaserWalls {
                    heading_rad: HEADING_DEG.to_radians(),
                    heading_var_rad2: 0.5f64.to_radians().powi(2),
                    d_left_m: 0.75,
                    d_right_m: 0.75,
                    status: ObservationStatus::OK,
                    ..LaserWalls::default()
                };
                self.walls.send(Stamp::sensor(now), &w).unwrap();
            }
            // Until an estimate arrives, repeated every 100 ms: right after a restart the killed
            // process's subscribers still count as connected until the new one cleans them up.
            match activated {
                None if start.elapsed() >= activate_after => {
                    self.activate(false);
                    activated = Some(Instant::now());
                }
                Some(at) if got.is_empty() && at.elapsed() >= Duration::from_millis(100) => {
                    self.activate(true);
                    activated = Some(Instant::now());
                }
                _ => {}
            }
            while let Some(a) = self.attitude.receive().unwrap() {
                got.push((*a, *a.header()));
            }
            k += 1;
            std::thread::sleep(Duration::from_millis(5));
        }
        got
    }
}

#[test]
fn converges_publishes_when_active_and_resumes_warm_after_a_kill() {
    let mut ns = Namespace::new("est");
    let rt = Runtime::start("test-sensors", &ns.ipc, RuntimeOptions::default()).unwrap();
    let mut sensors = Sensors::new(&rt);
    // The supervisor's part: the checkpoint blackboard outlives the estimator.
    let _checkpoint = stair_runtime::checkpoint::open_or_create(rt.node()).unwrap();
    let est = ns.spawn(ns.command(binary("estimator")));
    assert!(eventually(Duration::from_secs(10), || sensors
        .gyro
        .connected_subscribers()
        == 1));

    // Nothing is published before the supervisor's ACTIVATE. Meanwhile the filter initialises: its
    // first estimate waits for a still second (`rest_min_s`) to measure the bias.
    let before = sensors.run(Duration::from_millis(1300), Duration::from_secs(3600), true);
    assert!(before.is_empty(), "published while inactive: {}", before.len());

    let got = sensors.run(Duration::from_millis(2500), Duration::ZERO, true);
    let (last, header) = got.last().copied().expect("estimates once active");
    assert_eq!(last.status, EstimatorStatus::OK, "{last:?}");
    assert!(
        (last.heading_rad.to_degrees() - HEADING_DEG).abs() < 0.5,
        "{last:?}"
    );
    assert!(
        (last.pitch_rad - tilt_truth().0).abs() < 0.5f64.to_radians(),
        "{last:?}"
    );
    assert_eq!(
        header.origin_ns, header.acquired_ns,
        "an estimate inherits its gyro sample's times"
    );
    assert!(got.len() > 300, "published at the gyro rate: {}", got.len());

    // SIGKILL, restart, and feed gyros only: without its checkpoint it could never initialise.
    ns.signal(est, libc::SIGKILL);
    ns.wait(est, Duration::from_secs(5))
        .expect("killed estimator is reaped");
    let _restarted = ns.spawn(ns.command(binary("estimator")));
    assert!(eventually(Duration::from_secs(10), || sensors
        .gyro
        .connected_subscribers()
        == 1));
    let resumed = sensors.run(Duration::from_millis(800), Duration::ZERO, false);
    let Some((first, _)) = resumed.first().copied() else {
        ns.signal(_restarted, libc::SIGKILL);
        panic!(
            "a warm estimator publishes at once: {:?}",
            ns.wait(_restarted, Duration::from_secs(5))
        );
    };
    assert!(
        (first.heading_rad.to_degrees() - HEADING_DEG).abs() < 1.0,
        "resumed at {first:?}"
    );
}
