//! Message layouts are part of the wire contract between processes (and recordings): their sizes and
//! alignments are pinned here so that a change is deliberate, made together with a bump of the
//! `#[type_name]` version.

use core::mem::{align_of, size_of};

use shm_types::*;

macro_rules! pinned {
    ($($t:ty => ($size:expr, $align:expr, $name:expr)),* $(,)?) => {
        #[test]
        fn sizes_and_alignments_are_pinned() {
            $(
                assert_eq!(size_of::<$t>(), $size, "size of {}", stringify!($t));
                assert_eq!(align_of::<$t>(), $align, "alignment of {}", stringify!($t));
            )*
        }

        #[test]
        fn type_names_are_pinned() {
            $(
                // SAFETY: type_name only returns the attribute's string.
                assert_eq!(unsafe { <$t as ZeroCopySend>::type_name() }, $name);
            )*
        }
    };
}

pinned! {
    Header => (40, 8, "stair.Header.v1"),
    GyroSample => (32, 8, "stair.GyroSample.v1"),
    TiltSample => (24, 8, "stair.TiltSample.v1"),
    LaserScan => (736, 4, "stair.LaserScan.v1"),
    CameraFrame => (307_216, 4, "stair.CameraFrame.v1"),
    CanFrame => (12, 2, "stair.CanFrame.v1"),
    MotorFeedback => (40, 8, "stair.MotorFeedback.v1"),
    LaserWalls => (48, 8, "stair.LaserWalls.v1"),
    VisionEdges => (40, 8, "stair.VisionEdges.v1"),
    AttitudeEstimate => (408, 8, "stair.AttitudeEstimate.v2"),
    EstimatorCheckpoint => (360, 8, "stair.EstimatorCheckpoint.v1"),
    TrackCommand => (32, 8, "stair.TrackCommand.v1"),
    DrivePermit => (24, 8, "stair.DrivePermit.v1"),
    PublisherLoss => (48, 8, "stair.PublisherLoss.v1"),
    ResourceUsage => (56, 8, "stair.ResourceUsage.v1"),
    Heartbeat => (1488, 8, "stair.Heartbeat.v4"),
    LatencySnapshot => (8296, 8, "stair.LatencySnapshot.v2"),
    LifecycleRequest => (48, 8, "stair.LifecycleRequest.v1"),
    LifecycleResponse => (48, 8, "stair.LifecycleResponse.v1"),
    OperatorRequest => (48, 8, "stair.OperatorRequest.v1"),
    OperatorResponse => (16, 8, "stair.OperatorResponse.v1"),
    SimTruth => (112, 8, "stair.SimTruth.v2"),
    SimFault => (56, 8, "stair.SimFault.v1"),
    SimDevices => (160, 1, "stair.SimDevices.v1"),
    BenchSmall => (64, 8, "stair.BenchSmall.v1"),
}

#[test]
fn zeroed_messages_are_empty() {
    let f = CameraFrame::zeroed();
    assert!(f.pixels.iter().all(|&p| p == 0));
    let hb = Heartbeat::zeroed();
    assert!(hb.process.is_empty());
    assert_eq!(hb.state, ProcessState::STARTING);
}

#[test]
fn source_ids_are_stable_hashes() {
    // FNV-1a test vectors.
    assert_eq!(SourceId::of("").0, 0x811c_9dc5);
    assert_eq!(SourceId::of("a").0, 0xe40c_292c);
    assert_ne!(SourceId::of("estimator"), SourceId::of("controller"));
}

#[test]
fn header_ages_saturate() {
    let h = Header {
        origin_ns: 1_000,
        published_ns: 1_500,
        ..Header::default()
    };
    assert_eq!(h.age_ns(3_000), 2_000);
    assert_eq!(h.hop_ns(1_600), 100);
    assert_eq!(
        h.hop_ns(1_000),
        0,
        "a receiver clock behind the publisher gives 0, not a wrap"
    );
}

struct Names(Vec<&'static str>);
impl TopicVisitor for Names {
    type Error = ();
    fn visit<T: Message>(&mut self, topic: &Topic<T>) -> Result<(), ()> {
        self.0.push(topic.name);
        Ok(())
    }
}

#[test]
fn every_topic_is_visited_once_with_a_sane_qos() {
    let mut names = Names(Vec::new());
    topics::visit_all(&mut names).unwrap();
    let mut sorted = names.0.clone();
    sorted.sort_unstable();
    sorted.dedup();
    assert_eq!(
        sorted.len(),
        names.0.len(),
        "duplicate topic names: {:?}",
        names.0
    );
    assert_eq!(names.0.len(), 21);
    assert_eq!(
        topics::TRACK_COMMAND.qos.max_publishers,
        1,
        "only the controller may command tracks"
    );
    assert_eq!(
        topics::CAMERA.qos.subscriber_buffer,
        1,
        "perception takes the newest frame"
    );
}
