//! `stairctl status --watch` as a person sees it: in a terminal (a tmux pane of a private tmux
//! server), against processes publishing heartbeats in a namespace of the test's own. The table
//! refreshes in place; a process stopped with SIGSTOP turns LATE (highlighted), and a restart the
//! supervisor reports shows as RESTARTED. Skipped where tmux is absent.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::Command;
use std::time::Duration;

use stair_runtime::{Runtime, RuntimeOptions};
use system_tests::{Namespace, binary, config_dir, eventually};

const PEER: &str = env!("CARGO_BIN_EXE_pubsub_peer");

/// A private tmux server, killed with everything in it when dropped.
struct Tmux {
    socket: String,
}

impl Tmux {
    fn cmd(&self) -> Command {
        let mut c = Command::new("tmux");
        c.args(["-L", &self.socket]);
        c
    }

    /// The pane's screen as text; with `escapes`, its colours and attributes as escape sequences.
    fn screen(&self, escapes: bool) -> String {
        let mut c = self.cmd();
        c.args(["capture-pane", "-p", "-t", "watch"]);
        if escapes {
            c.arg("-e");
        }
        String::from_utf8_lossy(&c.output().unwrap().stdout).into_owned()
    }
}

impl Drop for Tmux {
    fn drop(&mut self) {
        let _ = self.cmd().arg("kill-server").output();
    }
}

fn line<'a>(screen: &'a str, process: &str) -> Option<&'a str> {
    screen.lines().find(|l| l.trim_start().starts_with(process))
}

#[test]
fn the_live_table_highlights_a_late_heartbeat_and_a_restart() {
    if Command::new("tmux").arg("-V").output().is_err() {
        eprintln!("skipped: tmux is not installed");
        return;
    }
    let mut ns = Namespace::new("watch");
    // Two processes of a "set": they heartbeat every 50 ms (the runtime's default).
    let mut peers = Vec::new();
    for name in ["worker-a", "worker-b"] {
        let mut cmd = ns.command(PEER);
        cmd.args([
            "publish",
            "--topic",
            "gyro",
            "--interval-ms",
            "10",
            "--name",
            name,
        ]);
        let p = ns.spawn(cmd);
        let mut ready = String::new();
        BufReader::new(ns.child(p).stdout.as_mut().unwrap())
            .read_line(&mut ready)
            .unwrap();
        peers.push(p);
    }
    // The supervisor's heartbeat is where restarts are reported (`restart:<process>`).
    let sup = Runtime::start("supervisor", &ns.ipc, RuntimeOptions::default()).unwrap();
    sup.publish_heartbeat().unwrap();

    let tmux = Tmux {
        socket: format!("stair-watch-{}", std::process::id()),
    };
    let stairctl = binary("stairctl");
    let shell_cmd = format!(
        "STAIR_IPC_PREFIX={} {} status --watch --window-ms 200 --config {}",
        ns.prefix(),
        stairctl.display(),
        config_dir().root().display()
    );
    let started = tmux
        .cmd()
        .args([
            "new-session",
            "-d",
            "-s",
            "watch",
            "-x",
            "160",
            "-y",
            "30",
            &shell_cmd,
        ])
        .status()
        .unwrap();
    assert!(started.success());
    let keep_up = |sup: &Runtime| {
        let _ = sup.publish_heartbeat();
    };

    // The table, refreshed: both workers and the supervisor, no alert.
    let mut screen = String::new();
    assert!(
        eventually(Duration::from_secs(10), || {
            keep_up(&sup);
            screen = tmux.screen(false);
            ["worker-a", "worker-b", "supervisor"]
                .iter()
                .all(|p| line(&screen, p).is_some())
        }),
        "{screen}"
    );
    assert!(screen.starts_with("stairctl status --watch"), "{screen}");
    assert!(!screen.contains("LATE"), "{screen}");

    // worker-b stopped: its heartbeat ages past the deadline and its row turns LATE, highlighted.
    ns.signal(peers[1], libc::SIGSTOP);
    assert!(
        eventually(Duration::from_secs(5), || {
            keep_up(&sup);
            screen = tmux.screen(false);
            line(&screen, "worker-b").is_some_and(|l| l.ends_with("LATE"))
        }),
        "{screen}"
    );
    assert!(!line(&screen, "worker-a").unwrap().contains("LATE"), "{screen}");
    let coloured = tmux.screen(true);
    let b = coloured.lines().find(|l| l.contains("worker-b")).unwrap();
    let a = coloured.lines().find(|l| l.contains("worker-a")).unwrap();
    assert!(b.contains("\x1b["), "highlighted: {b:?}");
    assert!(!a.contains("\x1b["), "not highlighted: {a:?}");

    // Continued: it heartbeats again and the alert goes.
    ns.signal(peers[1], libc::SIGCONT);
    assert!(
        eventually(Duration::from_secs(5), || {
            keep_up(&sup);
            screen = tmux.screen(false);
            line(&screen, "worker-b").is_some_and(|l| !l.contains("LATE"))
        }),
        "{screen}"
    );

    // The supervisor reports a restart of worker-a.
    sup.telemetry().count("restart:worker-a", 1);
    assert!(
        eventually(Duration::from_secs(5), || {
            keep_up(&sup);
            screen = tmux.screen(false);
            line(&screen, "worker-a").is_some_and(|l| l.ends_with("RESTARTED +1"))
        }),
        "{screen}"
    );

    // Ctrl-C ends it and gives the shell's screen back.
    let _ = tmux.cmd().args(["send-keys", "-t", "watch", "C-c"]).status();
    assert!(
        eventually(Duration::from_secs(5), || tmux
            .cmd()
            .args(["has-session", "-t", "watch"])
            .output()
            .is_ok_and(|o| !o.status.success())),
        "stairctl ended on Ctrl-C"
    );
    assert!(Path::new(&stairctl).is_file());
}
