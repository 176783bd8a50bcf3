//! `stairctl bench imu`: the attitude filter and VQF 6D (Laidig and Seel 2023, PyPI `vqf`) side by
//! side, in one run, on the same BROAD files, scored on the same samples by the same code.
//!
//! Ours runs in-process exactly as `stairctl replay imu` runs it (estimator.toml `[replay]`, the
//! robot's rates unless `--tilt-rate` says otherwise). VQF runs in the Python script beside the
//! estimator crate (`services/estimator/bench/vqf_broad.py`), which writes its orientation per
//! input row; both are then scored here with `estimator::replay::metrics` over the movement samples
//! that have a reference and an estimate from both (ours has none before it initialises), so
//! neither is scored on samples the other is not. Without Python's `vqf` the table says so and
//! shows ours alone.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::cmd::replay::opt;
use anyhow::Context;
use estimator::replay::metrics::RmsAccumulator;
use estimator::replay::{self, BroadMetrics, ImuSample, TiltRate};
use nalgebra::{Quaternion, UnitQuaternion};
use serde::Serialize;
use stair_config::ConfigDir;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// An IMU log laid out as BROAD's (repeatable; default: every .csv and .csv.gz in
    /// ../shared/data/broad beside the checkout).
    #[arg(long = "csv")]
    files: Vec<PathBuf>,
    /// The tilt sensor: `full` (every accelerometer sample) or a rate in Hz (default: estimator.toml
    /// [replay] tilt_rate_hz, the robot's).
    #[arg(long)]
    tilt_rate: Option<TiltRate>,
    /// The Python interpreter that runs the VQF script.
    #[arg(long, default_value = "python3")]
    python: PathBuf,
    /// The VQF script (default: services/estimator/bench/vqf_broad.py in the checkout).
    #[arg(long)]
    vqf_script: Option<PathBuf>,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    json: bool,
    /// Configuration directory (default: $STAIR_CONFIG_DIR, else the nearest config/).
    #[arg(long)]
    config: Option<PathBuf>,
}

#[derive(Debug, Serialize)]
struct Filter {
    inclination_rmse_deg: f64,
    heading_rmse_deg: f64,
}

#[derive(Debug, Serialize)]
struct Trial {
    file: String,
    /// Movement samples scored for both (reference valid, both have an estimate).
    scored: usize,
    ours: Filter,
    /// `None` when VQF did not run.
    vqf_6d_inclination_rmse_deg: Option<f64>,
    /// Ours over VQF's inclination RMSE (below 1: ours is better).
    ratio: Option<f64>,
}

#[derive(Debug, Serialize)]
struct Vqf {
    ran: bool,
    /// The script's first line (`vqf <version>, numpy <version>`), or why it did not run.
    note: String,
}

#[derive(Debug, Serialize)]
struct Report {
    tilt_rate: String,
    heading_rate_hz: f64,
    vqf: Vqf,
    trials: Vec<Trial>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let dir = ConfigDir::discover(args.config.as_deref())?;
    let params: estimator::EstimatorParams = dir.load("estimator.toml")?;
    let tilt = args.tilt_rate.unwrap_or(TiltRate::Hz(params.replay.tilt_rate_hz));
    let files = if args.files.is_empty() {
        default_files(&dir)?
    } else {
        args.files.clone()
    };
    anyhow::ensure!(!files.is_empty(), "no IMU logs to run (give --csv FILE)");

    let mut ours = Vec::new();
    for f in &files {
        let samples = replay::read_log(f).with_context(|| format!("reading {}", f.display()))?;
        anyhow::ensure!(!samples.is_empty(), "{}: no samples", f.display());
        let out = replay::run(&samples, replay::replay_settings(&params), &params.replay, tilt);
        ours.push((samples, out.rows));
    }

    let script = args
        .vqf_script
        .clone()
        .unwrap_or_else(|| dir.root().join("../services/estimator/bench/vqf_broad.py"));
    let quat_dir = std::env::temp_dir().join(format!("stairctl-bench-imu-{}", std::process::id()));
    std::fs::create_dir_all(&quat_dir).with_context(|| format!("creating {}", quat_dir.display()))?;
    let vqf = run_vqf(&args.python, &script, &quat_dir, &files);
    let mut trials = Vec::new();
    for (f, (samples, rows)) in files.iter().zip(&ours) {
        let vqf_q = match &vqf {
            Ok(_) => Some(read_quaternions(&quat_dir.join(vqf_name(f)), samples.len())?),
            Err(_) => None,
        };
        let (m_ours, m_vqf) = score(samples, rows, vqf_q.as_deref());
        trials.push(Trial {
            file: f
                .file_name()
                .map_or_else(|| f.display().to_string(), |n| n.to_string_lossy().into()),
            scored: m_ours.scored,
            ours: Filter {
                inclination_rmse_deg: m_ours.inclination_rmse_deg,
                heading_rmse_deg: m_ours.heading_rmse_deg,
            },
            vqf_6d_inclination_rmse_deg: m_vqf.map(|m| m.inclination_rmse_deg),
            ratio: m_vqf.map(|m| m_ours.inclination_rmse_deg / m.inclination_rmse_deg),
        });
    }
    let _ = std::fs::remove_dir_all(&quat_dir);
    let report = Report {
        tilt_rate: tilt.to_string(),
        heading_rate_hz: params.replay.heading_rate_hz,
        vqf: match vqf {
            Ok(version) => Vqf {
                ran: true,
                note: version,
            },
            Err(reason) => Vqf {
                ran: false,
                note: reason,
            },
        },
        trials,
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print_table(&report);
    }
    Ok(())
}

/// Every BROAD log beside the checkout: `<config>/../../shared/data/broad/*.csv[.gz]`, sorted.
fn default_files(dir: &ConfigDir) -> anyhow::Result<Vec<PathBuf>> {
    let data = dir.root().join("../../shared/data/broad");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&data)
        .with_context(|| format!("{} (give --csv FILE)", data.display()))?
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| {
            let n = p.to_string_lossy();
            n.ends_with(".csv") || n.ends_with(".csv.gz")
        })
        .collect();
    files.sort();
    Ok(files)
}

fn vqf_name(file: &Path) -> String {
    format!(
        "{}.vqf6d.csv",
        file.file_name().unwrap_or_default().to_string_lossy()
    )
}

/// Run the VQF script on `files`, its orientations into `quat_dir`: `Ok(its first line)`, or why
/// it did not run (no interpreter, no `vqf`, a failure), in one line.
fn run_vqf(python: &Path, script: &Path, quat_dir: &Path, files: &[PathBuf]) -> Result<String, String> {
    if !script.is_file() {
        return Err(format!("not run: no VQF script at {}", script.display()));
    }
    let out = Command::new(python)
        .arg(script)
        .arg("--quat-dir")
        .arg(quat_dir)
        .args(files)
        .output()
        .map_err(|e| format!("not run: {}: {e}", python.display()))?;
    let stderr = String::from_utf8_lossy(&out.stderr);
    let last = stderr.lines().rev().find(|l| !l.trim().is_empty()).unwrap_or("");
    match out.status.code() {
        Some(0) => Ok(String::from_utf8_lossy(&out.stdout)
            .lines()
            .next()
            .unwrap_or("vqf")
            .to_string()),
        Some(2) => Err(format!("not run: {last}")),
        _ => Err(format!("failed ({}): {last}", out.status)),
    }
}

/// The script's orientations, one per input row (`None` where it wrote NaN).
fn read_quaternions(path: &Path, rows: usize) -> anyhow::Result<Vec<Option<UnitQuaternion<f64>>>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut out = Vec::with_capacity(rows);
    for (i, line) in text.lines().enumerate().skip(1) {
        let v: Vec<f64> = line
            .split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .with_context(|| format!("{}:{}", path.display(), i + 1))?;
        anyhow::ensure!(v.len() == 5, "{}:{}: {} fields", path.display(), i + 1, v.len());
        let q = Quaternion::new(v[1], v[2], v[3], v[4]);
        out.push(
            (q.coords.iter().all(|x| x.is_finite()) && q.norm() > 0.5)
                .then(|| UnitQuaternion::new_normalize(q)),
        );
    }
    anyhow::ensure!(
        out.len() == rows,
        "{}: {} rows for {} input samples",
        path.display(),
        out.len(),
        rows
    );
    Ok(out)
}

/// Both filters over the movement samples with a reference where ours has an estimate (and
/// VQF's, when given, counts the same samples).
fn score(
    samples: &[ImuSample],
    ours: &[replay::ReplayRow],
    vqf: Option<&[Option<UnitQuaternion<f64>>]>,
) -> (BroadMetrics, Option<BroadMetrics>) {
    let mut a = RmsAccumulator::default();
    let mut b = RmsAccumulator::default();
    for (i, (s, row)) in samples.iter().zip(ours).enumerate() {
        let (true, Some(reference), Some(q)) = (s.movement, &s.reference, &row.q_es) else {
            continue;
        };
        a.add(Some(q), reference);
        if let Some(v) = vqf {
            b.add(v[i].as_ref(), reference);
        }
    }
    (a.finish(), vqf.map(|_| b.finish()))
}

fn print_table(r: &Report) {
    println!(
        "BROAD: ours (tilt {}, heading aid {} Hz) and VQF 6D on the same files and samples",
        r.tilt_rate, r.heading_rate_hz
    );
    println!(
        "VQF: {}",
        if r.vqf.ran {
            r.vqf.note.clone()
        } else {
            format!("{} (the table shows ours alone)", r.vqf.note)
        }
    );
    println!(
        "{:<56} {:>7}  {:>10}  {:>10}  {:>6}  {:>10}",
        "trial", "scored", "ours incl", "VQF6D incl", "ratio", "ours head"
    );
    println!(
        "{:<56} {:>7}  {:>10}  {:>10}  {:>6}  {:>10}",
        "", "", "deg", "deg", "", "deg"
    );
    for t in &r.trials {
        println!(
            "{:<56} {:>7}  {:>10.3}  {:>10}  {:>6}  {:>10.3}",
            t.file,
            t.scored,
            t.ours.inclination_rmse_deg,
            opt(t.vqf_6d_inclination_rmse_deg, 3),
            opt(t.ratio, 2),
            t.ours.heading_rmse_deg
        );
    }
    println!(
        "inclination and heading RMSE over the movement samples (BROAD's metric); ratio = ours / VQF 6D"
    );
    println!("data: BROAD, Laidig, Caruso, Cereatti, Seel, Data 6(7):72, 2021, CC BY 4.0");
}
