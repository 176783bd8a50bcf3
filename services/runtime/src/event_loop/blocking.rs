//! Waiting in a WaitSet: the process sleeps until an input's notification or fd, an input's
//! deadline, or a timer wakes it. With a spin window it also polls its inputs for that long after
//! each wake-up, and from that long before a periodic input's next sample is due
//! ([`Anticipation`]), so neither the answer to its own output nor its periodic trigger needs a
//! wake-up from idle.

use std::cell::{Cell, RefCell};
use std::time::Duration;

use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use tracing::{debug, info};

use super::anticipate::{Anticipation, Next};
use super::timer_fd::TimerFd;
use super::{Dispatch, Exit, Flow, InputId, Wake, spinning};
use crate::{Input, Runtime, RuntimeError, clock};

pub(super) fn run(
    rt: &Runtime,
    inputs: &[&dyn Input],
    timers: &[Duration],
    dispatch: &Dispatch<'_>,
    spin_window: Option<Duration>,
) -> anyhow::Result<Exit> {
    let ws_err = |e: String| RuntimeError::WaitSet(e);
    let waitset = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .map_err(|e| ws_err(format!("{e:?}")))?;
    let mut input_guards = Vec::with_capacity(inputs.len());
    for input in inputs {
        let guard = match input.deadline() {
            Some(d) => waitset.attach_deadline(input.waitable(), clock::real_duration(d)),
            None => waitset.attach_notification(input.waitable()),
        }
        .map_err(|e| ws_err(format!("attaching {}: {e:?}", input.name())))?;
        input_guards.push(guard);
    }
    // The process's own timers on timerfds (exact); heartbeat and latency on WaitSet intervals,
    // for which a millisecond does not matter.
    let timer_fds = timers
        .iter()
        .map(|t| {
            let fd = TimerFd::new()?;
            fd.arm_every(clock::real_duration(*t).as_nanos() as u64);
            Ok(fd)
        })
        .collect::<std::io::Result<Vec<_>>>()?;
    let mut timer_guards = Vec::with_capacity(timers.len());
    for fd in &timer_fds {
        timer_guards.push(
            waitset
                .attach_notification(&fd.waitable)
                .map_err(|e| ws_err(format!("timer: {e:?}")))?,
        );
    }
    let heartbeat = waitset
        .attach_interval(clock::real_duration(rt.options.heartbeat_period))
        .map_err(|e| ws_err(format!("heartbeat timer: {e:?}")))?;
    let latency = waitset
        .attach_interval(clock::real_duration(rt.options.latency_period))
        .map_err(|e| ws_err(format!("latency timer: {e:?}")))?;

    let spin_timer = spin_window.map(|_| TimerFd::new()).transpose()?;
    let spin_guard = match &spin_timer {
        Some(t) => Some(
            waitset
                .attach_notification(&t.waitable)
                .map_err(|e| ws_err(format!("spin timer: {e:?}")))?,
        ),
        None => None,
    };
    let lead_ns = spin_window.map_or(0, |w| w.as_nanos() as u64);
    let anticipation = RefCell::new(Anticipation::new(inputs.len(), lead_ns));
    let arrived = |i: usize| {
        if spin_window.is_some() {
            anticipation
                .borrow_mut()
                .arrived(i, clock::machine_monotonic_ns());
        }
    };
    // Shared with the callback, which the loop below hands to the WaitSet more than once.
    let failure: RefCell<Option<anyhow::Error>> = RefCell::new(None);
    let stopped = Cell::new(false);
    // Set by any wake-up that is not an input's notification: then every input is looked at.
    let sweep = Cell::new(false);
    let mut on_wake = |id: WaitSetAttachmentId<ipc::Service>| {
        let wake = if let Some(i) = input_guards.iter().position(|g| id.has_event_from(g)) {
            if let Err(e) = inputs[i].clear_wake() {
                *failure.borrow_mut() = Some(ws_err(format!("input {}: {e}", inputs[i].name())).into());
                return CallbackProgression::Stop;
            }
            // After a spin window the data that notified may be taken already.
            let fresh = spin_window.is_none() || inputs[i].has_data();
            if fresh {
                arrived(i);
            }
            fresh.then_some(Wake::Data(InputId::of(inputs[i])))
        } else if let Some(i) = input_guards.iter().position(|g| id.has_missed_deadline(g)) {
            sweep.set(true);
            rt.telemetry.borrow_mut().deadline_misses += 1;
            debug!(input = inputs[i].name(), "input deadline missed");
            Some(Wake::Deadline(InputId::of(inputs[i])))
        } else if let Some(i) = timer_guards.iter().position(|g| id.has_event_from(g)) {
            sweep.set(true);
            timer_fds[i].clear();
            Some(Wake::Timer(i))
        } else if let (Some(g), Some(t)) = (&spin_guard, &spin_timer)
            && id.has_event_from(g)
        {
            // Time to poll for an expected sample: the spin after this wait does it.
            t.clear();
            None
        } else {
            sweep.set(true);
            let outcome = if id.has_event_from(&heartbeat) {
                rt.publish_heartbeat()
            } else if id.has_event_from(&latency) {
                rt.publish_latency()
            } else {
                Ok(())
            };
            if let Err(e) = outcome {
                *failure.borrow_mut() = Some(e.into());
                return CallbackProgression::Stop;
            }
            None
        };
        match wake.map(dispatch) {
            None | Some(Ok(Flow::Continue)) => CallbackProgression::Continue,
            Some(Ok(Flow::Stop)) => {
                stopped.set(true);
                CallbackProgression::Stop
            }
            Some(Err(e)) => {
                *failure.borrow_mut() = Some(e);
                CallbackProgression::Stop
            }
        }
    };
    loop {
        let now = clock::machine_monotonic_ns();
        let next = match spin_window {
            Some(_) => anticipation.borrow().next(now),
            None => Next::Sleep,
        };
        if let Some(t) = &spin_timer {
            t.arm_at(match next {
                Next::SleepAtMost(ns) => now + ns,
                Next::Sleep | Next::Spin => 0,
            });
        }
        let result = match next {
            Next::Sleep | Next::SleepAtMost(_) => waitset.wait_and_process_once(&mut on_wake),
            // Timers and deadlines first, without sleeping.
            Next::Spin => waitset.wait_and_process_once_with_timeout(&mut on_wake, Duration::ZERO),
        };
        if let Some(e) = failure.borrow_mut().take() {
            return Err(e);
        }
        if stopped.get() {
            return Ok(Exit::Stopped);
        }
        match result.map_err(|e| ws_err(format!("{e:?}")))? {
            WaitSetRunResult::TerminationRequest => {
                info!(process = rt.name(), "termination requested");
                return Ok(Exit::Signal);
            }
            // Any other signal (SIGCONT after a SIGSTOP, SIGCHLD, ...) only interrupted the wait.
            WaitSetRunResult::Interrupt => {
                debug!(process = rt.name(), "wait interrupted; resuming");
                continue;
            }
            WaitSetRunResult::AllEventsHandled => {}
            other => return Err(ws_err(format!("wait ended unexpectedly: {other:?}")).into()),
        }
        if sweep.replace(false)
            && let Some(exit) = recover_unnotified(rt, inputs, dispatch)?
        {
            return Ok(exit);
        }
        if let Some(window) = spin_window
            && let Some(exit) = spinning::poll_for(rt, inputs, dispatch, window, &mut |i| arrived(i))?
        {
            return Ok(exit);
        }
    }
}

/// Data that no notification announced: taken now, and counted (`notifications_lost`).
///
/// iceoryx2 0.10 loses a wake-up for good in one interleaving: a notifier that moves the
/// listener's state from idle to notified while the listener drains (state back to idle, then the
/// socket emptied, the new datagram with it) leaves it "notified" with nothing to wake on, and
/// every later notifier skips its datagram. A simulated CAN bus stopped receiving that way (its
/// drives answered nothing and faulted on the master's heartbeat, every frame on the topic). So
/// every wake-up that is not an input's (timers, deadlines, the heartbeat) looks at every input;
/// draining one that has data resets its state, and notifications flow again.
fn recover_unnotified(
    rt: &Runtime,
    inputs: &[&dyn Input],
    dispatch: &Dispatch<'_>,
) -> anyhow::Result<Option<Exit>> {
    spinning::poll_round(inputs, dispatch, &mut |i| {
        let input = inputs[i];
        input
            .clear_wake()
            .map_err(|e| RuntimeError::WaitSet(format!("input {}: {e}", input.name())))?;
        rt.telemetry.borrow_mut().count("notifications_lost", 1);
        debug!(input = input.name(), "data without a notification");
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use std::cell::Cell;
    use std::time::Duration;

    use shm_types::{GyroSample, topics};

    use crate::{Flow, Runtime, RuntimeOptions, Stamp, Wake, clock};

    #[test]
    fn data_whose_notification_was_lost_is_taken_at_the_next_timer() {
        let ipc = crate::iceoryx::test_ipc("sweep");
        {
            let rt = Runtime::start("sweep", &ipc, RuntimeOptions::default()).unwrap();
            let rx = rt.subscriber(&topics::GYRO, None).unwrap();
            let tx = rt.publisher(&topics::GYRO).unwrap();
            let (ticks, sent_at_tick, got_at_tick) = (Cell::new(0u32), Cell::new(0u32), Cell::new(0u32));
            rt.run(&[&rx], &[Duration::from_millis(5)], |wake| {
                match wake {
                    Wake::Data(_) => {
                        if let Some(s) = rx.receive()? {
                            assert_eq!(s.board_seq, 7);
                            got_at_tick.set(ticks.get());
                            return Ok(Flow::Stop);
                        }
                    }
                    Wake::Timer(_) => {
                        ticks.set(ticks.get() + 1);
                        if ticks.get() == 2 {
                            let g = GyroSample {
                                rates_rad_s: [0.0; 3],
                                board_seq: 7,
                                flags: 0,
                            };
                            tx.send_unannounced(Stamp::sensor(clock::monotonic_ns()), &g)?;
                            sent_at_tick.set(ticks.get());
                        }
                        if ticks.get() > 200 {
                            return Ok(Flow::Stop);
                        }
                    }
                    Wake::Deadline(_) => {}
                }
                Ok(Flow::Continue)
            })
            .unwrap();
            assert_eq!(sent_at_tick.get(), 2);
            assert_eq!(
                got_at_tick.get(),
                2,
                "taken right after the timer wake-up it was sent in, never notified"
            );
            assert_eq!(rt.telemetry().counter("notifications_lost"), 1);
        }
        let _ = crate::iceoryx::remove_prefix_leftovers(&ipc.prefix);
    }
}
