//! Seeded climbs of the calibrated staircase and their Table 1 summary.
//!
//! [`Setup`] loads everything once (robot, scenario, the three algorithm configs, eval.toml);
//! [`Setup::climb`] runs one seed of one algorithm; [`Setup::evaluate`] runs a range of seeds,
//! sequentially or on two threads (the machine is shared), and averages. The same seed gives the
//! same climb whatever the thread count: every climb has its own simulator, stack and generators.

use std::ops::Range;

use controller::ControllerParams;
use estimator::EstimatorParams;
use perception::PerceptionParams;
use serde::Serialize;
use stair_config::robot::RobotModel;
use stair_config::{ConfigDir, ConfigError};
use stairsim::{ClimbReport, Outcome, Scenario, run_climb_observed};

use crate::Algorithm;
use crate::accuracy::{AccuracyTracker, EstimatorAccuracy};
use crate::params::EvalParams;
use crate::stack::{PipelineStats, Stack};

/// The scenario the evaluation climbs (`config/scenarios/<name>.toml`).
pub const SCENARIO: &str = "paper_staircase";

/// How often the estimator accuracy report samples the gyro bias estimates, s (a plotting
/// resolution, not a parameter of any algorithm).
pub const BIAS_SAMPLE_PERIOD_S: f64 = 0.1;

/// Why the evaluation could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum SetupError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("{algorithm}: {source}")]
    Design {
        algorithm: Algorithm,
        source: controller::DesignError,
    },
}

/// One algorithm's configuration: the process set's own files as its profile has them
/// (`config/profiles/<name>/`, [`ConfigDir::load_profile`]).
#[derive(Debug, Clone)]
pub struct Profile {
    pub perception: PerceptionParams,
    pub estimator: EstimatorParams,
    pub controller: ControllerParams,
}

impl Profile {
    pub fn load(dir: &ConfigDir, algorithm: Algorithm) -> Result<Self, ConfigError> {
        let name = algorithm.name();
        Ok(Self {
            perception: dir.load_profile(name, PerceptionParams::FILE)?,
            estimator: dir.load_profile(name, "estimator.toml")?,
            controller: dir.load_profile(name, controller::CONFIG_FILE)?,
        })
    }

    /// The files a process set runs with, as they are in `dir` (a run's staged configuration:
    /// what `stairctl replay run` replays a recording with).
    pub fn deployed(dir: &ConfigDir) -> Result<Self, ConfigError> {
        Ok(Self {
            perception: dir.load(PerceptionParams::FILE)?,
            estimator: dir.load("estimator.toml")?,
            controller: dir.load(controller::CONFIG_FILE)?,
        })
    }
}

/// Everything a climb needs, loaded and validated once.
#[derive(Debug, Clone)]
pub struct Setup {
    pub robot: RobotModel,
    pub scenario: Scenario,
    /// Each algorithm's profile, in [`Algorithm::ALL`]'s order.
    pub profiles: [Profile; 3],
    pub eval: EvalParams,
}

/// One climb, as Table 1 scores it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClimbSummary {
    pub seed: u64,
    pub outcome: Outcome,
    pub completed: bool,
    pub v_eff_cm_s: Option<f64>,
    pub theta_rms_deg: Option<f64>,
    pub ln_dl_dr_rms: Option<f64>,
    pub wall_contacts: u32,
    pub landing_speed_m_s: Option<f64>,
    pub ascent_time_s: Option<f64>,
    pub max_abs_heading_deg: f64,
    pub duration_s: f64,
    /// The controller's phase when the climb ended (`done` on a completed climb).
    pub controller_phase: &'static str,
    /// Why the controller gave up, if it did (`mount_timeout`: it could not get onto the flight).
    pub abort_reason: Option<&'static str>,
    pub pipeline: PipelineStats,
    /// The estimator against the truth (see [`EstimatorAccuracy`]; `None` without a filter):
    /// RMS and max |error| of its body-plane heading over the ascent interval, deg.
    pub estimator_heading_rms_deg: Option<f64>,
    pub estimator_heading_max_abs_deg: Option<f64>,
    /// RMS of its pitch and roll errors over the ascent interval, deg.
    pub estimator_pitch_rms_deg: Option<f64>,
    pub estimator_roll_rms_deg: Option<f64>,
    /// Each scan's and frame's heading against the truth at its capture, RMS over the ascent, deg.
    pub laser_heading_rms_deg: Option<f64>,
    pub vision_heading_rms_deg: Option<f64>,
    /// Gyro bias estimate minus true bias (x, y, z), deg/s, at the first estimate and at the end.
    pub gyro_bias_error_initial_deg_s: Option<[f64; 3]>,
    pub gyro_bias_error_final_deg_s: Option<[f64; 3]>,
}

impl ClimbSummary {
    fn new(r: &ClimbReport, stack: &Stack, accuracy: &EstimatorAccuracy) -> Self {
        Self {
            seed: r.seed,
            outcome: r.outcome,
            completed: r.outcome == Outcome::ReachedTop,
            v_eff_cm_s: r.v_eff_cm_s,
            theta_rms_deg: r.theta_rms_deg,
            ln_dl_dr_rms: r.ln_dl_dr_rms,
            wall_contacts: r.wall_contacts,
            landing_speed_m_s: r.landing_speed_m_s,
            ascent_time_s: r.ascent_time_s,
            max_abs_heading_deg: r.max_abs_heading_deg,
            duration_s: r.duration_s,
            controller_phase: stack.controller().phase().name(),
            abort_reason: match stack.controller().phase() {
                controller::Phase::Aborted(why) => Some(why.name()),
                _ => None,
            },
            pipeline: stack.stats(),
            estimator_heading_rms_deg: accuracy.heading_rms_deg,
            estimator_heading_max_abs_deg: accuracy.heading_max_abs_deg,
            estimator_pitch_rms_deg: accuracy.pitch_rms_deg,
            estimator_roll_rms_deg: accuracy.roll_rms_deg,
            laser_heading_rms_deg: accuracy.laser_heading_rms_deg,
            vision_heading_rms_deg: accuracy.vision_heading_rms_deg,
            gyro_bias_error_initial_deg_s: accuracy.bias_error_initial_deg_s(),
            gyro_bias_error_final_deg_s: accuracy.bias_error_final_deg_s(),
        }
    }
}

/// The means over a set of climbs of one algorithm, and the climbs themselves.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AlgorithmSummary {
    pub algorithm: Algorithm,
    pub runs: usize,
    /// Table 1's three figures: means over the completed climbs, as the paper's are over its
    /// ascents (a climb that ran away or stuck has no ascent time, and its heading RMS over the
    /// part it climbed, 50 deg and more, would let one loss in fifty add a degree to the mean);
    /// `completed_fraction` says how many completed, and each climb keeps its own figures.
    pub v_eff_cm_s: Option<f64>,
    pub theta_rms_deg: Option<f64>,
    pub ln_dl_dr_rms: Option<f64>,
    pub completed_fraction: f64,
    /// Mean wall contacts per climb.
    pub wall_contacts: f64,
    pub landing_speed_m_s: Option<f64>,
    /// The estimator's body-plane heading error RMS over the ascent: mean and worst over the
    /// climbs that have a filter, deg.
    pub estimator_heading_rms_deg: Option<f64>,
    pub estimator_heading_rms_worst_deg: Option<f64>,
    /// The same for its pitch and roll errors: mean and worst over the climbs, deg.
    pub estimator_pitch_rms_deg: Option<f64>,
    pub estimator_pitch_rms_worst_deg: Option<f64>,
    pub estimator_roll_rms_deg: Option<f64>,
    pub estimator_roll_rms_worst_deg: Option<f64>,
    /// Perception in motion: the mean over the climbs of each one's sensor heading RMS, deg.
    pub laser_heading_rms_deg: Option<f64>,
    pub vision_heading_rms_deg: Option<f64>,
    pub climbs: Vec<ClimbSummary>,
}

fn mean(values: impl Iterator<Item = Option<f64>>) -> Option<f64> {
    let (n, sum) = values.flatten().fold((0usize, 0.0), |(n, s), v| (n + 1, s + v));
    (n > 0).then(|| sum / n as f64)
}

fn worst(climbs: &[ClimbSummary], f: fn(&ClimbSummary) -> Option<f64>) -> Option<f64> {
    climbs.iter().filter_map(f).reduce(f64::max)
}

impl AlgorithmSummary {
    pub fn new(algorithm: Algorithm, climbs: Vec<ClimbSummary>) -> Self {
        let n = climbs.len();
        let m = |f: fn(&ClimbSummary) -> Option<f64>| mean(climbs.iter().map(f));
        let ascents =
            |f: fn(&ClimbSummary) -> Option<f64>| mean(climbs.iter().filter(|c| c.completed).map(f));
        Self {
            algorithm,
            runs: n,
            v_eff_cm_s: ascents(|c| c.v_eff_cm_s),
            theta_rms_deg: ascents(|c| c.theta_rms_deg),
            ln_dl_dr_rms: ascents(|c| c.ln_dl_dr_rms),
            completed_fraction: if n == 0 {
                0.0
            } else {
                climbs.iter().filter(|c| c.completed).count() as f64 / n as f64
            },
            wall_contacts: m(|c| Some(f64::from(c.wall_contacts))).unwrap_or(0.0),
            landing_speed_m_s: m(|c| c.landing_speed_m_s),
            estimator_heading_rms_deg: m(|c| c.estimator_heading_rms_deg),
            estimator_heading_rms_worst_deg: worst(&climbs, |c| c.estimator_heading_rms_deg),
            estimator_pitch_rms_deg: m(|c| c.estimator_pitch_rms_deg),
            estimator_pitch_rms_worst_deg: worst(&climbs, |c| c.estimator_pitch_rms_deg),
            estimator_roll_rms_deg: m(|c| c.estimator_roll_rms_deg),
            estimator_roll_rms_worst_deg: worst(&climbs, |c| c.estimator_roll_rms_deg),
            laser_heading_rms_deg: m(|c| c.laser_heading_rms_deg),
            vision_heading_rms_deg: m(|c| c.vision_heading_rms_deg),
            climbs,
        }
    }
}

impl Setup {
    /// Load robot.toml, the scenario, every profile's perception/estimator/controller.toml and
    /// eval.toml from `dir`; checks that every profile's controller designs.
    pub fn load(dir: &ConfigDir) -> Result<Self, SetupError> {
        let setup = Self {
            robot: dir.load("robot.toml")?,
            scenario: dir.load(&format!("scenarios/{SCENARIO}.toml"))?,
            profiles: [
                Profile::load(dir, Algorithm::ALL[0])?,
                Profile::load(dir, Algorithm::ALL[1])?,
                Profile::load(dir, Algorithm::ALL[2])?,
            ],
            eval: dir.load(EvalParams::FILE)?,
        };
        for algorithm in Algorithm::ALL {
            setup.stack(algorithm)?;
        }
        Ok(setup)
    }

    /// Load from the discovered configuration directory (`--config`, `$STAIR_CONFIG_DIR`, or the
    /// nearest `config/`).
    pub fn discover(explicit: Option<&std::path::Path>) -> Result<Self, SetupError> {
        Self::load(&ConfigDir::discover(explicit)?)
    }

    fn index(algorithm: Algorithm) -> usize {
        Algorithm::ALL
            .iter()
            .position(|&a| a == algorithm)
            .expect("every algorithm is in ALL")
    }

    pub fn profile(&self, algorithm: Algorithm) -> &Profile {
        &self.profiles[Self::index(algorithm)]
    }

    pub fn profile_mut(&mut self, algorithm: Algorithm) -> &mut Profile {
        &mut self.profiles[Self::index(algorithm)]
    }

    /// A fresh stack running `algorithm`.
    pub fn stack(&self, algorithm: Algorithm) -> Result<Stack, SetupError> {
        Stack::new(self.profile(algorithm), &self.robot, &self.eval)
            .map_err(|source| SetupError::Design { algorithm, source })
    }

    /// One climb: the simulator's full report and the stack that drove it.
    pub fn climb_with_report(
        &self,
        algorithm: Algorithm,
        seed: u64,
    ) -> Result<(ClimbReport, Stack), SetupError> {
        let mut stack = self.stack(algorithm)?;
        let report = self.climb_stack(&mut stack, seed);
        Ok((report, stack))
    }

    /// Climb seed `seed` with a stack the caller prepared (e.g. with its log enabled).
    pub fn climb_stack(&self, stack: &mut Stack, seed: u64) -> ClimbReport {
        self.climb_stack_with_accuracy(stack, seed).0
    }

    /// Climb seed `seed` with a prepared stack, the estimator watched against the truth.
    pub fn climb_stack_with_accuracy(
        &self,
        stack: &mut Stack,
        seed: u64,
    ) -> (ClimbReport, EstimatorAccuracy) {
        let mut tracker = AccuracyTracker::new(BIAS_SAMPLE_PERIOD_S);
        // The tracker scores the logged laser and vision headings.
        stack.enable_log();
        let report = run_climb_observed(&self.scenario, &self.robot, seed, stack, &mut |sim, stack| {
            tracker.observe(sim, stack)
        });
        (report, tracker.finish())
    }

    /// One climb: the simulator's report, the stack, and the estimator's accuracy.
    pub fn climb_with_accuracy(
        &self,
        algorithm: Algorithm,
        seed: u64,
    ) -> Result<(ClimbReport, Stack, EstimatorAccuracy), SetupError> {
        let mut stack = self.stack(algorithm)?;
        let (report, accuracy) = self.climb_stack_with_accuracy(&mut stack, seed);
        Ok((report, stack, accuracy))
    }

    /// One climb, summarised.
    pub fn climb(&self, algorithm: Algorithm, seed: u64) -> Result<ClimbSummary, SetupError> {
        let (report, stack, accuracy) = self.climb_with_accuracy(algorithm, seed)?;
        Ok(ClimbSummary::new(&report, &stack, &accuracy))
    }

    /// The climbs of `seeds` with `algorithm` on up to `threads` threads (1 or 2), in seed order.
    pub fn evaluate(
        &self,
        algorithm: Algorithm,
        seeds: Range<u64>,
        threads: usize,
    ) -> Result<AlgorithmSummary, SetupError> {
        let seeds: Vec<u64> = seeds.collect();
        let threads = threads.clamp(1, 2).min(seeds.len().max(1));
        let climbs = if threads == 1 {
            seeds
                .iter()
                .map(|&s| self.climb(algorithm, s))
                .collect::<Result<Vec<_>, _>>()?
        } else {
            let results: Vec<Result<ClimbSummary, SetupError>> = std::thread::scope(|scope| {
                let workers: Vec<_> = (0..threads)
                    .map(|w| {
                        let mine: Vec<u64> = seeds.iter().copied().skip(w).step_by(threads).collect();
                        scope.spawn(move || {
                            mine.into_iter()
                                .map(|s| self.climb(algorithm, s))
                                .collect::<Vec<_>>()
                        })
                    })
                    .collect();
                let per_worker: Vec<Vec<_>> = workers
                    .into_iter()
                    .map(|h| h.join().expect("a climb panicked"))
                    .collect();
                // Interleave back into seed order.
                let mut out = Vec::with_capacity(seeds.len());
                let mut iters: Vec<_> = per_worker.into_iter().map(Vec::into_iter).collect();
                'outer: loop {
                    for it in &mut iters {
                        match it.next() {
                            Some(r) => out.push(r),
                            None => break 'outer,
                        }
                    }
                }
                out
            });
            results.into_iter().collect::<Result<Vec<_>, _>>()?
        };
        Ok(AlgorithmSummary::new(algorithm, climbs))
    }
}
