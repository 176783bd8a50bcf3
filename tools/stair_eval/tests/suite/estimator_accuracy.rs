//! The estimator against the simulator's truth in whole paper-algorithm climbs (issue 6: heading
//! error RMS at most 0.5 deg during the ascent; gyro bias estimates that converge). What is compared
//! and why it is like with like: `stair_eval::accuracy`.

use stair_eval::{Algorithm, EstimatorAccuracy, Setup};
use stairsim::{Outcome, Simulator};

fn config_dir() -> stair_config::ConfigDir {
    stair_config::ConfigDir::at(concat!(env!("CARGO_MANIFEST_DIR"), "/../../config"))
}

/// The shipped configuration in the calibrated world (`scenarios/paper_staircase.toml`).
fn calibrated() -> Setup {
    Setup::load(&config_dir()).expect("the shipped configuration loads")
}

/// The shipped configuration on well-kept stairs, put down carefully
/// (`scenarios/well_kept_stairs.toml`, the world these figures were first measured in): the
/// calibrated world's by-eye placement and full grip asymmetry test the controller, not the filter.
fn setup() -> Setup {
    let mut s = calibrated();
    s.scenario = config_dir()
        .load("scenarios/well_kept_stairs.toml")
        .expect("the well-kept stairs load");
    s
}

/// The issue's target.
const MAX_HEADING_RMS_DEG: f64 = 0.5;
/// Issue 14: pitch and roll reported; the bounds are the worst of 20 seeds (0.48, 0.61 deg) with a
/// margin (the roll is mostly the TCM2's 0.3 deg mounting bias, which nothing observes).
const MAX_PITCH_RMS_DEG: f64 = 0.6;
const MAX_ROLL_RMS_DEG: f64 = 0.75;

fn norm(v: [f64; 3]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// robot.toml's power-on bias 1-sigma (QRS11: 0.5 deg/s), the scale of "knowing nothing".
fn power_on_sigma(s: &Setup) -> f64 {
    s.robot.sensors.gyro.initial_bias_sigma_deg_s
}

fn climb(s: &Setup, seed: u64) -> EstimatorAccuracy {
    let (report, _, accuracy) = s.climb_with_accuracy(Algorithm::Paper, seed).unwrap();
    assert_eq!(report.outcome, Outcome::ReachedTop, "seed {seed}");
    accuracy
}

#[test]
fn paper_climbs_hold_the_heading_within_half_a_degree_and_keep_the_biases() {
    let s = setup();
    let bound = 0.2 * power_on_sigma(&s); // 0.1 deg/s
    for seed in 0..4 {
        let a = climb(&s, seed);
        // One comparison per gyro sample over the ~8 s ascent.
        assert!(
            a.ascent_comparisons > 1000,
            "seed {seed}: {}",
            a.ascent_comparisons
        );
        let rms = a.heading_rms_deg.unwrap();
        assert!(
            rms <= MAX_HEADING_RMS_DEG,
            "seed {seed}: heading error RMS {rms:.3} deg"
        );
        let (pitch, roll) = (a.pitch_rms_deg.unwrap(), a.roll_rms_deg.unwrap());
        assert!(
            pitch <= MAX_PITCH_RMS_DEG,
            "seed {seed}: pitch error RMS {pitch:.3} deg"
        );
        assert!(
            roll <= MAX_ROLL_RMS_DEG,
            "seed {seed}: roll error RMS {roll:.3} deg"
        );
        // Biases: from the power-on bias (what a filter that knew nothing would be off by) to within
        // a fifth of its sigma on every axis at the end of the climb.
        let start = a.power_on_bias_deg_s;
        let end = a.bias_error_final_deg_s().unwrap();
        for k in 0..3 {
            assert!(end[k].abs() <= bound, "seed {seed} axis {k}: {end:?} deg/s");
        }
        assert!(
            norm(end) <= 0.25 * norm(start),
            "seed {seed}: {end:?} vs {start:?}"
        );
        // The still start measured them: within the bound from the first estimate.
        let first = a.bias_error_initial_deg_s().unwrap();
        assert!(norm(first) <= bound, "seed {seed}: {first:?}");
    }
}

/// In the calibrated world (`paper_staircase.toml`: the robot turned 6-7 deg RMS by the grip
/// asymmetry, yaw rates of tens of deg/s) the shipped estimator, which fuses each heading at its
/// sample's time, still holds issue 6's half degree; the paper's, fusing on arrival, does not
/// (50 seeds: 0.09 deg against 0.48, worst climbs near 1 deg).
#[test]
fn in_the_calibrated_world_the_shipped_estimator_still_holds_half_a_degree() {
    let s = calibrated();
    let (mut shipped, mut paper) = (0.0f64, 0.0f64);
    for seed in 0..4 {
        let (report, _, a) = s.climb_with_accuracy(Algorithm::Beyond, seed).unwrap();
        assert_eq!(report.outcome, Outcome::ReachedTop, "seed {seed}");
        let rms = a.heading_rms_deg.unwrap();
        assert!(
            rms <= MAX_HEADING_RMS_DEG,
            "seed {seed}: heading error RMS {rms:.3} deg"
        );
        shipped = shipped.max(rms);
        let (_, _, a) = s.climb_with_accuracy(Algorithm::Paper, seed).unwrap();
        paper = paper.max(a.heading_rms_deg.unwrap());
    }
    println!("worst heading error RMS, seeds 0..4: shipped {shipped:.3} deg, paper's {paper:.3} deg");
    assert!(
        shipped < 0.5 * paper,
        "shipped {shipped:.3}, paper {paper:.3} deg"
    );
}

/// The estimator without issue 14's tilt fusion: no track acceleration taken out, the reading fused
/// at its own time, no innovation-adapted noise, the old gate and accelerometer norm limit.
fn before_issue_14(s: &Setup) -> Setup {
    let mut b = s.clone();
    for p in &mut b.profiles {
        let e = &mut p.estimator;
        e.motion.subtract_track_acceleration = false;
        e.motion.delay_by_lag = false;
        e.tilt.inflate_above_chi2 = 0.0;
        e.tilt.gate_chi2 = 13.8;
        e.tilt.max_accel_norm_error = 0.1;
    }
    b
}

/// Issue 14 on the very same climbs: the pitch error falls by a third or more while the heading
/// error does not grow. (Measured over seeds 0..20 with the shipped estimator driving, when the
/// climb began at 24 deg of pitch: heading 0.139 vs 0.140 deg, pitch 0.242 vs 0.539, roll 0.272
/// vs 0.281. Since it begins at 18 deg, the speed-up to climb speed comes before the steepest
/// part of the mount and the old filter suffers less: seeds 0..6, pitch 0.173 vs 0.272 deg.
/// Climbs driven by each on its own differ in their paths, since the climb sequence watches the
/// pitch; see `shadow`.)
#[test]
fn on_the_same_climbs_the_pitch_improves_and_the_heading_does_not_suffer() {
    let s = setup();
    let before = before_issue_14(&s);
    let (mut n, mut heading, mut pitch) = (0.0, [0.0; 2], [0.0; 2]);
    for seed in 0..6 {
        let (report, now, then) = s.climb_shadowed(&before, Algorithm::Paper, seed).unwrap();
        assert_eq!(report.outcome, Outcome::ReachedTop, "seed {seed}");
        for (k, a) in [now, then].iter().enumerate() {
            heading[k] += a.heading_rms_deg.unwrap();
            pitch[k] += a.pitch_rms_deg.unwrap();
        }
        n += 1.0;
    }
    let (heading, pitch) = (heading.map(|x| x / n), pitch.map(|x| x / n));
    println!("seeds 0..6, mean RMS: heading {heading:.3?} deg, pitch {pitch:.3?} deg (now, before issue 14)");
    assert!(heading[0] <= heading[1] + 0.005, "{heading:?}");
    assert!(pitch[0] <= 0.67 * pitch[1], "{pitch:?}");
}

/// Without the still start the filter begins at zero bias (1-sigma 0.5 deg/s) and has only the
/// measurements to learn it from: the z bias, seen only through the heading updates, must converge.
#[test]
fn without_a_still_start_the_heading_updates_make_the_z_bias_converge() {
    let mut s = setup();
    // The filter never finds a still window (any spread counts as motion), so it starts at the
    // first tilt and heading with zero bias instead of waiting for rest_min_s.
    s.profile_mut(Algorithm::Paper)
        .estimator
        .init
        .rest_max_spread_deg_s = 0.0;
    let bound = 0.2 * power_on_sigma(&s);
    let mut checked = 0;
    // Climbs whose power-on z bias is large enough for convergence to be visible.
    for seed in 0..20 {
        if Simulator::new(&s.scenario, &s.robot, seed).gyro().bias_deg_s[2].abs() < 0.3 {
            continue;
        }
        let (_, _, a) = s.climb_with_accuracy(Algorithm::Paper, seed).unwrap();
        let start = a.bias_error_initial_deg_s().unwrap()[2];
        assert!(start.abs() >= 0.3, "seed {seed}: starts from zero bias: {start}");
        let init = a.initialised_s.unwrap();
        let settled = a.bias_settled_s(2, bound);
        assert!(
            settled.is_some_and(|t| t - init <= 10.0),
            "seed {seed}: z bias error {start:.3} deg/s at {init:.2} s, within {bound} from {settled:?}"
        );
        checked += 1;
        if checked == 2 {
            break;
        }
    }
    assert_eq!(checked, 2);
}

/// The figures for the report (20 seeds; `cargo test --release -p stair_eval --test suite
/// estimator_accuracy -- --ignored --nocapture`).
#[test]
#[ignore]
fn twenty_seeds_measured() {
    let s = setup();
    for algorithm in [Algorithm::Paper, Algorithm::Beyond] {
        let sum = s.evaluate(algorithm, 0..20, 2).unwrap();
        let mut z_settle = Vec::new();
        let mut worst_end = [0.0f64; 3];
        for seed in 0..20 {
            let (_, _, a) = s.climb_with_accuracy(algorithm, seed).unwrap();
            z_settle.push(a.bias_settled_s(2, 0.05).unwrap_or(f64::NAN) - a.initialised_s.unwrap());
            let e = a.bias_error_final_deg_s().unwrap();
            for k in 0..3 {
                worst_end[k] = worst_end[k].max(e[k].abs());
            }
        }
        println!(
            "{algorithm}: estimator heading RMS mean {:.3} worst {:.3} deg, pitch mean {:.3} worst {:.3}, roll mean {:.3} worst {:.3}; worst |bias error| at the end {worst_end:.3?} deg/s; z within 0.05 deg/s from (s after init) {z_settle:.1?}",
            sum.estimator_heading_rms_deg.unwrap(),
            sum.estimator_heading_rms_worst_deg.unwrap(),
            sum.estimator_pitch_rms_deg.unwrap(),
            sum.estimator_pitch_rms_worst_deg.unwrap(),
            sum.estimator_roll_rms_deg.unwrap(),
            sum.estimator_roll_rms_worst_deg.unwrap(),
        );
    }
}
