//! The acquisition processes as real processes in their own namespace, against the simulator's
//! wire-level devices: the actuator gate (stale commands, a revoked permit), the drives' own stop
//! when the CAN master dies, and the laser process over a pseudo-terminal.
//!
//! The `acquisition` binary is another package's; it is taken from the same target directory
//! (built first if missing).

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use shm_types::{ControlMode, DrivePermit, LatencyKind, Message, TrackCommand, topics};
use stair_config::robot::RobotModel;
use stair_runtime::{Runtime, RuntimeOptions, Stamp, clock};
use stairsim::devices::lms200::{LaserInput, Lms200Device};
use stairsim::devices::shell::{PtyDevice, run_can_devices};
use stairsim::devices::{CanDevices, CanInputs};
use system_tests::{Namespace, config_dir, eventually};

const MS: u64 = 1_000_000;

/// The production binary, from this test's target directory.
fn acquisition_exe() -> PathBuf {
    let me = std::env::current_exe().unwrap();
    let profile_dir = me.parent().unwrap().parent().unwrap().to_path_buf();
    let exe = profile_dir.join("acquisition");
    if !exe.exists() {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let mut c = std::process::Command::new(cargo);
        c.args(["build", "-p", "acquisition", "--bin", "acquisition"]);
        if profile_dir.ends_with("release") {
            c.arg("--release");
        }
        let status = c.status().expect("cargo runs");
        assert!(status.success(), "building the acquisition binary failed");
    }
    exe
}

fn robot() -> RobotModel {
    config_dir().load("robot.toml").unwrap()
}

/// The gyro board and both drives on the namespace's bus, in a thread of this process, with ideal
/// motors (actual = commanded).
struct BusDevices {
    devices: Arc<Mutex<CanDevices>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl BusDevices {
    fn start(ns: &Namespace) -> Self {
        let devices = Arc::new(Mutex::new(
            CanDevices::from_robot(&robot(), clock::monotonic_ns()).unwrap(),
        ));
        let stop = Arc::new(AtomicBool::new(false));
        let ipc = ns.ipc.clone();
        let thread = {
            let (devices, stop) = (devices.clone(), stop.clone());
            std::thread::spawn(move || {
                let rt = Runtime::start("sim-can-devices", &ipc, RuntimeOptions::default()).unwrap();
                let inputs = |d: &CanDevices| CanInputs {
                    gyro_rates_deg_s: [0.0, 0.0, 2.0],
                    actual_counts: d.motor_commands(),
                };
                run_can_devices(&rt, &devices, inputs, Duration::from_millis(1), &stop).unwrap();
            })
        };
        Self {
            devices,
            stop,
            thread: Some(thread),
        }
    }

    fn motors(&self) -> [i32; 2] {
        self.devices.lock().unwrap().motor_commands()
    }

    fn heartbeat_timeouts(&self) -> u64 {
        self.devices
            .lock()
            .unwrap()
            .drives
            .iter()
            .map(|d| d.heartbeat_timeouts)
            .sum()
    }
}

impl Drop for BusDevices {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Poll `cond` every millisecond; how long it took to hold, if it did within `timeout`.
fn time_until(timeout: Duration, mut cond: impl FnMut() -> bool) -> Option<Duration> {
    let start = Instant::now();
    while start.elapsed() < timeout {
        if cond() {
            return Some(start.elapsed());
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    None
}

#[test]
fn the_gate_stops_the_drives_on_stale_commands_and_on_a_revoked_permit_and_the_drives_stop_without_their_master()
 {
    let mut ns = Namespace::new("acqgate");
    let bus = BusDevices::start(&ns);
    let mut cmd = ns.command(acquisition_exe());
    cmd.args(["--bus", "can"]).env("STAIR_LOG", "warn");
    let can = ns.spawn(cmd);
    let rt = Runtime::start("test-controller", &ns.ipc, RuntimeOptions::default()).unwrap();
    let tracks = rt.publisher(&topics::TRACK_COMMAND).unwrap();
    let permits = rt.publisher(&topics::DRIVE_PERMIT).unwrap();
    let latency = rt.subscriber(&topics::LATENCY, None).unwrap();
    let mut epoch = 0;
    let mut permit = |granted: bool| {
        epoch += 1;
        let p = DrivePermit {
            valid_until_ns: clock::monotonic_ns() + 60_000 * MS,
            epoch,
            granted: u8::from(granted),
            _reserved: [0; 7],
        };
        permits.send(Stamp::sensor(clock::monotonic_ns()), &p).unwrap();
        clock::monotonic_ns()
    };
    let command = |v: f64| {
        let mut c = TrackCommand::zeroed();
        c.left_m_s = v;
        c.right_m_s = v;
        c.mode = ControlMode::ACTIVE;
        let now = clock::monotonic_ns();
        tracks.send(Stamp::sensor(now), &c).unwrap();
        now
    };
    let driving = |b: &BusDevices| b.motors().iter().all(|&m| m > 0);
    let stopped = |b: &BusDevices| b.motors() == [0, 0];

    // Commands at 50 Hz with a granted permit until both motors turn (drives enabled first).
    let mut last_sent = 0;
    assert!(
        eventually(Duration::from_secs(10), || {
            permit(true);
            last_sent = command(0.3);
            std::thread::sleep(Duration::from_millis(20));
            driving(&bus)
        }),
        "the drives never moved: {:?}",
        bus.motors()
    );
    let counts = robot().drive_counts_per_m_s();
    for _ in 0..10 {
        last_sent = command(0.3);
        std::thread::sleep(Duration::from_millis(20));
    }
    assert_eq!(bus.motors(), [(0.3 * counts).round() as i32; 2]);

    // 1. The controller stops sending: zero within the deadline (100 ms) plus one CAN cycle (10 ms).
    let waited = time_until(Duration::from_secs(2), || stopped(&bus)).expect("the gate stops the drives");
    let stale_ms = (clock::monotonic_ns() - last_sent) as f64 / 1e6 - 1.0;
    println!("stale commands: drives at zero {stale_ms:.1} ms after the last command (bound 110 ms)");
    // The bound plus the scheduling of three processes on a shared 2-core machine.
    assert!(stale_ms <= 110.0 + 25.0, "{stale_ms} ms ({waited:?})");
    assert!(stale_ms >= 95.0, "not before the deadline: {stale_ms} ms");

    // 2. Commands again, then the permit is revoked while they keep coming: zero at once.
    assert!(eventually(Duration::from_secs(3), || {
        command(0.3);
        std::thread::sleep(Duration::from_millis(20));
        driving(&bus)
    }));
    let revoked = permit(false);
    let mut zero_at = None;
    for _ in 0..50 {
        command(0.3);
        if let Some(d) = time_until(Duration::from_millis(20), || stopped(&bus)) {
            zero_at = Some(clock::monotonic_ns() - d.as_nanos() as u64);
            break;
        }
    }
    let revoke_ms = (zero_at.expect("a revoked permit stops the drives") - revoked) as f64 / 1e6;
    println!(
        "revoked permit: drives at zero {revoke_ms:.1} ms after the revocation (bound: one CAN cycle, 10 ms)"
    );
    assert!(revoke_ms <= 10.0 + 25.0, "{revoke_ms} ms");
    for _ in 0..10 {
        command(0.3);
        std::thread::sleep(Duration::from_millis(10));
        assert!(stopped(&bus), "no command passes a revoked permit");
    }

    // The loop latency (command origin to its CAN write) is in acq-can's snapshots.
    let mut loop_hist = None;
    assert!(eventually(Duration::from_secs(3), || {
        while let Some(s) = latency.receive().unwrap() {
            if s.process.as_str() == "acq-can" && s.kind == LatencyKind::LOOP {
                loop_hist = stair_runtime::telemetry::decode_snapshot(&s).ok();
            }
        }
        loop_hist.is_some()
    }));
    let h = loop_hist.unwrap();
    println!(
        "loop latency (command origin to CAN write): n={} p50={:.0} us p99={:.0} us max={:.0} us",
        h.len(),
        h.value_at_quantile(0.5) as f64 / 1e3,
        h.value_at_quantile(0.99) as f64 / 1e3,
        h.max() as f64 / 1e3
    );
    assert!(h.len() > 10);

    // 3. Driving again, then the CAN master dies: the drives stop by themselves.
    permit(true);
    assert!(eventually(Duration::from_secs(3), || {
        command(0.3);
        std::thread::sleep(Duration::from_millis(20));
        driving(&bus)
    }));
    let killed = clock::monotonic_ns();
    ns.signal(can, libc::SIGKILL);
    let waited = time_until(Duration::from_secs(2), || stopped(&bus)).expect("the drives stop on their own");
    let _ = killed;
    println!(
        "master killed: drives at zero after {:.1} ms (consumer heartbeat timeout 60 ms, master heartbeat 20 ms)",
        waited.as_secs_f64() * 1e3
    );
    assert!(waited <= Duration::from_millis(100), "{waited:?}");
    assert_eq!(bus.heartbeat_timeouts(), 2, "both drives detected the loss");
}

#[test]
fn the_laser_process_publishes_scans_from_the_emulated_lms200_over_a_pty() {
    let mut ns = Namespace::new("acqlaser");
    let mut device = Lms200Device::new();
    let ranges: Vec<u16> = (0..361).map(|i| 2000 + i as u16).collect();
    device.set_input(LaserInput {
        ranges_mm: ranges.clone(),
        resolution_cdeg: 50,
    });
    let pty = PtyDevice::spawn(device, 11).unwrap();
    let rt = Runtime::start("test-perception", &ns.ipc, RuntimeOptions::default()).unwrap();
    let scans = rt.subscriber(&topics::LASER_SCAN, None).unwrap();
    let beats = rt.subscriber(&topics::HEARTBEAT, None).unwrap();
    let mut cmd = ns.command(acquisition_exe());
    cmd.args(["--bus", "laser", "--device"])
        .arg(pty.path())
        .env("STAIR_LOG", "warn");
    ns.spawn(cmd);
    let mut got = Vec::new();
    assert!(
        eventually(Duration::from_secs(10), || {
            while let Some(s) = scans.receive().unwrap() {
                got.push((s.header().acquired_ns, s.ranges_mm, s.count));
            }
            got.len() >= 3
        }),
        "no scans"
    );
    for (t, r, n) in &got {
        assert_eq!(*n, 361);
        assert_eq!(&r[..], &ranges[..]);
        assert!(*t > 0);
    }
    let mut telegrams = 0;
    assert!(eventually(Duration::from_secs(3), || {
        while let Some(hb) = beats.receive().unwrap() {
            if hb.process.as_str() == "acq-laser" {
                telegrams = hb.counter("telegrams");
            }
        }
        telegrams >= 3
    }));
}

/// `stairctl` from this test's target directory (built first if missing).
fn stairctl_exe() -> PathBuf {
    let profile_dir = std::env::current_exe()
        .unwrap()
        .parent()
        .unwrap()
        .parent()
        .unwrap()
        .to_path_buf();
    let exe = profile_dir.join("stairctl");
    if !exe.exists() {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let mut c = std::process::Command::new(cargo);
        c.args(["build", "-p", "stairctl", "--bin", "stairctl"]);
        if profile_dir.ends_with("release") {
            c.arg("--release");
        }
        assert!(
            c.status().expect("cargo runs").success(),
            "building stairctl failed"
        );
    }
    exe
}

#[test]
fn stairctl_probe_brings_up_the_emulated_devices_and_prints_samples_and_counters() {
    use stairsim::devices::tcm2::{Tcm2Device, Tcm2Input, Tcm2Params};
    let mut lms = Lms200Device::new();
    lms.set_input(LaserInput {
        ranges_mm: (0..361).map(|i| 3000 + i as u16).collect(),
        resolution_cdeg: 50,
    });
    let laser = PtyDevice::spawn(lms, 21).unwrap();
    let out = std::process::Command::new(stairctl_exe())
        .args(["probe", "lms200", "--count", "2", "--json", "--device"])
        .arg(laser.path())
        .env("STAIR_CONFIG_DIR", config_dir().root())
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains("\"device\": \"lms200\"") && text.contains("\"baud\": 38400"),
        "{text}"
    );
    assert!(
        text.contains("3000") && text.contains("3360"),
        "every range in mm"
    );
    assert!(text.contains("\"checksum_errors\": 0"), "{text}");

    let mut tcm = Tcm2Device::new(Tcm2Params::default());
    tcm.set_input(Tcm2Input {
        pitch_deg: 12.5,
        roll_deg: -2.0,
        ..Tcm2Input::default()
    });
    let tilt = PtyDevice::spawn(tcm, 22).unwrap();
    let out = std::process::Command::new(stairctl_exe())
        .args(["probe", "tcm2", "--count", "3", "--device"])
        .arg(tilt.path())
        .env("STAIR_CONFIG_DIR", config_dir().root())
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    assert_eq!(text.matches("\"pitch_deg\":12.5").count(), 3, "{text}");
    assert!(text.contains("counters:"), "{text}");
}
