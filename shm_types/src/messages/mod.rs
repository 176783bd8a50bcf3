//! The payloads, grouped by the part of the pipeline that publishes them.

mod control;
mod estimation;
mod perception;
mod sensors;
mod sim;
mod system;

pub use control::*;
pub use estimation::*;
pub use perception::*;
pub use sensors::*;
pub use sim::*;
pub use system::*;

/// Implements [`crate::Message`] for plain numeric structs whose all-zero pattern is valid.
macro_rules! plain_messages {
    ($($t:ty),* $(,)?) => {
        $(
            // SAFETY: the type is a #[repr(C)] struct of integers, floats, byte arrays and nested
            // such structs; the all-zero bit pattern is a valid value.
            unsafe impl crate::Message for $t {}
        )*
    };
}

/// Expands `$m!(T, ...)` with every message type that travels on a topic (all but the
/// blackboard's [`EstimatorCheckpoint`]): the one list for code that must handle each of them, such
/// as the recorder's codecs. A new topic type is added here.
#[macro_export]
macro_rules! with_topic_messages {
    ($m:ident) => {
        $m! {
            GyroSample,
            TiltSample,
            LaserScan,
            CameraFrame,
            CanFrame,
            MotorFeedback,
            LaserWalls,
            VisionEdges,
            AttitudeEstimate,
            TrackCommand,
            DrivePermit,
            Heartbeat,
            LatencySnapshot,
            LifecycleRequest,
            LifecycleResponse,
            OperatorRequest,
            OperatorResponse,
            SimTruth,
            SimFault,
            SimDevices,
            BenchSmall,
        }
    };
}

with_topic_messages!(plain_messages);
plain_messages!(EstimatorCheckpoint);
