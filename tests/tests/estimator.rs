//! The estimator process for real: it converges on gyro, tilt and laser-heading samples, publishes
//! only once activated, carries the gyro sample's times, and a SIGKILLed estimator restarted with
//! gyros alone resumes warm from its shared-memory checkpoint instead of starting over. It takes
//! the tracks' acceleration (`sensors/motor_feedback`) out of the tilt reading, and faulty inputs
//! reach its heartbeat's counters and make it publish DEGRADED.

use std::time::{Duration, Instant};

use shm_types::{
    EstimatorStatus, FixedName, GyroSample, Heartbeat, LaserWalls, LifecycleCommand, LifecycleRequest,
    Message, MotorFeedback, ObservationStatus, TiltSample, topics,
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
    motor: Publisher<MotorFeedback>,
    lifecycle: Publisher<LifecycleRequest>,
    attitude: Subscriber<shm_types::AttitudeEstimate>,
    heartbeats: Subscriber<Heartbeat>,
    request_id: u64,
}

/// What the sensors report at one 5 ms tick, beyond the resting robot of [`Sensors::run`].
#[derive(Debug, Clone, Copy, Default)]
struct Tick {
    /// The robot drives forward at this acceleration (m/s²) from the start of the run: the TCM2's
    /// fluid reads it as extra pitch (through its 0.1 s lag).
    accel_m_s2: f64,
    /// The drives report the track speeds (at every other tick, the 10 ms CAN cycle).
    motor_feedback: bool,
    /// Spoil this tick's gyro sample with a NaN, its tilt with a pinned (saturated) pitch, and
    /// stamp every tenth gyro sample 100 s ahead.
    faulty: bool,
}

impl Sensors {
    fn new(rt: &Runtime) -> Self {
        Self {
            gyro: rt.publisher(&topics::GYRO).unwrap(),
            tilt: rt.publisher(&topics::TILT).unwrap(),
            walls: rt.publisher(&topics::LASER_WALLS).unwrap(),
            motor: rt.publisher(&topics::MOTOR_FEEDBACK).unwrap(),
            lifecycle: rt.publisher(&topics::LIFECYCLE_REQUEST).unwrap(),
            attitude: rt.subscriber(&topics::ATTITUDE, None).unwrap(),
            heartbeats: rt.subscriber(&topics::HEARTBEAT, None).unwrap(),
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
        self.run_with(duration, activate_after, absolute, Tick::default())
    }

    fn run_with(
        &mut self,
        duration: Duration,
        activate_after: Duration,
        absolute: bool,
        tick: Tick,
    ) -> Vec<(shm_types::AttitudeEstimate, shm_types::Header)> {
        let (pitch, roll) = tilt_truth();
        let start = Instant::now();
        let mut got = Vec::new();
        let mut activated: Option<Instant> = None;
        let mut k = 0u64;
        // The fluid's apparent up direction, lagged by the TCM2's 0.1 s.
        let truth_up = |a: f64| {
            let (sp, cp) = pitch.sin_cos();
            let (sr, cr) = roll.sin_cos();
            let f = [sp * 9.80665 + a, cp * sr * 9.80665, cp * cr * 9.80665];
            let n = (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
            f.map(|x| x / n)
        };
        let mut fluid = truth_up(0.0);
        let mut last_s = 0.0;
        while start.elapsed() < duration {
            let now = clock::monotonic_ns();
            let elapsed_s = start.elapsed().as_secs_f64();
            let bias = [0.004, -0.003, 0.002];
            // A real gyro's noise (zero mean over 13 samples): a reading repeated on all three
            // axes for 100 samples is a frozen board, and the estimator drops it as stuck.
            let noise = 1e-4 * (((k * 7919) % 13) as f64 - 6.0);
            let g = GyroSample {
                rates_rad_s: if tick.faulty && k % 3 == 1 {
                    [f64::NAN, 0.0, 0.0]
                } else {
                    bias.map(|b| b + noise)
                },
                board_seq: k as u32,
                flags: 0,
            };
            let stamp = if tick.faulty && k % 10 == 5 {
                Stamp::sensor(now + 100_000_000_000)
            } else {
                Stamp::sensor(now)
            };
            self.gyro.send(stamp, &g).unwrap();
            let target = truth_up(tick.accel_m_s2);
            let a = 1.0 - (-(elapsed_s - last_s) / 0.1).exp();
            last_s = elapsed_s;
            for i in 0..3 {
                fluid[i] += (target[i] - fluid[i]) * a;
            }
            if tick.motor_feedback && k.is_multiple_of(2) {
                let v = tick.accel_m_s2 * elapsed_s;
                let fb = MotorFeedback {
                    left_m_s: v,
                    right_m_s: v,
                    ..MotorFeedback::default()
                };
                self.motor.send(Stamp::sensor(now), &fb).unwrap();
            }
            if absolute && k.is_multiple_of(25) {
                let n = (fluid[0] * fluid[0] + fluid[1] * fluid[1] + fluid[2] * fluid[2]).sqrt();
                let t = TiltSample {
                    pitch_rad: if tick.faulty {
                        50f64.to_radians()
                    } else {
                        (fluid[0] / n).asin()
                    },
                    roll_rad: fluid[1].atan2(fluid[2]),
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

    /// Whether a heartbeat from process `pid` arrives within `within`.
    fn heartbeat_from(&mut self, pid: u32, within: Duration) -> bool {
        let start = Instant::now();
        while start.elapsed() < within {
            while let Some(hb) = self.heartbeats.receive().unwrap() {
                if hb.pid == pid {
                    return true;
                }
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        false
    }

    /// The estimator's latest heartbeat counters, waiting up to `within` for one with `name`.
    fn counter(&mut self, name: &str, within: Duration) -> u64 {
        let start = Instant::now();
        let mut value = 0;
        while start.elapsed() < within {
            while let Some(hb) = self.heartbeats.receive().unwrap() {
                if hb.process.as_str() != "estimator" {
                    continue;
                }
                if let Some(c) = hb.counters.iter().find(|c| c.name.as_str() == name) {
                    value = c.value;
                }
            }
            if value > 0 {
                break;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        value
    }
}

fn start_estimator(ns: &mut Namespace, sensors: &Sensors) -> usize {
    let est = ns.spawn(ns.command(binary("estimator")));
    assert!(eventually(Duration::from_secs(10), || sensors
        .gyro
        .connected_subscribers()
        == 1));
    assert!(eventually(Duration::from_secs(10), || sensors
        .motor
        .connected_subscribers()
        == 1));
    est
}

fn pitch_error_deg(e: &shm_types::AttitudeEstimate) -> f64 {
    (e.pitch_rad - tilt_truth().0).to_degrees()
}

#[test]
fn the_tracks_acceleration_is_taken_out_of_the_tilt_reading() {
    // A 2 m/s² start (the drives' ramp) reads as 5.8° of extra pitch in the fluid. With the
    // drives' speeds on sensors/motor_feedback the estimator takes it out and fuses the readings;
    // without, they are refused as outliers (the gate) and the filter coasts on its gyros.
    let mut results = Vec::new();
    for feedback in [true, false] {
        let mut ns = Namespace::new(if feedback { "estacc" } else { "estacn" });
        let rt = Runtime::start("test-sensors", &ns.ipc, RuntimeOptions::default()).unwrap();
        let mut sensors = Sensors::new(&rt);
        let _checkpoint = stair_runtime::checkpoint::open_or_create(rt.node()).unwrap();
        let _est = start_estimator(&mut ns, &sensors);
        let settled = sensors.run(Duration::from_millis(2500), Duration::ZERO, true);
        let (last, _) = settled.last().copied().expect("estimates once active");
        assert!(pitch_error_deg(&last).abs() < 0.5, "{last:?}");
        let tick = Tick {
            accel_m_s2: 2.0,
            motor_feedback: feedback,
            ..Tick::default()
        };
        let got = sensors.run_with(Duration::from_millis(2000), Duration::ZERO, true, tick);
        let worst = got
            .iter()
            .map(|(e, _)| pitch_error_deg(e).abs())
            .fold(0.0, f64::max);
        let gated = sensors.counter("gated", Duration::from_millis(500));
        results.push((worst, gated));
    }
    println!(
        "while accelerating (worst pitch error deg, tilt readings gated): with motor feedback {:?}, without {:?}",
        results[0], results[1]
    );
    let ((with_worst, with_gated), (_, without_gated)) = (results[0], results[1]);
    assert!(with_worst < 0.6, "{results:?}");
    assert!(with_gated <= 1, "{results:?}");
    assert!(without_gated >= 8, "{results:?}");
}

#[test]
fn faulty_inputs_are_counted_in_the_heartbeat_and_the_estimate_says_degraded() {
    let mut ns = Namespace::new("estbad");
    let rt = Runtime::start("test-sensors", &ns.ipc, RuntimeOptions::default()).unwrap();
    let mut sensors = Sensors::new(&rt);
    let _checkpoint = stair_runtime::checkpoint::open_or_create(rt.node()).unwrap();
    let _est = start_estimator(&mut ns, &sensors);
    let good = sensors.run(Duration::from_millis(2500), Duration::ZERO, true);
    assert_eq!(good.last().expect("estimates").0.status, EstimatorStatus::OK);
    // NaN rates, stamps 100 s ahead and a pitch pinned at the TCM2's 50° limit, for half a second.
    let tick = Tick {
        faulty: true,
        ..Tick::default()
    };
    let bad = sensors.run_with(Duration::from_millis(500), Duration::ZERO, true, tick);
    let degraded = bad
        .iter()
        .filter(|(e, _)| e.status == EstimatorStatus::DEGRADED)
        .count();
    assert!(
        degraded * 10 >= bad.len() * 9,
        "{degraded} of {} estimates degraded",
        bad.len()
    );
    for name in ["non_finite", "time_jump", "saturated"] {
        let n = sensors.counter(name, Duration::from_secs(2));
        assert!(n > 0, "heartbeat counter {name}: {n}");
    }
    // Good input again: confident again once the hold (1 s) has passed.
    let after = sensors.run(Duration::from_millis(1800), Duration::ZERO, true);
    assert_eq!(after.last().expect("estimates").0.status, EstimatorStatus::OK);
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
    // The dead estimator's ports still count as connected until iceoryx2 cleans its node up, so
    // the restarted one is known to be serving (and can take the ACTIVATE) by its heartbeat.
    let pid = ns.pid(_restarted) as u32;
    assert!(
        sensors.heartbeat_from(pid, Duration::from_secs(10)),
        "the restarted estimator heartbeats"
    );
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
