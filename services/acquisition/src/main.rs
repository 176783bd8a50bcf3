//! `acquisition --bus can|laser|tilt|camera [--device PATH]`: one acquisition process per device
//! bus. The process name is `$STAIR_PROCESS_NAME` when the supervisor sets it, else `acq-<bus>`.

/// Counts allocations, so the heartbeat can show the hot path makes none.
#[global_allocator]
static ALLOC: stair_runtime::CountingAllocator = stair_runtime::CountingAllocator;

use std::path::PathBuf;
use std::time::Duration;

use acquisition::AcquisitionConfig;
use acquisition::can::{CanBus, IceoryxBus, SocketCanBus};
use acquisition::config::CanBackend;
use clap::{Parser, ValueEnum};
use shm_types::topics;
use stair_config::robot::RobotModel;
use stair_runtime::Runtime;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Bus {
    Can,
    Laser,
    Tilt,
    Camera,
}

impl Bus {
    fn name(self) -> &'static str {
        match self {
            Bus::Can => "can",
            Bus::Laser => "laser",
            Bus::Tilt => "tilt",
            Bus::Camera => "camera",
        }
    }
}

#[derive(Debug, Parser)]
#[command(
    name = "acquisition",
    version,
    about = "Hardware I/O: one process per device bus"
)]
struct Args {
    #[command(flatten)]
    process: stair_runtime::cli::ProcessArgs,
    #[arg(long, value_enum)]
    bus: Bus,
    /// Serial device (laser, tilt) or V4L2 capture node (camera); overrides acquisition.toml.
    /// "sim": the path the simulator publishes on sim/devices (serial lines only).
    #[arg(long)]
    device: Option<String>,
}

/// Environment variable through which the supervisor names the process.
const PROCESS_NAME_ENV: &str = "STAIR_PROCESS_NAME";

fn main() -> std::process::ExitCode {
    stair_runtime::init_logging();
    let args: Args = stair_runtime::cli::parse();
    stair_runtime::cli::report("acquisition", run(args))
}

fn run(args: Args) -> anyhow::Result<()> {
    let name = std::env::var(PROCESS_NAME_ENV)
        .ok()
        .filter(|n| !n.is_empty())
        .unwrap_or_else(|| format!("acq-{}", args.bus.name()));
    let dir = args.process.config_dir()?;
    let cfg: AcquisitionConfig = dir.load("acquisition.toml")?;
    let robot: RobotModel = dir.load("robot.toml")?;
    let rt = Runtime::from_config(&name, &dir)?;
    match args.bus {
        Bus::Can => {
            let filter = acquisition::can::process::receive_filter(&cfg, &robot)?;
            let bus: Box<dyn CanBus> = match cfg.can.backend {
                CanBackend::Iceoryx => Box::new(IceoryxBus::open(&rt, filter)?),
                // A missing interface is not an exit: an error line, then retries with backoff.
                CanBackend::Socketcan => Box::new(SocketCanBus::new(
                    &cfg.can.interface,
                    filter,
                    acquisition::can::process::reopen_backoff(&cfg.can),
                )?),
            };
            acquisition::can::process::run(&rt, bus.as_ref(), &cfg, &robot)
        }
        Bus::Laser => {
            let device = device_path(&rt, configured(args.device.as_deref(), &cfg.laser.device), true)?;
            let settings =
                acquisition::laser::settings(&robot.sensors.laser, &cfg.laser).map_err(anyhow::Error::msg)?;
            acquisition::laser::process::run(&rt, &device, &settings)
        }
        Bus::Tilt => {
            let device = device_path(&rt, configured(args.device.as_deref(), &cfg.tilt.device), false)?;
            let settings = acquisition::tilt::settings(&robot.sensors.tilt, &cfg.tilt);
            acquisition::tilt::process::run(&rt, &device, &settings)
        }
        Bus::Camera => acquisition::camera::run(
            &rt,
            &cfg.camera,
            robot.sensors.camera.rate_hz,
            args.device.as_deref(),
        ),
    }
}

/// Set to 1 by the supervisor for every process when the set runs against the simulator.
const SIM_ENV: &str = "STAIR_SIM";

/// The serial device to open: `--device` if given; against the simulator (`STAIR_SIM=1`) the
/// simulator's pty ("sim"), so one configuration serves the robot and the simulator; else the
/// configured path.
fn configured<'a>(arg: Option<&'a str>, config: &'a str) -> &'a str {
    match arg {
        Some(d) => d,
        None if std::env::var(SIM_ENV).is_ok_and(|v| v == "1") => "sim",
        None => config,
    }
}

/// The device path: as given, or for "sim" the one the simulator publishes (waiting for it).
fn device_path(rt: &Runtime, configured: &str, laser: bool) -> anyhow::Result<PathBuf> {
    if configured != "sim" {
        return Ok(PathBuf::from(configured));
    }
    let devices = rt.subscriber(&topics::SIM_DEVICES, None)?;
    let mut hk = acquisition::housekeeping::Housekeeping::new(rt);
    while hk.tick() {
        if let Some(d) = devices.receive_latest()? {
            let raw = if laser { &d.laser_tty } else { &d.tilt_tty };
            let len = raw.iter().position(|&b| b == 0).unwrap_or(raw.len());
            if len > 0 {
                return Ok(PathBuf::from(String::from_utf8_lossy(&raw[..len]).into_owned()));
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    anyhow::bail!("stopped while waiting for the simulator's device paths")
}
