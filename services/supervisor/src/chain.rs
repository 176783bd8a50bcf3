//! The estimator's health as the drive chain needs it: active, and its attitude usable recently.
//!
//! The controller may only act on an attitude the estimator vouches for, so the supervisor
//! activates the controller only while the estimator is active, its latest attitude is usable (OK,
//! or DEGRADED) and recent, and it was OK within the degraded timeout. Two different failures:
//!
//! - *lost*: an estimator that was OK and then publishes nothing usable (silent, hung, INVALID) for
//!   longer than the OK timeout. It is restarted and resumes warm from its checkpoint.
//! - *degraded too long*: alive, but DEGRADED beyond the degraded timeout (both absolute heading
//!   sources gone, say). The chain stops the robot until the estimator is OK again; it is not
//!   restarted, since a restart cannot bring a sensor back and would only lose the state.
//!
//! One that never became OK after a start is merely not ready, and the chain simply waits, stopped,
//! rather than kill it in a loop.

use shm_types::EstimatorStatus;

/// What the supervisor knows of the current estimator instance's output.
#[derive(Debug, Clone)]
pub struct EstimatorWatch {
    ok_timeout_ns: u64,
    degraded_timeout_ns: u64,
    /// When the current instance started (spawned or adopted): older attitudes are its
    /// predecessor's and count for nothing.
    instance_since: u64,
    last_ok_at: Option<u64>,
    /// The newest OK or DEGRADED attitude (after the first OK).
    last_usable_at: Option<u64>,
    latest: Option<(EstimatorStatus, u64)>,
}

impl EstimatorWatch {
    pub fn new(ok_timeout_ns: u64, degraded_timeout_ns: u64) -> Self {
        Self {
            ok_timeout_ns,
            degraded_timeout_ns,
            instance_since: 0,
            last_ok_at: None,
            last_usable_at: None,
            latest: None,
        }
    }

    /// A new estimator instance runs since `since_ns` (or none runs): forget the old one's output.
    pub fn new_instance(&mut self, since_ns: u64) {
        self.instance_since = since_ns;
        self.last_ok_at = None;
        self.last_usable_at = None;
        self.latest = None;
    }

    /// An attitude sample with `status`, published at `at_ns`.
    pub fn on_attitude(&mut self, status: EstimatorStatus, at_ns: u64) {
        if at_ns < self.instance_since {
            return;
        }
        if self.latest.is_none_or(|(_, t)| at_ns >= t) {
            self.latest = Some((status, at_ns));
        }
        let newer = |last: Option<u64>| last.is_none_or(|t| at_ns > t);
        if status == EstimatorStatus::OK && newer(self.last_ok_at) {
            self.last_ok_at = Some(at_ns);
        }
        let usable = status == EstimatorStatus::OK || status == EstimatorStatus::DEGRADED;
        if usable && self.last_ok_at.is_some() && newer(self.last_usable_at) {
            self.last_usable_at = Some(at_ns);
        }
    }

    /// The supervisor itself was not scheduled for `gap_ns`: that time counts against nobody.
    pub fn absorb_stall(&mut self, gap_ns: u64) {
        self.last_ok_at = self.last_ok_at.map(|t| t + gap_ns);
        self.last_usable_at = self.last_usable_at.map(|t| t + gap_ns);
    }

    /// The estimator may be acted upon: it is active (`running_active`), its latest attitude is
    /// usable and recent, and it was OK within the degraded timeout.
    pub fn is_ok(&self, now_ns: u64, running_active: bool) -> bool {
        let within = |t: Option<u64>, limit: u64| t.is_some_and(|t| now_ns.saturating_sub(t) <= limit);
        running_active
            && within(self.last_usable_at, self.ok_timeout_ns)
            && within(self.last_ok_at, self.degraded_timeout_ns)
            && self.latest.is_none_or(|(s, _)| s != EstimatorStatus::INVALID)
    }

    /// The estimator was OK in this instance and has published nothing usable for longer than the
    /// OK timeout while still active: lost, to be restarted. Returns how long, ns.
    pub fn lost_for(&self, now_ns: u64, running_active: bool) -> Option<u64> {
        let since = now_ns.saturating_sub(self.last_usable_at?);
        (running_active && since > self.ok_timeout_ns).then_some(since)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn watch() -> EstimatorWatch {
        let mut w = EstimatorWatch::new(300 * MS, 1_000 * MS);
        w.new_instance(1_000 * MS);
        w
    }

    #[test]
    fn ok_needs_an_active_estimator_and_a_recent_ok_attitude() {
        let mut w = watch();
        assert!(!w.is_ok(1_100 * MS, true), "nothing received yet");
        w.on_attitude(EstimatorStatus::INITIALISING, 1_100 * MS);
        assert!(!w.is_ok(1_100 * MS, true));
        w.on_attitude(EstimatorStatus::OK, 1_200 * MS);
        assert!(w.is_ok(1_200 * MS, true));
        assert!(
            !w.is_ok(1_200 * MS, false),
            "an inactive estimator is not acted upon"
        );
        w.on_attitude(EstimatorStatus::DEGRADED, 1_300 * MS);
        assert!(
            w.is_ok(1_500 * MS, true),
            "a short spell of DEGRADED is tolerated"
        );
        assert!(
            !w.is_ok(1_601 * MS, true),
            "silent for longer than the OK timeout"
        );
        assert_eq!(w.lost_for(1_601 * MS, true), Some(301 * MS));
        assert_eq!(w.lost_for(1_601 * MS, false), None, "not lost while inactive");
    }

    #[test]
    fn degraded_too_long_stops_the_chain_but_is_not_lost() {
        let mut w = watch();
        w.on_attitude(EstimatorStatus::OK, 1_100 * MS);
        for k in 1..=20 {
            w.on_attitude(EstimatorStatus::DEGRADED, (1_100 + 100 * k) * MS);
        }
        assert!(
            w.is_ok(2_100 * MS, true),
            "degraded for the whole timeout: still usable"
        );
        assert!(!w.is_ok(2_101 * MS, true), "degraded beyond it: the robot stops");
        assert_eq!(
            w.lost_for(3_100 * MS, true),
            None,
            "alive and publishing: not restarted"
        );
        w.on_attitude(EstimatorStatus::OK, 3_200 * MS);
        assert!(w.is_ok(3_200 * MS, true), "OK again: the chain resumes");
    }

    #[test]
    fn invalid_stops_the_chain_at_once() {
        let mut w = watch();
        w.on_attitude(EstimatorStatus::OK, 1_100 * MS);
        w.on_attitude(EstimatorStatus::INVALID, 1_110 * MS);
        assert!(!w.is_ok(1_110 * MS, true));
        w.on_attitude(EstimatorStatus::OK, 1_120 * MS);
        assert!(w.is_ok(1_120 * MS, true));
    }

    #[test]
    fn an_estimator_that_never_became_ok_is_not_lost() {
        let mut w = watch();
        w.on_attitude(EstimatorStatus::INITIALISING, 1_100 * MS);
        assert_eq!(w.lost_for(60_000 * MS, true), None);
    }

    #[test]
    fn the_previous_instance_output_counts_for_nothing() {
        let mut w = watch();
        w.on_attitude(EstimatorStatus::OK, 1_100 * MS);
        w.new_instance(2_000 * MS);
        w.on_attitude(EstimatorStatus::OK, 1_900 * MS); // queued from the old instance
        assert!(!w.is_ok(2_000 * MS, true));
        assert_eq!(w.lost_for(9_000 * MS, true), None);
    }

    #[test]
    fn samples_out_of_order_keep_the_newest() {
        let mut w = watch();
        w.on_attitude(EstimatorStatus::OK, 1_200 * MS);
        w.on_attitude(EstimatorStatus::INVALID, 1_100 * MS);
        assert!(
            w.is_ok(1_200 * MS, true),
            "an older INVALID does not override a newer OK"
        );
    }
}
