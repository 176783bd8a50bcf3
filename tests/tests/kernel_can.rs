//! `acq-can` on the kernel's CAN stack, in the virtual machine whose stock kernel has vcan
//! (`tests/vm`; this machine's kernel has no CAN). Every test needs the interface the harness
//! brought up and is skipped, with a printed reason, when it is not set:
//!
//! * `STAIR_TEST_CAN_IF=vcan0`: a vcan interface, up, with can-utils (`candump`, `cansend`,
//!   `cangen`) on PATH and the right to run `ip link` on it (the guest runs as root);
//! * `STAIR_TEST_SLOWDOWN=N` (default 1): the guest is emulated, N times slower; waits scale by it.
//!
//! The simulated gyro board and drives run in this process on their own socket on the same
//! interface (`stairsim::devices::shell::run_can_devices_on_socket`), so every frame between them
//! and `acq-can` goes through the kernel. Run one at a time (`--test-threads 1`): the tests share
//! the interface, and some take it down.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use shm_types::{
    ControlMode, DrivePermit, GyroSample, Heartbeat, Message, ProcessState, TrackCommand, topics,
};
use stair_config::robot::RobotModel;
use stair_runtime::{Runtime, RuntimeOptions, Stamp, Subscriber, clock};
use stairsim::devices::shell::run_can_devices_on_socket;
use stairsim::devices::{CanDevices, CanInputs};
use system_tests::{Namespace, binary, config_dir, copy_tree};

/// The interface under test, or `None` (and the skip printed).
fn can_if() -> Option<String> {
    match std::env::var("STAIR_TEST_CAN_IF") {
        Ok(v) if !v.is_empty() => Some(v),
        _ => {
            println!("skipped: STAIR_TEST_CAN_IF not set");
            None
        }
    }
}

/// How much slower than the host the machine is.
fn slowdown() -> u32 {
    std::env::var("STAIR_TEST_SLOWDOWN")
        .ok()
        .and_then(|v| v.parse().ok())
        .filter(|&v| v >= 1)
        .unwrap_or(1)
}

/// A host-sized wait, scaled to this machine.
fn scaled(d: Duration) -> Duration {
    d * slowdown()
}

fn robot() -> RobotModel {
    config_dir().load("robot.toml").unwrap()
}

/// A copy of the project's configuration with `[can] backend = "socketcan"` on `interface`.
fn can_config(tag: &str, interface: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("kernel_can_{}_{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    copy_tree(config_dir().root(), &dir);
    let file = dir.join("acquisition.toml");
    let text = std::fs::read_to_string(&file).unwrap();
    let patched = text
        .replacen("backend = \"iceoryx\"", "backend = \"socketcan\"", 1)
        .replacen("interface = \"can0\"", &format!("interface = \"{interface}\""), 1);
    assert_ne!(text, patched, "acquisition.toml [can] has backend and interface");
    std::fs::write(&file, patched).unwrap();
    dir
}

/// Run a command to its end; its status and output.
fn sh(program: &str, args: &[&str]) -> (bool, String) {
    let out = Command::new(program)
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("{program}: {e}"));
    let text = String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    (out.status.success(), text)
}

fn ip_link(args: &[&str]) {
    let mut all = vec!["link"];
    all.extend_from_slice(args);
    let (ok, text) = sh("ip", &all);
    assert!(ok, "ip {}: {text}", all.join(" "));
}

fn cansend(interface: &str, frame: &str) {
    let (ok, text) = sh("cansend", &[interface, frame]);
    assert!(ok, "cansend {interface} {frame}: {text}");
}

/// A helper process (candump, cangen) ended with SIGINT, then killed, whatever the test's outcome.
struct Helper(Child);

impl Helper {
    fn spawn(program: &str, args: &[&str], stdout: Stdio) -> Self {
        Self(
            Command::new(program)
                .args(args)
                .stdout(stdout)
                .stderr(Stdio::null())
                .spawn()
                .unwrap_or_else(|e| panic!("{program}: {e}")),
        )
    }

    fn stop(&mut self) {
        // SAFETY: kill with our child's pid.
        unsafe { libc::kill(self.0.id() as i32, libc::SIGINT) };
        let end = Instant::now() + Duration::from_secs(5);
        while Instant::now() < end {
            if matches!(self.0.try_wait(), Ok(Some(_))) {
                return;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

impl Drop for Helper {
    fn drop(&mut self) {
        if matches!(self.0.try_wait(), Ok(None)) {
            self.stop();
        }
    }
}

/// The gyro board and both drives on `interface`, in a thread of this process, with ideal motors
/// (actual = commanded).
struct Devices {
    devices: Arc<Mutex<CanDevices>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Devices {
    fn start(ns: &Namespace, interface: &str) -> Self {
        let robot = robot();
        let devices = Arc::new(Mutex::new(
            CanDevices::from_robot(&robot, clock::monotonic_ns()).unwrap(),
        ));
        let stop = Arc::new(AtomicBool::new(false));
        let ipc = ns.ipc.clone();
        let interface = interface.to_string();
        let thread = {
            let (devices, stop) = (devices.clone(), stop.clone());
            std::thread::spawn(move || {
                let rt = Runtime::start("sim-can-devices", &ipc, RuntimeOptions::default()).unwrap();
                let inputs = |d: &CanDevices| CanInputs {
                    gyro_rates_deg_s: [0.0, 0.0, 2.0],
                    actual_counts: d.motor_commands(),
                };
                let tick = Duration::from_micros(250);
                let counts =
                    run_can_devices_on_socket(&rt, &interface, &robot, &devices, inputs, tick, &stop)
                        .unwrap();
                println!("simulated devices on {interface}: {counts:?}");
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
}

impl Drop for Devices {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// A stand-in controller and supervisor: a granted permit and a track command for both tracks at
/// the speed set (m/s), every 20 ms.
struct Driver {
    speed_bits: Arc<AtomicU64>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Driver {
    fn start(ns: &Namespace) -> Self {
        let speed_bits = Arc::new(AtomicU64::new(0f64.to_bits()));
        let stop = Arc::new(AtomicBool::new(false));
        let ipc = ns.ipc.clone();
        let thread = {
            let (speed_bits, stop) = (speed_bits.clone(), stop.clone());
            std::thread::spawn(move || {
                let rt = Runtime::start("test-controller", &ipc, RuntimeOptions::default()).unwrap();
                let tracks = rt.publisher(&topics::TRACK_COMMAND).unwrap();
                let permits = rt.publisher(&topics::DRIVE_PERMIT).unwrap();
                while !stop.load(Ordering::Relaxed) {
                    let now = clock::monotonic_ns();
                    let p = DrivePermit {
                        valid_until_ns: now + 60_000_000_000,
                        epoch: 1,
                        granted: 1,
                        _reserved: [0; 7],
                    };
                    permits.send(Stamp::sensor(now), &p).unwrap();
                    let v = f64::from_bits(speed_bits.load(Ordering::Relaxed));
                    let mut c = TrackCommand::zeroed();
                    c.left_m_s = v;
                    c.right_m_s = v;
                    c.mode = ControlMode::ACTIVE;
                    tracks.send(Stamp::sensor(now), &c).unwrap();
                    std::thread::sleep(Duration::from_millis(20));
                }
            })
        };
        Self {
            speed_bits,
            stop,
            thread: Some(thread),
        }
    }

    fn set(&self, v: f64) {
        self.speed_bits.store(v.to_bits(), Ordering::Relaxed);
    }
}

impl Drop for Driver {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// `acq-can` on a socketcan interface in its own namespace, and a reader of its heartbeats and
/// gyro samples.
struct Rig {
    ns: Namespace,
    can: usize,
    _rt: Runtime,
    heartbeats: Subscriber<Heartbeat>,
    gyro: Subscriber<GyroSample>,
    last: Option<Heartbeat>,
    config: PathBuf,
}

impl Rig {
    fn start(tag: &str, interface: &str) -> Self {
        let mut ns = Namespace::new(tag);
        let config = can_config(tag, interface);
        let mut cmd = ns.command(binary("acquisition"));
        cmd.args(["--bus", "can"])
            .env("STAIR_CONFIG_DIR", &config)
            .env("STAIR_LOG", "info");
        let can = ns.spawn(cmd);
        let rt = Runtime::start("test-observer", &ns.ipc, RuntimeOptions::default()).unwrap();
        let heartbeats = rt.subscriber(&topics::HEARTBEAT, None).unwrap();
        let gyro = rt.subscriber(&topics::GYRO, None).unwrap();
        Self {
            ns,
            can,
            _rt: rt,
            heartbeats,
            gyro,
            last: None,
            config,
        }
    }

    /// The newest heartbeat of acq-can.
    fn heartbeat(&mut self) -> Option<Heartbeat> {
        while let Some(h) = self.heartbeats.receive().unwrap() {
            if h.process.as_str() == "acq-can" {
                self.last = Some(*h);
            }
        }
        self.last
    }

    fn state(&mut self) -> Option<ProcessState> {
        self.heartbeat().map(|h| h.state)
    }

    fn counter(&mut self, name: &str) -> u64 {
        self.heartbeat()
            .and_then(|h| {
                h.counters
                    .iter()
                    .find(|c| c.name.as_str() == name)
                    .map(|c| c.value)
            })
            .unwrap_or(0)
    }

    fn counters(&mut self) -> Vec<(String, u64)> {
        self.heartbeat()
            .map(|h| {
                h.counters
                    .iter()
                    .filter(|c| !c.name.is_empty())
                    .map(|c| (c.name.as_str().to_string(), c.value))
                    .collect()
            })
            .unwrap_or_default()
    }

    /// How long until `cond` holds on acq-can's heartbeat, if within `timeout` (host-sized,
    /// scaled here).
    fn until(&mut self, timeout: Duration, mut cond: impl FnMut(&mut Self) -> bool) -> Option<Duration> {
        let start = Instant::now();
        while start.elapsed() < scaled(timeout) {
            if cond(self) {
                return Some(start.elapsed());
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        None
    }

    fn wait_state(&mut self, state: ProcessState, timeout: Duration) -> Option<Duration> {
        self.until(timeout, |r| r.state() == Some(state))
    }

    /// Drop the gyro samples received so far.
    fn drain_gyro(&mut self) {
        while self.gyro.receive().unwrap().is_some() {}
    }

    /// Gyro samples received over `window` (machine time): how many, per second, the largest
    /// publish-minus-acquired time (how old the kernel's receive stamp was when published, ns),
    /// and the board's frames missing between them (gaps in its sequence counter: frames the
    /// board sent that acq-can did not publish).
    fn gyro_rate(&mut self, window: Duration) -> (u64, f64, u64, u64) {
        self.drain_gyro();
        let start = Instant::now();
        let (mut n, mut worst, mut missing, mut prev) = (0u64, 0u64, 0u64, None::<u32>);
        while start.elapsed() < window {
            while let Some(s) = self.gyro.receive().unwrap() {
                let h = s.header();
                n += 1;
                worst = worst.max(h.published_ns.saturating_sub(h.acquired_ns));
                if let Some(p) = prev {
                    missing += u64::from((s.board_seq.wrapping_sub(p).wrapping_sub(1)) & 0xFF);
                }
                prev = Some(s.board_seq);
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        (n, n as f64 / start.elapsed().as_secs_f64(), worst, missing)
    }

    /// acq-can's stderr so far: stops it first.
    fn stop_and_log(&mut self) -> String {
        self.ns.signal(self.can, libc::SIGTERM);
        self.ns
            .wait(self.can, Duration::from_secs(10))
            .map(|(_, err, _)| err)
            .unwrap_or_default()
    }
}

impl Drop for Rig {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.config);
    }
}

/// The nominal gyro rate of robot.toml.
fn gyro_hz() -> f64 {
    robot().sensors.gyro.rate_hz
}

#[test]
fn acq_can_enables_the_drives_over_the_kernel_and_stamps_gyro_samples_with_the_kernel_receive_time() {
    let Some(interface) = can_if() else { return };
    let mut rig = Rig::start("canup", &interface);
    let devices = Devices::start(&rig.ns, &interface);
    let driver = Driver::start(&rig.ns);
    let up = rig.wait_state(ProcessState::ACTIVE, Duration::from_secs(10));
    assert!(
        up.is_some(),
        "acq-can never had both drives enabled: {:?}",
        rig.counters()
    );
    println!(
        "figure: drives enabled over {interface} {:?} after start",
        up.unwrap()
    );
    driver.set(0.3);
    let counts = (0.3 * robot().drive_counts_per_m_s()).round() as i32;
    assert!(
        rig.until(Duration::from_secs(3), |_| devices.motors() == [counts; 2])
            .is_some(),
        "the drives never followed the command: {:?}",
        devices.motors()
    );
    let (n, hz, worst_ns, _) = rig.gyro_rate(scaled(Duration::from_secs(2)));
    println!(
        "figure: gyro over {interface}: {n} samples, {hz:.1} Hz (nominal {:.0}), publish - kernel stamp at most {:.2} ms",
        gyro_hz(),
        worst_ns as f64 / 1e6
    );
    assert!(hz > 0.5 * gyro_hz() / f64::from(slowdown()).sqrt(), "{hz} Hz");
    // The stamp is the kernel's receive time: before the publication, by at most a poll and the
    // handling (generous: an emulated machine).
    assert!(worst_ns < 50_000_000 * u64::from(slowdown()), "{worst_ns} ns");
    let mut acquired = Vec::new();
    rig.drain_gyro();
    while acquired.len() < 20 {
        while let Some(s) = rig.gyro.receive().unwrap() {
            acquired.push((s.header().acquired_ns, s.header().published_ns));
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    assert!(
        acquired.iter().all(|(a, p)| a < p),
        "every sample acquired before it was published: {acquired:?}"
    );
    let c = rig.counters();
    assert_eq!(rig.counter("can_link_down"), 0, "{c:?}");
    assert_eq!(
        rig.counter("can_unknown_id"),
        0,
        "the kernel filter let foreign frames in: {c:?}"
    );
}

#[test]
fn link_down_holds_the_tracks_at_zero_degrades_and_recovers_without_a_restart() {
    let Some(interface) = can_if() else { return };
    let mut rig = Rig::start("canlink", &interface);
    let devices = Devices::start(&rig.ns, &interface);
    let driver = Driver::start(&rig.ns);
    assert!(
        rig.wait_state(ProcessState::ACTIVE, Duration::from_secs(10))
            .is_some()
    );
    driver.set(0.3);
    assert!(
        rig.until(Duration::from_secs(3), |_| devices.motors()[0] > 0)
            .is_some()
    );
    let pid = rig.heartbeat().unwrap().pid;

    ip_link(&["set", &interface, "down"]);
    let down = Instant::now();
    let degraded = rig.wait_state(ProcessState::DEGRADED, Duration::from_secs(2));
    let stopped = rig.until(Duration::from_secs(2), |_| devices.motors() == [0, 0]);
    let counted = rig.until(Duration::from_secs(2), |r| r.counter("can_link_down") >= 1);
    std::thread::sleep(scaled(Duration::from_millis(500)));
    let still_degraded = rig.state();
    ip_link(&["set", &interface, "up"]);
    let up = Instant::now();
    let recovered = rig.wait_state(ProcessState::ACTIVE, Duration::from_secs(10));
    let moving = rig.until(Duration::from_secs(3), |_| devices.motors()[0] > 0);
    println!(
        "figure: link down -> DEGRADED {:?}, drives at zero {:?}; up -> both drives enabled again (ACTIVE) {:?}, moving {:?} after `ip link set {interface} up`; down {:?} in all",
        degraded,
        stopped,
        recovered,
        moving.map(|m| m + recovered.unwrap_or_default()),
        up - down
    );
    assert!(degraded.is_some(), "never DEGRADED: {:?}", rig.counters());
    assert!(
        stopped.is_some(),
        "the drives did not stop: {:?}",
        devices.motors()
    );
    assert!(
        counted.is_some(),
        "can_link_down not counted: {:?}",
        rig.counters()
    );
    assert_eq!(still_degraded, Some(ProcessState::DEGRADED));
    assert!(recovered.is_some(), "never ACTIVE again: {:?}", rig.counters());
    assert!(
        moving.is_some(),
        "the drives did not resume: {:?}",
        devices.motors()
    );
    assert_eq!(rig.heartbeat().unwrap().pid, pid, "recovered without a restart");
    assert!(
        rig.until(Duration::from_secs(2), |r| r.counter("can_link_down_ms") > 0)
            .is_some(),
        "{:?}",
        rig.counters()
    );
    let log = rig.stop_and_log();
    assert!(log.contains("CAN link down"), "{log}");
    assert!(log.contains("CAN link up again after"), "{log}");
}

#[test]
fn a_missing_interface_is_named_and_retried_until_it_exists_and_a_deleted_one_is_reopened() {
    let Some(_) = can_if() else { return };
    let interface = format!("vcant{}", std::process::id() % 10_000);
    let _ = sh("ip", &["link", "del", &interface]);
    let mut rig = Rig::start("canmiss", &interface);
    // Heartbeating, STARTING, while the interface does not exist.
    assert!(
        rig.wait_state(ProcessState::STARTING, Duration::from_secs(5))
            .is_some()
    );
    std::thread::sleep(scaled(Duration::from_millis(700)));
    assert_eq!(rig.state(), Some(ProcessState::STARTING));
    ip_link(&["add", "dev", &interface, "type", "vcan"]);
    ip_link(&["set", &interface, "up"]);
    let created = Instant::now();
    let devices = Devices::start(&rig.ns, &interface);
    let up = rig.wait_state(ProcessState::ACTIVE, Duration::from_secs(10));
    println!(
        "figure: missing interface created -> both drives enabled {:?} later (reopen backoff at most 2 s)",
        up.map(|_| created.elapsed())
    );
    assert!(
        up.is_some(),
        "never ACTIVE after the interface appeared: {:?}",
        rig.counters()
    );

    // Deleted under the running process (the socket is unbound: ENODEV/ENXIO), then re-created.
    drop(devices);
    ip_link(&["del", &interface]);
    let degraded = rig.wait_state(ProcessState::DEGRADED, Duration::from_secs(3));
    ip_link(&["add", "dev", &interface, "type", "vcan"]);
    ip_link(&["set", &interface, "up"]);
    let back = Instant::now();
    let _devices = Devices::start(&rig.ns, &interface);
    let again = rig.wait_state(ProcessState::ACTIVE, Duration::from_secs(10));
    println!(
        "figure: interface deleted -> DEGRADED {degraded:?}; re-created -> ACTIVE {:?} later",
        again.map(|_| back.elapsed())
    );
    let log = rig.stop_and_log();
    let _ = sh("ip", &["link", "del", &interface]);
    assert!(degraded.is_some(), "{log}");
    assert!(again.is_some(), "never ACTIVE after the re-creation: {log}");
    assert!(
        log.contains(&format!("CAN interface {interface}: cannot open")),
        "the error names the interface: {log}"
    );
}

#[test]
fn error_frames_bad_lengths_and_foreign_ids_are_counted_and_never_published() {
    let Some(interface) = can_if() else { return };
    let mut rig = Rig::start("canerr", &interface);
    let _devices = Devices::start(&rig.ns, &interface);
    assert!(
        rig.wait_state(ProcessState::ACTIVE, Duration::from_secs(10))
            .is_some()
    );
    // Error frames (CAN_ERR_FLAG | class): bus error, bus-off, controller (RX passive).
    cansend(&interface, "20000080#0000000000000000");
    cansend(&interface, "20000040#0000000000000000");
    cansend(&interface, "20000004#0010000000000000");
    // The gyro board's id with 2 bytes; drive 1's TPDO1 with 1 byte.
    let robot = robot();
    let gyro_id = 0x180 + u16::from(robot.sensors.gyro.can_node_id);
    let left = robot.drives.left_node_id;
    let rejected_before = rig.heartbeat().unwrap().rejected;
    cansend(&interface, &format!("{gyro_id:03X}#0102"));
    cansend(&interface, &format!("{:03X}#27", 0x180 + u16::from(left)));
    // Foreign ids, a 29-bit id with the gyro's low bits, a remote request on the gyro's id: the
    // kernel filter drops them all.
    cansend(&interface, "123#DEADBEEF");
    cansend(&interface, &format!("00000{gyro_id:03X}#0000000000000000"));
    cansend(&interface, &format!("{gyro_id:03X}#R"));
    let counted = rig.until(Duration::from_secs(3), |r| {
        r.counter("can_err_protocol") >= 1
            && r.counter("can_err_bus_off") >= 1
            && r.counter("can_err_controller") >= 1
            && r.counter("gyro_bad_frame") >= 1
            && r.counter("drive_bad_frame") >= 1
    });
    let c = rig.counters();
    println!("figure: counters after the injected frames: {c:?}");
    assert!(counted.is_some(), "{c:?}");
    assert!(rig.heartbeat().unwrap().rejected >= rejected_before + 2);
    assert_eq!(
        rig.counter("can_unknown_id"),
        0,
        "the kernel filter passed foreign frames: {c:?}"
    );
    // No sample published from the bad gyro frame: every sample is the board's (2 deg/s about z).
    rig.drain_gyro();
    cansend(&interface, &format!("{gyro_id:03X}#FFFFFFFFFFFF"));
    let start = Instant::now();
    while start.elapsed() < scaled(Duration::from_millis(300)) {
        while let Some(s) = rig.gyro.receive().unwrap() {
            assert!((s.rates_rad_s[2] - 2f64.to_radians()).abs() < 1e-3, "{:?}", *s);
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let log = rig.stop_and_log();
    assert!(log.contains("bus-off"), "{log}");
}

/// Frames the interface has carried (its transmit counter: every frame sent on a vcan, by any
/// socket), from `ip -s -j link`.
fn tx_packets(interface: &str) -> u64 {
    let (ok, text) = sh("ip", &["-s", "-j", "link", "show", "dev", interface]);
    assert!(ok, "{text}");
    let v: serde_json::Value = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{e}: {text}"));
    v[0]["stats64"]["tx"]["packets"]
        .as_u64()
        .unwrap_or_else(|| panic!("no tx packets in {text}"))
}

/// The gyro rate while `floods` run, the bus's frame rate meanwhile, the largest stamp age at
/// publication and the board's frames not published.
fn gyro_during(rig: &mut Rig, interface: &str, floods: &[&[&str]], window: Duration) -> (f64, f64, u64, u64) {
    let mut running: Vec<Helper> = floods
        .iter()
        .map(|a| Helper::spawn("cangen", a, Stdio::null()))
        .collect();
    std::thread::sleep(Duration::from_millis(200));
    let (before, started) = (tx_packets(interface), Instant::now());
    let (_, hz, worst_ns, missing) = rig.gyro_rate(window);
    let bus_hz = (tx_packets(interface) - before) as f64 / started.elapsed().as_secs_f64();
    for f in &mut running {
        f.stop();
    }
    (hz, bus_hz, worst_ns, missing)
}

#[test]
fn a_flood_of_foreign_frames_does_not_starve_the_gyro_samples() {
    let Some(interface) = can_if() else { return };
    let mut rig = Rig::start("canflood", &interface);
    let _devices = Devices::start(&rig.ns, &interface);
    assert!(
        rig.wait_state(ProcessState::ACTIVE, Duration::from_secs(10))
            .is_some()
    );
    let window = scaled(Duration::from_secs(2));
    let (before, started) = (tx_packets(&interface), Instant::now());
    let (_, quiet_hz, _, _) = rig.gyro_rate(window);
    let quiet_bus_hz = (tx_packets(&interface) - before) as f64 / started.elapsed().as_secs_f64();
    let i = interface.as_str();
    // cangen at full speed (-g 0) on ids the robot does not use: an 11-bit one and a 29-bit one.
    let (flood_hz, flood_bus_hz, worst_ns, missing) = gyro_during(
        &mut rig,
        i,
        &[
            &[i, "-g", "0", "-I", "7F0", "-L", "8"],
            &[i, "-g", "0", "-e", "-I", "12345678", "-L", "8"],
        ],
        window,
    );
    let state = rig.state();
    println!(
        "figure: gyro {quiet_hz:.1} Hz quiet (bus {quiet_bus_hz:.0} frames/s), {flood_hz:.1} Hz during a cangen -g 0 flood of foreign ids (bus {flood_bus_hz:.0} frames/s; nominal {:.0} Hz; board frames not published {missing}; stamp age at publish at most {:.2} ms); acq-can {}",
        gyro_hz(),
        worst_ns as f64 / 1e6,
        state.map_or("-", |s| s.name())
    );
    assert!(
        flood_bus_hz > 5.0 * quiet_bus_hz,
        "the flood did not run: {flood_bus_hz} frames/s"
    );
    // Every frame the board sent was published: the filter kept the flood out of acq-can's queue.
    // The rate itself may drop on an emulated two-CPU guest, where the flooders take CPU from
    // the simulated board (software here, its own hardware on the robot): hence a loose bound.
    let published = flood_hz * window.as_secs_f64();
    assert!(
        (missing as f64) <= 0.01 * published + 1.0,
        "{missing} board frames not published of ~{published:.0}"
    );
    assert!(
        flood_hz >= 0.5 * quiet_hz,
        "{flood_hz} Hz during the flood against {quiet_hz} Hz quiet"
    );
    assert_eq!(rig.counter("can_unknown_id"), 0, "{:?}", rig.counters());

    // The plain `cangen IF -g 0`: random ids, lengths and data, so some frames land on the
    // robot's own ids (9 of 2048): those are not foreign and reach the decoders, which reject
    // what does not decode; the gyro samples keep coming.
    let (random_hz, random_bus_hz, _, random_missing) = gyro_during(&mut rig, i, &[&[i, "-g", "0"]], window);
    println!(
        "figure: gyro {random_hz:.1} Hz during a plain cangen -g 0 (random ids; bus {random_bus_hz:.0} frames/s; board frames not published {random_missing}); counters {:?}",
        rig.counters()
    );
    assert!(
        random_hz >= 0.5 * quiet_hz,
        "{random_hz} Hz during the random flood"
    );
}

#[test]
fn a_candump_recording_of_the_bus_keeps_to_the_drive_profile_and_the_gyro_frame() {
    let Some(interface) = can_if() else { return };
    let mut rig = Rig::start("candump", &interface);
    let devices = Devices::start(&rig.ns, &interface);
    let log = std::env::temp_dir().join(format!("kernel_can_{}_bus.log", std::process::id()));
    let file = std::fs::File::create(&log).unwrap();
    // Record from before the start: boot-up, configuration, enabling, motion.
    let mut dump = Helper::spawn("candump", &["-L", &interface], Stdio::from(file));
    let driver = Driver::start(&rig.ns);
    assert!(
        rig.wait_state(ProcessState::ACTIVE, Duration::from_secs(10))
            .is_some()
    );
    driver.set(0.3);
    assert!(
        rig.until(Duration::from_secs(3), |_| devices.motors()[0] > 0)
            .is_some()
    );
    std::thread::sleep(scaled(Duration::from_millis(500)));
    driver.set(-0.2);
    std::thread::sleep(scaled(Duration::from_millis(500)));
    dump.stop();

    let replay = |path: &Path| {
        let out = Command::new(binary("stairctl"))
            .args(["replay", "can", "--candump"])
            .arg(path)
            .arg("--json")
            .env("STAIR_CONFIG_DIR", &rig.config)
            .output()
            .unwrap();
        let report: serde_json::Value = serde_json::from_slice(&out.stdout)
            .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&out.stdout)));
        (
            out.status.success(),
            report,
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let (ok, report, err) = replay(&log);
    println!(
        "figure: candump -L of {interface}: {} frames, gyro {}, drives {}",
        report["frames"], report["gyro"], report["drives"]
    );
    assert!(
        ok,
        "the recording violates the protocol: {:#} {err}",
        report["violations"]
    );
    assert!(report["gyro"]["samples"].as_u64().unwrap() > 10, "{report:#}");
    for d in report["drives"].as_array().unwrap() {
        let states: Vec<&str> = d["transitions"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| t["to"].as_str().unwrap())
            .collect();
        assert!(states.contains(&"OperationEnabled"), "{states:?}");
        assert!(d["target_velocity"]["max"].as_i64().unwrap() > 0, "{d}");
        assert!(d["target_velocity"]["min"].as_i64().unwrap() < 0, "{d}");
    }

    // The same log with a gyro frame of 5 bytes appended: the replay refuses it.
    let mut text = std::fs::read_to_string(&log).unwrap();
    let gyro_id = 0x180 + u16::from(robot().sensors.gyro.can_node_id);
    text += &format!("(9999999999.000000) {interface} {gyro_id:03X}#0102030405\n");
    let bad = log.with_extension("bad.log");
    std::fs::write(&bad, text).unwrap();
    let (ok, report, _) = replay(&bad);
    assert!(!ok, "a bad gyro frame passed: {report:#}");
    assert_eq!(report["violation_count"], 1, "{report:#}");

    // And the probe hears the same bus live.
    let out = Command::new(binary("stairctl"))
        .args([
            "probe",
            "can",
            "--interface",
            &interface,
            "--count",
            "200",
            "--json",
        ])
        .env("STAIR_CONFIG_DIR", &rig.config)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let probe: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    println!("figure: probe can: {}", probe["report"]["by_kind"]);
    assert!(
        probe["report"]["by_kind"]["gyro"].as_u64().unwrap_or(0) > 0,
        "{probe:#}"
    );
    let _ = std::fs::remove_file(&log);
    let _ = std::fs::remove_file(&bad);
}
