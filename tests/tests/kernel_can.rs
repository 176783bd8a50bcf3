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

#[path = "kernel_can/rig.rs"]
mod rig;

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use shm_types::ProcessState;
use system_tests::binary;

use rig::*;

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
    let (n, hz, worst_ns, _) = rig.gyro_rate(window(Duration::from_secs(2)));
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
    std::thread::sleep(window(Duration::from_millis(500)));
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
    std::thread::sleep(window(Duration::from_millis(700)));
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
    while start.elapsed() < window(Duration::from_millis(300)) {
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
    let window = window(Duration::from_secs(2));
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
    let log = std::env::temp_dir().join(format!("kernel_can_{}_bus.log", std::process::id()));
    let file = std::fs::File::create(&log).unwrap();
    // Record from before acq-can and the drives start: boot-up, configuration, enabling, motion.
    // candump is listening once a marker frame (a foreign id: counted, not a violation) is in its
    // log; started after them, it once missed acq-can's first SDO request in the slow guest and
    // the audit rightly flagged the answer as unasked.
    let mut dump = Helper::spawn("candump", &["-L", &interface], Stdio::from(file));
    let listening = Instant::now();
    while listening.elapsed() < scaled(Duration::from_secs(1))
        && !std::fs::read_to_string(&log).is_ok_and(|t| t.contains("7FF#CA"))
    {
        cansend(&interface, "7FF#CA");
        std::thread::sleep(Duration::from_millis(100));
    }
    let mut rig = Rig::start("candump", &interface);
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
    std::thread::sleep(window(Duration::from_millis(500)));
    driver.set(-0.2);
    std::thread::sleep(window(Duration::from_millis(500)));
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
