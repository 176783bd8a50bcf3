//! Whole climbs of the calibrated staircase with the real libraries (a few seeds; the 50-seed
//! comparison is `stairctl eval --runs 50 --compare`, or the ignored test below).

use stair_eval::{Algorithm, Setup};
use stairsim::Outcome;

fn setup() -> Setup {
    let dir = stair_config::ConfigDir::at(concat!(env!("CARGO_MANIFEST_DIR"), "/../../config"));
    Setup::load(&dir).expect("the shipped configuration loads")
}

const SEEDS: std::ops::Range<u64> = 0..6;

#[test]
fn paper_and_baseline_complete_and_the_paper_beats_the_baseline_on_the_same_seeds() {
    let s = setup();
    let paper = s.evaluate(Algorithm::Paper, SEEDS, 2).unwrap();
    let base = s.evaluate(Algorithm::Baseline, SEEDS, 2).unwrap();
    for c in &paper.climbs {
        assert!(c.completed, "{c:?}");
    }
    // The previous algorithm fails a climb in twenty or so (Table 1 calibration, 50 seeds), so it
    // is compared on those it completes.
    let completed = base.climbs.iter().filter(|c| c.completed).count();
    assert!(completed >= 5, "{completed} of 6 baseline climbs completed");
    // The calibrated world turns the paper's robot 7 deg RMS and keeps it 0.2-0.3 m off the centre
    // line, as Table 1's robot was: about one climb in two brushes a wall (50 seeds: 0.60 and 0.50
    // contacts per climb; these 6: 4). More than one a climb is a centring that no longer works.
    let walls: u32 = paper.climbs.iter().map(|c| c.wall_contacts).sum();
    assert!(walls <= 6, "{walls} wall contacts in 6 paper climbs");
    for c in &paper.climbs {
        assert_eq!(
            c.controller_phase, "done",
            "the controller itself detected the top: {c:?}"
        );
        assert!(
            c.pipeline.headings_fused > 50 && c.pipeline.laser_observations > 0,
            "{c:?}"
        );
    }
    let (p, b) = (paper.v_eff_cm_s.unwrap(), base.v_eff_cm_s.unwrap());
    assert!(p >= 1.8 * b, "V_eff {p:.1} vs {b:.1} cm/s");
    // Table 1's robot improved on them by 0.85x and 0.69x; the calibrated world's 50 seeds give
    // 0.75x / 0.57x (seeds 0-49) and 0.62x / 0.55x (50-99), these 6 0.75x / 0.73x.
    let (p, b) = (paper.theta_rms_deg.unwrap(), base.theta_rms_deg.unwrap());
    assert!(p <= 0.9 * b, "theta_RMS {p:.2} vs {b:.2} deg");
    let (p, b) = (paper.ln_dl_dr_rms.unwrap(), base.ln_dl_dr_rms.unwrap());
    assert!(p <= 0.8 * b, "RMS ln(dL/dR) {p:.3} vs {b:.3}");
    // The baseline never sees the laser; as in the process set, the estimator still runs (the
    // climb sequence's pitch and the yaw rate are its), but the heading the baseline steers on is
    // vision's own.
    assert!(base.climbs.iter().all(|c| c.pipeline.scans == 0));
}

#[test]
fn the_same_seed_gives_the_same_climb() {
    let s = setup();
    let (a, sa) = s.climb_with_report(Algorithm::Paper, 7).unwrap();
    let (b, sb) = s.climb_with_report(Algorithm::Paper, 7).unwrap();
    assert_eq!(a, b, "identical report, truth series included");
    assert_eq!(sa.stats(), sb.stats());
    // Threads do not change anything either.
    let one = s.evaluate(Algorithm::Baseline, 3..5, 1).unwrap();
    let two = s.evaluate(Algorithm::Baseline, 3..5, 2).unwrap();
    assert_eq!(one, two);
}

#[test]
fn beyond_lands_slowly_and_fuses_late_measurements_at_their_own_time() {
    let s = setup();
    let (r, stack) = s.climb_with_report(Algorithm::Beyond, 1).unwrap();
    assert_eq!(r.outcome, Outcome::ReachedTop);
    let stats = stack.stats();
    assert!(stats.headings_fused_late > 0, "{stats:?}");
    let landing = stack.controller().landing().expect("top detected");
    assert!(landing.wall_seen, "the laser's wall ahead reached the sequencer");
    let (paper, _) = s.climb_with_report(Algorithm::Paper, 1).unwrap();
    let (slow, abrupt) = (r.landing_speed_m_s.unwrap(), paper.landing_speed_m_s.unwrap());
    assert!(
        slow < 0.6 * abrupt,
        "landing at {slow:.2} m/s vs the paper's {abrupt:.2} m/s"
    );
    // Every frame is processed (30 Hz), not the paper's 10 Hz.
    let (_, p) = s.climb_with_report(Algorithm::Paper, 1).unwrap();
    assert!(stats.frames as f64 > 2.5 * p.stats().frames as f64 * r.duration_s / paper.duration_s);
}

/// The 50-seed comparison against the paper's improvement (about a minute on two threads):
/// `cargo test --release -p stair_eval -- --ignored`.
#[test]
#[ignore]
fn fifty_seeds_reproduce_the_papers_improvement() {
    let s = setup();
    let paper = s.evaluate(Algorithm::Paper, 0..50, 2).unwrap();
    let base = s.evaluate(Algorithm::Baseline, 0..50, 2).unwrap();
    assert_eq!(paper.completed_fraction, 1.0);
    // The calibrated world keeps the paper's robot 0.2-0.3 m off the centre line, as Table 1's
    // was (measured: 0.60 wall contacts per climb, the baseline 1.20).
    assert!(paper.wall_contacts <= 0.8, "{} per climb", paper.wall_contacts);
    let r = |p: Option<f64>, b: Option<f64>| p.unwrap() / b.unwrap();
    // The paper doubled V_eff; here 1.92x on seeds 0-49 (2.05x on 50-99).
    assert!(r(paper.v_eff_cm_s, base.v_eff_cm_s) >= 1.8);
    assert!(r(paper.theta_rms_deg, base.theta_rms_deg) <= 0.85);
    assert!(r(paper.ln_dl_dr_rms, base.ln_dl_dr_rms) <= 0.69);
    // Issue 13: both rows within 25 % on every metric.
    let near = |v: Option<f64>, want: f64| (v.unwrap() / want - 1.0).abs() <= 0.25;
    assert!(near(paper.v_eff_cm_s, 48.0) && near(paper.theta_rms_deg, 7.2) && near(paper.ln_dl_dr_rms, 0.64));
    assert!(near(base.v_eff_cm_s, 24.0) && near(base.theta_rms_deg, 8.5) && near(base.ln_dl_dr_rms, 0.93));
}
