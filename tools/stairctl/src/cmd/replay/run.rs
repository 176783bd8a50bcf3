//! `stairctl replay run RECORDING.mcap [--out DIR] [--json] [--config DIR]`: a recording's sensor
//! and perception topics fed back through the processes' own tasks (`stair_eval::replay`), and the
//! outputs they give now set beside the ones the robot published.
//!
//! For each output topic (`perception/laser`, `estimator/attitude`, `control/tracks`) the report
//! says how many recorded samples found a replayed one of the same time (`compared`), how many of
//! those are the same in every field (`identical`), and the largest difference of any field
//! (`max_abs_diff`), with the first sample and field that differ. `DIR/replay.mcap` is the
//! recording with each replayed output on `<topic>/replayed` beside the recorded one (Foxglove
//! plots both), `DIR/report.json` the report.
//!
//! Replayed with the run's own configuration (`config/` beside a `stairctl climb` recording), the
//! outputs are identical; with `--config` pointing at changed parameters it shows what they would
//! have done on the same log. A message that does not decode is counted and skipped.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use anyhow::Context;

use crate::cmd::foxglove::ClockOffset;
use mcap::records::MessageHeader;
use serde::Serialize;
use serde_json::Value;
use shm_types::{Header, Message as ShmMessage, topics};
use stair_config::ConfigDir;
use stair_config::robot::RobotModel;
use stair_eval::Profile;
use stair_eval::replay::{Message, Recorded, Replayed, replay};

use crate::cmd::record::fields::Field;

#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// The MCAP recording (`stairctl climb` writes `recording.mcap` into its run directory;
    /// `stairctl record FILE` records a running set).
    recording: PathBuf,
    /// Write `replay.mcap` and `report.json` here [default: `replay/` beside the recording].
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
    /// The configuration to replay with [default: `config/` beside the recording (the run's
    /// staged files), else $STAIR_CONFIG_DIR or the nearest config/].
    #[arg(long)]
    config: Option<PathBuf>,
}

/// One output topic, recorded against replayed.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    pub topic: &'static str,
    pub recorded: usize,
    pub replayed: usize,
    /// Recorded samples with a replayed one of the same time.
    pub compared: usize,
    /// Of those, the ones equal in every field.
    pub identical: usize,
    /// The largest |recorded - replayed| over every numeric field of every compared sample (a
    /// value on one side and NaN on the other counts as infinite).
    pub max_abs_diff: f64,
    /// The first compared sample that differs: its time and the field that differs most.
    pub first_difference: Option<Difference>,
}

#[derive(Debug, Clone, Serialize)]
pub struct Difference {
    pub acquired_ns: u64,
    pub field: String,
    pub recorded: Value,
    pub replayed: Value,
}

/// What the recording held of each input topic.
#[derive(Debug, Clone, Default, Serialize)]
pub struct InputStats {
    pub messages: u64,
    /// Gaps in a publisher's sequence numbers: samples the recorder missed.
    pub lost: u64,
    /// The first recorded sequence number: above 1, the recording began after the publisher's
    /// first samples (which a replayed task then never saw).
    pub first_seq: u64,
    pub undecodable: u64,
}

#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub recording: PathBuf,
    pub config: PathBuf,
    pub outputs: Vec<Comparison>,
    pub inputs: BTreeMap<&'static str, InputStats>,
    /// Recorded commands where the replayed controller was not due to step.
    pub steps_not_due: u64,
    /// Inputs a replayed task could not hold for their tick (none expected).
    pub inputs_not_held: u64,
    /// Recorded gyro samples published before the process's estimator took its first one (it
    /// started after the recorder): left out of the replay, as the process never saw them.
    pub gyro_samples_before_start: usize,
    pub not_replayed: Vec<String>,
}

impl Report {
    /// Every compared sample of every output is identical, and there were samples to compare.
    pub fn identical(&self) -> bool {
        self.outputs
            .iter()
            .all(|c| c.compared > 0 && c.identical == c.compared)
    }
}

/// The topics replay reads, with what each becomes.
type Decode = fn(&Value) -> Result<Recorded, String>;

fn decoded<T: ShmMessage + Field>(v: &Value, wrap: fn(T) -> Message) -> Result<Recorded, String> {
    let mut header = Header::default();
    header
        .read(v.get("header").unwrap_or(&Value::Null))
        .map_err(|e| format!("header: {e}"))?;
    let mut message = T::zeroed();
    message.read(v)?;
    Ok(Recorded {
        header,
        message: wrap(message),
    })
}

/// The topic's decoder, with the topic's name as shm_types spells it.
fn decoder(topic: &str) -> Option<(&'static str, Decode)> {
    let table: [(&str, Decode); 8] = [
        (topics::LASER_SCAN.name, |v| {
            decoded(v, |s| Message::Scan(Box::new(s)))
        }),
        (topics::GYRO.name, |v| decoded(v, Message::Gyro)),
        (topics::TILT.name, |v| decoded(v, Message::Tilt)),
        (topics::MOTOR_FEEDBACK.name, |v| {
            decoded(v, Message::MotorFeedback)
        }),
        (topics::LASER_WALLS.name, |v| decoded(v, Message::Walls)),
        (topics::VISION_EDGES.name, |v| decoded(v, Message::Edges)),
        (topics::ATTITUDE.name, |v| {
            decoded(v, |a| Message::Attitude(Box::new(a)))
        }),
        (topics::TRACK_COMMAND.name, |v| decoded(v, Message::Tracks)),
    ];
    table.into_iter().find(|(name, _)| *name == topic)
}

/// Every message of the topics replay reads, with per-topic counts.
fn read_recording(bytes: &[u8]) -> anyhow::Result<(Vec<Recorded>, BTreeMap<&'static str, InputStats>)> {
    let mut recorded = Vec::new();
    let mut stats: BTreeMap<&'static str, InputStats> = BTreeMap::new();
    let mut last_seq: HashMap<(&'static str, u32), u64> = HashMap::new();
    for message in mcap::MessageStream::new(bytes)? {
        let message = message.context("reading the recording")?;
        let Some((topic, decode)) = decoder(&message.channel.topic) else {
            continue;
        };
        let s = stats.entry(topic).or_default();
        let r = serde_json::from_slice::<Value>(&message.data)
            .map_err(|e| e.to_string())
            .and_then(|v| decode(&v));
        let Ok(r) = r else {
            s.undecodable += 1;
            continue;
        };
        s.messages += 1;
        if s.first_seq == 0 {
            s.first_seq = r.header.seq;
        }
        if let Some(prev) = last_seq.insert((topic, r.header.source.0), r.header.seq)
            && r.header.seq > prev + 1
        {
            s.lost += r.header.seq - prev - 1;
        }
        recorded.push(r);
    }
    Ok((recorded, stats))
}

/// The numeric difference of two JSON values, field by field: the largest, and where.
fn diff(recorded: &Value, replayed: &Value, path: &str, worst: &mut (f64, String)) {
    let mut note = |d: f64| {
        if d > worst.0 || (worst.1.is_empty() && d > 0.0) {
            *worst = (d, path.to_string());
        }
    };
    match (recorded, replayed) {
        (Value::Object(a), Value::Object(b)) => {
            for (k, va) in a {
                if k != "header" {
                    diff(
                        va,
                        b.get(k).unwrap_or(&Value::Null),
                        &format!("{path}.{k}"),
                        worst,
                    );
                }
            }
        }
        (Value::Array(a), Value::Array(b)) => {
            for (i, (va, vb)) in a.iter().zip(b).enumerate() {
                diff(va, vb, &format!("{path}[{i}]"), worst);
            }
        }
        (Value::Number(a), Value::Number(b)) => match (a.as_f64(), b.as_f64()) {
            (Some(x), Some(y)) if x == y => {}
            (Some(x), Some(y)) => note((x - y).abs()),
            _ => note(f64::INFINITY),
        },
        (a, b) if a == b => {}
        _ => note(f64::INFINITY),
    }
}

fn compare<T: Field>(topic: &'static str, recorded: &[(Header, T)], replayed: &[(Header, T)]) -> Comparison {
    let by_time: HashMap<u64, &T> = replayed.iter().map(|(h, m)| (h.acquired_ns, m)).collect();
    let mut c = Comparison {
        topic,
        recorded: recorded.len(),
        replayed: replayed.len(),
        compared: 0,
        identical: 0,
        max_abs_diff: 0.0,
        first_difference: None,
    };
    for (h, m) in recorded {
        let Some(r) = by_time.get(&h.acquired_ns) else {
            continue;
        };
        c.compared += 1;
        let (a, b) = (m.json(), r.json());
        let mut worst = (0.0, String::new());
        diff(&a, &b, "", &mut worst);
        if worst.1.is_empty() {
            c.identical += 1;
            continue;
        }
        c.max_abs_diff = c.max_abs_diff.max(worst.0);
        if c.first_difference.is_none() {
            let pointer = worst.1.replace(['.', '['], "/").replace(']', "");
            c.first_difference = Some(Difference {
                acquired_ns: h.acquired_ns,
                field: worst.1.trim_start_matches('.').to_string(),
                recorded: a.pointer(&pointer).cloned().unwrap_or(Value::Null),
                replayed: b.pointer(&pointer).cloned().unwrap_or(Value::Null),
            });
        }
    }
    c
}

/// The recorded outputs of one kind.
fn outputs<T: Copy>(recorded: &[Recorded], pick: fn(&Message) -> Option<T>) -> Vec<(Header, T)> {
    recorded
        .iter()
        .filter_map(|r| pick(&r.message).map(|m| (r.header, m)))
        .collect()
}

fn config_dir(args: &RunArgs) -> anyhow::Result<ConfigDir> {
    if args.config.is_none()
        && let Some(beside) = args.recording.parent().map(|d| d.join("config"))
        && beside.join("robot.toml").is_file()
    {
        return Ok(ConfigDir::at(beside));
    }
    Ok(ConfigDir::discover(args.config.as_deref())?)
}

pub fn run(args: RunArgs) -> anyhow::Result<()> {
    let dir = config_dir(&args)?;
    let robot: RobotModel = dir.load("robot.toml")?;
    let profile = Profile::deployed(&dir)?;
    let bytes = std::fs::read(&args.recording).with_context(|| args.recording.display().to_string())?;
    let (recorded, inputs) = read_recording(&bytes)?;
    anyhow::ensure!(
        !recorded.is_empty(),
        "{}: no message of a replayed topic",
        args.recording.display()
    );
    let replayed = replay(&profile, &robot, &recorded)?;

    let report = Report {
        recording: args.recording.clone(),
        config: dir.root().to_path_buf(),
        outputs: vec![
            compare(
                topics::LASER_WALLS.name,
                &outputs(&recorded, |m| match m {
                    Message::Walls(w) => Some(*w),
                    _ => None,
                }),
                &replayed.walls,
            ),
            compare(
                topics::ATTITUDE.name,
                &outputs(&recorded, |m| match m {
                    Message::Attitude(a) => Some(**a),
                    _ => None,
                }),
                &replayed.attitudes,
            ),
            compare(
                topics::TRACK_COMMAND.name,
                &outputs(&recorded, |m| match m {
                    Message::Tracks(c) => Some(*c),
                    _ => None,
                }),
                &replayed.commands,
            ),
        ],
        inputs,
        steps_not_due: replayed.steps_not_due,
        inputs_not_held: replayed.not_held,
        gyro_samples_before_start: replayed.gyro_samples_before_start,
        not_replayed: vec![format!(
            "{}: camera frames are recorded decimated and as images; the recorded vision results \
             feed the estimator and the controller instead",
            topics::VISION_EDGES.name
        )],
    };

    let out = args
        .out
        .clone()
        .unwrap_or_else(|| args.recording.parent().unwrap_or(Path::new(".")).join("replay"));
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    write_mcap(&bytes, &replayed, &out.join("replay.mcap"))?;
    std::fs::write(
        out.join("report.json"),
        serde_json::to_string_pretty(&report)? + "\n",
    )?;

    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print_text(&report, &out);
    }
    Ok(())
}

fn print_text(r: &Report, out: &Path) {
    println!("replayed {} with {}", r.recording.display(), r.config.display());
    println!(
        "{:<22} {:>9} {:>9} {:>9} {:>9} {:>13}",
        "output", "recorded", "replayed", "compared", "identical", "max_abs_diff"
    );
    for c in &r.outputs {
        println!(
            "{:<22} {:>9} {:>9} {:>9} {:>9} {:>13.3e}",
            c.topic, c.recorded, c.replayed, c.compared, c.identical, c.max_abs_diff
        );
        if let Some(d) = &c.first_difference {
            println!(
                "  first difference at {} ns: {} recorded {} replayed {}",
                d.acquired_ns, d.field, d.recorded, d.replayed
            );
        }
    }
    for (topic, s) in &r.inputs {
        if s.lost > 0 || s.undecodable > 0 || s.first_seq > 1 {
            println!(
                "input {topic}: {} messages from seq {}, {} lost by the recorder, {} undecodable",
                s.messages, s.first_seq, s.lost, s.undecodable
            );
        }
    }
    for n in &r.not_replayed {
        println!("not replayed: {n}");
    }
    if r.identical() {
        println!("every replayed output is identical to the recorded one");
    }
    println!("wrote {}", out.display());
}

/// The offset of a recording's wall-clock log times from the set's monotonic clock, from its
/// `stair.clock` metadata record (`None` for a recording without one: its log times are the
/// monotonic stamps themselves).
fn recording_clock(recording: &[u8]) -> Option<ClockOffset> {
    let summary = mcap::Summary::read(recording).ok()??;
    let index = summary
        .metadata_indexes
        .iter()
        .find(|i| i.name == ClockOffset::METADATA_NAME)?;
    let record = mcap::read::metadata(recording, index).ok()?;
    ClockOffset::from_metadata(&record.metadata)
}

/// The recording, copied, with the replayed outputs on `<topic>/replayed` (the recorded topic's
/// schema), each at the log time of the recorded sample it stands beside.
fn write_mcap(recording: &[u8], replayed: &Replayed, path: &Path) -> anyhow::Result<()> {
    let clock = recording_clock(recording);
    let file = File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let mut writer = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .library(concat!("stairctl replay ", env!("CARGO_PKG_VERSION")))
        .create(BufWriter::new(file))?;
    let mut channels: HashMap<u16, u16> = HashMap::new();
    let mut schemas: HashMap<String, u16> = HashMap::new();
    // The recorded samples' log times by (topic, acquisition stamp), for the outputs replayed.
    let replayed_topics = [
        topics::LASER_WALLS.name,
        topics::ATTITUDE.name,
        topics::TRACK_COMMAND.name,
    ];
    let mut log_times: HashMap<(String, u64), u64> = HashMap::new();
    for message in mcap::MessageStream::new(recording)? {
        let message = message?;
        let ch = &message.channel;
        let id = match channels.get(&ch.id) {
            Some(&id) => id,
            None => {
                let schema_id = match &ch.schema {
                    Some(s) => writer.add_schema(&s.name, &s.encoding, &s.data)?,
                    None => 0,
                };
                schemas.insert(ch.topic.clone(), schema_id);
                let id = writer.add_channel(schema_id, &ch.topic, &ch.message_encoding, &ch.metadata)?;
                channels.insert(ch.id, id);
                id
            }
        };
        if replayed_topics.contains(&ch.topic.as_str())
            && let Some(acquired) = serde_json::from_slice::<Value>(&message.data)
                .ok()
                .and_then(|v| v["header"]["acquired_ns"].as_u64())
        {
            log_times.insert((ch.topic.clone(), acquired), message.log_time);
        }
        writer.write_to_known_channel(
            &MessageHeader {
                channel_id: id,
                sequence: message.sequence,
                log_time: message.log_time,
                publish_time: message.publish_time,
            },
            &message.data,
        )?;
    }
    let mut write = |topic: &str, header: &Header, json: Value| -> anyhow::Result<()> {
        let name = format!("{topic}/replayed");
        let schema_id = schemas.get(topic).copied().unwrap_or(0);
        let id = writer.add_channel(schema_id, &name, "json", &BTreeMap::new())?;
        let log_time = log_times
            .get(&(topic.to_string(), header.acquired_ns))
            .copied()
            .unwrap_or_else(|| clock.map_or(header.acquired_ns, |c| c.unix_ns(header.acquired_ns)));
        let mut json = json;
        if let Value::Object(m) = &mut json {
            m.insert("header".into(), header.json());
        }
        writer.write_to_known_channel(
            &MessageHeader {
                channel_id: id,
                sequence: header.seq as u32,
                log_time,
                publish_time: header.acquired_ns,
            },
            &serde_json::to_vec(&json)?,
        )?;
        Ok(())
    };
    for (h, m) in &replayed.walls {
        write(topics::LASER_WALLS.name, h, m.json())?;
    }
    for (h, m) in &replayed.attitudes {
        write(topics::ATTITUDE.name, h, m.json())?;
    }
    for (h, m) in &replayed.commands {
        write(topics::TRACK_COMMAND.name, h, m.json())?;
    }
    writer.finish()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn any_json() -> impl Strategy<Value = Value> {
        let leaf = prop_oneof![
            Just(Value::Null),
            any::<bool>().prop_map(Value::Bool),
            any::<i64>().prop_map(|n| json!(n)),
            any::<f64>().prop_map(|x| json!(x)),
            "[a-z_]{0,8}".prop_map(Value::String),
        ];
        leaf.prop_recursive(3, 64, 8, |inner| {
            prop_oneof![
                prop::collection::vec(inner.clone(), 0..8).prop_map(Value::Array),
                prop::collection::btree_map("[a-z_]{1,12}", inner, 0..8)
                    .prop_map(|m| Value::Object(m.into_iter().collect())),
            ]
        })
    }

    use serde_json::json;

    proptest! {
        /// A recording is outside input: whatever JSON a message holds, decoding it answers
        /// (a sample or the reason it is not one) and never panics.
        #[test]
        fn any_json_decodes_or_is_refused(v in any_json()) {
            for topic in [
                topics::LASER_SCAN.name, topics::GYRO.name, topics::TILT.name,
                topics::MOTOR_FEEDBACK.name, topics::LASER_WALLS.name, topics::VISION_EDGES.name,
                topics::ATTITUDE.name, topics::TRACK_COMMAND.name,
            ] {
                let (_, decode) = decoder(topic).expect("a decoder per replayed topic");
                let _ = decode(&v);
            }
        }

        #[test]
        fn any_bytes_are_read_or_refused(bytes in prop::collection::vec(any::<u8>(), 0..512)) {
            let _ = read_recording(&bytes);
        }
    }

    #[test]
    fn a_message_with_a_wrong_field_is_refused_by_name() {
        let (_, decode) = decoder(topics::GYRO.name).unwrap();
        let v = json!({ "header": { "seq": 1, "acquired_ns": 2, "published_ns": 3, "origin_ns": 2,
            "source": 9, "flags": 0 }, "rates_rad_s": [0.1, 0.2, 0.3], "board_seq": 1, "flags": 0 });
        let r = decode(&v).expect("a gyro sample");
        assert_eq!((r.header.seq, r.header.published_ns), (1, 3));
        let mut bad = v.clone();
        bad["rates_rad_s"] = json!([0.1, "x", 0.3]);
        assert!(decode(&bad).unwrap_err().contains("rates_rad_s"));
        let mut bad = v;
        bad["header"]["seq"] = json!(-1);
        assert!(decode(&bad).unwrap_err().starts_with("header: seq"));
    }

    #[test]
    fn differences_are_found_field_by_field() {
        let a = json!({ "x": 1.0, "v": [1.0, 2.0], "header": { "seq": 1 } });
        let mut worst = (0.0, String::new());
        diff(
            &a,
            &json!({ "x": 1.0, "v": [1.0, 2.0], "header": { "seq": 2 } }),
            "",
            &mut worst,
        );
        assert!(worst.1.is_empty(), "headers are not compared: {worst:?}");
        diff(&a, &json!({ "x": 1.0, "v": [1.0, 2.5] }), "", &mut worst);
        assert_eq!(worst, (0.5, ".v[1]".to_string()));
        let mut worst = (0.0, String::new());
        diff(&a, &json!({ "x": null, "v": [1.0, 2.0] }), "", &mut worst);
        assert_eq!(worst.0, f64::INFINITY);
    }
}
