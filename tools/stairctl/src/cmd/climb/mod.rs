//! `stairctl climb --sim [--seed S] [--algorithm paper|baseline|beyond] [--chaos PLAN] [--json] [--out DIR]`:
//! the main job. Starts the simulator and the process set in a namespace of the run's own, shows
//! the climb's progress, and when the simulator ends (top reached and stopped, a failure, or its
//! time limit) stops the set and writes the run's artifacts to DIR:
//!
//! - `summary.json`: outcome, Table 1 metrics, restarts, latency per hop and `loop`, control
//!   period jitter, and what each fault of the chaos plan did (also printed with `--json`);
//! - `truth.csv`, `estimate.csv`, `observations.csv`, `sim_metrics.json`: the time series;
//! - `heading.png`, `centre.png`, `latency.png`: the paper's Fig. 7 and 8 and the latency plot;
//! - `latency.json`, `latency.hlog`: the merged histograms (HdrHistogram interval log);
//! - `recording.mcap`: every topic (Foxglove Studio), camera frames decimated;
//! - `config/`: the configuration the run used; `logs/`: the simulator's and the supervisor's.
//!
//! stairctl only watches: the simulator and the set are separate processes, so what the run shows
//! is what the deployed set does.

mod accuracy;
pub mod launch;
mod summary;
mod watch;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use stair_config::ConfigDir;
use stair_config::ipc::{IpcConfig, PREFIX_ENV};
use stair_runtime::clock::TimeScale;
use stair_runtime::{Flow, Runtime, clock};

use self::launch::{ClimbAlgorithm, Launched, SimulatorArgs, stage_config};
use self::summary::{LatencyReport, Summary, outcome_name};
use self::watch::Watch;
use super::chaos::plan::{Action, Schedule};
use super::chaos::timeline::EventRecord;
use super::chaos::{Injector, load_plan};
use super::latency::write_hlog;
use super::record::Recorder;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Climb the simulator's staircase (the only mode: on the robot, run `stairctl up`).
    #[arg(long)]
    sim: bool,
    /// The simulator's seed (placement, disturbances, sensor noise).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    #[arg(long, value_enum, default_value = "paper")]
    algorithm: ClimbAlgorithm,
    /// A chaos plan run during the climb; its clock starts when the robot first moves.
    #[arg(long)]
    chaos: Option<PathBuf>,
    /// Print summary.json to stdout (progress and tables are not shown).
    #[arg(long)]
    json: bool,
    /// The run directory (default: runs/climb-<seed>-<unix seconds>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Scenario file (default: the simulator's, config/scenarios/paper_staircase.toml).
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Bound on the simulator's run, s (default: the simulator's).
    #[arg(long)]
    max_time_s: Option<f64>,
    /// Record every Nth camera frame into the MCAP file (all other topics completely).
    #[arg(long, default_value_t = 10)]
    camera_every: u32,
    /// Do not write recording.mcap.
    #[arg(long)]
    no_record: bool,
    /// Configuration directory (default: $STAIR_CONFIG_DIR, else the nearest config/).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Run the world and the whole set slowed by this factor (0.01 to 1: world seconds per
    /// second), for a machine too slow to keep real time, such as an emulated guest kernel.
    /// Deadlines, timers, rates, baud-paced lines and CAN timeouts all scale with it; latencies
    /// are still reported in machine time.
    #[arg(long, default_value_t = 1.0)]
    real_time_factor: f64,
    /// See through V4L2: acq-camera captures from this node (`[camera] source = "v4l2"` in the
    /// staged acquisition.toml) and the simulator writes its frames to the output node that loops
    /// into it (v4l2loopback: the same node; vivid: its output node).
    #[arg(long)]
    camera: Option<PathBuf>,
    /// Every CAN frame through the kernel's CAN stack: the simulator's gyro board and drives on
    /// this interface (e.g. vcan0) and acq-can on it (`[can] backend = "socketcan"`, `interface`
    /// in the staged acquisition.toml).
    #[arg(long, value_name = "IF")]
    can: Option<String>,
}

/// How often the watch drains its subscribers and the chaos plan is looked at.
const POLL: Duration = Duration::from_millis(5);
/// After the simulator ends, listen this long for the processes' final latency snapshots (they
/// publish one per `latency_snapshot_period_ms`, 1 s).
const FINAL_SNAPSHOTS: Duration = Duration::from_millis(1300);

pub fn run(args: Args) -> anyhow::Result<()> {
    anyhow::ensure!(
        args.sim,
        "climb drives the simulator only: pass --sim (on the robot, `stairctl up` runs the set)"
    );
    let started = Instant::now();
    // The run's world clock, fixed before anything reads it; the children get it in their
    // environment (launch), all from one epoch.
    let scale = TimeScale::new(args.real_time_factor, clock::machine_monotonic_ns())
        .map_err(|e| anyhow::anyhow!("--real-time-factor: {e}"))?;
    anyhow::ensure!(
        clock::configure(scale),
        "the clock was read before the run's time scale was fixed"
    );
    let source = ConfigDir::discover(args.config.as_deref())?;
    let run_dir = args.out.clone().unwrap_or_else(|| default_run_dir(args.seed));
    std::fs::create_dir_all(&run_dir).with_context(|| format!("creating {}", run_dir.display()))?;
    let config = stage_config(&source, &run_dir, args.algorithm)?;
    if let Some(node) = &args.camera {
        let node = node.to_string_lossy();
        launch::patch_staged_key(&config, "acquisition.toml", Some("camera"), "source", "v4l2")?;
        launch::patch_staged_key(&config, "acquisition.toml", Some("camera"), "device", &node)?;
    }
    if let Some(interface) = &args.can {
        launch::patch_staged_key(&config, "acquisition.toml", Some("can"), "backend", "socketcan")?;
        launch::patch_staged_key(&config, "acquisition.toml", Some("can"), "interface", interface)?;
    }
    let plan = args.chaos.as_deref().map(load_plan).transpose()?;
    let mut ipc = IpcConfig::load(&config)?;
    if std::env::var_os(PREFIX_ENV).is_none() {
        ipc.prefix = format!("climb{}_", std::process::id());
    }
    let prefix = ipc.prefix.clone();

    let outcome = {
        let rt = Runtime::observer(&format!("stairctl-climb-{}", std::process::id()), &ipc)?;
        let mut watch = Watch::new(&rt, &run_dir)?;
        let mut recorder = if args.no_record {
            None
        } else {
            // The staircase the simulator climbs, drawn in the recording's 3D panel.
            let stairs = super::foxglove::staircase(Some(config.root()), args.scenario.as_deref()).ok();
            Some(Recorder::new(
                &rt,
                &run_dir.join("recording.mcap"),
                args.camera_every,
                stairs,
            )?)
        };
        let injector = Injector::new(&rt)?;
        let mut schedule = plan.map(Schedule::new);
        let sim_args = SimulatorArgs {
            seed: args.seed,
            scenario: args.scenario.clone(),
            max_time_s: args.max_time_s,
            camera_output: args.camera.clone(),
            can: args.can.clone(),
        };
        let mut set = Launched::start(&config, &prefix, &run_dir, &sim_args)?;
        if !args.json {
            eprintln!(
                "climbing: seed {}, {:?} algorithm, namespace {prefix} (STAIR_IPC_PREFIX={prefix} stairctl status), run dir {}",
                args.seed,
                args.algorithm,
                run_dir.display()
            );
        }
        let progress = progress_bar(args.json);
        let mut records: Vec<EventRecord> = Vec::new();
        let mut supervisors = 1u32;
        let mut sim_ended_at: Option<u64> = None;
        let mut poll = || -> anyhow::Result<bool> {
            let seen = watch.poll()?;
            for r in records.iter_mut() {
                for &(ns, cmds) in &seen.truth {
                    r.observe_truth(ns, cmds);
                }
                for (name, pid, ns) in &seen.new_pids {
                    r.observe_new_instance(name, *pid, *ns);
                }
            }
            if let Some(rec) = recorder.as_mut() {
                rec.poll()?;
            }
            if let Some(s) = schedule.as_mut() {
                let now = clock::monotonic_ns();
                let elapsed = watch
                    .moving_since_ns
                    .map(|t0| now.saturating_sub(t0) as f64 / 1e9);
                let x = watch.last_truth.map(|t| t.position_m[0]);
                for (i, e) in s.due(elapsed, x) {
                    let mut r = if e.action == Action::RestartSupervisor {
                        supervisors += 1;
                        let mut r = EventRecord::new(i, e.describe(), e.action, None, now);
                        match launch::restart_supervisor(&config, &prefix, set.log_dir(), supervisors) {
                            Ok(child) => {
                                r.pid = Some(child.id());
                                set.adopt_supervisor(child);
                            }
                            Err(err) => r.error = Some(format!("{err:#}")),
                        }
                        r
                    } else {
                        let pid = e.service.as_deref().and_then(|s| {
                            if s == "supervisor" {
                                Some(set.supervisor_pid())
                            } else {
                                watch.latest_heartbeat.get(s).map(|h| h.pid)
                            }
                        });
                        injector.fire(&rt, i, &e, pid, watch.last_command_ns)
                    };
                    r.at_sim_s = watch.last_truth.map(|t| t.t_s);
                    progress.println(format!(
                        "fault: {}{}",
                        r.what,
                        r.error
                            .as_deref()
                            .map(|e| format!(" FAILED: {e}"))
                            .unwrap_or_default()
                    ));
                    records.push(r);
                }
            }
            if let Some(t) = &watch.last_truth {
                progress.set_message(format!(
                    "{:>9}  climbed {:5.2} m  x {:5.2} m  heading {:+5.1} deg  {:.2} m/s",
                    shm_types::SimPhase::name(t.phase),
                    t.progress_m.max(0.0),
                    t.position_m[0],
                    t.heading_rad.to_degrees(),
                    t.speed_m_s
                ));
            }
            let now = clock::monotonic_ns();
            if sim_ended_at.is_none() && set.simulator_exit().is_some() {
                sim_ended_at = Some(now);
            }
            Ok(sim_ended_at.is_some_and(|t| now - t >= FINAL_SNAPSHOTS.as_nanos() as u64))
        };
        let mut failure = None;
        rt.run(&[], &[POLL], |_| match poll() {
            Ok(true) => Ok(Flow::Stop),
            Ok(false) => Ok(Flow::Continue),
            Err(e) => {
                failure = Some(e);
                Ok(Flow::Stop)
            }
        })?;
        progress.finish_and_clear();
        set.stop(Duration::from_secs(5));
        if let Some(e) = failure {
            return Err(e);
        }
        let restarts = watch.restarts();
        let resources = watch.resources();
        let estimator = watch.estimator_errors();
        let book = watch.finish()?;
        if let Some(rec) = recorder {
            let stats = rec.finish()?;
            if !args.json {
                eprintln!("recorded {} messages into recording.mcap", stats.written());
            }
        }
        (book, restarts, resources, records, estimator)
    };
    let leftovers = stair_runtime::iceoryx::remove_prefix_leftovers(&prefix).unwrap_or_default();
    if !leftovers.is_empty() {
        tracing::info!(
            "removed {} files the run's namespace left behind (shared memory, sockets, node directories)",
            leftovers.len()
        );
    }

    let (book, restarts, resources, chaos, estimator) = outcome;
    let latest = book.merged();
    let report = LatencyReport::of(&latest);
    write_hlog(&run_dir.join("latency.hlog"), &book)?;
    std::fs::write(
        run_dir.join("latency.json"),
        serde_json::to_string_pretty(&report.hops)?,
    )?;
    let simulator = read_json(&run_dir.join("sim_metrics.json"));
    let f = |k: &str| simulator.get(k).and_then(serde_json::Value::as_f64);
    let summary = Summary {
        outcome: outcome_name(&simulator),
        seed: args.seed,
        algorithm: args.algorithm,
        v_eff_cm_s: f("v_eff_cm_s"),
        theta_rms_deg: f("theta_rms_deg"),
        ln_dl_dr_rms: f("ln_dl_dr_rms"),
        ascent_time_s: f("ascent_time_s"),
        wall_contacts: simulator.get("wall_contacts").and_then(serde_json::Value::as_u64),
        landing_speed_m_s: f("landing_speed_m_s"),
        estimator,
        restarts,
        resources,
        latency: report.hops.clone(),
        processing: report.processing.clone(),
        notify: report.notify.clone(),
        wake: report.wake.clone(),
        control_period: report.control_period,
        chaos,
        prefix,
        wall_time_s: started.elapsed().as_secs_f64(),
        real_time_factor: args.real_time_factor,
        simulator,
    };
    let json = serde_json::to_string_pretty(&summary)?;
    std::fs::write(run_dir.join("summary.json"), &json)?;
    let plots = super::plot::plot_run(&run_dir);
    if args.json {
        println!("{json}");
    } else {
        summary::print(&summary);
        match &plots {
            Ok(files) => println!(
                "\nplots: {}",
                files
                    .iter()
                    .map(|p| p.display().to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            Err(e) => println!("\nplots failed: {e:#}"),
        }
        println!("run directory: {}", run_dir.display());
    }
    // The outcome before the plots: a climb that did not complete says so (exit 1) even if its
    // plots also failed; the summary is on stdout already, with `--json` too.
    if summary.outcome != "completed" {
        return Err(crate::exit::not_completed(format!(
            "the climb did not complete: {} (see {}/logs)",
            summary.outcome,
            run_dir.display()
        )));
    }
    plots?;
    Ok(())
}

fn default_run_dir(seed: u64) -> PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    PathBuf::from("runs").join(format!("climb-{seed}-{secs}"))
}

fn read_json(path: &Path) -> serde_json::Value {
    std::fs::read_to_string(path)
        .ok()
        .and_then(|s| serde_json::from_str(&s).ok())
        .unwrap_or(serde_json::Value::Null)
}

fn progress_bar(hidden: bool) -> ProgressBar {
    if hidden {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new_spinner().with_style(
        ProgressStyle::with_template("{spinner} {elapsed:>4} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_spinner()),
    );
    bar.enable_steady_tick(Duration::from_millis(200));
    bar
}
