//! `stairctl fault kill|stop|cont SERVICE`: inject a process fault into the running set.
//!
//! The pid comes from the running set itself. `kill` and `stop` take the instance that heartbeats
//! (observed through an observer node, which publishes nothing), else the one with a live iceoryx2
//! node; `cont` takes the instance that is stopped (a stopped process does not heartbeat, but its
//! node stays alive). `kill` sends SIGKILL (the supervisor restarts the process); `stop` sends
//! SIGSTOP (the supervisor sees the hang through the heartbeat deadline, then kills and restarts
//! it); a `cont` sooner than the deadline resumes it.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use clap::ValueEnum;
use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;
use shm_types::topics;
use stair_runtime::Runtime;

use super::observe::observer;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Fault {
    /// SIGKILL.
    Kill,
    /// SIGSTOP: the process hangs.
    Stop,
    /// SIGCONT: a stopped process resumes.
    Cont,
}

impl Fault {
    pub fn signal(self) -> (i32, &'static str) {
        match self {
            Fault::Kill => (libc::SIGKILL, "SIGKILL"),
            Fault::Stop => (libc::SIGSTOP, "SIGSTOP"),
            Fault::Cont => (libc::SIGCONT, "SIGCONT"),
        }
    }
}

#[derive(Debug, clap::Args)]
pub struct Args {
    #[arg(value_enum)]
    fault: Fault,
    /// The process's name in the set (as in processes.toml), or `supervisor`.
    service: String,
    /// How long to listen for the process's heartbeat, ms.
    #[arg(long, default_value_t = 500)]
    window_ms: u64,
    #[arg(long)]
    json: bool,
    #[arg(long)]
    config: Option<PathBuf>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let rt = observer(args.config.as_deref(), "fault")?;
    let window = Duration::from_millis(args.window_ms);
    let (pid, name) = inject(&rt, &args.service, args.fault, window)?;
    if args.json {
        println!(
            "{}",
            serde_json::json!({ "service": args.service, "pid": pid, "signal": name })
        );
    } else {
        println!("{name} sent to {} (pid {pid})", args.service);
    }
    Ok(())
}

/// Send `fault`'s signal to the running instance of `service` (found within `window`); its pid
/// and the signal's name.
pub fn inject(
    rt: &Runtime,
    service: &str,
    fault: Fault,
    window: Duration,
) -> anyhow::Result<(u32, &'static str)> {
    let nodes = node_pids(rt, service)?;
    let pid = if fault == Fault::Cont {
        nodes.iter().copied().find(|&p| is_stopped(p))
    } else {
        None
    };
    let pid = match pid {
        Some(p) => p,
        None => heartbeat_pid(rt, service, window)?
            .or_else(|| nodes.first().copied())
            .ok_or_else(|| {
                anyhow::anyhow!(
                    "no process {service:?} in this namespace: no heartbeat within {} ms and no live node",
                    window.as_millis()
                )
            })?,
    };
    let name = send(pid, fault).map_err(|e| anyhow::anyhow!("{service}: {e}"))?;
    Ok((pid, name))
}

/// Send `fault`'s signal to `pid`; the signal's name. Refuses a pid that is not `plausible`.
pub fn send(pid: u32, fault: Fault) -> anyhow::Result<&'static str> {
    anyhow::ensure!(plausible(pid), "refusing to signal pid {pid}");
    let (signal, name) = fault.signal();
    // SAFETY: kill with a single positive pid (never 0, 1 or our own: see `plausible`) and a
    // valid signal number.
    if unsafe { libc::kill(pid as i32, signal) } != 0 {
        anyhow::bail!("{name} to pid {pid}: {}", std::io::Error::last_os_error());
    }
    Ok(name)
}

/// A pid that may be signalled: not 0 or 1 (process groups, init) and not this process.
fn plausible(pid: u32) -> bool {
    pid > 1 && pid != std::process::id() && i32::try_from(pid).is_ok()
}

/// The pid of the first heartbeat of `service` within `window`.
fn heartbeat_pid(rt: &Runtime, service: &str, window: Duration) -> anyhow::Result<Option<u32>> {
    let sub = rt.subscriber(&topics::HEARTBEAT, None)?;
    let end = Instant::now() + window;
    while Instant::now() < end {
        while let Some(hb) = sub.receive()? {
            if hb.process.as_str() == service && plausible(hb.pid) {
                return Ok(Some(hb.pid));
            }
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    Ok(None)
}

/// The pids of the live iceoryx2 nodes named `service`.
fn node_pids(rt: &Runtime, service: &str) -> anyhow::Result<Vec<u32>> {
    let mut found = Vec::new();
    Node::<ipc::Service>::list(rt.ipc_config(), |state| {
        if let NodeState::Alive(view) = &state
            && let Some(d) = view.details()
            && d.name().as_str() == service
        {
            found.push(d.process_id().value() as u32);
        }
        CallbackProgression::Continue
    })
    .map_err(|e| anyhow::anyhow!("listing the iceoryx2 nodes: {e:?}"))?;
    found.retain(|&p| plausible(p));
    Ok(found)
}

/// The process is stopped (state T in /proc/PID/stat).
fn is_stopped(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .ok()
        .and_then(|s| {
            s.rsplit_once(')')
                .and_then(|(_, rest)| rest.trim_start().chars().next())
        })
        == Some('T')
}
