//! Perception in whole climbs (issue 5's targets: heading error RMS <= 1.0 deg for the laser and
//! 1.5 deg for vision, on the simulator's scans and frames with its noise): every scan's and every
//! frame's heading during the ascent against the true body-plane heading at its capture time, the
//! robot rocking on the nosings as the simulator makes it (roll about 1 deg, lifts of the front).
//!
//! Vision fits the body's roll relative to the nosings with each frame's heading
//! (`perception::vision::plane`, the shipped perception.toml); the paper's zero roll is measured
//! beside it on the same seeds, where the rocking's roll reads as heading. Both in the paper
//! algorithm's climbs (its profile, `config/profiles/paper/perception.toml`, with `fit_plane_roll`
//! switched here).

use stair_eval::{Algorithm, Setup};
use stairsim::Outcome;

fn setup(fit_plane_roll: bool) -> Setup {
    let dir = stair_config::ConfigDir::at(concat!(env!("CARGO_MANIFEST_DIR"), "/../../config"));
    let mut s = Setup::load(&dir).expect("the shipped configuration loads");
    s.profile_mut(Algorithm::Paper).perception.vision.fit_plane_roll = fit_plane_roll;
    s
}

/// (laser RMS, vision RMS) of one paper-algorithm climb, deg.
fn climb(s: &Setup, seed: u64) -> (f64, f64) {
    let c = s.climb(Algorithm::Paper, seed).unwrap();
    assert_eq!(c.outcome, Outcome::ReachedTop, "seed {seed}");
    (
        c.laser_heading_rms_deg.expect("laser headings in the ascent"),
        c.vision_heading_rms_deg.expect("vision headings in the ascent"),
    )
}

#[test]
fn sensor_headings_in_climbs_meet_the_targets_with_the_roll_fitted() {
    let (fitted, paper) = (setup(true), setup(false));
    for seed in 0..3 {
        let (laser, vision) = climb(&fitted, seed);
        let (_, vision_paper) = climb(&paper, seed);
        eprintln!(
            "seed {seed}: laser heading RMS {laser:.3} deg; vision {vision:.3} deg with the roll fitted, \
             {vision_paper:.3} deg with the paper's zero roll"
        );
        assert!(laser <= 1.0, "seed {seed}: laser {laser:.3} deg");
        assert!(vision <= 1.5, "seed {seed}: vision {vision:.3} deg");
        assert!(
            vision < 0.7 * vision_paper,
            "seed {seed}: the fit must remove the rocking: {vision:.3} vs {vision_paper:.3} deg"
        );
    }
}
