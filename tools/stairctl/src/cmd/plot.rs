//! `stairctl plot RUN_DIR`: PNG plots of a climb's run directory, like the paper's figures:
//! `heading.png` (Fig. 7: heading against time, truth, estimate and the laser and vision
//! observations, the time on the stairs shaded), `centre.png` (Fig. 8: ln(d_L/d_R) and the lateral
//! position y against time) and `latency.png` (p50/p99/p99.9/max per hop).

mod charts;
mod data;

use std::path::{Path, PathBuf};

use charts::{ESTIMATE, LASER, Panel, TRUTH, VISION, observations_of, stairs_intervals};
use data::Source;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The run directory (truth.csv, estimate.csv, observations.csv, latency.json).
    run_dir: PathBuf,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    for p in plot_run(&args.run_dir)? {
        println!("{}", p.display());
    }
    Ok(())
}

/// What [`plot_report`] wrote, and what it skipped for lack of data (with why).
#[derive(Debug, Clone, Default)]
pub struct PlotReport {
    pub written: Vec<PathBuf>,
    pub skipped: Vec<String>,
}

/// Write every plot the run directory has data for; says on stderr what was skipped. Returns the
/// PNGs written. A malformed file is an error naming the file and line.
pub fn plot_run(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let report = plot_report(dir)?;
    for s in &report.skipped {
        eprintln!("plot: skipped {s}");
    }
    Ok(report.written)
}

/// [`plot_run`] without printing.
pub fn plot_report(dir: &Path) -> anyhow::Result<PlotReport> {
    anyhow::ensure!(dir.is_dir(), "{} is not a run directory", dir.display());
    let truth = data::read_truth(dir)?;
    let estimate = data::read_estimate(dir)?;
    let observations = data::read_observations(dir)?;
    let latency = data::read_latency(dir)?;
    let mut report = PlotReport::default();

    let truth = truth.unwrap_or_else(|| {
        report.skipped.push("truth (no truth.csv)".into());
        Vec::new()
    });
    let obs = observations.unwrap_or_default();
    let shade = stairs_intervals(&truth);

    let heading = Panel {
        title: "Heading relative to the staircase (cf. Fig. 7)",
        y_desc: "heading (deg, CCW +)",
        lines: vec![
            (
                "truth",
                TRUTH,
                truth.iter().map(|r| (r.t_s, r.heading_deg)).collect(),
            ),
            (
                "estimate",
                ESTIMATE,
                estimate
                    .iter()
                    .flatten()
                    .map(|e| (e.t_s, e.heading_deg))
                    .collect(),
            ),
        ],
        dots: vec![
            (
                "laser",
                LASER,
                observations_of(&obs, Source::Laser, |o| Some(o.heading_deg)),
            ),
            (
                "vision",
                VISION,
                observations_of(&obs, Source::Vision, |o| Some(o.heading_deg)),
            ),
        ],
        shade: &shade,
    };
    write(dir, "heading.png", &mut report, vec![(heading, 4.0)])?;

    let centre = Panel {
        title: "Centring: ln(d_L / d_R) (cf. Fig. 8; > 0: right of centre)",
        y_desc: "ln(d_L / d_R)",
        lines: vec![(
            "truth",
            TRUTH,
            truth
                .iter()
                .filter_map(|r| Some((r.t_s, r.ln_dl_dr()?)))
                .collect(),
        )],
        dots: vec![
            (
                "laser",
                LASER,
                observations_of(&obs, Source::Laser, |o| o.ln_dl_dr),
            ),
            (
                "vision",
                VISION,
                observations_of(&obs, Source::Vision, |o| o.ln_dl_dr),
            ),
        ],
        shade: &shade,
    };
    let lateral = Panel {
        title: "Lateral position (truth; + left of the centre line)",
        y_desc: "y (m)",
        lines: vec![("truth", TRUTH, truth.iter().map(|r| (r.t_s, r.y_m)).collect())],
        dots: Vec::new(),
        shade: &shade,
    };
    let panels: Vec<_> = [(centre, 0.2), (lateral, 0.1)]
        .into_iter()
        .filter(|(p, _)| !p.is_empty())
        .collect();
    write(dir, "centre.png", &mut report, panels)?;

    match latency {
        Some(hops) if !hops.is_empty() => {
            let path = dir.join("latency.png");
            charts::draw_latency(&path, &hops)?;
            report.written.push(path);
        }
        Some(_) => report
            .skipped
            .push("latency.png (latency.json has no hops)".into()),
        None => report.skipped.push("latency.png (no latency.json)".into()),
    }
    Ok(report)
}

/// Draw the non-empty panels into `name`, or note that there was nothing to draw.
fn write(
    dir: &Path,
    name: &str,
    report: &mut PlotReport,
    panels: Vec<(Panel<'_>, f64)>,
) -> anyhow::Result<()> {
    let panels: Vec<_> = panels.into_iter().filter(|(p, _)| !p.is_empty()).collect();
    if panels.is_empty() {
        report.skipped.push(format!("{name} (no data)"));
        return Ok(());
    }
    let path = dir.join(name);
    charts::draw_time_series(&path, &panels)?;
    report.written.push(path);
    Ok(())
}

#[cfg(test)]
mod tests;
