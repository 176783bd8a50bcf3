//! One stage of `bench chain`, in a process of its own on the project's runtime: the real topics,
//! message types, ports, event loop and wait strategies of the hot chain, with the algorithms
//! left out so the chain's own cost is what is measured.
//!
//! - `source`: the gyro board, a CAN frame on `can/bus` at the bench's rate (a timer);
//! - `acq`: the CAN owner, frame to `sensors/gyro`, and the actuator gate: a track command to a
//!   CAN write on `can/bus`, where the loop latency is recorded (sensor receipt to the write);
//! - `estimator`: `sensors/gyro` to `estimator/attitude`;
//! - `controller`: `estimator/attitude` to `control/tracks`.
//!
//! Each stage runs until SIGTERM; its histograms and CPU reach the driver in its latency
//! snapshots and heartbeats, as a process of the set reports them.

use std::path::PathBuf;
use std::time::Duration;

use shm_types::{
    AttitudeEstimate, CanFrame, GyroSample, LatencyKind, Message, SourceId, TrackCommand, topics,
};
use stair_config::ConfigDir;
use stair_config::ipc::IpcConfig;
use stair_config::processes::WaitStrategy;
use stair_runtime::{Flow, Runtime, RuntimeOptions, Stamp, WaitMode, Wake, clock};

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Stage {
    Source,
    Acq,
    Estimator,
    Controller,
}

impl Stage {
    pub fn name(self) -> &'static str {
        match self {
            Self::Source => "bench-source",
            Self::Acq => "bench-acq",
            Self::Estimator => "bench-estimator",
            Self::Controller => "bench-controller",
        }
    }
}

#[derive(Debug, clap::Args)]
pub struct Args {
    #[arg(long, value_enum)]
    pub stage: Stage,
    #[arg(long)]
    pub prefix: String,
    #[arg(long, value_parser = parse_wait)]
    pub wait: WaitStrategy,
    #[arg(long, default_value_t = 0)]
    pub spin_window_us: u64,
    #[arg(long)]
    pub core: usize,
    #[arg(long, default_value_t = 0)]
    pub priority: u8,
    /// The source's rate, Hz.
    #[arg(long, default_value_t = 1000.0)]
    pub rate_hz: f64,
    #[arg(long)]
    pub config: Option<PathBuf>,
}

pub fn parse_wait(s: &str) -> Result<WaitStrategy, String> {
    match s {
        "block" => Ok(WaitStrategy::Block),
        "spin_then_block" => Ok(WaitStrategy::SpinThenBlock),
        "spin" => Ok(WaitStrategy::Spin),
        _ => Err(format!("{s:?}: block, spin_then_block or spin")),
    }
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let dir = ConfigDir::discover(args.config.as_deref())?;
    let mut ipc: IpcConfig = dir.load("ipc.toml")?;
    ipc.prefix = args.prefix.clone();
    let rt = Runtime::start(
        args.stage.name(),
        &ipc,
        RuntimeOptions {
            cores: vec![args.core],
            priority: args.priority,
            lock_memory: true,
            heartbeat_period: Duration::from_millis(100),
            latency_period: Duration::from_millis(250),
            publish_telemetry: true,
            wait: WaitMode::of(args.wait, args.spin_window_us),
        },
    )?;
    match args.stage {
        Stage::Source => source(&rt, args.rate_hz),
        Stage::Acq => acq(&rt),
        Stage::Estimator => relay(&rt, &topics::GYRO, &topics::ATTITUDE, |g: &GyroSample| {
            let mut a = AttitudeEstimate::zeroed();
            a.rates_rad_s = g.rates_rad_s;
            a
        }),
        Stage::Controller => relay(
            &rt,
            &topics::ATTITUDE,
            &topics::TRACK_COMMAND,
            |a: &AttitudeEstimate| {
                let mut t = TrackCommand::zeroed();
                t.left_m_s = 0.3 + a.rates_rad_s[2];
                t.right_m_s = 0.3 - a.rates_rad_s[2];
                t
            },
        ),
    }
}

fn source(rt: &Runtime, rate_hz: f64) -> anyhow::Result<()> {
    let tx = rt.publisher(&topics::CAN_BUS)?;
    let mut frame = CanFrame::zeroed();
    frame.id = 0x190;
    frame.len = 8;
    let period = Duration::from_secs_f64(1.0 / rate_hz.clamp(1.0, 20_000.0));
    rt.run(&[], &[period], |_| {
        frame.data[0] = frame.data[0].wrapping_add(1);
        tx.send(Stamp::sensor(clock::monotonic_ns()), &frame)?;
        Ok(Flow::Continue)
    })?;
    Ok(())
}

/// The CAN owner's two paths: frames in (published as gyro samples, stamped at receipt), and
/// the gate: a command out as a CAN write, the loop latency recorded at the write.
fn acq(rt: &Runtime) -> anyhow::Result<()> {
    let rx = rt.subscriber(&topics::CAN_BUS, None)?;
    let tracks = rt.subscriber(&topics::TRACK_COMMAND, None)?;
    let tx = rt.publisher(&topics::CAN_BUS)?;
    let gyro = rt.publisher(&topics::GYRO)?;
    let own = SourceId::of(rt.name());
    let loop_latency = rt.telemetry().histogram(LatencyKind::LOOP, "loop");
    let mut rpdo = CanFrame::zeroed();
    rpdo.id = 0x201;
    rpdo.len = 8;
    rt.run(&[&rx, &tracks], &[], |wake| {
        match wake {
            Wake::Data(i) if i.is(&rx) => {
                while let Some(f) = rx.receive()? {
                    if f.header().source == own {
                        continue;
                    }
                    let mut g = GyroSample::zeroed();
                    g.rates_rad_s[2] = f64::from(f.data[0]) * 1e-3;
                    g.board_seq = u32::from(f.data[0]);
                    gyro.send(Stamp::sensor(f.received_ns()), &g)?;
                }
            }
            Wake::Data(i) if i.is(&tracks) => {
                while let Some(t) = tracks.receive()? {
                    rpdo.data[..4].copy_from_slice(&(t.left_m_s as f32).to_le_bytes());
                    rpdo.data[4..].copy_from_slice(&(t.right_m_s as f32).to_le_bytes());
                    tx.send(Stamp::derived_from(t.header()), &rpdo)?;
                    let written = clock::monotonic_ns();
                    rt.telemetry()
                        .record(loop_latency, written.saturating_sub(t.header().origin_ns));
                }
            }
            Wake::Data(_) => return Err(wake.unrouted()),
            Wake::Deadline(_) | Wake::Timer(_) => {}
        }
        Ok(Flow::Continue)
    })?;
    Ok(())
}

/// Receive `I`, publish `O` derived from it (the header's times carried on).
fn relay<I: Message + Copy, O: Message + Copy>(
    rt: &Runtime,
    input: &shm_types::Topic<I>,
    output: &shm_types::Topic<O>,
    mut step: impl FnMut(&I) -> O,
) -> anyhow::Result<()> {
    let rx = rt.subscriber(input, None)?;
    let tx = rt.publisher(output)?;
    rt.run(&[&rx], &[], |_| {
        while let Some(s) = rx.receive()? {
            tx.send(Stamp::derived_from(s.header()), &step(&s))?;
        }
        Ok(Flow::Continue)
    })?;
    Ok(())
}
