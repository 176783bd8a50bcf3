//! Waiting by polling: every input is checked in shared memory (or with one `poll` for an fd), and
//! the core is yielded between rounds, so the processes pinned to one core take turns and a hop
//! between them costs a context switch, not a wake-up from idle.
//!
//! A spinning process keeps every promise a blocked one does: its timers fire, its heartbeat and
//! latency snapshots go out, a silent input's deadline is reported (at most one round late), and
//! SIGINT/SIGTERM end it, so the supervisor sees a stalled spinner as fast as a stalled sleeper.
//! It never drains its listeners: a publisher whose reader is still notified skips the
//! notification's syscall, which is much of what spinning saves.

use std::time::Duration;

use iceoryx2_bb_posix::signal::SignalHandler;
use tracing::{debug, info};

use super::turns::TurnOrder;
use super::{Dispatch, Exit, Flow, InputId, Wake};
use crate::{Input, Runtime, clock};

/// Give the core to the next process of its run queue (returns at once when there is none).
fn yield_core() {
    // SAFETY: sched_yield takes no arguments and cannot fail on Linux.
    unsafe {
        libc::sched_yield();
    }
}

/// Sleep briefly, so that the scheduler queues this spinner again, just before whichever process
/// of its core runs when it wakes: its place in the core's round is wrong (`turns`).
fn requeue(rt: &Runtime, late_input: &str) {
    rt.telemetry.borrow_mut().count("turn_moves", 1);
    debug!(
        input = late_input,
        "two turns behind its input: moving in the core's round"
    );
    std::thread::sleep(REQUEUE_SLEEP);
}

/// Long enough to be a real sleep, short enough to cost the chain at most one sample's latency.
const REQUEUE_SLEEP: Duration = Duration::from_micros(30);

/// One round over the inputs: dispatch each that has data, `on_data(i)` just before. `Some(exit)`
/// when the handler stopped.
pub(super) fn poll_round(
    inputs: &[&dyn Input],
    dispatch: &Dispatch<'_>,
    on_data: &mut impl FnMut(usize) -> anyhow::Result<()>,
) -> anyhow::Result<Option<Exit>> {
    for (i, input) in inputs.iter().enumerate() {
        if input.has_data() {
            on_data(i)?;
            if dispatch(Wake::Data(InputId::of(*input)))? == Flow::Stop {
                return Ok(Some(Exit::Stopped));
            }
        }
    }
    Ok(None)
}

/// After a wake-up: poll the inputs for `window` (machine time), then return to the WaitSet;
/// `on_data(i)` for each input that had data. `Some(exit)` when the handler stopped or a
/// termination signal came.
pub(super) fn poll_for(
    rt: &Runtime,
    inputs: &[&dyn Input],
    dispatch: &Dispatch<'_>,
    window: Duration,
    on_data: &mut dyn FnMut(usize),
) -> anyhow::Result<Option<Exit>> {
    let end = clock::machine_monotonic_ns() + window.as_nanos() as u64;
    loop {
        if SignalHandler::termination_requested() {
            info!(process = rt.name(), "termination requested");
            return Ok(Some(Exit::Signal));
        }
        let mut any = false;
        let found = poll_round(inputs, dispatch, &mut |i| {
            any = true;
            on_data(i);
            Ok(())
        })?;
        if let Some(exit) = found {
            return Ok(Some(exit));
        }
        if !any {
            if clock::machine_monotonic_ns() >= end {
                return Ok(None);
            }
            rt.loan_ahead();
            yield_core();
        }
    }
}

/// A periodic duty kept by the clock (world time, like the WaitSet's intervals).
#[derive(Debug, Clone, Copy)]
struct Every {
    period_ns: u64,
    next_ns: u64,
}

impl Every {
    fn new(period: Duration, now: u64) -> Self {
        let period_ns = (period.as_nanos() as u64).max(1);
        Self {
            period_ns,
            next_ns: now + period_ns,
        }
    }

    /// Due at `now`? Then schedule the next one (one firing for any number of missed periods).
    fn due(&mut self, now: u64) -> bool {
        if now < self.next_ns {
            return false;
        }
        self.next_ns += self.period_ns;
        if self.next_ns <= now {
            self.next_ns = now + self.period_ns;
        }
        true
    }
}

/// An input's deadline: missed when neither data nor a report came for `deadline_ns`.
#[derive(Debug, Clone, Copy)]
struct Silence {
    deadline_ns: u64,
    since_ns: u64,
}

pub(super) fn run(
    rt: &Runtime,
    inputs: &[&dyn Input],
    timers: &[Duration],
    dispatch: &Dispatch<'_>,
) -> anyhow::Result<Exit> {
    let now = clock::monotonic_ns();
    let mut timers: Vec<Every> = timers.iter().map(|t| Every::new(*t, now)).collect();
    let mut heartbeat = Every::new(rt.options.heartbeat_period, now);
    let mut latency = Every::new(rt.options.latency_period, now);
    let mut silences: Vec<Option<Silence>> = inputs
        .iter()
        .map(|i| {
            i.deadline().map(|d| Silence {
                deadline_ns: d.as_nanos() as u64,
                since_ns: now,
            })
        })
        .collect();
    let mut turns = TurnOrder::new(inputs.len(), std::process::id());
    let mut previous_round_start = now;
    let mut duties_put_off = false;
    debug!(process = rt.name(), "spinning on {} inputs", inputs.len());
    for round in 0u64.. {
        // A signal's flag sits behind a mutex: looked at every few rounds (microseconds apart).
        if round % HOUSEKEEPING_ROUNDS == 0 && SignalHandler::termination_requested() {
            info!(process = rt.name(), "termination requested");
            return Ok(Exit::Signal);
        }
        let mut any = false;
        let round_start = clock::monotonic_ns();
        let round_ns = round_start.saturating_sub(previous_round_start);
        previous_round_start = round_start;
        // In the order given, up to the first input with data: its handler drains it and the core
        // goes to the stage next in turn, which waits for what it published, not for this
        // process to poll the rest (each poll looks at every publisher's queue). The rest is the
        // next round's, a turn later.
        for (i, input) in inputs.iter().enumerate() {
            if !input.has_data() {
                continue;
            }
            any = true;
            if let Some(s) = silences[i].as_mut() {
                s.since_ns = round_start;
            }
            if dispatch(Wake::Data(InputId::of(*input)))? == Flow::Stop {
                return Ok(Exit::Stopped);
            }
            let waited = rt.telemetry.borrow().cycle_newest_wait_ns;
            if let Some(waited) = waited
                && turns.observe(i, waited, round_ns)
            {
                requeue(rt, inputs[i].name());
            }
            break;
        }
        // What this round published is the next stage's to take: the clock's duties wait a
        // round, unless the last round put them off already (then data every round still
        // leaves them every other one).
        if any && !duties_put_off {
            duties_put_off = true;
            yield_core();
            continue;
        }
        duties_put_off = false;
        let now = clock::monotonic_ns();
        for (i, t) in timers.iter_mut().enumerate() {
            if t.due(now) && dispatch(Wake::Timer(i))? == Flow::Stop {
                return Ok(Exit::Stopped);
            }
        }
        for (i, s) in silences.iter_mut().enumerate() {
            if let Some(s) = s
                && now.saturating_sub(s.since_ns) >= s.deadline_ns
            {
                // Reported again after each further deadline of silence, as the WaitSet does.
                s.since_ns = now;
                rt.telemetry.borrow_mut().deadline_misses += 1;
                debug!(input = inputs[i].name(), "input deadline missed");
                if dispatch(Wake::Deadline(InputId::of(inputs[i])))? == Flow::Stop {
                    return Ok(Exit::Stopped);
                }
            }
        }
        if heartbeat.due(now) {
            rt.publish_heartbeat()?;
        }
        if latency.due(now) {
            rt.publish_latency()?;
        }
        if !any {
            // The next publication's loan, here where nobody waits for it.
            rt.loan_ahead();
            if round % HOUSEKEEPING_ROUNDS == 1 {
                // New publishers are connected between data, never in front of it: iceoryx2
                // allocates for a new connection, and the stage next in turn waits for this one.
                inputs.iter().for_each(|i| i.connect_publishers());
            }
        }
        yield_core();
    }
    unreachable!("the rounds of a spinner do not run out")
}

/// Rounds between looks at the termination flag and for new publishers.
const HOUSEKEEPING_ROUNDS: u64 = 8;

#[cfg(test)]
mod tests {
    use std::cell::Cell;

    use shm_types::{GyroSample, LatencyKind, Message, TiltSample, topics};

    use super::*;
    use crate::{RuntimeOptions, Stamp, WaitMode};

    fn spinning_runtime(name: &str, ipc: &stair_config::ipc::IpcConfig) -> Runtime {
        let options = RuntimeOptions {
            wait: WaitMode::Spin,
            ..RuntimeOptions::default()
        };
        Runtime::start(name, ipc, options).unwrap()
    }

    /// Two inputs with data at once: each is handled (the first listed first), nothing is lost or
    /// reordered, and the process's own samples are counted in but recorded as no hop.
    #[test]
    fn a_spinner_serves_every_input_in_order_and_records_no_hop_for_its_own_samples() {
        let ipc = crate::iceoryx::test_ipc("spinrounds");
        {
            let rt = spinning_runtime("spinrounds", &ipc);
            let gyro_rx = rt.subscriber(&topics::GYRO, None).unwrap();
            let tilt_rx = rt.subscriber(&topics::TILT, None).unwrap();
            let gyro_tx = rt.publisher(&topics::GYRO).unwrap();
            let tilt_tx = rt.publisher(&topics::TILT).unwrap();
            let (sent, gyro_seen, tilt_seen) = (Cell::new(0u32), Cell::new(0u32), Cell::new(0u32));
            // Which input each handled wake-up was.
            let order = std::cell::RefCell::new(Vec::new());
            rt.run(&[&gyro_rx, &tilt_rx], &[Duration::from_millis(2)], |wake| {
                match wake {
                    Wake::Timer(_) => {
                        if sent.get() == 20 {
                            return Ok(Flow::Stop);
                        }
                        sent.set(sent.get() + 1);
                        let now = clock::monotonic_ns();
                        let mut g = GyroSample::zeroed();
                        g.board_seq = sent.get();
                        gyro_tx.send(Stamp::sensor(now), &g)?;
                        tilt_tx.send(Stamp::sensor(now), &TiltSample::zeroed())?;
                    }
                    Wake::Data(i) if i.is(&gyro_rx) => {
                        order.borrow_mut().push('g');
                        while let Some(g) = gyro_rx.receive()? {
                            assert_eq!(g.board_seq, gyro_seen.get() + 1, "in order, none lost");
                            gyro_seen.set(g.board_seq);
                        }
                    }
                    Wake::Data(i) if i.is(&tilt_rx) => {
                        order.borrow_mut().push('t');
                        while tilt_rx.receive()?.is_some() {
                            tilt_seen.set(tilt_seen.get() + 1);
                        }
                    }
                    Wake::Data(_) | Wake::Deadline(_) => {}
                }
                Ok(Flow::Continue)
            })
            .unwrap();
            assert_eq!((gyro_seen.get(), tilt_seen.get()), (20, 20));
            // The loop offers every input once before it spins (nothing queued then); after
            // that, each timer's pair of samples: gyro, then tilt.
            let handled: String = order.borrow().iter().skip(2).collect();
            assert_eq!(handled, "gt".repeat(20));
            let mut t = rt.telemetry();
            assert_eq!(t.samples_in, 40);
            let hop = t.histogram(LatencyKind::HOP, topics::GYRO.name);
            assert_eq!(t.histogram_of(hop).len(), 0, "its own samples are no hop");
        }
        let _ = crate::iceoryx::remove_prefix_leftovers(&ipc.prefix);
    }

    /// Data in every round (the process answers each of its own samples with another) still
    /// leaves the clock's duties every other round: its timer keeps firing.
    #[test]
    fn a_spinner_with_data_in_every_round_still_keeps_its_timers() {
        let ipc = crate::iceoryx::test_ipc("spinbusy");
        {
            let rt = spinning_runtime("spinbusy", &ipc);
            let rx = rt.subscriber(&topics::GYRO, None).unwrap();
            let tx = rt.publisher(&topics::GYRO).unwrap();
            let (rounds, fired) = (Cell::new(0u64), Cell::new(0u32));
            tx.send(Stamp::sensor(clock::monotonic_ns()), &GyroSample::zeroed())
                .unwrap();
            rt.run(&[&rx], &[Duration::from_millis(2)], |wake| {
                match wake {
                    Wake::Timer(_) => fired.set(fired.get() + 1),
                    Wake::Data(_) => {
                        while rx.receive()?.is_some() {}
                        rounds.set(rounds.get() + 1);
                        tx.send(Stamp::sensor(clock::monotonic_ns()), &GyroSample::zeroed())?;
                    }
                    Wake::Deadline(_) => {}
                }
                let done = fired.get() == 5 || rounds.get() == 2_000_000;
                Ok(if done { Flow::Stop } else { Flow::Continue })
            })
            .unwrap();
            assert_eq!(fired.get(), 5, "after {} rounds with data", rounds.get());
            assert!(rounds.get() > 10, "data came every round: {}", rounds.get());
        }
        let _ = crate::iceoryx::remove_prefix_leftovers(&ipc.prefix);
    }

    #[test]
    fn a_periodic_duty_fires_once_per_period_and_once_after_a_stall() {
        let mut e = Every::new(Duration::from_nanos(100), 0);
        assert!(!e.due(99));
        assert!(e.due(100));
        assert!(!e.due(150));
        assert!(e.due(200));
        // Stalled for ten periods: one firing, then back on a period from now.
        assert!(e.due(1_250));
        assert!(!e.due(1_300));
        assert!(e.due(1_350));
    }
}
