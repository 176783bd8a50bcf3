//! The three figures, drawn with plotters into PNGs (its own rasteriser and an embedded DejaVu
//! font, so text renders the same on every machine, with no fontconfig).

use std::path::Path;
use std::sync::Once;

use anyhow::anyhow;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::data::{HopLatency, Observation, Source, Truth};

pub const TIME_SERIES_SIZE: (u32, u32) = (1200, 800);
pub const LATENCY_SIZE: (u32, u32) = (1200, 700);

const FONT: &str = "sans-serif";
const STAIRS_SHADE: RGBColor = RGBColor(225, 225, 225);
pub const TRUTH: RGBColor = BLACK;
pub const ESTIMATE: RGBColor = RGBColor(30, 90, 220);
pub const LASER: RGBColor = RGBColor(220, 40, 40);
pub const VISION: RGBColor = RGBColor(20, 160, 60);

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The bytes are a valid TTF shipped by the `dejavu` crate; failure would only mean text is
        // missing, which the tests catch.
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
    });
}

fn plot_err<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow!("drawing: {e}")
}

/// A named, coloured series of (time, value) points.
pub type Series<'a> = (&'a str, RGBColor, Vec<(f64, f64)>);

/// One time-series panel: lines, dots and the shaded "on the stairs" intervals.
pub struct Panel<'a> {
    pub title: &'a str,
    pub y_desc: &'a str,
    pub lines: Vec<Series<'a>>,
    pub dots: Vec<Series<'a>>,
    pub shade: &'a [(f64, f64)],
}

impl Panel<'_> {
    fn points(&self) -> impl Iterator<Item = &(f64, f64)> {
        self.lines.iter().chain(&self.dots).flat_map(|(_, _, p)| p)
    }

    pub fn is_empty(&self) -> bool {
        self.points().next().is_none()
    }
}

/// A range that contains every value, padded by 5 % (and at least `min_span` wide).
fn span(values: impl Iterator<Item = f64>, min_span: f64) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if !lo.is_finite() {
        return (-min_span / 2.0, min_span / 2.0);
    }
    let mid = (lo + hi) / 2.0;
    let half = ((hi - lo) * 1.05).max(min_span) / 2.0;
    (mid - half, mid + half)
}

fn draw_panel(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    p: &Panel<'_>,
    min_y_span: f64,
) -> anyhow::Result<()> {
    let (x0, x1) = span(
        p.points()
            .map(|q| q.0)
            .chain(p.shade.iter().flat_map(|s| [s.0, s.1])),
        1.0,
    );
    let (y0, y1) = span(p.points().map(|q| q.1), min_y_span);
    let mut chart = ChartBuilder::on(area)
        .caption(p.title, (FONT, 24))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(plot_err)?;
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .y_desc(p.y_desc)
        .label_style((FONT, 15))
        .draw()
        .map_err(plot_err)?;
    if !p.shade.is_empty() {
        chart
            .draw_series(
                p.shade
                    .iter()
                    .map(|&(a, b)| Rectangle::new([(a, y0), (b, y1)], STAIRS_SHADE.filled())),
            )
            .map_err(plot_err)?
            .label("on the stairs")
            .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 16, y + 5)], STAIRS_SHADE.filled()));
    }
    for (name, colour, points) in &p.lines {
        let colour = *colour;
        chart
            .draw_series(LineSeries::new(points.iter().copied(), colour.stroke_width(2)))
            .map_err(plot_err)?
            .label(*name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], colour.stroke_width(2)));
    }
    for (name, colour, points) in &p.dots {
        let colour = *colour;
        chart
            .draw_series(points.iter().map(|&q| Circle::new(q, 2, colour.filled())))
            .map_err(plot_err)?
            .label(*name)
            .legend(move |(x, y)| Circle::new((x + 8, y), 3, colour.filled()));
    }
    chart
        .configure_series_labels()
        .label_font((FONT, 15))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(plot_err)?;
    Ok(())
}

/// Contiguous runs of truth rows on the stairs, as (start, end) times.
pub fn stairs_intervals(truth: &[Truth]) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = Vec::new();
    let mut open: Option<(f64, f64)> = None;
    for r in truth {
        match (&mut open, r.on_stairs()) {
            (Some(run), true) => run.1 = r.t_s,
            (None, true) => open = Some((r.t_s, r.t_s)),
            (Some(_), false) => out.extend(open.take()),
            (None, false) => {}
        }
    }
    out.extend(open);
    out
}

pub fn observations_of(
    obs: &[Observation],
    source: Source,
    value: impl Fn(&Observation) -> Option<f64>,
) -> Vec<(f64, f64)> {
    obs.iter()
        .filter(|o| o.source == source)
        .filter_map(|o| value(o).map(|v| (o.t_s, v)))
        .collect()
}

/// Time-series panels stacked vertically in one PNG.
pub fn draw_time_series(path: &Path, panels: &[(Panel<'_>, f64)]) -> anyhow::Result<()> {
    register_font();
    let root = BitMapBackend::new(path, TIME_SERIES_SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(plot_err)?;
    let areas = root.split_evenly((panels.len().max(1), 1));
    for ((panel, min_y_span), area) in panels.iter().zip(&areas) {
        draw_panel(area, panel, *min_y_span)?;
    }
    root.present().map_err(plot_err)?;
    Ok(())
}

/// p50 / p99 / p99.9 / max of every hop, on a log scale of microseconds.
pub fn draw_latency(path: &Path, hops: &[(String, HopLatency)]) -> anyhow::Result<()> {
    register_font();
    let root = BitMapBackend::new(path, LATENCY_SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(plot_err)?;
    // A zero (or corrupt negative) latency has no place on a log axis: drawn at the floor.
    const FLOOR_US: f64 = 0.1;
    let stats = |h: &HopLatency| [h.p50_us, h.p99_us, h.p999_us, h.max_us].map(|v| v.max(FLOOR_US));
    let all = hops.iter().flat_map(|(_, h)| stats(h));
    let (lo, hi) = all.fold((f64::INFINITY, 0.0f64), |(lo, hi), v| (lo.min(v), hi.max(v)));
    let (lo, hi) = if lo.is_finite() {
        (lo / 2.0, hi * 2.0)
    } else {
        (1.0, 1000.0)
    };
    let n = hops.len().max(1);
    let names: Vec<&str> = hops.iter().map(|(k, _)| k.as_str()).collect();
    let mut chart = ChartBuilder::on(&root)
        .caption("Latency per hop", (FONT, 24))
        .margin(12)
        .x_label_area_size(90)
        .y_label_area_size(80)
        .build_cartesian_2d(-0.5f64..(n as f64 - 0.5), (lo..hi).log_scale())
        .map_err(plot_err)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(n)
        .x_label_formatter(&|x| {
            let i = x.round();
            if (x - i).abs() < 0.01 && i >= 0.0 {
                names.get(i as usize).map_or(String::new(), |s| s.to_string())
            } else {
                String::new()
            }
        })
        .x_label_style((FONT, 13).into_font().transform(FontTransform::Rotate90))
        .y_desc("latency (us, log scale)")
        .label_style((FONT, 14))
        .draw()
        .map_err(plot_err)?;
    let marks = [
        ("p50", RGBColor(30, 90, 220)),
        ("p99", RGBColor(20, 160, 60)),
        ("p99.9", RGBColor(230, 140, 0)),
        ("max", RGBColor(220, 40, 40)),
    ];
    for (k, (name, colour)) in marks.iter().enumerate() {
        let colour = *colour;
        let dx = (k as f64 - 1.5) * 0.12;
        chart
            .draw_series(hops.iter().enumerate().map(|(i, (_, h))| {
                let x = i as f64 + dx;
                let v = stats(h)[k];
                Rectangle::new([(x - 0.05, lo), (x + 0.05, v)], colour.filled())
            }))
            .map_err(plot_err)?
            .label(*name)
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 12, y + 5)], colour.filled()));
    }
    chart
        .configure_series_labels()
        .label_font((FONT, 15))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()
        .map_err(plot_err)?;
    root.present().map_err(plot_err)?;
    Ok(())
}
