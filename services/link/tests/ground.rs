//! The `link` binary against a Rust ground station built from `stair_link::session`: the same
//! configurations the tools use, over loopback. (The set and Python clients are in
//! `tests/tests/link.rs`.)

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use stair_link::RobotKeys;
use stair_link::session::{Credentials, client_config};
use zenoh::Wait;

struct Link {
    child: Child,
    dir: PathBuf,
    endpoint: String,
    prefix: String,
}

impl Drop for Link {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        let _ = stair_runtime::iceoryx::remove_prefix_leftovers(&self.prefix);
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

fn start() -> Link {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config");
    let dir = std::env::temp_dir().join(format!("stair-link-unit-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    for f in ["ipc.toml", "link.toml", "robot.toml", "processes.toml"] {
        std::fs::copy(root.join(f), dir.join(f)).unwrap();
    }
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .unwrap()
        .port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let text = std::fs::read_to_string(dir.join("link.toml"))
        .unwrap()
        .replace("robot = \"\"", "robot = \"unit\"")
        .replace("tcp/127.0.0.1:7447", &endpoint);
    std::fs::write(dir.join("link.toml"), text).unwrap();
    std::fs::write(dir.join("link.credentials"), "ops:pw\n").unwrap();
    let prefix = format!("tl{}_", std::process::id());
    let child = Command::new(env!("CARGO_BIN_EXE_link"))
        .arg("--config")
        .arg(&dir)
        .env("STAIR_IPC_PREFIX", &prefix)
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    Link {
        child,
        dir,
        endpoint,
        prefix,
    }
}

/// The payload of the first reply to `key`, retrying while the link comes up; `None` when no
/// session could be opened or nothing answered.
fn ask(link: &Link, credentials: Option<&str>, key: &str, within: Duration) -> Option<String> {
    let credentials = credentials.map(|c| Credentials::parse(c).unwrap());
    let end = Instant::now() + within;
    while Instant::now() < end {
        let config = client_config(std::slice::from_ref(&link.endpoint), credentials.as_ref()).unwrap();
        if let Ok(session) = zenoh::open(config).wait() {
            let replies = session.get(key).timeout(Duration::from_secs(2)).wait().unwrap();
            if let Ok(reply) = replies.recv() {
                let body = match reply.result() {
                    Ok(s) => s.payload().to_bytes().into_owned(),
                    Err(e) => e.payload().to_bytes().into_owned(),
                };
                return Some(String::from_utf8(body).unwrap());
            }
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    None
}

#[test]
fn the_link_answers_its_users_and_no_one_else() {
    let link = start();
    let keys = RobotKeys::new("unit");
    // No set runs in this namespace: the status (the shape of `stairctl status --json`) holds
    // the link alone, from its own heartbeat, once the first one is out.
    let end = Instant::now() + Duration::from_secs(20);
    let status = loop {
        let status = ask(&link, Some("ops:pw"), &keys.status(), Duration::from_secs(20))
            .expect("the status, to a user of the dictionary");
        let status: serde_json::Value = serde_json::from_str(&status).unwrap();
        if status["processes"].as_array().is_some_and(|p| !p.is_empty()) || Instant::now() > end {
            break status;
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let processes = status["processes"].as_array().unwrap();
    assert_eq!(processes.len(), 1, "{status}");
    assert_eq!(
        (&processes[0]["name"], &processes[0]["state"]),
        (&"link".into(), &"active".into())
    );
    assert_eq!(processes[0]["pid"], link.child.id());
    let latency = ask(&link, Some("ops:pw"), &keys.latency(), Duration::from_secs(5)).unwrap();
    assert_eq!(latency, r#"{"histograms":[],"undecodable":0}"#);
    // No supervisor: a command times out, and says so.
    let stop = ask(
        &link,
        Some("ops:pw"),
        &keys.command("stop"),
        Duration::from_secs(5),
    )
    .unwrap();
    assert!(stop.contains("\"outcome\":\"timeout\""), "{stop}");
    let unknown = ask(
        &link,
        Some("ops:pw"),
        &keys.command("fly"),
        Duration::from_secs(5),
    )
    .unwrap();
    assert!(unknown.contains("unknown_command"), "{unknown}");
    for stranger in [None, Some("ops:wrong"), Some("eve:pw")] {
        assert_eq!(
            ask(&link, stranger, &keys.status(), Duration::from_millis(500)),
            None,
            "{stranger:?} gets nothing"
        );
    }
}
