//! `stairctl replay run RECORDING.mcap [--out DIR] [--json]`: a recording through the processes'
//! own tasks, their outputs beside the recorded ones ([`run`]).
//!
//! `stairctl replay can --candump FILE [--json]`: a can-utils recording of the bus checked
//! against the drive profile and the gyro board's frame ([`can`]).
//!
//! `stairctl replay laser --carmen FILE [--json]`: run a recorded laser log through the laser wall
//! algorithm (the same library the perception process runs) and print, per scan, the heading and
//! wall distances, then a summary with the reasons scans gave no observation and the time per scan.
//!
//! The log is read as the robot's own scanner would see it: readings at or beyond the robot's
//! laser range (`config/robot.toml` `[sensors.laser] max_range_m`, or `--max-range`) are no echo.
//! Heading is CCW positive relative to the walls, modulo 90 deg, in [-45, 45).

pub mod can;
pub mod run;

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use estimator::replay::TiltRate;
use perception::PerceptionParams;
use perception::carmen::read_log;
use perception::replay::{LaserReplay, ReplayReport};
use stair_config::ConfigDir;
use stair_config::robot::RobotModel;

/// What to replay.
#[derive(Debug, clap::Subcommand)]
pub enum ReplayTarget {
    /// Replay a CARMEN log's FLASER scans through the laser wall algorithm.
    Laser(LaserArgs),
    /// Replay a BROAD-style IMU log through the attitude filter and score it against its reference.
    Imu(ImuArgs),
    /// Check a `candump -L` log of the CAN bus against the CiA 402 profile and the gyro frame.
    Can(can::CanArgs),
    /// Feed an MCAP recording's sensor and perception topics through the processes' own tasks and
    /// set their outputs beside the recorded ones (replay.mcap, report.json).
    Run(run::RunArgs),
}

#[derive(Debug, clap::Args)]
pub struct ImuArgs {
    /// IMU log laid out as ../shared/data/broad (CSV, plain or .gz).
    #[arg(long)]
    csv: PathBuf,
    /// The accelerometer as the tilt sensor: block-averaged to this rate in Hz, or `full` for every
    /// sample (default: estimator.toml [replay] tilt_rate_hz, the robot's rate).
    #[arg(long)]
    tilt_rate: Option<TiltRate>,
    /// Rate of the heading measurements (reference yaw plus noise), Hz.
    #[arg(long)]
    heading_rate: Option<f64>,
    /// 1-sigma of the Gaussian noise added to the reference yaw, deg.
    #[arg(long)]
    heading_noise_deg: Option<f64>,
    /// Seed of the heading noise.
    #[arg(long)]
    seed: Option<u64>,
    /// Write the estimated orientation, one row per input sample: t_s,qw,qx,qy,qz (sensor to ENU,
    /// Hamilton, scalar first, as the reference).
    #[arg(long)]
    out: Option<PathBuf>,
    #[arg(long)]
    json: bool,
    #[arg(long)]
    config: Option<PathBuf>,
}

#[derive(Debug, clap::Args)]
pub struct LaserArgs {
    /// CARMEN log (plain or .gz).
    #[arg(long)]
    carmen: PathBuf,
    /// Print the report as JSON instead of tables.
    #[arg(long)]
    json: bool,
    /// Configuration directory (default: $STAIR_CONFIG_DIR, else the nearest config/).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Treat readings at or beyond this range as no echo, m (default: the robot's laser range).
    #[arg(long)]
    max_range: Option<f64>,
}

pub fn run(target: ReplayTarget) -> anyhow::Result<()> {
    match target {
        ReplayTarget::Laser(a) => laser(a),
        ReplayTarget::Imu(a) => imu(a),
        ReplayTarget::Can(a) => can::run(a),
        ReplayTarget::Run(a) => run::run(a),
    }
}

fn laser(args: LaserArgs) -> anyhow::Result<()> {
    let dir = ConfigDir::discover(args.config.as_deref())?;
    let params: PerceptionParams = dir.load(PerceptionParams::FILE)?;
    let max_range = match args.max_range {
        Some(m) => m,
        None => dir.load::<RobotModel>("robot.toml")?.sensors.laser.max_range_m,
    };
    anyhow::ensure!(
        max_range.is_finite() && max_range > 0.0,
        "--max-range must be a positive number"
    );
    let scans = read_log(&args.carmen).with_context(|| "reading the CARMEN log")?;
    let mut replay = LaserReplay::new(params.laser, max_range);
    let start = Instant::now();
    for scan in &scans {
        replay.push(scan);
    }
    let elapsed = start.elapsed().as_secs_f64();
    let mut report = replay.finish();
    report.summary.set_elapsed(elapsed);
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print_tables(&report);
    }
    Ok(())
}

/// A figure with `digits` decimals, or "-" where there is none.
pub(crate) fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "-".to_string(), |x| format!("{x:.digits$}"))
}

fn print_tables(report: &ReplayReport) {
    println!(
        "{:>6}  {:>9}  {:>8}  {:>7}  {:>7}  {:>8}  note",
        "scan", "heading", "sigma", "d_left", "d_right", "segments"
    );
    println!(
        "{:>6}  {:>9}  {:>8}  {:>7}  {:>7}  {:>8}",
        "", "deg", "deg", "m", "m", ""
    );
    for s in &report.scans {
        println!(
            "{:>6}  {:>9}  {:>8}  {:>7}  {:>7}  {:>8}  {}",
            s.index,
            opt(s.heading_deg, 2),
            opt(s.heading_sigma_deg, 2),
            opt(s.d_left_m, 3),
            opt(s.d_right_m, 3),
            s.segments,
            s.reject.map(|r| r.to_string()).unwrap_or_default()
        );
    }
    let m = &report.summary;
    println!();
    println!("scans               {}", m.scans);
    println!("with heading        {}", m.observed);
    println!("with both walls     {}", m.both_walls);
    println!("without observation {}", m.scans - m.observed);
    for (reason, count) in &m.no_observation {
        println!("  {reason:<17} {count}");
    }
    if let (Some(e), Some(per)) = (m.elapsed_s, m.time_per_scan_us) {
        println!("time                {:.1} ms, {per:.1} us per scan", e * 1e3);
    }
}

fn imu(args: ImuArgs) -> anyhow::Result<()> {
    let dir = ConfigDir::discover(args.config.as_deref())?;
    let mut params: estimator::EstimatorParams = dir.load("estimator.toml")?;
    let r = &mut params.replay;
    let tilt = args.tilt_rate.unwrap_or(TiltRate::Hz(r.tilt_rate_hz));
    if let TiltRate::Hz(hz) = tilt {
        r.tilt_rate_hz = hz;
    }
    r.heading_rate_hz = args.heading_rate.unwrap_or(r.heading_rate_hz);
    r.heading_noise_deg = args.heading_noise_deg.unwrap_or(r.heading_noise_deg);
    r.seed = args.seed.unwrap_or(r.seed);
    let violations = stair_config::check(&params);
    anyhow::ensure!(
        violations.is_empty(),
        "{}",
        violations
            .iter()
            .map(|v| format!("--{}: {}", v.key, v.reason))
            .collect::<Vec<_>>()
            .join("; ")
    );
    let start = Instant::now();
    let out = estimator::replay::run_file_at(&args.csv, &params, tilt)?;
    let elapsed = start.elapsed();
    if let Some(path) = &args.out {
        let file = std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
        estimator::replay::write_csv(&out.rows, std::io::BufWriter::new(file))?;
    }
    let m = &out.metrics;
    if args.json {
        let v = serde_json::json!({
            "samples": out.rows.len(),
            "tilt_rate": tilt.to_string(),
            "inclination_rmse_deg": m.inclination_rmse_deg,
            "heading_rmse_deg": m.heading_rmse_deg,
            "scored_movement_samples": m.scored,
            "movement_samples_without_estimate": m.missing_estimate,
            "elapsed_s": elapsed.as_secs_f64(),
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "{} samples replayed in {:.2} s (tilt {tilt}, heading aid {} Hz)",
            out.rows.len(),
            elapsed.as_secs_f64(),
            params.replay.heading_rate_hz
        );
        println!("inclination RMSE {:.3} deg", m.inclination_rmse_deg);
        println!("heading RMSE     {:.3} deg", m.heading_rmse_deg);
        println!(
            "over {} movement samples ({} before the filter initialised)",
            m.scored, m.missing_estimate
        );
    }
    Ok(())
}
