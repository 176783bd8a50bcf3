//! When to restart a process that ended, and when to stop trying.
//!
//! A process that keeps failing is restarted with a doubling delay, so a crash loop does not eat
//! the CPU the rest of the set needs, and after too many restarts within a sliding window the
//! supervisor gives up on it and reports it instead of hiding a permanent fault behind restarts.

use std::collections::VecDeque;

use stair_config::processes::{RestartLimits, RestartPolicy};

use crate::ms;

/// How a process came to an end, as far as the restart policy cares.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ended {
    /// It exited on its own with this code.
    Exited(i32),
    /// It was killed by this signal (by someone else, or by the supervisor because it hung).
    Signalled(i32),
    /// It was not our child (adopted): it is gone, with no exit status to read.
    Vanished,
    /// It could not be started at all (missing executable, fork failure).
    FailedToStart,
}

impl Ended {
    /// A clean exit (code 0) is the only ending that is not a failure.
    pub fn is_failure(self) -> bool {
        self != Ended::Exited(0)
    }
}

/// Whether `policy` restarts a process that ended `how`.
pub fn policy_restarts(policy: RestartPolicy, how: Ended) -> bool {
    match policy {
        RestartPolicy::Always => true,
        RestartPolicy::OnFailure => how.is_failure(),
        RestartPolicy::Never => false,
    }
}

/// The decision for one ending.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RestartDecision {
    /// Start it again after this delay, ns; this is restart number `count` within the window.
    After { delay_ns: u64, count: u32 },
    /// Too many restarts within the window: leave it stopped and report it.
    GiveUp { restarts_in_window: u32 },
}

/// Restarts of one process within the sliding window, and the backoff that follows from them.
#[derive(Debug, Clone)]
pub struct RestartTracker {
    limits: RestartLimits,
    /// Times of the restarts still inside the window, oldest first.
    recent: VecDeque<u64>,
}

impl RestartTracker {
    pub fn new(limits: RestartLimits) -> Self {
        Self {
            limits,
            recent: VecDeque::new(),
        }
    }

    /// A restart is due because the process ended at `now_ns`: how long to wait, or give up.
    pub fn decide(&mut self, now_ns: u64) -> RestartDecision {
        let window = ms(self.limits.window_ms);
        while self
            .recent
            .front()
            .is_some_and(|&t| now_ns.saturating_sub(t) >= window)
        {
            self.recent.pop_front();
        }
        let so_far = self.recent.len() as u32;
        if so_far >= self.limits.max_restarts {
            return RestartDecision::GiveUp {
                restarts_in_window: so_far,
            };
        }
        self.recent.push_back(now_ns);
        RestartDecision::After {
            delay_ns: backoff_ns(&self.limits, so_far),
            count: so_far + 1,
        }
    }

    /// Restarts counted in the window as of the last decision.
    pub fn restarts_in_window(&self) -> u32 {
        self.recent.len() as u32
    }
}

/// The delay before restart number `previous + 1`: the initial backoff doubled `previous` times,
/// capped.
pub fn backoff_ns(limits: &RestartLimits, previous: u32) -> u64 {
    let doubled =
        ms(limits.backoff_initial_ms).saturating_mul(1u64.checked_shl(previous).unwrap_or(u64::MAX));
    doubled.min(ms(limits.backoff_max_ms))
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: u64 = 1_000_000_000;

    fn limits(max_restarts: u32, window_ms: u64) -> RestartLimits {
        RestartLimits {
            backoff_initial_ms: 20,
            backoff_max_ms: 200,
            max_restarts,
            window_ms,
        }
    }

    #[test]
    fn the_policy_decides_which_endings_restart() {
        use RestartPolicy::*;
        let clean = Ended::Exited(0);
        for failure in [
            Ended::Exited(1),
            Ended::Signalled(9),
            Ended::Vanished,
            Ended::FailedToStart,
        ] {
            assert!(policy_restarts(OnFailure, failure) && policy_restarts(Always, failure));
            assert!(!policy_restarts(Never, failure));
        }
        assert!(!policy_restarts(OnFailure, clean));
        assert!(policy_restarts(Always, clean));
        assert!(!policy_restarts(Never, clean));
    }

    #[test]
    fn backoff_doubles_up_to_its_cap() {
        let l = limits(100, 60_000);
        let delays: Vec<u64> = (0..6).map(|n| backoff_ns(&l, n) / 1_000_000).collect();
        assert_eq!(delays, [20, 40, 80, 160, 200, 200]);
        assert_eq!(backoff_ns(&l, 200), 200_000_000, "no overflow for absurd counts");
    }

    #[test]
    fn gives_up_after_the_limit_within_the_window() {
        let mut t = RestartTracker::new(limits(3, 10_000));
        let got: Vec<_> = (0..4).map(|i| t.decide(i * S)).collect();
        assert_eq!(
            got,
            [
                RestartDecision::After {
                    delay_ns: 20_000_000,
                    count: 1
                },
                RestartDecision::After {
                    delay_ns: 40_000_000,
                    count: 2
                },
                RestartDecision::After {
                    delay_ns: 80_000_000,
                    count: 3
                },
                RestartDecision::GiveUp {
                    restarts_in_window: 3
                },
            ]
        );
    }

    #[test]
    fn a_process_that_stays_up_for_a_window_starts_again_from_the_initial_backoff() {
        let mut t = RestartTracker::new(limits(2, 1_000));
        assert!(matches!(t.decide(0), RestartDecision::After { count: 1, .. }));
        assert!(matches!(t.decide(S / 2), RestartDecision::After { count: 2, .. }));
        // 0.9 s later the first restart has left the window, the second has not.
        assert_eq!(
            t.decide(S * 14 / 10),
            RestartDecision::After {
                delay_ns: 40_000_000,
                count: 2
            }
        );
        // Long after, both are gone: the first backoff again.
        assert_eq!(
            t.decide(10 * S),
            RestartDecision::After {
                delay_ns: 20_000_000,
                count: 1
            }
        );
    }

    #[test]
    fn zero_restarts_allowed_gives_up_at_once() {
        let mut t = RestartTracker::new(limits(0, 1_000));
        assert_eq!(
            t.decide(0),
            RestartDecision::GiveUp {
                restarts_in_window: 0
            }
        );
    }
}
