//! What the filter reports about itself: its status, why inputs were refused, and the counters a
//! heartbeat carries.

/// Why an input sample was refused. Every refusal is counted under its reason; none changes the state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Rejection {
    /// A NaN or an infinity in a value, a variance or a time stamp.
    NonFinite,
    /// A rate beyond the gyro's range, or an angle beyond the inclinometer's.
    OutOfRange,
    /// A reading at the sensor's full scale (an accelerometer axis at its range, an inclinometer
    /// angle pinned at its limit): the true value may be anywhere beyond it.
    Saturated,
    /// A gyro sample not later than the previous one.
    TimeNotIncreasing,
    /// A gyro sample stamped further after the previous one than `gyro.max_time_jump_s`: its
    /// stamp is not believed (a gyro that was really silent is coasted by the shell meanwhile).
    TimeJump,
    /// A variance that is zero, negative or absurd.
    InvalidVariance,
    /// An accelerometer sample whose norm is too far from g: the body is accelerating.
    BodyAcceleration,
    /// The residual failed the Mahalanobis (χ²) gate: an outlier.
    Gated,
    /// Older than the history reaches back (or than the filter's initialisation).
    TooOld,
    /// Stamped further ahead of the last gyro sample than the lead allowance.
    TooEarly,
    /// The measurement is singular at the current attitude (heading near ±90° pitch).
    IllConditioned,
    /// The innovation covariance was not positive definite.
    Numerical,
    /// One axis repeated one raw value too long while the others moved (the axis was dropped, the
    /// sample used without it).
    StuckAxis,
}

impl Rejection {
    pub const ALL: [Rejection; 13] = [
        Rejection::NonFinite,
        Rejection::OutOfRange,
        Rejection::Saturated,
        Rejection::TimeNotIncreasing,
        Rejection::TimeJump,
        Rejection::InvalidVariance,
        Rejection::BodyAcceleration,
        Rejection::Gated,
        Rejection::TooOld,
        Rejection::TooEarly,
        Rejection::IllConditioned,
        Rejection::Numerical,
        Rejection::StuckAxis,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Rejection::NonFinite => "non_finite",
            Rejection::OutOfRange => "out_of_range",
            Rejection::Saturated => "saturated",
            Rejection::TimeNotIncreasing => "time_not_increasing",
            Rejection::TimeJump => "time_jump",
            Rejection::InvalidVariance => "invalid_variance",
            Rejection::BodyAcceleration => "body_acceleration",
            Rejection::Gated => "gated",
            Rejection::TooOld => "too_old",
            Rejection::TooEarly => "too_early",
            Rejection::IllConditioned => "ill_conditioned",
            Rejection::Numerical => "numerical",
            Rejection::StuckAxis => "stuck_axis",
        }
    }
}

impl Rejection {
    /// A refusal that says the sensor or its stamps are faulty (as opposed to a sample that is
    /// fine but disagrees, arrives too late, or is taken while ill-conditioned): the estimate is
    /// reported degraded for `health.degraded_hold_s` after one.
    pub fn is_input_fault(self) -> bool {
        matches!(
            self,
            Rejection::NonFinite
                | Rejection::OutOfRange
                | Rejection::Saturated
                | Rejection::TimeNotIncreasing
                | Rejection::TimeJump
                | Rejection::InvalidVariance
                | Rejection::StuckAxis
        )
    }
}

impl std::fmt::Display for Rejection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::error::Error for Rejection {}

/// Refusals by reason.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RejectionCounts([u64; Rejection::ALL.len()]);

impl RejectionCounts {
    pub fn add(&mut self, r: Rejection) {
        self.0[r as usize] += 1;
    }
    pub fn get(&self, r: Rejection) -> u64 {
        self.0[r as usize]
    }
    pub fn total(&self) -> u64 {
        self.0.iter().sum()
    }
    /// (reason, count) for every reason with a non-zero count.
    pub fn nonzero(&self) -> impl Iterator<Item = (Rejection, u64)> + '_ {
        Rejection::ALL
            .iter()
            .map(|&r| (r, self.get(r)))
            .filter(|&(_, n)| n > 0)
    }
}

/// Accepted and refused samples of one input.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct InputCounters {
    pub accepted: u64,
    pub rejected: RejectionCounts,
    /// Fused at their own time in the past, through the history (late measurements).
    pub fused_late: u64,
    /// Taken without the gate after too many consecutive gate rejections.
    pub gate_overrides: u64,
}

/// Everything the heartbeat reports.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    pub gyro: InputCounters,
    pub tilt: InputCounters,
    pub laser_heading: InputCounters,
    pub vision_heading: InputCounters,
    pub other_heading: InputCounters,
    /// Gyro intervals longer than the allowed gap.
    pub gyro_gaps: u64,
    /// Covariances rebuilt after losing symmetry, finiteness or positive definiteness.
    pub covariance_recoveries: u64,
    /// Times the gyro's time line was re-based after a confirmed jump (`gyro.rebase_after`).
    pub gyro_rebases: u64,
}

/// Why the estimate is usable but not to be trusted fully.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Degradation {
    /// The covariance had to be rebuilt recently.
    CovarianceRecovered,
    /// The gyro stream had a gap recently (or has one now).
    GyroGap,
    /// A gyro axis is stuck and is being propagated blind.
    GyroAxisStuck,
    /// An input was refused as faulty recently (NaN, saturated, out of range, a stamp that jumped,
    /// a bad variance: [`Rejection::is_input_fault`]).
    InputFault,
    /// The heading 1-σ is above the health limit (no recent heading measurements).
    HeadingUncertain,
    /// No absolute heading was fused for longer than the health limit (laser and vision lost).
    HeadingUnobserved,
    /// The tilt 1-σ is above the health limit (no recent tilt measurements).
    TiltUncertain,
}

/// The filter's state as a whole.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Status {
    /// No estimate yet: waiting for a first tilt and heading.
    Initialising,
    /// Running, covariance within the health limits.
    Ok,
    /// Running, but see the reason (the most severe one is reported).
    Degraded(Degradation),
}

impl Status {
    pub fn name(self) -> &'static str {
        match self {
            Status::Initialising => "initialising",
            Status::Ok => "ok",
            Status::Degraded(Degradation::CovarianceRecovered) => "degraded_covariance_recovered",
            Status::Degraded(Degradation::GyroGap) => "degraded_gyro_gap",
            Status::Degraded(Degradation::GyroAxisStuck) => "degraded_gyro_axis_stuck",
            Status::Degraded(Degradation::InputFault) => "degraded_input_fault",
            Status::Degraded(Degradation::HeadingUncertain) => "degraded_heading_uncertain",
            Status::Degraded(Degradation::HeadingUnobserved) => "degraded_heading_unobserved",
            Status::Degraded(Degradation::TiltUncertain) => "degraded_tilt_uncertain",
        }
    }
}
