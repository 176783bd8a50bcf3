//! `stairctl chaos --plan FILE [--json]`: run a timed schedule of faults against the running set —
//! kills, stops and continues of processes, and the simulator's sensor and device faults — and
//! report what each did (when the tracks stopped, when the process came back).
//!
//! The same schedule runs inside `stairctl climb --sim --chaos FILE`, where the plan's clock starts
//! when the robot first moves and `at_x_m` events fire at a position on the flight.

pub mod plan;
pub mod timeline;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use shm_types::{FixedName, SimFault, SimFaultCode, topics};
use stair_runtime::{Publisher, Runtime, Stamp, clock};

use self::plan::{Action, ChaosPlan, PlannedEvent, Schedule};
use self::timeline::EventRecord;
use super::fault::{Fault, inject, send};
use super::observe::observer;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The plan (TOML; see config/chaos/ for examples).
    #[arg(long)]
    plan: PathBuf,
    /// Give up on events still pending after this long, s.
    #[arg(long, default_value_t = 600.0)]
    timeout_s: f64,
    #[arg(long)]
    json: bool,
    #[arg(long)]
    config: Option<PathBuf>,
}

/// Load and check a plan.
pub fn load_plan(path: &Path) -> anyhow::Result<ChaosPlan> {
    Ok(stair_config::load(path)?)
}

/// Carries out planned events in a namespace: signals to processes, fault requests to the simulator.
pub struct Injector {
    sim_faults: Publisher<SimFault>,
}

impl Injector {
    pub fn new(rt: &Runtime) -> anyhow::Result<Self> {
        Ok(Self {
            sim_faults: rt.publisher(&topics::SIM_FAULT)?,
        })
    }

    /// Fire `event`. `pid` is the instance to signal when the caller knows it (else it is looked up
    /// in the namespace); `restart_supervisor` is left to the caller, which owns the supervisor.
    pub fn fire(
        &self,
        rt: &Runtime,
        index: usize,
        event: &PlannedEvent,
        pid: Option<u32>,
        last_command_ns: Option<u64>,
    ) -> EventRecord {
        let now = clock::monotonic_ns();
        let mut r = EventRecord::new(index, event.describe(), event.action, event.service.clone(), now);
        r.last_command_ns = last_command_ns;
        let result = match event.action {
            Action::Kill | Action::Stop | Action::Cont => {
                let service = event.service.as_deref().unwrap_or_default();
                let fault = event.action.signal().unwrap_or(Fault::Kill);
                match pid.filter(|_| fault != Fault::Cont) {
                    Some(p) => send(p, fault).map(|_| p),
                    None => inject(rt, service, fault, Duration::from_millis(300)).map(|(p, _)| p),
                }
                .map(|p| r.pid = Some(p))
            }
            Action::SimFault => self.sim_fault(event),
            Action::RestartSupervisor => Ok(()),
        };
        if let Err(e) = result {
            r.error = Some(format!("{e:#}"));
        }
        r
    }

    fn sim_fault(&self, e: &PlannedEvent) -> anyhow::Result<()> {
        let name = e.fault.as_deref().unwrap_or_default();
        let code = SimFaultCode::from_name(name).ok_or_else(|| anyhow::anyhow!("unknown fault {name:?}"))?;
        let fault = SimFault {
            device: FixedName::new(e.device.as_deref().unwrap_or_default()),
            fault: code,
            axis: e.axis,
            magnitude: e.magnitude,
            duration_ns: (e.duration_s * 1e9) as u64,
            ..SimFault::default()
        };
        self.sim_faults
            .send(Stamp::sensor(clock::monotonic_ns()), &fault)?;
        Ok(())
    }
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let plan = load_plan(&args.plan)?;
    let rt = observer(args.config.as_deref(), "chaos")?;
    let injector = Injector::new(&rt)?;
    let truth = rt.subscriber(&topics::SIM_TRUTH, None)?;
    let mut schedule = Schedule::new(plan);
    let start = Instant::now();
    let mut x = None;
    let mut records = Vec::new();
    while !schedule.finished() && start.elapsed().as_secs_f64() < args.timeout_s {
        while let Some(t) = truth.receive()? {
            x = Some(t.position_m[0]);
        }
        for (i, e) in schedule.due(Some(start.elapsed().as_secs_f64()), x) {
            let r = if e.action == Action::RestartSupervisor {
                let mut r = EventRecord::new(i, e.describe(), e.action, None, clock::monotonic_ns());
                match restart_supervisor_detached() {
                    Ok(pid) => r.pid = Some(pid),
                    Err(err) => r.error = Some(format!("{err:#}")),
                }
                r
            } else {
                injector.fire(&rt, i, &e, None, None)
            };
            if !args.json {
                match &r.error {
                    None => println!(
                        "{:>8.3} s  {}  (pid {:?})",
                        start.elapsed().as_secs_f64(),
                        r.what,
                        r.pid
                    ),
                    Some(err) => println!(
                        "{:>8.3} s  {}  FAILED: {err}",
                        start.elapsed().as_secs_f64(),
                        r.what
                    ),
                }
            }
            records.push(r);
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({ "events": records }))?
        );
    }
    let failed = records.iter().filter(|r| r.error.is_some()).count();
    anyhow::ensure!(
        schedule.finished(),
        "{} of {} events never came due",
        schedule.len() - records.len(),
        schedule.len()
    );
    if failed > 0 {
        return Err(crate::exit::not_completed(format!("{failed} events failed")));
    }
    Ok(())
}

/// A supervisor outside this command's lifetime (it adopts the running set and keeps it).
fn restart_supervisor_detached() -> anyhow::Result<u32> {
    use std::os::unix::process::CommandExt;
    let exe = super::climb::launch::sibling_executable("supervisor", "STAIR_SUPERVISOR")
        .ok_or_else(|| anyhow::anyhow!("the supervisor executable was not found"))?;
    let mut c = std::process::Command::new(exe);
    if std::env::var("STAIR_SIM").is_ok_and(|v| v == "1") {
        c.arg("--sim");
    }
    let child = c
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .process_group(0)
        .spawn()?;
    Ok(child.id())
}
