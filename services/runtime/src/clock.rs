//! The one clock of the system: CLOCK_MONOTONIC in nanoseconds, comparable across processes, and
//! optionally slowed by a real-time factor.
//!
//! A simulated climb can run slower than real time (`stairctl climb --sim --real-time-factor F`),
//! as Gazebo's real-time factor does, so that a machine too slow for the world and the whole set,
//! such as an emulated guest kernel, still hosts a climb whose timing is right. Every process of the
//! run then reads *world time*: `epoch + (machine time - epoch) * F`, with the factor and the epoch
//! passed to all of them in the environment ([`FACTOR_ENV`], [`EPOCH_ENV`]). Stamps, ages,
//! deadlines, rates, CAN timeouts and the simulator's physics and baud pacing are all world time;
//! only waiting is machine time, through [`real_duration`] (the event loop's timers and deadlines,
//! sleeps, serial read timeouts). Latencies recorded in histograms are converted back to machine
//! time ([`real_ns`]), because the cost of a hop is the machine's, not the world's.
//!
//! At F = 1 (the robot, and the default) world time is CLOCK_MONOTONIC itself.

use std::sync::OnceLock;
use std::time::Duration;

/// The real-time factor of the run, in (0, 1]: world seconds per machine second.
pub const FACTOR_ENV: &str = "STAIR_REAL_TIME_FACTOR";
/// CLOCK_MONOTONIC (ns) at which world time and machine time coincide, shared by the whole run.
pub const EPOCH_ENV: &str = "STAIR_CLOCK_EPOCH_NS";

/// The slowest world the clock accepts: below this, timer granularity dominates everything.
pub const MIN_FACTOR: f64 = 0.01;

/// How world time relates to machine time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeScale {
    factor: f64,
    epoch_ns: u64,
}

/// Why the environment's time scale was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TimeScaleError {
    #[error("{FACTOR_ENV}={0:?}: not a number in [{MIN_FACTOR}, 1]")]
    Factor(String),
    #[error("{EPOCH_ENV}={0:?}: not a CLOCK_MONOTONIC time in ns")]
    Epoch(String),
    #[error(
        "{FACTOR_ENV} is below 1 but {EPOCH_ENV} is not set: the processes would not agree on world time"
    )]
    NoEpoch,
}

impl TimeScale {
    /// Machine time: the robot.
    pub const REAL: Self = Self {
        factor: 1.0,
        epoch_ns: 0,
    };

    /// World time at `factor` (in [`MIN_FACTOR`], 1]) of machine time since `epoch_ns`.
    pub fn new(factor: f64, epoch_ns: u64) -> Result<Self, TimeScaleError> {
        if !(MIN_FACTOR..=1.0).contains(&factor) {
            return Err(TimeScaleError::Factor(factor.to_string()));
        }
        Ok(if factor == 1.0 {
            Self::REAL
        } else {
            Self { factor, epoch_ns }
        })
    }

    /// The time scale the environment gives this process (unset: [`TimeScale::REAL`]).
    pub fn from_env() -> Result<Self, TimeScaleError> {
        let factor = match std::env::var(FACTOR_ENV) {
            Err(_) => return Ok(Self::REAL),
            Ok(s) => s
                .trim()
                .parse::<f64>()
                .map_err(|_| TimeScaleError::Factor(s.clone()))?,
        };
        if factor == 1.0 {
            return Self::new(factor, 0);
        }
        let epoch = std::env::var(EPOCH_ENV).map_err(|_| TimeScaleError::NoEpoch)?;
        let epoch_ns = epoch
            .trim()
            .parse::<u64>()
            .map_err(|_| TimeScaleError::Epoch(epoch.clone()))?;
        Self::new(factor, epoch_ns)
    }

    pub fn factor(&self) -> f64 {
        self.factor
    }

    pub fn epoch_ns(&self) -> u64 {
        self.epoch_ns
    }

    pub fn is_real(&self) -> bool {
        self.factor == 1.0
    }

    /// World time of machine time `machine_ns` (both CLOCK_MONOTONIC ns).
    pub fn world_ns(&self, machine_ns: u64) -> u64 {
        if self.is_real() {
            return machine_ns;
        }
        let scaled = |d: u64| (d as f64 * self.factor) as u64;
        if machine_ns >= self.epoch_ns {
            self.epoch_ns + scaled(machine_ns - self.epoch_ns)
        } else {
            self.epoch_ns - scaled(self.epoch_ns - machine_ns)
        }
    }

    /// How long the machine takes for `world` of world time.
    pub fn real_duration(&self, world: Duration) -> Duration {
        if self.is_real() {
            world
        } else {
            world.div_f64(self.factor)
        }
    }

    /// Machine nanoseconds of a world-time interval.
    pub fn real_ns(&self, world_ns: u64) -> u64 {
        if self.is_real() {
            world_ns
        } else {
            (world_ns as f64 / self.factor) as u64
        }
    }
}

static SCALE: OnceLock<TimeScale> = OnceLock::new();

/// The process's time scale, read from the environment once. A malformed environment reads as
/// machine time here; [`init`] (called by `Runtime::start`) refuses it with the reason instead.
pub fn scale() -> TimeScale {
    *SCALE.get_or_init(|| TimeScale::from_env().unwrap_or(TimeScale::REAL))
}

/// Fix the process's time scale from the environment, or say why it is refused. Called before
/// anything reads the clock, so a run with a bad factor stops at start-up rather than disagreeing
/// with its peers about the time.
pub fn init() -> Result<TimeScale, TimeScaleError> {
    let s = TimeScale::from_env()?;
    Ok(*SCALE.get_or_init(|| s))
}

/// Fix the process's time scale to `s` (a process that starts a slowed run, and so sets its
/// epoch, rather than reading one). `false` if the clock was already fixed to another scale.
pub fn configure(s: TimeScale) -> bool {
    *SCALE.get_or_init(|| s) == s
}

/// The environment that gives a child process this process's time scale.
pub fn child_env() -> Vec<(&'static str, String)> {
    let s = scale();
    if s.is_real() {
        return Vec::new();
    }
    vec![
        (FACTOR_ENV, s.factor().to_string()),
        (EPOCH_ENV, s.epoch_ns().to_string()),
    ]
}

/// CLOCK_MONOTONIC of the machine, ns: what kernel timestamps (CAN, V4L2) are taken on.
pub fn machine_monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes a timespec through a valid pointer; CLOCK_MONOTONIC always exists
    // on Linux, so it cannot fail.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// World time now, ns: never goes backwards and is shared by every process of the run, so one
/// process can subtract another's timestamp. On the robot it is CLOCK_MONOTONIC.
pub fn monotonic_ns() -> u64 {
    scale().world_ns(machine_monotonic_ns())
}

/// World time of a kernel timestamp taken on the machine's CLOCK_MONOTONIC.
pub fn from_machine_ns(machine_ns: u64) -> u64 {
    scale().world_ns(machine_ns)
}

/// How long to wait on the machine for `world` of world time (timers, deadlines, timeouts).
pub fn real_duration(world: Duration) -> Duration {
    scale().real_duration(world)
}

/// Machine nanoseconds of a world-time interval (a latency for the histograms).
pub fn real_ns(world_ns: u64) -> u64 {
    scale().real_ns(world_ns)
}

/// Sleep for `world` of world time.
pub fn sleep(world: Duration) {
    std::thread::sleep(real_duration(world));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn never_goes_backwards() {
        let mut last = super::monotonic_ns();
        for _ in 0..10_000 {
            let now = super::monotonic_ns();
            assert!(now >= last);
            last = now;
        }
    }

    #[test]
    fn world_time_runs_at_the_factor_from_the_shared_epoch() {
        let s = TimeScale::new(0.1, 1_000_000_000).unwrap();
        assert_eq!(s.world_ns(1_000_000_000), 1_000_000_000);
        assert_eq!(s.world_ns(11_000_000_000), 2_000_000_000);
        assert_eq!(
            s.world_ns(0),
            900_000_000,
            "before the epoch, slowed the same way"
        );
        assert_eq!(
            s.real_duration(Duration::from_millis(10)),
            Duration::from_millis(100)
        );
        assert_eq!(s.real_ns(5_000), 50_000);
        // World time is monotonic in machine time, and exact at F = 1.
        let mut last = 0;
        for m in (0..20_000_000_000u64).step_by(333_333_333) {
            let w = s.world_ns(m);
            assert!(w >= last);
            last = w;
        }
        let real = TimeScale::new(1.0, 123).unwrap();
        assert_eq!(real, TimeScale::REAL);
        assert_eq!(real.world_ns(987_654_321), 987_654_321);
    }

    #[test]
    fn factors_outside_the_range_are_refused() {
        for f in [0.0, -1.0, 1.5, f64::NAN, 0.001] {
            assert!(TimeScale::new(f, 0).is_err(), "{f}");
        }
        assert!(TimeScale::new(MIN_FACTOR, 0).is_ok());
    }
}
