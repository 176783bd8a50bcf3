use std::fmt::Write as _;
use std::path::Path;

use super::charts::{LATENCY_SIZE, TIME_SERIES_SIZE};
use super::*;

const TRUTH_HEADER: &str = "t_s,x_m,y_m,heading_deg,pitch_deg,roll_deg,speed_m_s,d_left_m,d_right_m,phase,\
                            wall_contacts,left_cmd_counts,right_cmd_counts";

/// A 20 s climb: approach, 12 s on the stairs, landing; heading oscillating, drifting right.
fn write_run(dir: &Path) {
    let mut truth = format!("{TRUTH_HEADER}\n");
    let mut estimate = String::from("t_s,heading_deg,pitch_deg,roll_deg,status\n");
    let mut obs = String::from("t_s,source,heading_deg,ln_dl_dr\n");
    for i in 0..200 {
        let t = i as f64 * 0.1;
        let phase = match t {
            t if t < 4.0 => "approach",
            t if t < 5.0 => "mounting",
            t if t < 15.0 => "flight",
            t if t < 16.0 => "cresting",
            _ => "landing",
        };
        let heading = 5.0 * (t * 0.5).sin();
        let y = -0.01 * t;
        let (dl, dr) = (0.6 - y, 0.6 + y);
        writeln!(
            truth,
            "{t:.3},{:.3},{y:.4},{heading:.3},0,0,0.2,{dl:.4},{dr:.4},{phase},0,0,0",
            t * 0.2
        )
        .unwrap();
        writeln!(estimate, "{:.3},{:.3},0,0,1", t + 0.05, heading + 0.3).unwrap();
        if i % 3 == 0 {
            writeln!(
                obs,
                "{t:.3},laser,{:.3},{:.5}",
                heading - 0.5,
                (dl / dr).ln() + 0.01
            )
            .unwrap();
        }
        if i % 5 == 0 {
            writeln!(obs, "{t:.3},vision,{:.3},", heading + 0.8).unwrap();
        }
    }
    std::fs::write(dir.join("truth.csv"), truth).unwrap();
    std::fs::write(dir.join("estimate.csv"), estimate).unwrap();
    std::fs::write(dir.join("observations.csv"), obs).unwrap();
    std::fs::write(
        dir.join("latency.json"),
        r#"{"gyro->estimator": {"count": 1000, "p50_us": 12.5, "p99_us": 40.0, "p999_us": 90.0, "max_us": 300.0},
            "loop": {"count": 500, "p50_us": 900.0, "p99_us": 2500.0, "p999_us": 4000.0, "max_us": 9000.0},
            "scan->perception": {"count": 0, "p50_us": 0.0, "p99_us": 0.0, "p999_us": 0.0, "max_us": 0.0}}"#,
    )
    .unwrap();
}

fn png(path: &Path) -> image::RgbImage {
    let img = image::open(path).unwrap_or_else(|e| panic!("{} is not a valid image: {e}", path.display()));
    assert_eq!(
        image::ImageFormat::from_path(path).unwrap(),
        image::ImageFormat::Png
    );
    img.to_rgb8()
}

/// Dark pixels in the top `rows` rows: the caption's text was rasterised.
fn has_text_at_top(img: &image::RgbImage, rows: u32) -> bool {
    (0..rows).any(|y| (0..img.width()).any(|x| img.get_pixel(x, y).0.iter().all(|&c| c < 100)))
}

#[test]
fn a_complete_run_gives_three_pngs_of_the_expected_size_with_text() {
    let dir = tempfile::tempdir().unwrap();
    write_run(dir.path());
    let report = plot_report(dir.path()).unwrap();
    let names: Vec<_> = report
        .written
        .iter()
        .map(|p| p.file_name().unwrap().to_str().unwrap())
        .collect();
    assert_eq!(names, ["heading.png", "centre.png", "latency.png"]);
    assert!(report.skipped.is_empty(), "{:?}", report.skipped);
    for p in &report.written {
        let img = png(p);
        let expected = if p.ends_with("latency.png") {
            LATENCY_SIZE
        } else {
            TIME_SERIES_SIZE
        };
        assert_eq!(img.dimensions(), expected, "{}", p.display());
        assert!(has_text_at_top(&img, 40), "no caption text in {}", p.display());
    }
    // The time on the stairs is shaded.
    let heading = png(&dir.path().join("heading.png"));
    assert!(heading.pixels().any(|p| p.0 == [225, 225, 225]));
}

#[test]
fn missing_files_are_skipped_and_said_so() {
    let dir = tempfile::tempdir().unwrap();
    write_run(dir.path());
    std::fs::remove_file(dir.path().join("latency.json")).unwrap();
    std::fs::remove_file(dir.path().join("truth.csv")).unwrap();
    std::fs::write(
        dir.path().join("estimate.csv"),
        "t_s,heading_deg,pitch_deg,roll_deg,status\n",
    )
    .unwrap();
    let report = plot_report(dir.path()).unwrap();
    let names: Vec<_> = report
        .written
        .iter()
        .map(|p| p.file_name().unwrap().to_str().unwrap())
        .collect();
    // Observations alone still make both time-series plots (centre: the laser's ln(dL/dR)).
    assert_eq!(names, ["heading.png", "centre.png"]);
    assert!(
        report.skipped.iter().any(|s| s.contains("no truth.csv")),
        "{:?}",
        report.skipped
    );
    assert!(
        report.skipped.iter().any(|s| s.contains("no latency.json")),
        "{:?}",
        report.skipped
    );

    let empty = tempfile::tempdir().unwrap();
    let report = plot_report(empty.path()).unwrap();
    assert!(report.written.is_empty());
    assert_eq!(report.skipped.len(), 4, "{:?}", report.skipped);
}

fn error_of(dir: &Path) -> String {
    format!("{:#}", plot_report(dir).unwrap_err())
}

#[test]
fn garbled_files_are_errors_naming_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    write_run(dir.path());
    let truth = dir.path().join("truth.csv");
    let text = std::fs::read_to_string(&truth).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let mut fields: Vec<&str> = lines[2].split(',').collect();
    fields[3] = "north";
    lines[2] = fields.join(",");
    std::fs::write(&truth, lines.join("\n")).unwrap();
    let e = error_of(dir.path());
    assert!(
        e.contains("truth.csv line 3") && e.contains("heading_deg") && e.contains("north"),
        "{e}"
    );

    lines[2] = "1.0,2.0,3.0".into();
    std::fs::write(&truth, lines.join("\n")).unwrap();
    let e = error_of(dir.path());
    assert!(e.contains("truth.csv line 3: 3 fields, the header has 13"), "{e}");

    std::fs::write(&truth, "t_s,x_m\n").unwrap();
    let e = error_of(dir.path());
    assert!(e.contains("truth.csv line 1: no column \"y_m\""), "{e}");

    write_run(dir.path());
    std::fs::write(
        dir.path().join("observations.csv"),
        "t_s,source,heading_deg,ln_dl_dr\n1.0,sonar,2.0,\n",
    )
    .unwrap();
    let e = error_of(dir.path());
    assert!(e.contains("observations.csv line 2: source \"sonar\""), "{e}");

    write_run(dir.path());
    std::fs::write(
        dir.path().join("latency.json"),
        "{\"loop\": {\"count\": 1,\n \"p50_us\": \"fast\"}}",
    )
    .unwrap();
    let e = error_of(dir.path());
    assert!(e.contains("latency.json") && e.contains("line 2"), "{e}");
}
