//! The CANopen master against the simulator's drive and gyro emulators on an in-memory bus,
//! stepped in simulated time: bring-up, cyclic velocity, the drives' own stop when the master
//! falls silent, a silent drive, and recovery from the faults.

use acquisition::can::{CanMaster, GyroDecoder, LinkParams, MasterParams, Phase, Track};
use stair_config::robot::RobotModel;
use stair_protocols::can::{CanFrame, Cia402State};
use stairsim::devices::{CanDevices, CanInputs};

const MS: u64 = 1_000_000;

fn robot() -> RobotModel {
    let dir =
        stair_config::ConfigDir::at(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config"));
    dir.load("robot.toml").unwrap()
}

fn params(robot: &RobotModel) -> MasterParams {
    MasterParams {
        link: LinkParams {
            master_node_id: 100,
            drive_heartbeat_ms: 20,
            drive_consumer_timeout_ms: 100,
            silent_ns: 100 * MS,
            sdo_timeout_ns: 50 * MS,
            sdo_retries: 3,
        },
        master_heartbeat_ns: 20 * MS,
        nodes: [robot.drives.left_node_id, robot.drives.right_node_id],
        counts_per_m_s: robot.drive_counts_per_m_s(),
    }
}

/// The bus and everything on it, stepped 1 ms at a time.
struct Bench {
    now: u64,
    devices: CanDevices,
    master: Option<CanMaster>,
    gyro: GyroDecoder,
    gyro_samples: usize,
    speeds: [f64; 2],
}

impl Bench {
    fn new() -> Self {
        let robot = robot();
        Self {
            now: 0,
            devices: CanDevices::from_robot(&robot, 0).unwrap(),
            master: Some(CanMaster::new(params(&robot), 0)),
            gyro: GyroDecoder::new(
                robot.sensors.gyro.can_node_id,
                robot.sensors.gyro.resolution_deg_s,
            )
            .unwrap(),
            gyro_samples: 0,
            speeds: [0.0; 2],
        }
    }

    fn step(&mut self) {
        self.now += MS;
        let now = self.now;
        let mut from_devices = Vec::new();
        // The motors do what their drives command (an ideal plant).
        let inputs = CanInputs {
            gyro_rates_deg_s: [0.0, 0.0, 1.0],
            actual_counts: self.devices.motor_commands(),
        };
        self.devices.tick(now, &inputs, &mut from_devices);
        let mut from_master: Vec<CanFrame> = Vec::new();
        if let Some(m) = self.master.as_mut() {
            m.poll(now, &mut from_master);
            if now.is_multiple_of(10 * MS) {
                m.rpdos(self.speeds, &mut from_master);
            }
        }
        // Deliver until the bus is quiet (answers to answers within the same millisecond).
        while !from_devices.is_empty() || !from_master.is_empty() {
            let mut answers = Vec::new();
            for f in from_master.drain(..) {
                self.devices.on_frame(&f, now, &mut answers);
            }
            for f in from_devices.drain(..) {
                if let Some(m) = self.master.as_mut()
                    && m.on_frame(&f, now)
                {
                    continue;
                }
                if let Some(s) = self.gyro.decode(&f) {
                    s.unwrap();
                    self.gyro_samples += 1;
                }
            }
            from_devices = answers;
        }
    }

    fn run_ms(&mut self, ms: u64) {
        for _ in 0..ms {
            self.step();
        }
    }

    fn master(&self) -> &CanMaster {
        self.master.as_ref().unwrap()
    }
}

#[test]
fn the_master_brings_both_drives_up_and_they_follow_the_targets() {
    let mut b = Bench::new();
    let mut ready_at = None;
    for _ in 0..500 {
        b.step();
        if b.master().drives_ready() {
            ready_at = Some(b.now / MS);
            break;
        }
    }
    let ready_at = ready_at.expect("drives enabled within 500 ms");
    assert!(ready_at < 100, "enabled after {ready_at} ms");
    println!("both drives enabled {ready_at} ms after power-on (simulated time)");
    for d in &b.devices.drives {
        assert_eq!(d.state(), Cia402State::OperationEnabled);
    }
    b.speeds = [0.5, -0.25];
    b.run_ms(30);
    let counts = robot().drive_counts_per_m_s();
    assert_eq!(
        b.devices.motor_commands(),
        [(0.5 * counts).round() as i32, (-0.25 * counts).round() as i32]
    );
    assert!((b.master().actual_m_s(Track::Left) - 0.5).abs() < 1e-3);
    assert!((b.master().actual_m_s(Track::Right) + 0.25).abs() < 1e-3);
    let expected = (b.now / MS / 5) as usize;
    assert!(
        b.gyro_samples.abs_diff(expected) <= 1,
        "gyro at 200 Hz: {} in {} ms",
        b.gyro_samples,
        b.now / MS
    );
    assert_eq!(b.gyro.lost, 0);
    let c = b.master().counters();
    assert_eq!(
        (c.enables, c.faults, c.silent, c.sdo_aborts),
        (2, 0, 0, 0),
        "{c:?}"
    );
}

#[test]
fn the_drives_stop_by_themselves_when_the_master_falls_silent_and_a_new_master_recovers_them() {
    let mut b = Bench::new();
    b.run_ms(200);
    b.speeds = [1.0, 1.0];
    b.run_ms(50);
    assert!(b.devices.motor_commands().iter().all(|&c| c > 0));
    // The master dies: no heartbeat, no RPDO.
    b.master = None;
    let died = b.now;
    let mut stopped_after = None;
    for _ in 0..300 {
        b.step();
        if b.devices.motor_commands() == [0, 0] {
            stopped_after = Some((b.now - died) / MS);
            break;
        }
    }
    let stopped_after = stopped_after.expect("drives stop without their master");
    // Consumer timeout 100 ms after the last heartbeat, which was at most 20 ms before the death.
    assert!(
        (80..=101).contains(&stopped_after),
        "stopped after {stopped_after} ms"
    );
    for d in &b.devices.drives {
        assert_eq!(d.state(), Cia402State::Fault);
        assert_eq!(d.heartbeat_timeouts, 1);
    }
    // A restarted master finds them faulted and pre-operational, resets and re-enables them, at
    // zero speed until told otherwise.
    b.master = Some(CanMaster::new(params(&robot()), b.now));
    b.speeds = [0.0, 0.0];
    b.run_ms(300);
    assert!(b.master().drives_ready(), "{:?}", b.master().phases());
    assert_eq!(b.devices.motor_commands(), [0, 0]);
    b.speeds = [0.2, 0.2];
    b.run_ms(20);
    assert!(b.devices.motor_commands().iter().all(|&c| c > 0));
}

#[test]
fn a_silent_drive_is_a_fault_and_gets_quick_stop_while_it_lasts() {
    let mut b = Bench::new();
    b.run_ms(200);
    b.speeds = [1.0, 1.0];
    b.run_ms(50);
    b.devices.drives[1].faults.mute = true;
    let muted = b.now;
    let mut detected_after = None;
    for _ in 0..300 {
        b.step();
        if b.master().drive(Track::Right).is_silent() {
            detected_after = Some((b.now - muted) / MS);
            break;
        }
    }
    let detected_after = detected_after.expect("silence detected");
    assert!((80..=121).contains(&detected_after), "after {detected_after} ms");
    assert!(!b.master().drives_ready());
    // The gate holds zero for both (speeds 0); the mute drive still hears its quick stop.
    b.speeds = [0.0, 0.0];
    b.run_ms(20);
    assert_eq!(b.devices.motor_commands(), [0, 0]);
    assert_eq!(b.devices.drives[1].state(), Cia402State::QuickStopActive);
    assert_eq!(b.master().counters().silent, 1);
    // It speaks again: the link re-configures and re-enables it.
    b.devices.drives[1].faults.mute = false;
    b.run_ms(300);
    assert!(b.master().drives_ready(), "{:?}", b.master().phases());
    assert_eq!(b.master().phases(), [Phase::Enabled, Phase::Enabled]);
}
