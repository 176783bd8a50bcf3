//! How each message type is written as JSON: the channels ("views") one topic of that type gets,
//! and the JSON of one sample on each.
//!
//! Every type is written as itself (schema `stair.<Type>`, the header included), except camera
//! frames, which have no JSON view (the raw struct is 300 KB of JSON numbers): the Foxglove sink
//! serves them as `foxglove.RawImage`, as it serves scans as `foxglove.LaserScan` beside their own
//! JSON (`super::super::foxglove`).
//!
//! The topic visitor hands the recorder a generic `T: Message`; [`codec_for`] finds the codec of
//! that type by its `TypeId`, so a type without one is reported, not mis-encoded (and a test fails).

use std::any::{Any, TypeId};

use serde_json::{Value, json};
use shm_types::*;

use super::fields::Field;

/// Why a sample was not written. Counted per topic; the recording goes on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rejected {
    /// A camera frame whose width or height is zero or larger than the buffer.
    FrameSize,
    /// A scan whose beam count is zero or larger than the buffer.
    BeamCount,
    /// A scan whose start angle or resolution is not finite.
    ScanGeometry,
    /// The codec was called with a sample of another type (a bug in the recorder).
    WrongType,
}

impl Rejected {
    /// The name it is counted under.
    pub fn reason(self) -> &'static str {
        match self {
            Self::FrameSize => "frame_size",
            Self::BeamCount => "beam_count",
            Self::ScanGeometry => "scan_geometry",
            Self::WrongType => "wrong_type",
        }
    }
}

/// One MCAP channel of a topic.
#[derive(Debug, Clone)]
pub struct View {
    /// Appended to the topic name ("" for the topic itself).
    pub suffix: &'static str,
    pub schema_name: String,
    pub schema: Value,
}

/// A message type that the recorder knows how to write.
pub trait Recordable: Message {
    /// Camera streams: only every Nth sample is written (a raw frame stream is 9 MB/s).
    const DECIMATED: bool = false;
    fn views() -> Vec<View>;
    /// Push `(view index, JSON)` for every view this sample is written to. On `Err`, what was
    /// pushed is still written (a scan's raw view when its Foxglove view is not drawable).
    fn encode(&self, header: &Header, out: &mut Encoded) -> Result<(), Rejected>;
}

/// The type's own fields plus its header, as one JSON object.
fn with_header<T: Field>(msg: &T, header: &Header) -> Value {
    let mut v = msg.json();
    if let Value::Object(m) = &mut v {
        m.insert("header".into(), header.json());
    }
    v
}

fn raw_view<T: Message + Field>(schema_name: &str) -> View {
    let mut schema = T::zeroed().schema();
    schema["title"] = json!(schema_name);
    schema["properties"]["header"] = Header::default().schema();
    View {
        suffix: "",
        schema_name: schema_name.into(),
        schema,
    }
}

macro_rules! written_as_themselves {
    ($($t:ident),* $(,)?) => {
        $(impl Recordable for $t {
            fn views() -> Vec<View> {
                vec![raw_view::<Self>(concat!("stair.", stringify!($t)))]
            }
            fn encode(&self, header: &Header, out: &mut Encoded) -> Result<(), Rejected> {
                out.push((0, with_header(self, header)));
                Ok(())
            }
        })*
    };
}

written_as_themselves!(
    GyroSample,
    TiltSample,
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
);

impl Recordable for CameraFrame {
    const DECIMATED: bool = true;
    /// None: frames are only ever served as images, by the Foxglove sink.
    fn views() -> Vec<View> {
        Vec::new()
    }
    fn encode(&self, _header: &Header, _out: &mut Encoded) -> Result<(), Rejected> {
        Ok(())
    }
}

written_as_themselves!(LaserScan);

/// What one sample encodes to: (view index, JSON) per channel it is written to.
pub type Encoded = Vec<(usize, Value)>;
/// A codec's encoder with the payload type erased.
pub type EncodeFn = fn(&dyn Any, &Header, &mut Encoded) -> Result<(), Rejected>;

/// A type's codec with the type erased, for a recorder that holds topics of every type.
#[derive(Debug, Clone, Copy)]
pub struct Codec {
    pub views: fn() -> Vec<View>,
    pub decimated: bool,
    pub encode: EncodeFn,
}

fn codec<T: Recordable>() -> Codec {
    Codec {
        views: T::views,
        decimated: T::DECIMATED,
        encode: |msg, header, out| match msg.downcast_ref::<T>() {
            Some(m) => m.encode(header, out),
            None => Err(Rejected::WrongType),
        },
    }
}

/// The codec of `T`, if it is one of the recordable types.
pub fn codec_for<T: 'static>() -> Option<Codec> {
    let id = TypeId::of::<T>();
    macro_rules! find {
        ($($t:ident),* $(,)?) => {
            $(if id == TypeId::of::<$t>() {
                return Some(codec::<$t>());
            })*
        };
    }
    shm_types::with_topic_messages!(find);
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A new message type on a topic without a codec fails here, not in a recording.
    #[test]
    fn every_topic_of_the_system_has_a_codec() {
        struct Check(Vec<&'static str>);
        impl TopicVisitor for Check {
            type Error = ();
            fn visit<T: Message>(&mut self, topic: &Topic<T>) -> Result<(), ()> {
                match codec_for::<T>() {
                    // Camera frames have no JSON view: the Foxglove sink serves them as images.
                    Some(c) => assert!(
                        !(c.views)().is_empty()
                            || std::any::TypeId::of::<T>() == std::any::TypeId::of::<CameraFrame>(),
                        "{}",
                        topic.name
                    ),
                    None => self.0.push(topic.name),
                }
                Ok(())
            }
        }
        let mut check = Check(Vec::new());
        topics::visit_all(&mut check).unwrap();
        assert!(check.0.is_empty(), "topics without a codec: {:?}", check.0);
    }

    #[test]
    fn raw_json_carries_the_header_and_the_schema_describes_it() {
        let c = codec_for::<TiltSample>().unwrap();
        let views = (c.views)();
        assert_eq!(views[0].schema_name, "stair.TiltSample");
        assert_eq!(
            views[0].schema["properties"]["header"]["properties"]["seq"]["type"],
            "integer"
        );
        let tilt = TiltSample {
            pitch_rad: 0.5,
            valid: 1,
            ..TiltSample::default()
        };
        let header = Header {
            seq: 9,
            ..Header::default()
        };
        let mut out = Vec::new();
        (c.encode)(&tilt, &header, &mut out).unwrap();
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].1["pitch_rad"], 0.5);
        assert_eq!(out[0].1["header"]["seq"], 9);
        assert_eq!((c.encode)(&5u8, &header, &mut out), Err(Rejected::WrongType));
        assert!(codec_for::<u8>().is_none());
    }
}
