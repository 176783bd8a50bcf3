//! A stand-in for a process of the set, for the supervisor's system tests.
//!
//! Runs the runtime under `$STAIR_PROCESS_NAME` with its entry of the set's `processes.toml`,
//! heartbeats (one at once, so even a short-lived instance is seen), and optionally:
//! - `--lifecycle`: answers the supervisor's lifecycle requests (a managed process), else it is
//!   ACTIVE from the start;
//! - `--attitude`: publishes an attitude every 10 ms, status OK once it has been active for
//!   `--ok-after-ms`, INVALID while inactive (a fake estimator);
//! - `--exit-after-ms N --exit-code C`: exits by itself (a crashing or finishing process);
//! - `--config DIR`, as the supervisor passes every child.

use std::time::{Duration, Instant};

use clap::Parser;
use shm_types::{AttitudeEstimate, EstimatorStatus, LifecycleCommand, Message, ProcessState, topics};
use stair_runtime::{Flow, Input, LifecycleEndpoint, Runtime, Stamp, Transition, Wake, clock};

#[derive(Debug, Parser)]
struct Args {
    #[arg(long)]
    lifecycle: bool,
    #[arg(long)]
    attitude: bool,
    #[arg(long, default_value_t = 0)]
    ok_after_ms: u64,
    #[arg(long, default_value_t = 0)]
    exit_after_ms: u64,
    #[arg(long, default_value_t = 0)]
    exit_code: i32,
    /// What the supervisor passes every child, as to the set's own processes.
    #[command(flatten)]
    process: stair_runtime::cli::ProcessArgs,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let name = stair_runtime::process_name("fake");
    let code = {
        let rt = Runtime::from_config(&name, &args.process.config_dir()?)?;
        serve(&rt, &args)?
    };
    std::process::exit(code)
}

fn serve(rt: &Runtime, args: &Args) -> anyhow::Result<i32> {
    let lifecycle = args.lifecycle.then(|| LifecycleEndpoint::open(rt)).transpose()?;
    let attitude = args
        .attitude
        .then(|| rt.publisher(&topics::ATTITUDE))
        .transpose()?;
    let started = Instant::now();
    let mut active_since = None;
    if lifecycle.is_none() {
        rt.set_state(ProcessState::ACTIVE);
        active_since = Some(started);
    }
    rt.publish_heartbeat()?;
    let inputs: Vec<&dyn Input> = lifecycle.iter().map(|l| l as &dyn Input).collect();
    let mut exited = false;
    rt.run(&inputs, &[Duration::from_millis(10)], |wake| {
        match wake {
            Wake::Data(_) => {
                if let Some(l) = &lifecycle {
                    l.serve(|command| match command {
                        LifecycleCommand::ACTIVATE => {
                            active_since.get_or_insert_with(Instant::now);
                            Transition::done(ProcessState::ACTIVE)
                        }
                        _ => {
                            active_since = None;
                            Transition::done(ProcessState::INACTIVE)
                        }
                    })?;
                }
            }
            Wake::Timer(_) => {
                if args.exit_after_ms > 0 && started.elapsed() >= Duration::from_millis(args.exit_after_ms) {
                    exited = true;
                    return Ok(Flow::Stop);
                }
                if let Some(p) = &attitude {
                    let ok_after = Duration::from_millis(args.ok_after_ms);
                    let mut a = AttitudeEstimate::zeroed();
                    a.status = match active_since {
                        Some(t) if t.elapsed() >= ok_after => EstimatorStatus::OK,
                        Some(_) => EstimatorStatus::INITIALISING,
                        None => EstimatorStatus::INVALID,
                    };
                    a.q_jpl[3] = 1.0;
                    p.send(Stamp::sensor(clock::monotonic_ns()), &a)?;
                }
            }
            Wake::Deadline(_) => {}
        }
        Ok(Flow::Continue)
    })?;
    Ok(if exited { args.exit_code } else { 0 })
}
