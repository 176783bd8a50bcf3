//! Why an input was not used, and how often each reason occurred.
//!
//! Bad input never panics and never becomes a command: it is refused with one of these reasons,
//! counted (the process publishes the counts in its heartbeat), and the controller holds or stops.

/// The reason an input (or a whole step) was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Rejection {
    /// The step time is NaN or infinite.
    TimeNotFinite,
    /// The step time is earlier than the previous step's.
    TimeWentBackwards,
    /// No attitude estimate at all.
    AttitudeMissing,
    /// Pitch, heading, yaw rate or age is NaN or infinite, or the age is negative.
    AttitudeNotFinite,
    /// The attitude estimate is older than the configured limit.
    AttitudeStale,
    /// |heading| beyond the configured limit: outside the model's and perception's range.
    HeadingOutOfRange,
    /// |yaw rate| beyond the gyro's range.
    YawRateOutOfRange,
    /// |pitch| beyond 90 deg.
    PitchOutOfRange,
    /// No centre observation (d_L / d_R) this step.
    CentreMissing,
    /// ln(d_L / d_R) or its age is NaN or infinite, or the age is negative.
    CentreNotFinite,
    /// |ln(d_L / d_R)| beyond the configured limit (absurd: that close to a wall).
    CentreOutOfRange,
    /// The centre observation is older than the configured limit.
    CentreStale,
    /// The wall-ahead distance or its age is NaN or infinite, or the age is negative.
    WallAheadNotFinite,
    /// The wall-ahead distance is not positive or beyond the laser's range.
    WallAheadOutOfRange,
    /// The wall-ahead observation is older than the configured limit.
    WallAheadStale,
    /// The computation produced a non-finite command (a bug, caught before it reaches the tracks).
    CommandNotFinite,
}

impl Rejection {
    /// Every reason, in a fixed order (the counters' order).
    pub const ALL: [Rejection; 16] = [
        Rejection::TimeNotFinite,
        Rejection::TimeWentBackwards,
        Rejection::AttitudeMissing,
        Rejection::AttitudeNotFinite,
        Rejection::AttitudeStale,
        Rejection::HeadingOutOfRange,
        Rejection::YawRateOutOfRange,
        Rejection::PitchOutOfRange,
        Rejection::CentreMissing,
        Rejection::CentreNotFinite,
        Rejection::CentreOutOfRange,
        Rejection::CentreStale,
        Rejection::WallAheadNotFinite,
        Rejection::WallAheadOutOfRange,
        Rejection::WallAheadStale,
        Rejection::CommandNotFinite,
    ];

    fn index(self) -> usize {
        self as usize
    }

    /// A short stable name, for heartbeats and logs.
    pub fn name(self) -> &'static str {
        match self {
            Rejection::TimeNotFinite => "time_not_finite",
            Rejection::TimeWentBackwards => "time_went_backwards",
            Rejection::AttitudeMissing => "attitude_missing",
            Rejection::AttitudeNotFinite => "attitude_not_finite",
            Rejection::AttitudeStale => "attitude_stale",
            Rejection::HeadingOutOfRange => "heading_out_of_range",
            Rejection::YawRateOutOfRange => "yaw_rate_out_of_range",
            Rejection::PitchOutOfRange => "pitch_out_of_range",
            Rejection::CentreMissing => "centre_missing",
            Rejection::CentreNotFinite => "centre_not_finite",
            Rejection::CentreOutOfRange => "centre_out_of_range",
            Rejection::CentreStale => "centre_stale",
            Rejection::WallAheadNotFinite => "wall_ahead_not_finite",
            Rejection::WallAheadOutOfRange => "wall_ahead_out_of_range",
            Rejection::WallAheadStale => "wall_ahead_stale",
            Rejection::CommandNotFinite => "command_not_finite",
        }
    }
}

/// How many times each [`Rejection`] occurred.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RejectionCounts {
    counts: [u64; Rejection::ALL.len()],
}

impl RejectionCounts {
    pub fn record(&mut self, why: Rejection) {
        self.counts[why.index()] += 1;
    }

    pub fn get(&self, why: Rejection) -> u64 {
        self.counts[why.index()]
    }

    pub fn total(&self) -> u64 {
        self.counts.iter().sum()
    }

    /// `(reason, count)` for every reason, zeros included.
    pub fn iter(&self) -> impl Iterator<Item = (Rejection, u64)> + '_ {
        Rejection::ALL.iter().map(|&r| (r, self.get(r)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn all_lists_every_reason_at_its_own_index() {
        for (i, r) in Rejection::ALL.iter().enumerate() {
            assert_eq!(r.index(), i, "{}", r.name());
        }
    }

    #[test]
    fn counts_are_per_reason() {
        let mut c = RejectionCounts::default();
        c.record(Rejection::CentreStale);
        c.record(Rejection::CentreStale);
        c.record(Rejection::TimeNotFinite);
        assert_eq!(c.get(Rejection::CentreStale), 2);
        assert_eq!(c.total(), 3);
        assert_eq!(c.iter().count(), Rejection::ALL.len());
    }
}
