//! Typed publishers and subscribers: a data service paired with an event service of the same name,
//! the header stamped on send, and the hop latency recorded on receive.

use core::ops::Deref;
use std::cell::{Cell, RefCell};
use std::rc::{Rc, Weak};
use std::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample;
use iceoryx2::sample_mut::SampleMut;
use iceoryx2_bb_posix::file_descriptor_set::SynchronousMultiplexing;
use shm_types::{Header, LatencyKind, Message, SourceId, Topic};

use crate::error::reason;
use crate::loss::LossTable;
use crate::telemetry::{HistogramId, SharedTelemetry};
use crate::{RuntimeError, clock, iceoryx};

type DataPublisher<T> = iceoryx2::port::publisher::Publisher<ipc::Service, T, Header>;
type DataSubscriber<T> = iceoryx2::port::subscriber::Subscriber<ipc::Service, T, Header>;
pub(crate) type DataService<T> =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, Header>;
pub(crate) type EventService = iceoryx2::service::port_factory::event::PortFactory<ipc::Service>;

/// Open (or create, with the topic's QoS) the data and event services of `topic`.
pub(crate) fn open_topic<T: Message>(
    node: &Node<ipc::Service>,
    topic: &Topic<T>,
) -> Result<(DataService<T>, EventService), RuntimeError> {
    let fail = |e: String| RuntimeError::OpenTopic {
        topic: topic.name,
        reason: e,
    };
    let name: ServiceName = topic.name.try_into().map_err(|e| fail(reason(e)))?;
    let q = topic.qos;
    let data = retry_open(|| {
        node.service_builder(&name)
            .publish_subscribe::<T>()
            .user_header::<Header>()
            .max_publishers(q.max_publishers)
            .max_subscribers(q.max_subscribers)
            .max_nodes(q.max_nodes)
            .subscriber_max_buffer_size(q.subscriber_buffer.max(q.recorder_buffer))
            .history_size(q.history)
            .subscriber_max_borrowed_samples(q.max_borrowed)
            .enable_safe_overflow(true)
            .open_or_create()
    })
    .map_err(|e| fail(reason(e)))?;
    let event = retry_open(|| {
        node.service_builder(&name)
            .event()
            .max_notifiers(q.max_publishers)
            .max_listeners(q.max_subscribers)
            .max_nodes(q.max_nodes)
            .notifier_dead_event(iceoryx::PUBLISHER_DEAD_EVENT)
            .open_or_create()
    })
    .map_err(|e| fail(reason(e)))?;
    Ok((data, event))
}

/// How long a service may stay half-made by another process before opening it fails.
const OPEN_RACE_WINDOW: std::time::Duration = std::time::Duration::from_millis(500);

/// `open_or_create`, again while another process is creating the same service. Two processes
/// opening a topic at once (a stage and an observer such as `stairctl view` starting together)
/// can see it neither absent nor complete: iceoryx2 0.10 then fails the open with `DoesNotExist`
/// and the like (eclipse-iceoryx/iceoryx2#108). The second attempt finds it made. A lasting
/// error (incompatible QoS, no permission) fails the same way each time and is returned at the
/// end of the window.
fn retry_open<S, E>(mut open: impl FnMut() -> Result<S, E>) -> Result<S, E> {
    let start = std::time::Instant::now();
    loop {
        match open() {
            Ok(s) => return Ok(s),
            Err(e) if start.elapsed() >= OPEN_RACE_WINDOW => return Err(e),
            Err(_) => std::thread::sleep(std::time::Duration::from_millis(5)),
        }
    }
}

/// Publishes `T` on one topic: stamps the header, notifies the readers, records processing time.
pub struct Publisher<T: Message> {
    topic: &'static str,
    port: Rc<LoanPort<T>>,
    notifier: Notifier<ipc::Service>,
    source: SourceId,
    seq: Cell<u64>,
    processing: HistogramId,
    notify: HistogramId,
    telemetry: SharedTelemetry,
    // Keep the services open for as long as the ports live.
    _services: (DataService<T>, EventService),
}

/// The iceoryx2 publisher, and the sample loaned ahead for its next publication.
///
/// A loan first takes back every sample the readers released, reading each reader's queue in
/// shared memory. A stage that publishes only now and then finds those lines cold: the
/// controller's loan of a track command cost 5 us p50 in a spinning climb, more than the control
/// step and the send together. A spinner therefore loans its next sample in a round without data
/// ([`Runtime::loan_ahead`](crate::Runtime::loan_ahead)), and the publication takes it ready.
struct LoanPort<T: Message> {
    topic: &'static str,
    // Field order is drop order: the sample held ahead goes back before its publisher.
    ahead: RefCell<Option<Loan<T>>>,
    data: DataPublisher<T>,
}

/// A publisher that can loan its next sample ahead, type-erased for the runtime's list.
pub(crate) trait LoanAhead {
    /// Loan the next sample unless one is held already (a full pool leaves it for next time).
    fn loan_ahead(&self);
}

/// Every publisher of a process, to loan ahead between data; dropped publishers fall out.
pub(crate) type LoansAhead = Rc<RefCell<Vec<Weak<dyn LoanAhead>>>>;

impl<T: Message> LoanPort<T> {
    fn loan(&self) -> Result<Loan<T>, RuntimeError> {
        let mut uninit = self.data.loan_uninit().map_err(|e| RuntimeError::Send {
            topic: self.topic,
            reason: reason(e),
        })?;
        crate::resources::loan_made();
        // SAFETY: `Message` guarantees the all-zero pattern is a valid T; the loan is exclusively ours.
        let sample = unsafe {
            core::ptr::write_bytes(uninit.payload_mut().as_mut_ptr(), 0, 1);
            uninit.assume_init()
        };
        Ok(Loan { sample })
    }
}

impl<T: Message> LoanAhead for LoanPort<T> {
    fn loan_ahead(&self) {
        let mut ahead = self.ahead.borrow_mut();
        if ahead.is_none() {
            *ahead = self.loan().ok();
        }
    }
}

impl<T: Message> core::fmt::Debug for Publisher<T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Publisher")
            .field("topic", &self.topic)
            .field("seq", &self.seq.get())
            .finish()
    }
}

/// Where a published sample's data came from, for its header.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stamp {
    /// When the data was acquired (sensor) or the time it describes (derived).
    pub acquired_ns: u64,
    /// Acquisition time of the oldest sensor sample it depends on.
    pub origin_ns: u64,
}

impl Stamp {
    /// A fresh sensor sample: acquired and origin are the same instant.
    pub fn sensor(acquired_ns: u64) -> Self {
        Self {
            acquired_ns,
            origin_ns: acquired_ns,
        }
    }

    /// Data derived from an input with header `h`: inherits its times.
    pub fn derived_from(h: &Header) -> Self {
        Self {
            acquired_ns: h.acquired_ns,
            origin_ns: h.origin_ns,
        }
    }
}

impl<T: Message> Publisher<T> {
    /// `ahead`: the runtime's list of publishers that loan ahead; none for the runtime's own
    /// heartbeat and latency publishers, which publish on the clock.
    pub(crate) fn create(
        node: &Node<ipc::Service>,
        topic: &Topic<T>,
        process: &str,
        telemetry: SharedTelemetry,
        ahead: Option<&LoansAhead>,
    ) -> Result<Self, RuntimeError> {
        let (data_service, event_service) = open_topic(node, topic)?;
        let fail = |port, e: String| RuntimeError::CreatePort {
            topic: topic.name,
            port,
            reason: e,
        };
        let data = data_service
            .publisher_builder()
            .max_loaned_samples(topic.qos.max_loaned)
            .create()
            .map_err(|e| fail("publisher", reason(e)))?;
        let notifier = event_service
            .notifier_builder()
            .create()
            .map_err(|e| fail("notifier", reason(e)))?;
        let (processing, notify) = {
            let mut t = telemetry.borrow_mut();
            (
                t.histogram(LatencyKind::PROCESSING, topic.name),
                t.histogram(LatencyKind::NOTIFY, topic.name),
            )
        };
        let port = Rc::new(LoanPort {
            topic: topic.name,
            ahead: RefCell::new(None),
            data,
        });
        if let Some(list) = ahead {
            let erased: Rc<dyn LoanAhead> = port.clone();
            list.borrow_mut().push(Rc::downgrade(&erased));
        }
        Ok(Self {
            topic: topic.name,
            port,
            notifier,
            source: SourceId::of(process),
            seq: Cell::new(0),
            processing,
            notify,
            telemetry,
            _services: (data_service, event_service),
        })
    }

    pub fn topic(&self) -> &'static str {
        self.topic
    }

    /// Subscribers currently connected to the topic (a publisher may wait for its first reader).
    pub fn connected_subscribers(&self) -> usize {
        self._services.0.dynamic_config().number_of_subscribers()
    }

    /// Deliver history to subscribers that connected since the last send (a publisher that sends
    /// rarely calls this periodically, so a late reader of a state topic gets the value at once).
    pub fn update_connections(&self) -> Result<(), RuntimeError> {
        use iceoryx2::port::update_connections::UpdateConnections;
        self.port
            .data
            .update_connections()
            .map_err(|e| RuntimeError::Send {
                topic: self.topic,
                reason: reason(e),
            })
    }

    /// Copy `value` into shared memory and publish it.
    pub fn send(&self, stamp: Stamp, value: &T) -> Result<(), RuntimeError>
    where
        T: Copy,
    {
        let mut sample = self.loan()?;
        *sample = *value;
        self.publish(sample, stamp)
    }

    /// Borrow a zero-initialised sample in shared memory to fill in place (no copy: camera frames):
    /// the one loaned ahead, if any.
    pub fn loan(&self) -> Result<Loan<T>, RuntimeError> {
        match self.port.ahead.borrow_mut().take() {
            Some(loan) => Ok(loan),
            None => self.port.loan(),
        }
    }

    /// Stamp the header of a filled loan, publish it and wake the readers.
    pub fn publish(&self, loan: Loan<T>, stamp: Stamp) -> Result<(), RuntimeError> {
        self.publish_notifying(loan, stamp, true)
    }

    /// A sample whose notification is lost, as iceoryx2 can lose one (the event loop's tests).
    #[cfg(test)]
    pub(crate) fn send_unannounced(&self, stamp: Stamp, value: &T) -> Result<(), RuntimeError>
    where
        T: Copy,
    {
        let mut sample = self.loan()?;
        *sample = *value;
        self.publish_notifying(sample, stamp, false)
    }

    fn publish_notifying(&self, loan: Loan<T>, stamp: Stamp, notify: bool) -> Result<(), RuntimeError> {
        let Loan { mut sample } = loan;
        let seq = self.seq.get() + 1;
        self.seq.set(seq);
        let now = clock::monotonic_ns();
        *sample.user_header_mut() = Header {
            seq,
            acquired_ns: stamp.acquired_ns,
            published_ns: now,
            origin_ns: stamp.origin_ns,
            source: self.source,
            flags: 0,
        };
        let send_err = |e: String| RuntimeError::Send {
            topic: self.topic,
            reason: e,
        };
        sample.send().map_err(|e| send_err(reason(e)))?;
        if notify {
            self.notifier
                .notify_with_custom_event_id(iceoryx::DATA_EVENT)
                .map_err(|e| send_err(reason(e)))?;
        }
        let sent_ns = clock::monotonic_ns();
        let mut t = self.telemetry.borrow_mut();
        t.samples_out += 1;
        t.record(self.notify, sent_ns.saturating_sub(now));
        if t.cycle_start_ns != 0 {
            let start = t.cycle_start_ns;
            t.record(self.processing, now.saturating_sub(start));
        }
        Ok(())
    }
}

/// A sample borrowed from a publisher, written in place, then handed to [`Publisher::publish`].
pub struct Loan<T: Message> {
    sample: SampleMut<ipc::Service, T, Header>,
}

impl<T: Message> core::fmt::Debug for Loan<T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str("Loan")
    }
}

impl<T: Message> Deref for Loan<T> {
    type Target = T;
    fn deref(&self) -> &T {
        self.sample.payload()
    }
}

impl<T: Message> core::ops::DerefMut for Loan<T> {
    fn deref_mut(&mut self) -> &mut T {
        self.sample.payload_mut()
    }
}

/// Receives `T` from one topic; sleeps in the process's WaitSet until its publisher notifies.
pub struct Subscriber<T: Message> {
    topic: &'static str,
    data: DataSubscriber<T>,
    listener: Listener<ipc::Service>,
    deadline: Option<Duration>,
    hop: HistogramId,
    wake: HistogramId,
    telemetry: SharedTelemetry,
    /// This process's own samples on the topic (the CAN owner reads its writes back on
    /// `can/bus`): no hop of its chain, and nothing they waited says where a spinner stands in
    /// its core's round.
    own: SourceId,
    /// Last sequence number per publisher (the topic may have several: `can/bus`).
    losses: RefCell<LossTable>,
    _services: (DataService<T>, EventService),
}

impl<T: Message> core::fmt::Debug for Subscriber<T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Subscriber").field("topic", &self.topic).finish()
    }
}

/// A received sample, read in place in shared memory.
pub struct Received<T: Message> {
    sample: Sample<ipc::Service, T, Header>,
    received_ns: u64,
}

impl<T: Message> core::fmt::Debug for Received<T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Received").field("header", self.header()).finish()
    }
}

impl<T: Message> Received<T> {
    pub fn header(&self) -> &Header {
        self.sample.user_header()
    }

    /// When this process took the sample, CLOCK_MONOTONIC ns.
    pub fn received_ns(&self) -> u64 {
        self.received_ns
    }

    /// Publish-to-receive time of this hop, ns.
    pub fn hop_ns(&self) -> u64 {
        self.header().hop_ns(self.received_ns)
    }
}

impl<T: Message> Deref for Received<T> {
    type Target = T;
    fn deref(&self) -> &T {
        self.sample.payload()
    }
}

impl<T: Message> Subscriber<T> {
    pub(crate) fn create(
        node: &Node<ipc::Service>,
        topic: &Topic<T>,
        deadline: Option<Duration>,
        buffer: usize,
        telemetry: SharedTelemetry,
    ) -> Result<Self, RuntimeError> {
        let (data_service, event_service) = open_topic(node, topic)?;
        let fail = |port, e: String| RuntimeError::CreatePort {
            topic: topic.name,
            port,
            reason: e,
        };
        let data = data_service
            .subscriber_builder()
            .buffer_size(buffer)
            .history_request(topic.qos.history)
            .create()
            .map_err(|e| fail("subscriber", reason(e)))?;
        let listener = event_service
            .listener_builder()
            .create()
            .map_err(|e| fail("listener", reason(e)))?;
        let own = SourceId::of(telemetry.borrow().process.as_str());
        let (hop, wake) = {
            let mut t = telemetry.borrow_mut();
            (
                t.histogram(LatencyKind::HOP, topic.name),
                t.histogram(LatencyKind::WAKE, topic.name),
            )
        };
        Ok(Self {
            topic: topic.name,
            data,
            listener,
            deadline,
            hop,
            wake,
            own,
            telemetry,
            losses: RefCell::new(LossTable::new(topic.qos.max_publishers)),
            _services: (data_service, event_service),
        })
    }

    pub fn topic(&self) -> &'static str {
        self.topic
    }

    /// The next queued sample, if any; records its hop latency.
    pub fn receive(&self) -> Result<Option<Received<T>>, RuntimeError> {
        let sample = self.data.receive().map_err(|e| RuntimeError::Receive {
            topic: self.topic,
            reason: reason(e),
        })?;
        let Some(sample) = sample else {
            return Ok(None);
        };
        let received_ns = clock::monotonic_ns();
        let header = *sample.user_header();
        let mut t = self.telemetry.borrow_mut();
        t.samples_in += 1;
        // Its own samples read back are no hop of the process's chain.
        if header.source != self.own {
            t.record(self.hop, header.hop_ns(received_ns));
            // Only a sample that was there when the cycle woke can have woken it.
            if t.cycle_start_ns >= header.published_ns && header.published_ns != 0 {
                let waited = t.cycle_start_ns - header.published_ns;
                t.record(self.wake, waited);
                t.cycle_newest_wait_ns = Some(t.cycle_newest_wait_ns.map_or(waited, |w| w.min(waited)));
            }
        }
        let seen = self.losses.borrow_mut().observe(header.source, header.seq);
        t.lost(self.topic, header.source, seen.lost);
        if seen.evicted {
            t.count("loss_table_evictions", 1);
        }
        Ok(Some(Received { sample, received_ns }))
    }

    /// Drain the queue and return only the newest sample (older ones are counted as skipped): for
    /// consumers that must act on the latest data rather than fall behind.
    pub fn receive_latest(&self) -> Result<Option<Received<T>>, RuntimeError> {
        let mut newest = None;
        while let Some(s) = self.receive()? {
            if newest.replace(s).is_some() {
                self.telemetry.borrow_mut().count("skipped_stale", 1);
            }
        }
        Ok(newest)
    }
}

/// What the WaitSet can sleep on: an iceoryx2 listener, or a device's fd ([`crate::FdInput`]).
pub trait Waitable: SynchronousMultiplexing + core::fmt::Debug {}

impl<T: SynchronousMultiplexing + core::fmt::Debug> Waitable for T {}

/// Something the event loop can wait on: a subscriber (its listener and its deadline), or a
/// device's fd.
pub trait Input {
    /// The topic or device, for logs and errors.
    fn name(&self) -> &str;
    /// What the WaitSet sleeps on until this input has data.
    fn waitable(&self) -> &dyn Waitable;
    /// Consume what woke the WaitSet (a listener's notifications), or it would wake again at once.
    fn clear_wake(&self) -> Result<(), String>;
    /// Data is ready now: what a spinning loop polls instead of sleeping. A cheap check in shared
    /// memory for a subscriber, one `poll` for an fd.
    fn has_data(&self) -> bool;
    /// Longest silence tolerated before the loop reports a missed deadline.
    fn deadline(&self) -> Option<Duration>;
    /// Connect to the publishers that appeared since the last look. iceoryx2 allocates for each
    /// new connection; the loop does this before the handler runs, so handling data never does.
    fn connect_publishers(&self) {}
}

impl<T: Message> Input for Subscriber<T> {
    fn name(&self) -> &str {
        self.topic
    }
    fn waitable(&self) -> &dyn Waitable {
        &self.listener
    }
    fn clear_wake(&self) -> Result<(), String> {
        self.listener
            .try_wait(|_| {})
            .map(|_| ())
            .map_err(|e| format!("{e:?}"))
    }
    fn has_data(&self) -> bool {
        // A connection failure is the receive's to report; here it only means "look".
        self.data.has_samples().unwrap_or(true)
    }
    fn deadline(&self) -> Option<Duration> {
        self.deadline
    }
    fn connect_publishers(&self) {
        use iceoryx2::port::update_connections::UpdateConnections;
        // A failure here is the receive's to report.
        let _ = self.data.update_connections();
    }
}

#[cfg(test)]
mod tests {
    use shm_types::{GyroSample, Message, topics};

    use crate::{Runtime, RuntimeOptions, Stamp};

    /// A sample loaned ahead is the next one published, zeroed and then filled, and a publisher
    /// holds at most one; a dropped publisher leaves the runtime's list.
    #[test]
    fn a_sample_loaned_ahead_is_published_next_and_a_dropped_publisher_leaves_the_list() {
        let ipc = crate::iceoryx::test_ipc("loanahead");
        {
            let rt = Runtime::start("loanahead", &ipc, RuntimeOptions::default()).unwrap();
            let rx = rt.subscriber(&topics::GYRO, None).unwrap();
            let tx = rt.publisher(&topics::GYRO).unwrap();
            rt.loan_ahead();
            rt.loan_ahead();
            // The topic allows two loans: the one held ahead and one more.
            let ahead = tx.loan().unwrap();
            let fresh = tx.loan().unwrap();
            assert!(tx.loan().is_err(), "only one sample is held ahead");
            drop((ahead, fresh));
            rt.loan_ahead();
            let mut g = GyroSample::zeroed();
            g.board_seq = 7;
            tx.send(Stamp::sensor(1), &g).unwrap();
            let got = rx.receive().unwrap().expect("the sample loaned ahead, published");
            assert_eq!(got.board_seq, 7);
            assert_eq!(got.rates_rad_s, [0.0; 3]);
            drop(got);
            assert_eq!(rt.loans_ahead.borrow().len(), 1);
            drop(tx);
            rt.loan_ahead();
            assert_eq!(rt.loans_ahead.borrow().len(), 0, "the dropped publisher is gone");
        }
        let _ = crate::iceoryx::remove_prefix_leftovers(&ipc.prefix);
    }
}
