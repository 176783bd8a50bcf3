//! The supervisor's view of one managed process's lifecycle: the state it is in, the command that
//! moves it towards the state the supervisor wants, and the request in flight with its retries.
//!
//! The state is learnt from two sources, the answers to requests and the process's heartbeats; the
//! newer one (by its publish time) wins, so a heartbeat sent just before a command was carried out
//! cannot undo what the answer reported.
//!
//! Besides the state it is moved towards, a process can be asked for one RESET (an operator's
//! CLIMB starts the controller's sequence over): sent once nothing else is in flight and the
//! process is configured, retried with its id until answered, never countermanded (its answer
//! leaves the process inactive either way).

use shm_types::{LifecycleCommand, ProcessState};

/// The state the supervisor wants a managed process in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Want {
    Inactive,
    Active,
}

/// A request to send: a new one, or a retry of one not yet answered (same id).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Request {
    pub request_id: u64,
    pub command: LifecycleCommand,
    pub retry: bool,
}

/// What an answer did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Answered {
    /// The command was carried out; the process is now in this state.
    Done(ProcessState),
    /// The process refused the command; it is asked again after the retry period.
    Refused(ProcessState),
    /// An answer to a request no longer in flight (replaced, or a duplicate): ignored.
    Stale,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct InFlight {
    request_id: u64,
    command: LifecycleCommand,
    sent_at: u64,
}

/// One managed process as the supervisor sees it.
#[derive(Debug, Clone)]
pub struct ManagedLifecycle {
    retry_ns: u64,
    observed: ProcessState,
    observed_at: u64,
    in_flight: Option<InFlight>,
    /// After a refusal, nothing is sent before this time.
    hold_until: u64,
    /// A RESET is asked for and not yet sent (or was refused, to be asked again).
    reset_wanted: bool,
}

impl ManagedLifecycle {
    pub fn new(retry_ns: u64) -> Self {
        Self {
            retry_ns,
            observed: ProcessState::STARTING,
            observed_at: 0,
            in_flight: None,
            hold_until: 0,
            reset_wanted: false,
        }
    }

    /// A new instance of the process (started, restarted, adopted): nothing is known of it, and a
    /// RESET asked of the previous one is forgotten (a new process starts from scratch anyway).
    pub fn reset(&mut self) {
        *self = Self::new(self.retry_ns);
    }

    /// Ask the process for one RESET (drop its state and start over), sent by [`step`](Self::step)
    /// as soon as nothing else is in flight and the process is configured. Asking again before it
    /// was sent still sends one.
    pub fn request_reset(&mut self) {
        self.reset_wanted = true;
    }

    /// A RESET is asked for and not yet answered.
    pub fn reset_pending(&self) -> bool {
        self.reset_wanted || self.in_flight_command() == Some(LifecycleCommand::RESET)
    }

    pub fn observed(&self) -> ProcessState {
        self.observed
    }

    /// The command of the request in flight, if any.
    pub fn in_flight_command(&self) -> Option<LifecycleCommand> {
        self.in_flight.map(|f| f.command)
    }

    /// Active and not being deactivated or reset: what the drive permit requires of the controller.
    pub fn is_active(&self) -> bool {
        self.observed == ProcessState::ACTIVE
            && !self.reset_pending()
            && self
                .in_flight
                .is_none_or(|f| f.command != LifecycleCommand::DEACTIVATE)
    }

    /// Running its algorithm, possibly degraded: what the chain requires of the estimator (its
    /// attitude status says how good the output is).
    pub fn is_running_active(&self) -> bool {
        matches!(self.observed, ProcessState::ACTIVE | ProcessState::DEGRADED)
    }

    /// The state reported by a heartbeat published at `at_ns`.
    pub fn observe(&mut self, state: ProcessState, at_ns: u64) {
        if at_ns >= self.observed_at {
            self.observed = state;
            self.observed_at = at_ns;
        }
    }

    /// An answer, published at `at_ns`, received at `now_ns`.
    pub fn answer(
        &mut self,
        request_id: u64,
        state: ProcessState,
        accepted: bool,
        at_ns: u64,
        now_ns: u64,
    ) -> Answered {
        let Some(f) = self.in_flight.filter(|f| f.request_id == request_id) else {
            return Answered::Stale;
        };
        self.in_flight = None;
        self.observe(state, at_ns);
        if accepted {
            Answered::Done(state)
        } else {
            self.hold_until = now_ns + self.retry_ns;
            // A refused RESET is asked for again (with a new id) after the retry period.
            self.reset_wanted |= f.command == LifecycleCommand::RESET;
            Answered::Refused(state)
        }
    }

    /// The request to send now to move the process towards `want`, if any. `next_id` hands out
    /// request ids unique across the supervisor's lifetime.
    pub fn step(&mut self, want: Want, now_ns: u64, next_id: &mut u64) -> Option<Request> {
        // A RESET in flight is only retried: its answer leaves the process inactive, whatever is
        // wanted now, and what is wanted next follows from that answer.
        if let Some(f) = self.in_flight.filter(|f| f.command == LifecycleCommand::RESET) {
            return self.retry_if_due(f, now_ns);
        }
        let configured = matches!(
            self.observed,
            ProcessState::INACTIVE | ProcessState::ACTIVE | ProcessState::DEGRADED
        );
        if self.reset_wanted && configured && self.in_flight.is_none() && now_ns >= self.hold_until {
            self.reset_wanted = false;
            return Some(self.send(LifecycleCommand::RESET, now_ns, next_id));
        }
        let mut wanted = command_towards(self.observed, want);
        // An activation still in flight must be countermanded, not merely forgotten: the process
        // may carry it out after we stopped wanting it.
        if want == Want::Inactive
            && self
                .in_flight
                .is_some_and(|f| f.command == LifecycleCommand::ACTIVATE)
        {
            wanted = Some(LifecycleCommand::DEACTIVATE);
        }
        match (self.in_flight, wanted) {
            (Some(f), Some(c)) if f.command != c => Some(self.send(c, now_ns, next_id)),
            // In flight and still wanted (or already reached as far as heartbeats tell): retried
            // until answered.
            (Some(f), _) => self.retry_if_due(f, now_ns),
            (None, Some(c)) if now_ns >= self.hold_until => Some(self.send(c, now_ns, next_id)),
            (None, _) => None,
        }
    }

    /// The request in flight again once the retry period has passed, with the same id so the
    /// process does not carry it out twice (it replays its answer to a repeated id).
    fn retry_if_due(&mut self, f: InFlight, now_ns: u64) -> Option<Request> {
        (now_ns.saturating_sub(f.sent_at) >= self.retry_ns).then(|| {
            self.in_flight = Some(InFlight { sent_at: now_ns, ..f });
            Request {
                request_id: f.request_id,
                command: f.command,
                retry: true,
            }
        })
    }

    fn send(&mut self, command: LifecycleCommand, now_ns: u64, next_id: &mut u64) -> Request {
        *next_id += 1;
        self.in_flight = Some(InFlight {
            request_id: *next_id,
            command,
            sent_at: now_ns,
        });
        Request {
            request_id: *next_id,
            command,
            retry: false,
        }
    }
}

/// The one command that moves a process in `observed` towards `want`.
pub fn command_towards(observed: ProcessState, want: Want) -> Option<LifecycleCommand> {
    match (observed, want) {
        (ProcessState::STARTING, _) => Some(LifecycleCommand::CONFIGURE),
        (ProcessState::INACTIVE, Want::Active) => Some(LifecycleCommand::ACTIVATE),
        (ProcessState::ACTIVE | ProcessState::DEGRADED, Want::Inactive) => Some(LifecycleCommand::DEACTIVATE),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn managed() -> (ManagedLifecycle, u64) {
        (ManagedLifecycle::new(100 * MS), 1000)
    }

    #[test]
    fn configures_then_activates_one_request_at_a_time() {
        let (mut m, mut id) = managed();
        let r = m.step(Want::Active, 0, &mut id).unwrap();
        assert_eq!((r.command, r.retry), (LifecycleCommand::CONFIGURE, false));
        assert_eq!(m.step(Want::Active, MS, &mut id), None, "one in flight");
        assert_eq!(
            m.answer(r.request_id, ProcessState::INACTIVE, true, 2 * MS, 2 * MS),
            Answered::Done(ProcessState::INACTIVE)
        );
        let a = m.step(Want::Active, 3 * MS, &mut id).unwrap();
        assert_eq!(a.command, LifecycleCommand::ACTIVATE);
        assert_ne!(a.request_id, r.request_id);
        m.answer(a.request_id, ProcessState::ACTIVE, true, 4 * MS, 4 * MS);
        assert!(m.is_active());
        assert_eq!(m.step(Want::Active, 5 * MS, &mut id), None, "nothing left to do");
    }

    #[test]
    fn an_unanswered_request_is_retried_with_the_same_id() {
        let (mut m, mut id) = managed();
        let r = m.step(Want::Active, 0, &mut id).unwrap();
        assert_eq!(m.step(Want::Active, 99 * MS, &mut id), None);
        let again = m.step(Want::Active, 100 * MS, &mut id).unwrap();
        assert_eq!((again.request_id, again.retry), (r.request_id, true));
        assert_eq!(
            m.step(Want::Active, 150 * MS, &mut id),
            None,
            "the retry period restarts"
        );
        assert!(m.step(Want::Active, 200 * MS, &mut id).is_some());
    }

    #[test]
    fn a_pending_activation_is_countermanded_when_no_longer_wanted() {
        let (mut m, mut id) = managed();
        m.observe(ProcessState::INACTIVE, 1);
        let a = m.step(Want::Active, 0, &mut id).unwrap();
        assert_eq!(a.command, LifecycleCommand::ACTIVATE);
        let d = m.step(Want::Inactive, MS, &mut id).unwrap();
        assert_eq!((d.command, d.retry), (LifecycleCommand::DEACTIVATE, false));
        // The late answer to the activation is stale; the process's own heartbeat then shows it
        // active, and the deactivation (still in flight) is retried until answered.
        assert_eq!(
            m.answer(a.request_id, ProcessState::ACTIVE, true, 2 * MS, 2 * MS),
            Answered::Stale
        );
        m.observe(ProcessState::ACTIVE, 3 * MS);
        assert!(
            !m.is_active(),
            "a deactivation in flight means not active for the permit"
        );
        let retry = m.step(Want::Inactive, 200 * MS, &mut id).unwrap();
        assert_eq!((retry.request_id, retry.retry), (d.request_id, true));
        m.answer(d.request_id, ProcessState::INACTIVE, true, 201 * MS, 201 * MS);
        assert_eq!(m.observed(), ProcessState::INACTIVE);
        assert_eq!(m.step(Want::Inactive, 300 * MS, &mut id), None);
    }

    #[test]
    fn an_older_heartbeat_does_not_undo_a_newer_answer() {
        let (mut m, mut id) = managed();
        m.observe(ProcessState::INACTIVE, 10);
        let a = m.step(Want::Active, 20, &mut id).unwrap();
        m.answer(a.request_id, ProcessState::ACTIVE, true, 30, 31);
        m.observe(ProcessState::INACTIVE, 25); // published before the answer, received after it
        assert_eq!(m.observed(), ProcessState::ACTIVE);
        m.observe(ProcessState::DEGRADED, 40);
        assert!(m.is_running_active() && !m.is_active());
    }

    #[test]
    fn a_refused_command_is_asked_again_after_the_retry_period_with_a_new_id() {
        let (mut m, mut id) = managed();
        m.observe(ProcessState::INACTIVE, 1);
        let a = m.step(Want::Active, 0, &mut id).unwrap();
        assert_eq!(
            m.answer(a.request_id, ProcessState::INACTIVE, false, MS, MS),
            Answered::Refused(ProcessState::INACTIVE)
        );
        assert_eq!(m.step(Want::Active, 50 * MS, &mut id), None);
        let b = m.step(Want::Active, 101 * MS, &mut id).unwrap();
        assert_eq!(b.command, LifecycleCommand::ACTIVATE);
        assert!(b.request_id > a.request_id && !b.retry);
    }

    #[test]
    fn a_new_instance_starts_from_scratch() {
        let (mut m, mut id) = managed();
        m.observe(ProcessState::ACTIVE, 5);
        m.reset();
        assert_eq!(m.observed(), ProcessState::STARTING);
        assert_eq!(
            m.step(Want::Inactive, 0, &mut id).unwrap().command,
            LifecycleCommand::CONFIGURE
        );
    }

    #[test]
    fn a_reset_waits_for_the_request_in_flight_and_is_retried_with_its_id() {
        let (mut m, mut id) = managed();
        m.observe(ProcessState::INACTIVE, 1);
        let a = m.step(Want::Active, 0, &mut id).unwrap();
        assert_eq!(a.command, LifecycleCommand::ACTIVATE);
        m.request_reset();
        assert!(m.reset_pending());
        assert_eq!(
            m.step(Want::Active, MS, &mut id),
            None,
            "the activation is in flight"
        );
        m.answer(a.request_id, ProcessState::ACTIVE, true, 2 * MS, 2 * MS);
        assert!(!m.is_active(), "a reset asked for: not active for the permit");
        let r = m.step(Want::Active, 3 * MS, &mut id).unwrap();
        assert_eq!((r.command, r.retry), (LifecycleCommand::RESET, false));
        assert!(!m.is_active(), "a reset in flight: not active for the permit");
        // Neither wanting the process inactive nor active countermands it: only retried.
        assert_eq!(m.step(Want::Inactive, 4 * MS, &mut id), None);
        let again = m.step(Want::Active, 103 * MS, &mut id).unwrap();
        assert_eq!(
            (again.request_id, again.command, again.retry),
            (r.request_id, LifecycleCommand::RESET, true)
        );
        m.answer(r.request_id, ProcessState::INACTIVE, true, 104 * MS, 104 * MS);
        assert!(!m.reset_pending());
        let b = m.step(Want::Active, 105 * MS, &mut id).unwrap();
        assert_eq!(b.command, LifecycleCommand::ACTIVATE, "then activated as usual");
        m.answer(b.request_id, ProcessState::ACTIVE, true, 106 * MS, 106 * MS);
        assert!(m.is_active());
        assert_eq!(m.step(Want::Active, 300 * MS, &mut id), None, "one reset only");
    }

    #[test]
    fn a_reset_is_sent_only_to_a_configured_process_and_asked_again_when_refused() {
        let (mut m, mut id) = managed();
        m.request_reset();
        let c = m.step(Want::Active, 0, &mut id).unwrap();
        assert_eq!(c.command, LifecycleCommand::CONFIGURE, "configured first");
        m.answer(c.request_id, ProcessState::INACTIVE, true, MS, MS);
        let r = m.step(Want::Active, 2 * MS, &mut id).unwrap();
        assert_eq!(r.command, LifecycleCommand::RESET);
        assert_eq!(
            m.answer(r.request_id, ProcessState::INACTIVE, false, 3 * MS, 3 * MS),
            Answered::Refused(ProcessState::INACTIVE)
        );
        assert!(m.reset_pending());
        assert_eq!(
            m.step(Want::Active, 50 * MS, &mut id),
            None,
            "the retry period first"
        );
        let again = m.step(Want::Active, 103 * MS, &mut id).unwrap();
        assert_eq!(again.command, LifecycleCommand::RESET);
        assert!(again.request_id > r.request_id && !again.retry);
        m.reset();
        assert!(!m.reset_pending(), "a new instance starts from scratch");
    }

    #[test]
    fn commands_follow_the_state_machine() {
        use LifecycleCommand as C;
        use ProcessState as S;
        assert_eq!(command_towards(S::STARTING, Want::Inactive), Some(C::CONFIGURE));
        assert_eq!(command_towards(S::INACTIVE, Want::Inactive), None);
        assert_eq!(command_towards(S::DEGRADED, Want::Inactive), Some(C::DEACTIVATE));
        assert_eq!(command_towards(S::ACTIVE, Want::Active), None);
        assert_eq!(command_towards(S::STOPPING, Want::Active), None);
        assert_eq!(command_towards(ProcessState(77), Want::Active), None);
    }
}
