//! The lifecycle protocol between the supervisor and the processes it manages (estimator,
//! controller), and the process name the supervisor hands each process.
//!
//! The supervisor owns *when* a managed process acts: it configures it, activates it only once
//! what it depends on is healthy, and deactivates it at once when that is lost. A managed process
//! opens a [`LifecycleEndpoint`], puts it among the inputs of its run loop, and on each wake-up of
//! that input lets [`LifecycleEndpoint::serve`] hand it the commands addressed to it; it answers
//! each with its new [`ProcessState`], which the endpoint publishes as the response and also writes
//! into the process's heartbeat, so the supervisor sees the state even if a response is lost.
//!
//! ```ignore
//! let name = stair_runtime::process_name("controller");
//! let rt = Runtime::from_config(&name, &dir)?;
//! let lifecycle = LifecycleEndpoint::open(&rt)?;
//! rt.run(&[&lifecycle, &attitude], &[period], |wake| {
//!     if let Wake::Data(id) = wake && id.is(&lifecycle) {
//!         lifecycle.serve(|cmd| match cmd {
//!             LifecycleCommand::CONFIGURE => Transition::done(ProcessState::INACTIVE),
//!             LifecycleCommand::ACTIVATE => { controller.activate(); Transition::done(ProcessState::ACTIVE) }
//!             LifecycleCommand::DEACTIVATE => { controller.stop(); Transition::done(ProcessState::INACTIVE) }
//!             _ => { controller.reset(); Transition::done(ProcessState::INACTIVE) }
//!         })?;
//!     }
//!     Ok(Flow::Continue)
//! })?;
//! ```
//!
//! The supervisor retries a request (same `request_id`) until it is answered. The endpoint
//! therefore remembers its last answer and repeats it for a repeated id without calling the
//! process again: a retried RESET must not reset twice.
//!
//! This module also holds the supervisor's side of keeping the set's services alive
//! ([`ServiceHold`]): the supervisor creates every topic with the QoS of `shm_types`, through the
//! same code the processes open them with, so the two can never disagree.

use std::any::Any;
use std::cell::Cell;
use std::time::Duration;

use shm_types::{FixedName, LifecycleCommand, LifecycleRequest, LifecycleResponse, Message, ProcessState};
use shm_types::{Topic, topics};

use crate::port::Waitable;
use crate::telemetry::SharedTelemetry;
use crate::{Input, Publisher, Runtime, RuntimeError, Stamp, Subscriber, clock};

/// Environment variable through which the supervisor tells a process its name in the set (one
/// executable can run under several names: `acq-can`, `acq-laser`, ...).
pub const PROCESS_NAME_ENV: &str = "STAIR_PROCESS_NAME";

/// The process's name: `$STAIR_PROCESS_NAME` when the supervisor set it, else `default` (the name
/// the binary uses when started by hand).
pub fn process_name(default: &str) -> String {
    match std::env::var(PROCESS_NAME_ENV) {
        Ok(name) if !name.is_empty() => name,
        _ => default.to_string(),
    }
}

/// A managed process's answer to one command: the state it is in afterwards, and whether it
/// carried the command out (a controller may refuse ACTIVATE while it has no valid input).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Transition {
    pub state: ProcessState,
    pub accepted: bool,
}

impl Transition {
    /// The command was carried out; the process is now in `state`.
    pub fn done(state: ProcessState) -> Self {
        Self {
            state,
            accepted: true,
        }
    }

    /// The command was refused; the process stays in `state`.
    pub fn refused(state: ProcessState) -> Self {
        Self {
            state,
            accepted: false,
        }
    }
}

/// A managed process's end of the lifecycle protocol: receives the supervisor's requests for this
/// process, hands them to the process and publishes its answers.
pub struct LifecycleEndpoint {
    name: FixedName,
    requests: Subscriber<LifecycleRequest>,
    responses: Publisher<LifecycleResponse>,
    telemetry: SharedTelemetry,
    /// The last request handled and its answer, repeated for a retried request.
    last: Cell<Option<(u64, Transition)>>,
}

impl core::fmt::Debug for LifecycleEndpoint {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("LifecycleEndpoint")
            .field("name", &self.name)
            .field("last", &self.last.get())
            .finish()
    }
}

impl LifecycleEndpoint {
    /// Subscribe to the supervisor's requests under the runtime's process name.
    pub fn open(rt: &Runtime) -> Result<Self, RuntimeError> {
        Ok(Self {
            name: FixedName::new(rt.name()),
            requests: rt.subscriber(&topics::LIFECYCLE_REQUEST, None)?,
            responses: rt.publisher(&topics::LIFECYCLE_RESPONSE)?,
            telemetry: rt.telemetry.clone(),
            last: Cell::new(None),
        })
    }

    /// [`serve`](Self::serve) with the usual meaning of the commands for a process that computes all
    /// along and acts only while active: ACTIVATE sets `active`, DEACTIVATE and CONFIGURE clear it,
    /// RESET clears it and calls `reset` (drop all state).
    pub fn serve_standard(&self, active: &mut bool, mut reset: impl FnMut()) -> Result<usize, RuntimeError> {
        self.serve(|cmd| {
            *active = cmd == LifecycleCommand::ACTIVATE;
            if cmd == LifecycleCommand::RESET {
                reset();
            }
            Transition::done(if *active {
                ProcessState::ACTIVE
            } else {
                ProcessState::INACTIVE
            })
        })
    }

    /// Handle every queued request addressed to this process: `handle` carries out the command and
    /// returns the process's new state, which is answered and set as the heartbeat's state.
    /// Requests for other processes are skipped. Returns the number of requests answered.
    pub fn serve(
        &self,
        mut handle: impl FnMut(LifecycleCommand) -> Transition,
    ) -> Result<usize, RuntimeError> {
        let mut answered = 0;
        while let Some(request) = self.requests.receive()? {
            if request.target != self.name {
                continue;
            }
            let transition = match self.last.get() {
                Some((id, t)) if id == request.request_id => t,
                _ => {
                    let t = if is_known(request.command) {
                        handle(request.command)
                    } else {
                        let mut tel = self.telemetry.borrow_mut();
                        tel.reject("lifecycle_unknown_command");
                        Transition::refused(tel.state)
                    };
                    self.last.set(Some((request.request_id, t)));
                    t
                }
            };
            self.telemetry.borrow_mut().state = transition.state;
            self.answer(request.request_id, transition)?;
            answered += 1;
        }
        Ok(answered)
    }

    fn answer(&self, request_id: u64, t: Transition) -> Result<(), RuntimeError> {
        let mut response = LifecycleResponse::zeroed();
        response.process = self.name;
        response.request_id = request_id;
        response.state = t.state;
        response.accepted = u8::from(t.accepted);
        self.responses
            .send(Stamp::sensor(clock::monotonic_ns()), &response)
    }
}

fn is_known(c: LifecycleCommand) -> bool {
    [
        LifecycleCommand::CONFIGURE,
        LifecycleCommand::ACTIVATE,
        LifecycleCommand::DEACTIVATE,
        LifecycleCommand::RESET,
    ]
    .contains(&c)
}

impl Input for LifecycleEndpoint {
    fn name(&self) -> &str {
        self.requests.name()
    }
    fn waitable(&self) -> &dyn Waitable {
        self.requests.waitable()
    }
    fn clear_wake(&self) -> Result<(), String> {
        self.requests.clear_wake()
    }
    fn has_data(&self) -> bool {
        self.requests.has_data()
    }
    fn deadline(&self) -> Option<Duration> {
        None
    }
    fn connect_publishers(&self) {
        self.requests.connect_publishers()
    }
}

/// Services kept open by the supervisor for as long as it runs.
///
/// An iceoryx2 service lives while some node holds it; whoever creates it fixes its sizes. The
/// supervisor creates every topic (data and event service) with the topic's QoS and holds them, so
/// a restarted process always reopens what it had and `control/tracks` keeps `max_publishers = 1`
/// whoever opens it first.
#[derive(Default)]
pub struct ServiceHold {
    held: Vec<(&'static str, Box<dyn Any>)>,
}

impl core::fmt::Debug for ServiceHold {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_list().entries(self.held.iter().map(|h| h.0)).finish()
    }
}

impl ServiceHold {
    pub fn new() -> Self {
        Self::default()
    }

    /// Open or create `topic`'s data and event services on the runtime's node and keep them open.
    pub fn hold<T: Message>(&mut self, rt: &Runtime, topic: &Topic<T>) -> Result<(), RuntimeError> {
        let services = crate::port::open_topic(rt.node(), topic)?;
        self.held.push((topic.name, Box::new(services)));
        Ok(())
    }

    /// Keep any other iceoryx2 object open (the estimator's checkpoint blackboard).
    pub fn hold_other(&mut self, name: &'static str, object: impl Any) {
        self.held.push((name, Box::new(object)));
    }

    /// The names of the services held, in creation order.
    pub fn names(&self) -> impl Iterator<Item = &'static str> + '_ {
        self.held.iter().map(|h| h.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn process_name_falls_back_to_the_default() {
        // The variable is not set by the test harness.
        if std::env::var_os(PROCESS_NAME_ENV).is_none() {
            assert_eq!(process_name("estimator"), "estimator");
        }
    }

    /// A supervisor and a managed process as two nodes of this test process, in a namespace of
    /// their own.
    #[test]
    fn requests_are_answered_once_and_retries_replayed() {
        let ipc = crate::iceoryx::test_ipc("lc");
        {
            let managed = Runtime::start("ctl", &ipc, crate::RuntimeOptions::default()).unwrap();
            let endpoint = LifecycleEndpoint::open(&managed).unwrap();
            let sup = Runtime::start("sup", &ipc, crate::RuntimeOptions::default()).unwrap();
            let requests = sup.publisher(&topics::LIFECYCLE_REQUEST).unwrap();
            let responses = sup.subscriber(&topics::LIFECYCLE_RESPONSE, None).unwrap();
            let send = |target: &str, id: u64, command: LifecycleCommand| {
                let mut r = LifecycleRequest::zeroed();
                r.target = FixedName::new(target);
                r.request_id = id;
                r.command = command;
                requests.send(Stamp::sensor(clock::monotonic_ns()), &r).unwrap();
            };
            send("ctl", 7, LifecycleCommand::CONFIGURE);
            send("other", 8, LifecycleCommand::ACTIVATE);
            send("ctl", 9, LifecycleCommand::RESET);
            send("ctl", 9, LifecycleCommand::RESET);
            send("ctl", 10, LifecycleCommand(42));
            let mut calls = Vec::new();
            let answered = endpoint
                .serve(|c| {
                    calls.push(c);
                    Transition::done(ProcessState::INACTIVE)
                })
                .unwrap();
            assert_eq!(answered, 4, "the request for another process is skipped");
            assert_eq!(
                calls,
                [LifecycleCommand::CONFIGURE, LifecycleCommand::RESET],
                "a retried id is not handled twice; an unknown command is not handled"
            );
            let mut got = Vec::new();
            while let Some(r) = responses.receive().unwrap() {
                got.push((r.process.as_str().to_string(), r.request_id, r.state, r.accepted));
            }
            let inactive = ProcessState::INACTIVE;
            assert_eq!(
                got,
                [
                    ("ctl".to_string(), 7, inactive, 1),
                    ("ctl".to_string(), 9, inactive, 1),
                    ("ctl".to_string(), 9, inactive, 1),
                    ("ctl".to_string(), 10, inactive, 0),
                ]
            );
            assert_eq!(managed.state(), inactive, "the heartbeat carries the new state");
            assert_eq!(managed.telemetry().rejected, 1);
        }
        let _ = crate::iceoryx::remove_prefix_leftovers(&ipc.prefix);
    }

    #[test]
    fn only_the_four_commands_are_known() {
        assert!(is_known(LifecycleCommand::RESET));
        assert!(!is_known(LifecycleCommand(4)));
        assert!(!is_known(LifecycleCommand(255)));
    }
}
