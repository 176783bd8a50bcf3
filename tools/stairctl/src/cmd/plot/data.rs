//! The run directory's files, read strictly: a malformed line is an error that names the file and
//! the line, never a panic and never a silently dropped point. A missing file is `None`: the plots
//! that need it are skipped.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use serde::Deserialize;

/// One row of `truth.csv`: the simulator's ground truth (the columns the plots use).
#[derive(Debug, Clone, PartialEq)]
pub struct Truth {
    pub t_s: f64,
    pub y_m: f64,
    pub heading_deg: f64,
    pub d_left_m: f64,
    pub d_right_m: f64,
    pub phase: String,
}

impl Truth {
    /// On the stairs: from the first riser to the last nosing (the simulator's phases between
    /// approach and landing).
    pub fn on_stairs(&self) -> bool {
        matches!(self.phase.as_str(), "mounting" | "flight" | "cresting")
    }

    /// ln(d_L/d_R), when both distances are positive.
    pub fn ln_dl_dr(&self) -> Option<f64> {
        (self.d_left_m > 0.0 && self.d_right_m > 0.0).then(|| (self.d_left_m / self.d_right_m).ln())
    }
}

/// One row of `estimate.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate {
    pub t_s: f64,
    pub heading_deg: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    Laser,
    Vision,
}

/// One row of `observations.csv`: a measured heading, with ln(d_L/d_R) when it was measured too.
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    pub t_s: f64,
    pub source: Source,
    pub heading_deg: f64,
    pub ln_dl_dr: Option<f64>,
}

/// One hop of `latency.json`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HopLatency {
    pub count: u64,
    pub p50_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
}

/// A CSV file with a header line; columns are found by name, so added columns do no harm.
struct Table {
    path: PathBuf,
    columns: Vec<String>,
    /// (1-based line number, fields)
    rows: Vec<(usize, Vec<String>)>,
}

impl Table {
    /// `None` when the file does not exist.
    fn read(path: &Path, required: &[&str]) -> anyhow::Result<Option<Self>> {
        let text = match std::fs::read_to_string(path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(e).with_context(|| format!("reading {}", path.display())),
        };
        let mut lines = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l.trim_end_matches('\r')));
        let Some((_, header)) = lines.next() else {
            bail!(
                "{} line 1: no header (expected {})",
                path.display(),
                required.join(",")
            );
        };
        let columns: Vec<String> = header.split(',').map(|c| c.trim().to_string()).collect();
        for r in required {
            if !columns.iter().any(|c| c == r) {
                bail!("{} line 1: no column {r:?} in header {header:?}", path.display());
            }
        }
        let mut rows = Vec::new();
        for (n, line) in lines {
            if line.trim().is_empty() {
                continue;
            }
            let fields: Vec<String> = line.split(',').map(|f| f.trim().to_string()).collect();
            if fields.len() != columns.len() {
                bail!(
                    "{} line {n}: {} fields, the header has {}",
                    path.display(),
                    fields.len(),
                    columns.len()
                );
            }
            rows.push((n, fields));
        }
        Ok(Some(Self {
            path: path.to_path_buf(),
            columns,
            rows,
        }))
    }

    fn index(&self, column: &str) -> usize {
        // Checked in `read`.
        self.columns
            .iter()
            .position(|c| c == column)
            .unwrap_or(usize::MAX)
    }

    /// Parse every row with `f`, which gets a field accessor.
    fn parse<T>(&self, mut f: impl FnMut(&Row<'_>) -> anyhow::Result<T>) -> anyhow::Result<Vec<T>> {
        self.rows
            .iter()
            .map(|(line, fields)| {
                f(&Row {
                    table: self,
                    line: *line,
                    fields,
                })
            })
            .collect()
    }
}

struct Row<'a> {
    table: &'a Table,
    line: usize,
    fields: &'a [String],
}

impl Row<'_> {
    fn text(&self, column: &str) -> &str {
        self.fields
            .get(self.table.index(column))
            .map_or("", String::as_str)
    }

    fn number(&self, column: &str) -> anyhow::Result<f64> {
        let v = self.text(column);
        match v.parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(x),
            _ => bail!(
                "{} line {}: column {column}: {v:?} is not a finite number",
                self.table.path.display(),
                self.line
            ),
        }
    }

    /// An empty field is `None` (not measured); anything else must be a number.
    fn optional_number(&self, column: &str) -> anyhow::Result<Option<f64>> {
        if self.text(column).is_empty() {
            Ok(None)
        } else {
            self.number(column).map(Some)
        }
    }
}

pub fn read_truth(dir: &Path) -> anyhow::Result<Option<Vec<Truth>>> {
    let cols = ["t_s", "y_m", "heading_deg", "d_left_m", "d_right_m", "phase"];
    let Some(table) = Table::read(&dir.join("truth.csv"), &cols)? else {
        return Ok(None);
    };
    table
        .parse(|r| {
            Ok(Truth {
                t_s: r.number("t_s")?,
                y_m: r.number("y_m")?,
                heading_deg: r.number("heading_deg")?,
                d_left_m: r.number("d_left_m")?,
                d_right_m: r.number("d_right_m")?,
                phase: r.text("phase").to_string(),
            })
        })
        .map(Some)
}

pub fn read_estimate(dir: &Path) -> anyhow::Result<Option<Vec<Estimate>>> {
    let Some(table) = Table::read(&dir.join("estimate.csv"), &["t_s", "heading_deg"])? else {
        return Ok(None);
    };
    table
        .parse(|r| {
            Ok(Estimate {
                t_s: r.number("t_s")?,
                heading_deg: r.number("heading_deg")?,
            })
        })
        .map(Some)
}

pub fn read_observations(dir: &Path) -> anyhow::Result<Option<Vec<Observation>>> {
    let cols = ["t_s", "source", "heading_deg", "ln_dl_dr"];
    let Some(table) = Table::read(&dir.join("observations.csv"), &cols)? else {
        return Ok(None);
    };
    table
        .parse(|r| {
            let source = match r.text("source") {
                "laser" => Source::Laser,
                "vision" => Source::Vision,
                other => bail!(
                    "{} line {}: source {other:?} is neither laser nor vision",
                    table.path.display(),
                    r.line
                ),
            };
            Ok(Observation {
                t_s: r.number("t_s")?,
                source,
                heading_deg: r.number("heading_deg")?,
                ln_dl_dr: r.optional_number("ln_dl_dr")?,
            })
        })
        .map(Some)
}

/// Hops in the file's key order (alphabetical), with "loop" (end to end) last.
pub fn read_latency(dir: &Path) -> anyhow::Result<Option<Vec<(String, HopLatency)>>> {
    let path = dir.join("latency.json");
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(e).with_context(|| format!("reading {}", path.display())),
    };
    let hops: BTreeMap<String, HopLatency> =
        serde_json::from_str(&text).with_context(|| format!("{}: not a latency summary", path.display()))?;
    let (mut rest, last): (Vec<_>, Vec<_>) = hops.into_iter().partition(|(k, _)| k != "loop");
    rest.extend(last);
    Ok(Some(rest))
}
