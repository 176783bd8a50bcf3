//! The realtime binary as a process in a private iceoryx2 namespace: it publishes where its serial
//! devices are, the devices on those paths answer as an LMS-200 and a TCM2 would, ground truth
//! flows, and SIGTERM ends it cleanly with the metrics written and no shared memory left.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serialport::TTYPort;
use shm_types::{SimDevices, topics};
use stair_config::ConfigDir;
use stair_config::ipc::{IpcConfig, PREFIX_ENV};
use stair_protocols::lms200::HostCommand;
use stair_runtime::Runtime;

fn config_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config")
}

/// The child and the namespace, killed and cleaned up whatever the test's outcome.
struct Sim {
    child: Child,
    prefix: String,
}

impl Drop for Sim {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        let _ = stair_runtime::iceoryx::remove_prefix_leftovers(&self.prefix);
    }
}

fn shm_files(prefix: &str) -> Vec<String> {
    std::fs::read_dir("/dev/shm")
        .map(|d| {
            d.filter_map(Result::ok)
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.starts_with(prefix) && !n.ends_with("global_mgmt"))
                .collect()
        })
        .unwrap_or_default()
}

fn path_of(field: &[u8; 64]) -> PathBuf {
    let len = field.iter().position(|&b| b == 0).unwrap_or(64);
    PathBuf::from(String::from_utf8_lossy(&field[..len]).into_owned())
}

/// Read from `port` until `pred` holds for what arrived or `timeout` passes; what arrived.
fn read_until(port: &mut TTYPort, timeout: Duration, pred: impl Fn(&[u8]) -> bool) -> Vec<u8> {
    let end = Instant::now() + timeout;
    let mut got = Vec::new();
    let mut buf = [0u8; 256];
    while Instant::now() < end && !pred(&got) {
        if let Ok(n) = port.read(&mut buf) {
            got.extend_from_slice(&buf[..n]);
        }
    }
    got
}

fn open(path: &Path) -> TTYPort {
    serialport::new(path.to_string_lossy(), 9600)
        .timeout(Duration::from_millis(20))
        .open_native()
        .expect("the pty opens")
}

#[test]
fn serves_devices_publishes_truth_and_stops_cleanly_on_sigterm() {
    let prefix = format!("t{}stairsim_", std::process::id());
    let metrics = std::env::temp_dir().join(format!("{prefix}metrics.json"));
    let csv = std::env::temp_dir().join(format!("{prefix}truth.csv"));
    let child = Command::new(env!("CARGO_BIN_EXE_stairsim"))
        .env(PREFIX_ENV, &prefix)
        .env("STAIR_CONFIG_DIR", config_dir())
        .args(["--max-time-s", "60", "--metrics"])
        .arg(&metrics)
        .arg("--truth-csv")
        .arg(&csv)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("stairsim starts");
    let mut sim = Sim {
        child,
        prefix: prefix.clone(),
    };

    let mut ipc: IpcConfig = ConfigDir::at(config_dir()).load("ipc.toml").unwrap();
    ipc.prefix = prefix.clone();
    let observer = Runtime::observer("stairsim-test", &ipc).unwrap();
    let devices_rx = observer.subscriber(&topics::SIM_DEVICES, None).unwrap();
    let truth_rx = observer.subscriber(&topics::SIM_TRUTH, None).unwrap();

    // Where the devices are.
    let end = Instant::now() + Duration::from_secs(10);
    let devices: SimDevices = loop {
        if let Some(d) = devices_rx.receive_latest().unwrap() {
            break *d;
        }
        assert!(Instant::now() < end, "no sim/devices within 10 s");
        std::thread::sleep(Duration::from_millis(20));
    };
    assert_eq!(devices.simulator.as_str(), "stairsim");
    let (laser, tilt) = (path_of(&devices.laser_tty), path_of(&devices.tilt_tty));
    assert!(laser.exists() && tilt.exists(), "{laser:?} {tilt:?}");

    // The TCM2 streams at power-on; halted, it answers a single `s?` with one output word.
    let mut port = open(&tilt);
    let streamed = read_until(&mut port, Duration::from_secs(2), |b| b.contains(&b'$'));
    assert!(streamed.contains(&b'$'), "no output word: {streamed:?}");
    port.write_all(b"h\r\n").unwrap();
    std::thread::sleep(Duration::from_millis(400));
    let _ = read_until(&mut port, Duration::from_millis(200), |_| false);
    port.write_all(b"s?\r\n").unwrap();
    let word = read_until(&mut port, Duration::from_secs(2), |b| b.ends_with(b"\n"));
    let word = String::from_utf8_lossy(&word);
    assert!(
        word.starts_with('$') && word.contains('P') && word.contains('R'),
        "{word:?}"
    );
    drop(port);

    // The LMS-200 answers a type request at its power-on rate.
    let mut port = open(&laser);
    port.write_all(&HostCommand::RequestType.encode()).unwrap();
    let reply = read_until(&mut port, Duration::from_secs(3), |b| {
        b.windows(12).any(|w| w == b"LMS200;30106")
    });
    assert_eq!(reply.first(), Some(&0x06), "ACK first: {reply:02x?}");
    assert!(reply.windows(12).any(|w| w == b"LMS200;30106"), "{reply:02x?}");
    drop(port);

    // Ground truth flows, stamped on the monotonic clock, standing still at the start.
    let end = Instant::now() + Duration::from_secs(5);
    let truth = loop {
        if let Some(t) = truth_rx.receive_latest().unwrap()
            && t.t_s > 0.5
        {
            break *t;
        }
        assert!(Instant::now() < end, "no truth within 5 s");
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(
        truth.position_m[0] < 0.0,
        "still in front of the stairs: {truth:?}"
    );
    assert_eq!(
        truth.motor_command_counts,
        [0, 0],
        "no CAN master: the drives command nothing"
    );
    drop((devices_rx, truth_rx, observer));

    // SIGTERM: exit 1 (not at the top), files written, nothing left in /dev/shm.
    // SAFETY: kill with our child's pid.
    unsafe { libc::kill(sim.child.id() as i32, libc::SIGTERM) };
    let end = Instant::now() + Duration::from_secs(5);
    let status = loop {
        if let Some(s) = sim.child.try_wait().unwrap() {
            break s;
        }
        assert!(
            Instant::now() < end,
            "stairsim did not stop within 5 s of SIGTERM"
        );
        std::thread::sleep(Duration::from_millis(10));
    };
    let mut stderr = String::new();
    sim.child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut stderr)
        .unwrap();
    assert_eq!(status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("Interrupted"), "{stderr}");
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&metrics).unwrap()).unwrap();
    assert_eq!(json["outcome"], "Interrupted");
    assert!(json["realtime"]["steps"].as_u64().unwrap() > 500, "{json}");
    let text = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(text.lines().next(), Some(stairsim::realtime::TRUTH_CSV_HEADER));
    assert!(text.lines().count() > 10);
    assert_eq!(shm_files(&prefix), Vec::<String>::new(), "stale shared memory");
    let _ = std::fs::remove_file(&metrics);
    let _ = std::fs::remove_file(&csv);
}
