//! Every topic of the system: its name, its payload type and its quality of service.
//!
//! A data topic is an iceoryx2 publish-subscribe service; the runtime pairs each one with an event
//! service of the same name so receivers sleep in a WaitSet until data arrives. Whoever creates a
//! service fixes its sizes (opening only checks them as minimums), so the supervisor creates all of
//! them up front from these definitions, and a restarted process can always reopen its topics.

use core::marker::PhantomData;

use crate::*;

/// Sizes and limits of one topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    /// Most publishers that may exist at once. 1 on command topics: a stray process cannot drive.
    pub max_publishers: usize,
    pub max_subscribers: usize,
    /// Most nodes that may open the service.
    pub max_nodes: usize,
    /// Samples queued per subscriber; when full the oldest is overwritten (latest-value semantics).
    pub subscriber_buffer: usize,
    /// Samples queued for a recorder (`stairctl record`, a climb's recording), which drains every
    /// topic in batches from a process of normal priority: a replay needs every sample, and a
    /// recorder held off its core for a moment must not lose any. The processes' own subscribers
    /// keep `subscriber_buffer`.
    pub recorder_buffer: usize,
    /// Samples a late subscriber receives on connecting (0: none).
    pub history: usize,
    /// Samples a publisher may hold loaned at once.
    pub max_loaned: usize,
    /// Samples a subscriber may hold borrowed at once.
    pub max_borrowed: usize,
}

impl Qos {
    /// A sensor stream: one publisher (and a spare slot, see below), a few readers, no history (old
    /// sensor data is worthless).
    ///
    /// The spare publisher slot is for restarts: a publisher killed with SIGKILL keeps its slot until
    /// its node is cleaned up, and with a single slot the restarted publisher's samples were seen to
    /// reach existing subscribers only after a delay of about a second (measured in
    /// tests/tests/estimator.rs); with a spare they flow at once.
    pub const fn sensor(buffer: usize) -> Self {
        Self {
            max_publishers: 2,
            max_subscribers: 6,
            max_nodes: 12,
            subscriber_buffer: buffer,
            // About a second of the gyro (200 Hz), many of the slower streams.
            recorder_buffer: 256,
            history: 0,
            max_loaned: 2,
            max_borrowed: 2,
        }
    }

    /// A state stream: like a sensor, but a late subscriber gets the latest value at once.
    pub const fn state(buffer: usize) -> Self {
        Self {
            history: 1,
            ..Self::sensor(buffer)
        }
    }

    /// System traffic every process publishes into (heartbeats, latency, lifecycle answers).
    pub const fn system(buffer: usize) -> Self {
        Self {
            max_publishers: 24,
            max_subscribers: 8,
            max_nodes: 32,
            subscriber_buffer: buffer,
            recorder_buffer: buffer,
            history: 0,
            max_loaned: 2,
            max_borrowed: 2,
        }
    }
}

/// A topic: a name, a payload type and its quality of service.
#[derive(Debug)]
pub struct Topic<T> {
    pub name: &'static str,
    pub qos: Qos,
    _payload: PhantomData<fn() -> T>,
}

impl<T> Topic<T> {
    pub const fn new(name: &'static str, qos: Qos) -> Self {
        Self {
            name,
            qos,
            _payload: PhantomData,
        }
    }
}

impl<T> Clone for Topic<T> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T> Copy for Topic<T> {}

/// Receives every topic with its type, for code that must handle them all (the supervisor creating
/// services, the recorder subscribing to everything).
pub trait TopicVisitor {
    type Error;
    fn visit<T: Message>(&mut self, topic: &Topic<T>) -> Result<(), Self::Error>;
}

pub const GYRO: Topic<GyroSample> = Topic::new("sensors/gyro", Qos::sensor(8));
pub const TILT: Topic<TiltSample> = Topic::new("sensors/tilt", Qos::sensor(4));
pub const LASER_SCAN: Topic<LaserScan> = Topic::new("sensors/scan", Qos::sensor(2));
/// One buffered frame per reader: perception always takes the newest frame rather than fall behind.
pub const CAMERA: Topic<CameraFrame> = Topic::new(
    "sensors/image",
    Qos {
        max_subscribers: 3,
        // 300 KB a frame: recorded decimated anyway.
        recorder_buffer: 1,
        ..Qos::sensor(1)
    },
);
pub const MOTOR_FEEDBACK: Topic<MotorFeedback> = Topic::new("sensors/motor_feedback", Qos::sensor(4));
/// The simulated CAN bus: every node on the bus publishes and reads every frame.
pub const CAN_BUS: Topic<CanFrame> = Topic::new(
    "can/bus",
    Qos {
        max_publishers: 8,
        max_subscribers: 8,
        max_nodes: 12,
        subscriber_buffer: 64,
        recorder_buffer: 256,
        history: 0,
        max_loaned: 4,
        max_borrowed: 4,
    },
);
pub const LASER_WALLS: Topic<LaserWalls> = Topic::new("perception/laser", Qos::sensor(4));
pub const VISION_EDGES: Topic<VisionEdges> = Topic::new("perception/vision", Qos::sensor(4));
pub const ATTITUDE: Topic<AttitudeEstimate> = Topic::new("estimator/attitude", Qos::state(4));
/// Exactly one publisher may exist: the controller. No spare slot here, by design: a stray process
/// must never be able to command the tracks, and the gate holds zero while a restarted controller
/// reconnects.
pub const TRACK_COMMAND: Topic<TrackCommand> = Topic::new(
    "control/tracks",
    Qos {
        max_publishers: 1,
        ..Qos::sensor(4)
    },
);
pub const DRIVE_PERMIT: Topic<DrivePermit> = Topic::new("supervisor/permit", Qos::state(2));
pub const HEARTBEAT: Topic<Heartbeat> = Topic::new("system/heartbeat", Qos::system(64));
pub const LATENCY: Topic<LatencySnapshot> = Topic::new("system/latency", Qos::system(128));
pub const LIFECYCLE_REQUEST: Topic<LifecycleRequest> = Topic::new(
    "system/lifecycle_request",
    Qos {
        max_publishers: 2,
        max_subscribers: 16,
        ..Qos::system(8)
    },
);
pub const LIFECYCLE_RESPONSE: Topic<LifecycleResponse> =
    Topic::new("system/lifecycle_response", Qos::system(16));
/// Operator commands (stop, climb) for the supervisor: from the ground-station link and local
/// tools, so more than one publisher.
pub const OPERATOR_REQUEST: Topic<OperatorRequest> = Topic::new(
    "system/operator_request",
    Qos {
        max_publishers: 4,
        ..Qos::system(8)
    },
);
pub const OPERATOR_RESPONSE: Topic<OperatorResponse> = Topic::new("system/operator_response", Qos::system(8));
pub const SIM_TRUTH: Topic<SimTruth> = Topic::new("sim/truth", Qos::sensor(32));
pub const SIM_FAULT: Topic<SimFault> = Topic::new(
    "sim/fault",
    Qos {
        max_publishers: 4,
        ..Qos::sensor(8)
    },
);
pub const SIM_DEVICES: Topic<SimDevices> = Topic::new("sim/devices", Qos::state(1));
/// The simulator's frame grabber: raw frames, same layout as the camera's; `acq-camera` copies
/// each into a `sensors/image` sample in place, keeping the simulator's exposure time as the
/// acquisition time (header `acquired_ns`).
pub const SIM_CAMERA: Topic<CameraFrame> = Topic::new(
    "sim/camera",
    Qos {
        max_subscribers: 2,
        recorder_buffer: 1,
        ..Qos::sensor(1)
    },
);

/// The estimator's warm-restart state lives in an iceoryx2 blackboard of this name (key 0).
pub const ESTIMATOR_CHECKPOINT: &str = "estimator/checkpoint";

/// Visit every publish-subscribe topic of the system.
pub fn visit_all<V: TopicVisitor>(v: &mut V) -> Result<(), V::Error> {
    v.visit(&GYRO)?;
    v.visit(&TILT)?;
    v.visit(&LASER_SCAN)?;
    v.visit(&CAMERA)?;
    v.visit(&MOTOR_FEEDBACK)?;
    v.visit(&CAN_BUS)?;
    v.visit(&LASER_WALLS)?;
    v.visit(&VISION_EDGES)?;
    v.visit(&ATTITUDE)?;
    v.visit(&TRACK_COMMAND)?;
    v.visit(&DRIVE_PERMIT)?;
    v.visit(&HEARTBEAT)?;
    v.visit(&LATENCY)?;
    v.visit(&LIFECYCLE_REQUEST)?;
    v.visit(&LIFECYCLE_RESPONSE)?;
    v.visit(&OPERATOR_REQUEST)?;
    v.visit(&OPERATOR_RESPONSE)?;
    v.visit(&SIM_TRUTH)?;
    v.visit(&SIM_FAULT)?;
    v.visit(&SIM_DEVICES)?;
    v.visit(&SIM_CAMERA)?;
    Ok(())
}

/// `stairctl bench ipc` payloads: the same hop, once through bare iceoryx2 and once through the
/// runtime, for a small message and for a camera frame. Not part of the running system.
pub mod bench {
    use super::*;

    const QOS: Qos = Qos {
        max_publishers: 1,
        max_subscribers: 2,
        max_nodes: 4,
        subscriber_buffer: 4,
        recorder_buffer: 4,
        history: 0,
        max_loaned: 2,
        max_borrowed: 2,
    };

    pub const SMALL_BARE: Topic<BenchSmall> = Topic::new("bench/small_bare", QOS);
    pub const SMALL: Topic<BenchSmall> = Topic::new("bench/small", QOS);
    pub const FRAME_BARE: Topic<CameraFrame> = Topic::new("bench/frame_bare", QOS);
    pub const FRAME: Topic<CameraFrame> = Topic::new("bench/frame", QOS);
}
