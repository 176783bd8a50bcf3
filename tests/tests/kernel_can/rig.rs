//! The rig of the kernel CAN tests: the interface and the guest's slowdown from the environment,
//! helper processes (can-utils), the simulated gyro board and drives on their own socket, a
//! stand-in controller and supervisor, and `acq-can` with a reader of its heartbeats.

use std::path::PathBuf;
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
pub fn can_if() -> Option<String> {
    match std::env::var("STAIR_TEST_CAN_IF") {
        Ok(v) if !v.is_empty() => Some(v),
        _ => {
            println!("skipped: STAIR_TEST_CAN_IF not set");
            None
        }
    }
}

/// How much slower than the host the machine is.
pub fn slowdown() -> u32 {
    std::env::var("STAIR_TEST_SLOWDOWN")
        .ok()
        .and_then(|v| v.parse().ok())
        .filter(|&v| v >= 1)
        .unwrap_or(1)
}

/// A host-sized timeout, scaled to this machine: it bounds how long a slow guest may take to get
/// somewhere, and costs nothing when it gets there sooner.
pub fn scaled(d: Duration) -> Duration {
    d * slowdown()
}

/// A host-sized measuring or holding window, stretched at most twice. The emulated guest's clock
/// runs at real speed and the gyro board keeps its rate there (195 Hz of 200 measured under TCG),
/// so a window's sample count does not shrink with the slowdown; scaling it by 16 spent 150 s of
/// CI on waiting.
pub fn window(d: Duration) -> Duration {
    d * slowdown().min(2)
}

pub fn robot() -> RobotModel {
    config_dir().load("robot.toml").unwrap()
}

/// A copy of the project's configuration with `[can] backend = "socketcan"` on `interface`.
pub fn can_config(tag: &str, interface: &str) -> PathBuf {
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
pub fn sh(program: &str, args: &[&str]) -> (bool, String) {
    let out = Command::new(program)
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("{program}: {e}"));
    let text = String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    (out.status.success(), text)
}

pub fn ip_link(args: &[&str]) {
    let mut all = vec!["link"];
    all.extend_from_slice(args);
    let (ok, text) = sh("ip", &all);
    assert!(ok, "ip {}: {text}", all.join(" "));
}

pub fn cansend(interface: &str, frame: &str) {
    let (ok, text) = sh("cansend", &[interface, frame]);
    assert!(ok, "cansend {interface} {frame}: {text}");
}

/// A helper process (candump, cangen) ended with SIGINT, then killed, whatever the test's outcome.
pub struct Helper(pub Child);

impl Helper {
    pub fn spawn(program: &str, args: &[&str], stdout: Stdio) -> Self {
        Self(
            Command::new(program)
                .args(args)
                .stdout(stdout)
                .stderr(Stdio::null())
                .spawn()
                .unwrap_or_else(|e| panic!("{program}: {e}")),
        )
    }

    pub fn stop(&mut self) {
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
pub struct Devices {
    pub devices: Arc<Mutex<CanDevices>>,
    pub stop: Arc<AtomicBool>,
    pub thread: Option<JoinHandle<()>>,
}

impl Devices {
    pub fn start(ns: &Namespace, interface: &str) -> Self {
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

    pub fn motors(&self) -> [i32; 2] {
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
pub struct Driver {
    pub speed_bits: Arc<AtomicU64>,
    pub stop: Arc<AtomicBool>,
    pub thread: Option<JoinHandle<()>>,
}

impl Driver {
    pub fn start(ns: &Namespace) -> Self {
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

    pub fn set(&self, v: f64) {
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
pub struct Rig {
    pub ns: Namespace,
    pub can: usize,
    pub _rt: Runtime,
    pub heartbeats: Subscriber<Heartbeat>,
    pub gyro: Subscriber<GyroSample>,
    pub last: Option<Heartbeat>,
    pub config: PathBuf,
}

impl Rig {
    pub fn start(tag: &str, interface: &str) -> Self {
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
    pub fn heartbeat(&mut self) -> Option<Heartbeat> {
        while let Some(h) = self.heartbeats.receive().unwrap() {
            if h.process.as_str() == "acq-can" {
                self.last = Some(*h);
            }
        }
        self.last
    }

    pub fn state(&mut self) -> Option<ProcessState> {
        self.heartbeat().map(|h| h.state)
    }

    pub fn counter(&mut self, name: &str) -> u64 {
        self.heartbeat().map_or(0, |h| h.counter(name))
    }

    pub fn counters(&mut self) -> Vec<(String, u64)> {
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
    pub fn until(&mut self, timeout: Duration, mut cond: impl FnMut(&mut Self) -> bool) -> Option<Duration> {
        let start = Instant::now();
        while start.elapsed() < scaled(timeout) {
            if cond(self) {
                return Some(start.elapsed());
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        None
    }

    pub fn wait_state(&mut self, state: ProcessState, timeout: Duration) -> Option<Duration> {
        self.until(timeout, |r| r.state() == Some(state))
    }

    /// Drop the gyro samples received so far.
    pub fn drain_gyro(&mut self) {
        while self.gyro.receive().unwrap().is_some() {}
    }

    /// Gyro samples received over `window` (machine time): how many, per second, the largest
    /// publish-minus-acquired time (how old the kernel's receive stamp was when published, ns),
    /// and the board's frames missing between them (gaps in its sequence counter: frames the
    /// board sent that acq-can did not publish).
    pub fn gyro_rate(&mut self, window: Duration) -> (u64, f64, u64, u64) {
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
    pub fn stop_and_log(&mut self) -> String {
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
pub fn gyro_hz() -> f64 {
    robot().sensors.gyro.rate_hz
}
