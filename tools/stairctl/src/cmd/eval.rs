//! `stairctl eval [--runs N] [--algorithm paper|baseline|beyond] [--compare] [--seed S]
//! [--scenario FILE | --scenarios DIR] [--json]`: seeded climbs of the calibrated staircase (by default
//! config/scenarios/paper_staircase.toml) with the perception, estimator and controller processes'
//! own tasks in the simulator's fast mode (tools/stair_eval), each algorithm the profile `stairctl
//! climb --algorithm` runs, scored as the paper's Table 1.
//!
//! Seeds S..S+N; the same seed is the same climb for every algorithm (placement, disturbances,
//! sensor noise). `--compare` runs paper, baseline and beyond on the same seeds beside Table 1.
//! `--json` prints one object with a key per algorithm run, each with `runs`, `v_eff_cm_s`,
//! `theta_rms_deg`, `ln_dl_dr_rms`, `completed_fraction`, `wall_contacts`, `landing_speed_m_s`
//! (means over the runs; Table 1's three over the completed ones), the estimator's error RMS over
//! the ascent (`estimator_heading_rms_deg`, `estimator_pitch_rms_deg`, `estimator_roll_rms_deg`,
//! each also `_worst_`) and `climbs` (the
//! same per climb, plus outcome and pipeline counters). With `--compare` it also holds
//! `calibration`: for `baseline` (against the previous algorithm's row) and `paper` (against the
//! new one's), per metric the robot's figure, the simulated one, their ratio and whether it is
//! within 25 %.
//!
//! `--scenarios DIR` climbs every scenario file of DIR on the same seeds: `--json` prints
//! `scenarios` (per file: `scenario` and a key per algorithm, as above) and `overall` (each
//! algorithm over every climb of every scenario).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;

use stair_eval::{Algorithm, AlgorithmSummary, ClimbSummary, Setup, table1};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Number of climbs (seeds S..S+N).
    #[arg(long, default_value_t = 10)]
    runs: u64,
    /// Which software climbs (ignored with --compare).
    #[arg(long, default_value = "paper", value_parser = parse_algorithm)]
    algorithm: Algorithm,
    /// Run paper, baseline and beyond on the same seeds, beside the paper's Table 1.
    #[arg(long)]
    compare: bool,
    /// First seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Print one JSON object instead of tables.
    #[arg(long)]
    json: bool,
    /// Threads (1 or 2: the machine is shared).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=2))]
    jobs: u64,
    /// Scenario file (default: the simulator's, config/scenarios/paper_staircase.toml), checked
    /// like any configuration file.
    #[arg(long, conflicts_with = "scenarios")]
    scenario: Option<PathBuf>,
    /// Every scenario file in this directory (config/scenarios/sweep/: staircases the simulator was
    /// not calibrated on), each on the same seeds, scored one by one and all together.
    #[arg(long)]
    scenarios: Option<PathBuf>,
    /// Configuration directory (default: $STAIR_CONFIG_DIR, else the nearest config/).
    #[arg(long)]
    config: Option<PathBuf>,
}

fn parse_algorithm(s: &str) -> Result<Algorithm, String> {
    s.parse().map_err(|e: stair_eval::UnknownAlgorithm| e.to_string())
}

pub fn run(args: Args) -> anyhow::Result<()> {
    anyhow::ensure!(args.runs >= 1, "--runs must be at least 1");
    let mut setup = Setup::discover(args.config.as_deref())?;
    if let Some(file) = &args.scenario {
        setup.scenario = stair_config::load(file)?;
    }
    let algorithms: Vec<Algorithm> = if args.compare {
        vec![Algorithm::Paper, Algorithm::Baseline, Algorithm::Beyond]
    } else {
        vec![args.algorithm]
    };
    let seeds = args.seed..args.seed + args.runs;
    if let Some(dir) = &args.scenarios {
        return sweep(&args, setup, dir, &algorithms, seeds);
    }
    let start = Instant::now();
    let mut results = BTreeMap::new();
    for &a in &algorithms {
        results.insert(a, setup.evaluate(a, seeds.clone(), args.jobs as usize)?);
    }
    let elapsed = start.elapsed().as_secs_f64();
    if args.json {
        let mut object = serde_json::Map::new();
        for (a, s) in &results {
            object.insert(a.name().to_string(), serde_json::to_value(s)?);
        }
        if args.compare {
            object.insert(
                "calibration".to_string(),
                serde_json::to_value(calibration(&results))?,
            );
        }
        println!("{}", serde_json::to_string_pretty(&object)?);
        return Ok(());
    }
    for s in results.values() {
        print_climbs(s);
    }
    if args.compare {
        print_comparison(&results);
        print_calibration(&results);
    }
    println!(
        "{} climbs in {elapsed:.1} s ({} thread{})",
        args.runs as usize * algorithms.len(),
        args.jobs,
        if args.jobs == 1 { "" } else { "s" }
    );
    Ok(())
}

/// One scenario of a sweep: its file's name and each algorithm's climbs on it.
#[derive(Debug, serde::Serialize)]
struct ScenarioResult {
    scenario: String,
    #[serde(flatten)]
    algorithms: BTreeMap<&'static str, AlgorithmSummary>,
}

/// `--scenarios DIR`: every `*.toml` of DIR (sorted), loaded and checked like any configuration
/// file (file, key, reason), climbed on the same seeds; then all climbs of each algorithm together.
fn sweep(
    args: &Args,
    mut setup: Setup,
    dir: &Path,
    algorithms: &[Algorithm],
    seeds: std::ops::Range<u64>,
) -> anyhow::Result<()> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("reading {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    anyhow::ensure!(!files.is_empty(), "{}: no scenario files (*.toml)", dir.display());
    let mut results = Vec::new();
    let mut all: BTreeMap<Algorithm, Vec<ClimbSummary>> = BTreeMap::new();
    for file in &files {
        setup.scenario = stair_config::load(file)?;
        let mut by_algorithm = BTreeMap::new();
        for &a in algorithms {
            let s = setup.evaluate(a, seeds.clone(), args.jobs as usize)?;
            all.entry(a).or_default().extend(s.climbs.iter().cloned());
            by_algorithm.insert(a.name(), s);
        }
        let name = file
            .file_stem()
            .unwrap_or_default()
            .to_string_lossy()
            .into_owned();
        results.push(ScenarioResult {
            scenario: name,
            algorithms: by_algorithm,
        });
    }
    let overall: BTreeMap<&str, AlgorithmSummary> = all
        .into_iter()
        .map(|(a, climbs)| (a.name(), AlgorithmSummary::new(a, climbs)))
        .collect();
    if args.json {
        let v = serde_json::json!({ "scenarios": results, "overall": overall });
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    println!(
        "{:<24} {:<9} {:>9} {:>7} {:>7} {:>8}  not completed (seed: outcome, why)",
        "scenario", "algorithm", "completed", "V_eff", "th_RMS", "ln_RMS"
    );
    let line = |name: &str, s: &AlgorithmSummary| {
        let failed: Vec<String> = s
            .climbs
            .iter()
            .filter(|c| !c.completed)
            .map(|c| {
                format!(
                    "{}: {:?}{}",
                    c.seed,
                    c.outcome,
                    c.abort_reason.map(|r| format!(", {r}")).unwrap_or_default()
                )
            })
            .collect();
        println!(
            "{name:<24} {:<9} {:>8.0}% {:>7} {:>7} {:>8}  {}",
            s.algorithm.name(),
            100.0 * s.completed_fraction,
            opt(s.v_eff_cm_s, 1),
            opt(s.theta_rms_deg, 2),
            opt(s.ln_dl_dr_rms, 3),
            failed.join("; ")
        );
    };
    for r in &results {
        for s in r.algorithms.values() {
            line(&r.scenario, s);
        }
    }
    for s in overall.values() {
        let mut s = s.clone();
        s.climbs.retain(|_| false);
        line(&format!("all {} scenarios", results.len()), &s);
    }
    Ok(())
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "-".to_string(), |x| format!("{x:.digits$}"))
}

fn row(label: &str, c: &ClimbSummary) -> String {
    format!(
        "{label:>6}  {:>7}  {:>7}  {:>8}  {:>5}  {:>9}  {:>7}  {:>6}  {:>6}  {:>6}  {:?}",
        opt(c.v_eff_cm_s, 1),
        opt(c.theta_rms_deg, 2),
        opt(c.ln_dl_dr_rms, 3),
        c.wall_contacts,
        if c.completed { "yes" } else { "no" },
        opt(c.landing_speed_m_s, 2),
        opt(c.estimator_heading_rms_deg, 2),
        opt(c.estimator_pitch_rms_deg, 2),
        opt(c.estimator_roll_rms_deg, 2),
        c.outcome,
    )
}

fn print_climbs(s: &AlgorithmSummary) {
    println!("{} ({} climbs)", s.algorithm, s.runs);
    println!(
        "{:>6}  {:>7}  {:>7}  {:>8}  {:>5}  {:>9}  {:>7}  {:>6}  {:>6}  {:>6}  outcome",
        "seed", "V_eff", "th_RMS", "ln_RMS", "walls", "completed", "landing", "est_hd", "est_pi", "est_ro"
    );
    println!(
        "{:>6}  {:>7}  {:>7}  {:>8}  {:>5}  {:>9}  {:>7}  {:>6}  {:>6}  {:>6}",
        "", "cm/s", "deg", "", "", "", "m/s", "deg", "deg", "deg"
    );
    for c in &s.climbs {
        println!("{}", row(&c.seed.to_string(), c));
    }
    println!(
        "{:>6}  {:>7}  {:>7}  {:>8}  {:>5.2}  {:>8.0}%  {:>7}  {:>6}  {:>6}  {:>6}",
        "mean",
        opt(s.v_eff_cm_s, 1),
        opt(s.theta_rms_deg, 2),
        opt(s.ln_dl_dr_rms, 3),
        s.wall_contacts,
        100.0 * s.completed_fraction,
        opt(s.landing_speed_m_s, 2),
        opt(s.estimator_heading_rms_deg, 2),
        opt(s.estimator_pitch_rms_deg, 2),
        opt(s.estimator_roll_rms_deg, 2),
    );
    println!(
        "est_hd, est_pi, est_ro: the estimator's body-plane heading, pitch and roll error RMS over the ascent"
    );
    println!();
}

/// Each Table 1 row against the simulated algorithm that stands for it: the previous algorithm's
/// row against the baseline, the new one's against the paper profile.
fn calibration(results: &BTreeMap<Algorithm, AlgorithmSummary>) -> BTreeMap<&'static str, [table1::Cell; 3]> {
    [
        (Algorithm::Baseline, &table1::PREVIOUS),
        (Algorithm::Paper, &table1::NEW),
    ]
    .into_iter()
    .filter_map(|(a, paper)| Some((a.name(), table1::row(paper, table1::metrics(results.get(&a)?)))))
    .collect()
}

fn print_calibration(results: &BTreeMap<Algorithm, AlgorithmSummary>) {
    println!(
        "Calibration: simulated / robot, each metric within {:.0} % to count",
        100.0 * table1::TOLERANCE
    );
    println!(
        "{:<10} {:<15} {:>8} {:>10} {:>7}  within",
        "row", "metric", "robot", "simulated", "ratio"
    );
    for (name, cells) in calibration(results) {
        for c in cells {
            println!(
                "{name:<10} {:<15} {:>8} {:>10} {:>7}  {}",
                c.metric,
                c.paper,
                opt(c.simulated, 2),
                opt(c.ratio, 2),
                if c.within_tolerance { "yes" } else { "no" }
            );
        }
    }
    println!();
}

fn print_comparison(results: &BTreeMap<Algorithm, AlgorithmSummary>) {
    let get = |a: Algorithm| results.get(&a);
    let metric = |s: Option<&AlgorithmSummary>, k: usize| s.and_then(|s| table1::metrics(s)[k]);
    let (paper, base, beyond) = (
        get(Algorithm::Paper),
        get(Algorithm::Baseline),
        get(Algorithm::Beyond),
    );
    println!("Table 1 (paper: Helmick et al. 2002) beside the simulated climbs, same seeds");
    println!(
        "{:<18} {:>9} {:>9} {:>9} {:>9} {:>9} {:>10}",
        "", "prev [3]", "baseline", "new", "paper", "beyond", "paper/base"
    );
    let names = ["V_eff (cm/s)", "theta_RMS (deg)", "RMS ln(dL/dR)"];
    for (k, name) in names.iter().enumerate() {
        let ratio = match (metric(paper, k), metric(base, k)) {
            (Some(p), Some(b)) if b != 0.0 => format!("{:.2}x", p / b),
            _ => "-".to_string(),
        };
        let paper_ratio = table1::NEW[k] / table1::PREVIOUS[k];
        println!(
            "{:<18} {:>9} {:>9} {:>9} {:>9} {:>9} {:>10}",
            name,
            table1::PREVIOUS[k],
            opt(metric(base, k), 2),
            table1::NEW[k],
            opt(metric(paper, k), 2),
            opt(metric(beyond, k), 2),
            format!("{ratio} ({paper_ratio:.2}x)"),
        );
    }
    let extra =
        |f: fn(&AlgorithmSummary) -> String| [base, paper, beyond].map(|s| s.map_or("-".to_string(), f));
    let completed = extra(|s| format!("{:.0}%", 100.0 * s.completed_fraction));
    let walls = extra(|s| format!("{:.2}", s.wall_contacts));
    let landing = extra(|s| opt(s.landing_speed_m_s, 2));
    for (name, v) in [
        ("completed", completed),
        ("wall contacts", walls),
        ("landing (m/s)", landing),
    ] {
        println!(
            "{:<18} {:>9} {:>9} {:>9} {:>9} {:>9}",
            name, "", v[0], "", v[1], v[2]
        );
    }
    println!();
}
