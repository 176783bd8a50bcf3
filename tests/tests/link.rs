//! The ground-station link end to end: the set with its `link` process, run by the supervisor,
//! and independent ground stations (Eclipse Zenoh's Python binding, `tests/peers/zenoh_ground.py`,
//! and `stairctl --remote` in another namespace), all on loopback.

use std::path::{Path, PathBuf};
use std::time::Duration;

use serde_json::Value;
use system_tests::{Namespace, binary, config_dir, copy_tree, eventually};

/// One set at a time: two sets and their ground stations on two cores would measure the machine.
static ONE_SET_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// The peers must be installed: `bash tests/peers/setup.sh` (`.ci/run` runs it).
fn python() -> &'static str {
    let ok = std::process::Command::new("python3")
        .args(["-c", "import zenoh"])
        .status()
        .is_ok_and(|s| s.success());
    assert!(
        ok,
        "python3 with eclipse-zenoh is needed: bash tests/peers/setup.sh"
    );
    "python3"
}

fn ground_script() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("peers/zenoh_ground.py")
}

/// A robot's configuration: the project's, with the link in the set, its own robot name, a free
/// loopback port, and a user-password dictionary; plus a ground station's credentials and a
/// wrong pair.
struct Robot {
    dir: PathBuf,
    name: String,
    endpoint: String,
}

impl Robot {
    fn new(tag: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("stair-link-{}-{tag}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        copy_tree(config_dir().root(), &dir.join("config"));
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .unwrap()
            .port();
        let name = format!("r{}{tag}", std::process::id());
        let endpoint = format!("tcp/127.0.0.1:{port}");
        std::fs::write(dir.join("config/link.credentials"), "ops:correct-horse\n").unwrap();
        std::fs::write(dir.join("ground.credentials"), "ops:correct-horse\n").unwrap();
        std::fs::write(dir.join("wrong.credentials"), "ops:battery-staple\n").unwrap();
        let link = dir.join("config/link.toml");
        let text = std::fs::read_to_string(&link)
            .unwrap()
            .replace("robot = \"\"", &format!("robot = {name:?}"))
            .replace("tcp/127.0.0.1:7447", &endpoint)
            // The credentials by absolute path: a climb stages only the TOML files.
            .replace(
                "credentials_file = \"link.credentials\"",
                &format!("credentials_file = {:?}", dir.join("config/link.credentials")),
            );
        std::fs::write(&link, text).unwrap();
        let set = dir.join("config/processes.toml");
        let mut text = std::fs::read_to_string(&set).unwrap();
        text.push_str(
            "\n[[process]]\nname = \"link\"\nexecutable = \"link\"\ncores = [0]\npriority = 0\n\
             restart = \"always\"\nheartbeat_deadline_ms = 500\n",
        );
        std::fs::write(&set, text).unwrap();
        Self { dir, name, endpoint }
    }

    fn config(&self) -> PathBuf {
        self.dir.join("config")
    }

    /// A Python ground station for `seconds`, with these extra arguments.
    fn ground(&self, ns: &mut Namespace, credentials: Option<&str>, seconds: f64, extra: &[&str]) -> usize {
        let mut cmd = ns.command(python());
        cmd.arg(ground_script())
            .args(["--connect", &self.endpoint, "--robot", &self.name])
            .args(["--seconds", &seconds.to_string()])
            .args(extra);
        if let Some(c) = credentials {
            cmd.arg("--credentials").arg(self.dir.join(c));
        }
        ns.spawn(cmd)
    }

    fn stairctl_remote(&self, args: &[&str], credentials: &str) -> (String, String, Option<i32>) {
        // Another namespace: nothing of the robot's iceoryx2 set is reachable from it.
        let mut other = Namespace::new("ground");
        let mut cmd = other.command(binary("stairctl"));
        cmd.args(args)
            .args(["--remote", &self.name, "--connect", &self.endpoint])
            .arg("--credentials")
            .arg(self.dir.join(credentials));
        let i = other.spawn(cmd);
        other
            .wait(i, Duration::from_secs(30))
            .expect("stairctl --remote ends")
    }
}

impl Drop for Robot {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

fn lines(out: &str) -> Vec<Value> {
    out.lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect()
}

fn rss_kb(pid: i32) -> u64 {
    std::fs::read_to_string(format!("/proc/{pid}/status"))
        .unwrap()
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap()
}

fn statuses(lines: &[Value]) -> Vec<&Value> {
    lines.iter().filter(|l| l["key"] == "status").collect()
}

fn process<'a>(status: &'a Value, name: &str) -> Option<&'a Value> {
    status["json"]["processes"]
        .as_array()?
        .iter()
        .find(|p| p["name"] == name)
}

/// The pids of this robot's link processes (its directory is in their `--config`, the robot's
/// own or a climb's staged copy).
fn link_pids(robot: &Robot) -> Vec<i32> {
    let needle = robot.dir.display().to_string();
    std::fs::read_dir("/proc")
        .unwrap()
        .filter_map(Result::ok)
        .filter_map(|e| e.file_name().to_str()?.parse::<i32>().ok())
        .filter(|pid| {
            std::fs::read(format!("/proc/{pid}/cmdline")).is_ok_and(|c| {
                let c = String::from_utf8_lossy(&c);
                c.split('\0').next().is_some_and(|exe| exe.ends_with("/link")) && c.contains(&needle)
            })
        })
        .collect()
}

/// The set under its supervisor against the simulator, with the link; a Python ground station
/// with credentials reads the status (the object of `stairctl status --json`), sends STOP and
/// CLIMB and sees the permit follow; one without credentials and one with a wrong password get
/// nothing, and their commands reach nobody; `stairctl status --remote` and `latency --remote`
/// answer from another namespace.
#[test]
fn a_ground_station_reads_the_status_and_commands_the_robot_and_strangers_get_nothing() {
    let _one = ONE_SET_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let robot = Robot::new("cmd");
    let mut ns = Namespace::new("link");
    let mut sim = ns.command(binary("stairsim"));
    sim.args(["--seed", "1", "--config"]).arg(robot.config());
    sim.stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null());
    ns.spawn(sim);
    let mut sup = ns.command(binary("supervisor"));
    sup.args(["--sim", "--config"]).arg(robot.config());
    sup.stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null());
    let supervisor = ns.spawn(sup);
    assert!(
        eventually(Duration::from_secs(20), || !link_pids(&robot).is_empty()),
        "the supervisor starts the link"
    );

    let ground = robot.ground(
        &mut ns,
        Some("ground.credentials"),
        9.0,
        &[
            "--get",
            "status@2.5",
            "--command",
            "stop@3",
            "--command",
            "climb@5.5",
            "--command",
            "jump@6",
        ],
    );
    let stranger = robot.ground(&mut ns, None, 7.0, &["--command", "stop@4"]);
    let impostor = robot.ground(&mut ns, Some("wrong.credentials"), 7.0, &["--get", "status@4"]);
    let rss_before = rss_kb(link_pids(&robot)[0]);
    let flooder = robot.ground(&mut ns, Some("ground.credentials"), 11.0, &["--flood", "3000@7"]);

    std::thread::sleep(Duration::from_secs(4));
    let (out, err, code) = robot.stairctl_remote(&["status", "--json"], "ground.credentials");
    assert_eq!(code, Some(0), "{err}");
    let remote: Value = serde_json::from_str(&out).unwrap();
    let names: Vec<&str> = remote["processes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["name"].as_str().unwrap())
        .collect();
    for n in ["supervisor", "estimator", "controller", "acq-can", "link"] {
        assert!(names.contains(&n), "{n} in {names:?}");
    }
    let (out, err, code) = robot.stairctl_remote(&["latency", "--json"], "ground.credentials");
    assert_eq!(code, Some(0), "{err}");
    let latency: Value = serde_json::from_str(&out).unwrap();
    assert!(
        latency["histograms"]
            .as_array()
            .unwrap()
            .iter()
            .any(|h| h["kind"] == "loop" && h["count"].as_u64() > Some(0)),
        "{latency}"
    );
    let (_, err, code) = robot.stairctl_remote(&["status"], "wrong.credentials");
    assert_ne!(code, Some(0), "a wrong password is refused");
    assert!(err.contains("no session with the link"), "{err}");

    let (out, err, code) = ns
        .wait(ground, Duration::from_secs(30))
        .expect("the ground station ends");
    assert_eq!(code, Some(0), "{err}");
    let got = lines(&out);
    let reply = |what: &str| {
        got.iter()
            .find(|l| l["reply"] == what)
            .unwrap_or_else(|| panic!("a reply to {what}: {out}"))
    };
    let queried = reply("status");
    assert_eq!(queried["ok"], true);
    assert!(
        queried["json"]["processes"]
            .as_array()
            .is_some_and(|p| p.len() >= 8),
        "{queried}"
    );
    let stop = reply("command/stop");
    assert_eq!(
        (&stop["ok"], &stop["json"]["outcome"], &stop["json"]["held"]),
        (&Value::Bool(true), &"accepted".into(), &Value::Bool(true))
    );
    let climb = reply("command/climb");
    assert_eq!(
        (&climb["ok"], &climb["json"]["held"]),
        (&Value::Bool(true), &Value::Bool(false))
    );
    let jump = reply("command/jump");
    assert_eq!(
        (&jump["ok"], &jump["json"]["outcome"]),
        (&Value::Bool(false), &"unknown_command".into())
    );
    // The permit follows the commands: revoked after the stop, granted again after the climb.
    let permits: Vec<(f64, &str)> = got
        .iter()
        .filter(|l| l["key"] == "events" && l["json"]["kind"] == "permit")
        .map(|l| (l["t"].as_f64().unwrap(), l["json"]["detail"].as_str().unwrap()))
        .collect();
    let (t_stop, t_climb) = (stop["t"].as_f64().unwrap(), climb["t"].as_f64().unwrap());
    assert!(
        permits
            .iter()
            .any(|(t, d)| *d == "revoked" && *t > t_stop - 0.5 && *t < t_climb),
        "revoked after the stop: {permits:?} (stop at {t_stop}, climb at {t_climb})"
    );
    assert!(
        permits.iter().any(|(t, d)| *d == "granted" && *t > t_climb - 0.5),
        "granted after the climb: {permits:?}"
    );
    let status = statuses(&got);
    // A status every second, the flood's seconds included (the flood starts at 7 s).
    let times: Vec<f64> = status.iter().map(|s| s["t"].as_f64().unwrap()).collect();
    assert!(status.len() >= 7, "a status every second: {times:?}");
    assert!(
        times.windows(2).all(|w| w[1] - w[0] < 2.5),
        "no gap in the status: {times:?}"
    );
    let last = status.last().unwrap();
    assert!(process(last, "estimator").is_some(), "{last}");

    for (who, i) in [
        ("without credentials", stranger),
        ("with a wrong password", impostor),
    ] {
        let (out, err, code) = ns.wait(i, Duration::from_secs(30)).expect("the stranger ends");
        assert_eq!(code, Some(0), "{err}");
        let got = lines(&out);
        let done = got.last().unwrap();
        assert_eq!(
            done["counts"],
            serde_json::json!({}),
            "{who} received nothing: {out}"
        );
        assert!(
            got.iter().all(|l| l.get("reply").is_none()),
            "{who}: no reply to anything: {out}"
        );
    }
    let (out, err, code) = ns
        .wait(flooder, Duration::from_secs(30))
        .expect("the flooder ends");
    assert_eq!(code, Some(0), "{err}");
    assert!(out.contains("\"flooded\": 6000"), "{out}");
    // The flood neither stalled the link (a status every second throughout, above) nor grew it.
    let rss_after = rss_kb(link_pids(&robot)[0]);
    assert!(
        rss_after < rss_before + 100_000,
        "the link's RSS {rss_before} -> {rss_after} kB"
    );
    eprintln!("link RSS {rss_before} -> {rss_after} kB across a flood of 6000 queries");
    // The refusals are counted in the link's heartbeat.
    let (out, _, _) = robot.stairctl_remote(&["status", "--json"], "ground.credentials");
    let remote: Value = serde_json::from_str(&out).unwrap();
    let link = remote["processes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["name"] == "link")
        .unwrap();
    assert!(
        link["counters"]["auth_refused"].as_u64() >= Some(2),
        "refused connections counted: {link}"
    );
    assert!(
        link["counters"]["command_unknown_command"].as_u64() > Some(1),
        "unknown commands counted: {link}"
    );
    assert!(
        link["counters"]["query_dropped"].as_u64() > Some(0),
        "the flood's queries beyond the link's queues refused and counted: {link}"
    );
    eprintln!(
        "queries refused by the link during the flood: {}",
        link["counters"]["query_dropped"]
    );
    ns.signal(supervisor, libc::SIGTERM);
    assert!(
        ns.wait(supervisor, Duration::from_secs(15)).is_some(),
        "the set stops"
    );
    assert!(link_pids(&robot).is_empty(), "the link stopped with the set");
}

/// The link is killed in the middle of a climb: the climb goes on and completes (the link is off
/// the hot chain and the permit does not depend on it), the supervisor restarts the link, and the
/// ground station, which keeps its session open, sees the status come back from the new link.
#[test]
fn a_robot_whose_link_is_killed_keeps_climbing_and_the_ground_sees_it_come_back() {
    let _one = ONE_SET_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let robot = Robot::new("drop");
    let mut ns = Namespace::new("linkdrop");
    let out_dir = robot.dir.join("climb");
    let mut climb = ns.command(binary("stairctl"));
    climb
        .args([
            "climb",
            "--sim",
            "--json",
            "--no-record",
            "--seed",
            "1",
            "--config",
        ])
        .arg(robot.config())
        .arg("--out")
        .arg(&out_dir);
    let climbing = ns.spawn(climb);
    assert!(
        eventually(Duration::from_secs(30), || !link_pids(&robot).is_empty()),
        "the supervisor starts the link"
    );
    let ground = robot.ground(&mut ns, Some("ground.credentials"), 14.0, &[]);
    std::thread::sleep(Duration::from_secs(4));
    let before = link_pids(&robot);
    assert_eq!(before.len(), 1, "{before:?}");
    // SAFETY: kill with a pid read from /proc just now.
    unsafe { libc::kill(before[0], libc::SIGKILL) };
    let killed_at = std::time::Instant::now();
    assert!(
        eventually(Duration::from_secs(10), || link_pids(&robot)
            .iter()
            .any(|p| !before.contains(p))),
        "the supervisor restarts the link"
    );
    eprintln!("link restarted {:?} after the kill", killed_at.elapsed());

    let (out, err, code) = ns
        .wait(ground, Duration::from_secs(40))
        .expect("the ground station ends");
    assert_eq!(code, Some(0), "{err}");
    let got = lines(&out);
    let link_pid = |s: &Value| process(s, "link").and_then(|p| p["pid"].as_i64());
    let pids: Vec<i64> = statuses(&got).iter().filter_map(|s| link_pid(s)).collect();
    assert!(
        pids.contains(&i64::from(before[0])),
        "the status from the first link: {pids:?}"
    );
    assert!(
        pids.iter().any(|p| *p != i64::from(before[0])),
        "the status from the restarted link: {pids:?}"
    );

    let (out, err, code) = ns
        .wait(climbing, Duration::from_secs(240))
        .expect("the climb ends");
    let summary: Value = serde_json::from_str(&out).unwrap_or_else(|e| panic!("{e}: {out}\n{err}"));
    assert_eq!(summary["outcome"], "completed", "{summary}");
    assert_eq!(code, Some(0));
}
