//! The Foxglove sink: every topic's own JSON on a channel of its name, and Foxglove's types derived
//! from the samples (scan, camera, the body's transform, the staircase, the set's events as logs,
//! latency percentiles), all on one `foxglove::Context`, which a WebSocket server (`view`) or an
//! MCAP writer (`record`) serves.
//!
//! Nothing is encoded for a channel no sink subscribes to, so an idle view costs the drain of the
//! subscribers and nothing more.

use std::any::Any;
use std::collections::BTreeMap;
use std::sync::Arc;

use foxglove::messages::{FrameTransforms, LaserScan as FgLaserScan, Log, RawImage, SceneUpdate, log::Level};
use foxglove::{Channel, Context, PartialMetadata, RawChannel, Schema};
use serde_json::json;
use shm_types::{
    AttitudeEstimate, CameraFrame, Header, Heartbeat, LaserScan, LatencySnapshot, SimTruth, topics,
};

use stair_telemetry::{ProcessEvent, ProcessTracker};
use stairsim::scenario::StaircaseParams;

use super::convert::{self, ClockOffset};
use crate::cmd::latency::{LatencyBook, rows};
use crate::cmd::record::codec::View;
use crate::cmd::record::taps::Sink;

/// The Foxglove channels the view derives, named beside the topics they come from.
/// The camera's own channel: its frames are only ever served as images.
pub const IMAGE_CHANNEL: &str = topics::CAMERA.name;
pub const TRANSFORMS_CHANNEL: &str = "transforms";
pub const SCENE_CHANNEL: &str = "stairs/scene";
pub const LOG_CHANNEL: &str = "log";
pub const PERCENTILES_CHANNEL: &str = "system/latency/percentiles";
/// The view's own health: clients, what the server refused, what the view rejected or lost.
pub const VIEW_STATUS_CHANNEL: &str = "view/status";

/// How the view paces what it derives.
#[derive(Debug, Clone, Copy)]
pub struct Pacing {
    /// At most one body transform per this many ns of attitude stamps (the estimator publishes
    /// at the gyro's rate; a 3D panel needs far fewer).
    pub transform_period_ns: u64,
    /// The staircase and the latency percentiles are re-sent this often, for clients that join
    /// late.
    pub summary_period_ns: u64,
}

/// What the view refused or left out, by reason.
#[derive(Debug, Default, Clone)]
pub struct ViewCounters {
    pub rejected: BTreeMap<&'static str, u64>,
    pub transforms_skipped: u64,
    pub logs: u64,
}

pub struct FoxgloveSink {
    ctx: Arc<Context>,
    clock: ClockOffset,
    pacing: Pacing,
    stairs: Option<StaircaseParams>,
    raw: Vec<Arc<RawChannel>>,
    scan: Channel<FgLaserScan>,
    image: Channel<RawImage>,
    transforms: Channel<FrameTransforms>,
    scene: Channel<SceneUpdate>,
    log: Channel<Log>,
    percentiles: Arc<RawChannel>,
    status: Arc<RawChannel>,
    last_transform_ns: Option<u64>,
    truth_position: Option<[f64; 3]>,
    /// The last heartbeat of each process, to tell events from repeats.
    processes: ProcessTracker,
    latency: LatencyBook,
    last_summary_ns: Option<u64>,
    pub counters: ViewCounters,
}

impl std::fmt::Debug for FoxgloveSink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FoxgloveSink")
            .field("channels", &self.raw.len())
            .field("counters", &self.counters)
            .finish_non_exhaustive()
    }
}

/// The scan in Foxglove's type, beside the scan's own JSON (as the MCAP recording names it).
pub fn scan_channel() -> String {
    format!("{}/foxglove", topics::LASER_SCAN.name)
}

fn status_schema() -> Schema {
    let count = json!({ "type": "integer" });
    let schema = json!({
        "title": "stair.ViewStatus",
        "type": "object",
        "properties": {
            "clients": count, "client_messages_refused": count, "outbox_full_reports": count,
            "samples_lost": count, "logs": count, "transforms_paced_out": count,
            "rejected": { "type": "object", "additionalProperties": count }
        }
    });
    Schema::new("stair.ViewStatus", "jsonschema", schema.to_string().into_bytes())
}

/// What the view reports of itself each second, beside what it tallies in [`ViewCounters`].
#[derive(Debug, Clone, Copy, Default)]
pub struct ViewHealth {
    pub clients: usize,
    pub samples_lost: u64,
}

fn percentiles_schema() -> Schema {
    let schema = json!({
        "title": "stair.LatencyPercentiles",
        "type": "object",
        "properties": {
            "histograms": { "type": "array", "items": { "type": "object", "properties": {
                "process": { "type": "string" }, "kind": { "type": "string" },
                "channel": { "type": "string" }, "count": { "type": "integer" },
                "p50_us": { "type": "number" }, "p99_us": { "type": "number" },
                "p999_us": { "type": "number" }, "max_us": { "type": "number" }
            } } }
        }
    });
    Schema::new(
        "stair.LatencyPercentiles",
        "jsonschema",
        schema.to_string().into_bytes(),
    )
}

impl FoxgloveSink {
    /// `stairs`: the staircase to draw once the world shows it is simulated (a `sim/truth`
    /// sample); `None` draws none.
    pub fn new(
        ctx: &Arc<Context>,
        clock: ClockOffset,
        pacing: Pacing,
        stairs: Option<StaircaseParams>,
    ) -> anyhow::Result<Self> {
        Ok(Self {
            ctx: ctx.clone(),
            clock,
            pacing,
            stairs,
            raw: Vec::new(),
            scan: ctx.channel_builder(scan_channel()).build(),
            image: ctx.channel_builder(IMAGE_CHANNEL).build(),
            transforms: ctx.channel_builder(TRANSFORMS_CHANNEL).build(),
            scene: ctx.channel_builder(SCENE_CHANNEL).build(),
            log: ctx.channel_builder(LOG_CHANNEL).build(),
            percentiles: ctx
                .channel_builder(PERCENTILES_CHANNEL)
                .message_encoding("json")
                .schema(percentiles_schema())
                .build_raw()?,
            status: ctx
                .channel_builder(VIEW_STATUS_CHANNEL)
                .message_encoding("json")
                .schema(status_schema())
                .build_raw()?,
            last_transform_ns: None,
            truth_position: None,
            processes: ProcessTracker::default(),
            latency: LatencyBook::default(),
            last_summary_ns: None,
            counters: ViewCounters::default(),
        })
    }

    fn meta(&self, t_ns: u64) -> PartialMetadata {
        PartialMetadata {
            log_time: Some(self.clock.unix_ns(t_ns)),
        }
    }

    fn reject(&mut self, r: crate::cmd::record::codec::Rejected) {
        *self.counters.rejected.entry(r.reason()).or_default() += 1;
    }

    fn emit_log(&mut self, level: Level, name: &str, message: String, t_ns: u64) {
        self.counters.logs += 1;
        let entry = convert::log(level, name, message, t_ns, &self.clock);
        self.log.log_with_meta(&entry, self.meta(t_ns));
    }

    /// A heartbeat's news: a new process, a restart (new pid), a change of state, and inputs
    /// refused or deadlines missed since its last heartbeat.
    fn heartbeat(&mut self, hb: &Heartbeat, t_ns: u64) {
        let name = hb.process.as_str().to_string();
        for event in self.processes.observe(hb) {
            let (level, message) = match event {
                ProcessEvent::Seen { pid, state } => {
                    (Level::Info, format!("seen: pid {pid}, {}", state.name()))
                }
                ProcessEvent::Restarted { from, to, state } => (
                    Level::Error,
                    format!("restarted: pid {from} -> {to}, {}", state.name()),
                ),
                ProcessEvent::StateChanged { from, to } => {
                    let level = if to == shm_types::ProcessState::DEGRADED {
                        Level::Warning
                    } else {
                        Level::Info
                    };
                    (level, format!("{} -> {}", from.name(), to.name()))
                }
                ProcessEvent::Rejected(n) => (Level::Warning, format!("{n} inputs rejected")),
                ProcessEvent::DeadlinesMissed(n) => (Level::Warning, format!("{n} input deadlines missed")),
            };
            self.emit_log(level, &name, message, t_ns);
        }
    }

    /// Re-send what a late client needs (the staircase, the latency percentiles); call it from the
    /// loop with the set's monotonic time.
    pub fn tick(&mut self, now_ns: u64, health: ViewHealth) {
        if self
            .last_summary_ns
            .is_some_and(|t| now_ns.saturating_sub(t) < self.pacing.summary_period_ns)
        {
            return;
        }
        self.last_summary_ns = Some(now_ns);
        if let (Some(g), Some(_)) = (&self.stairs, self.truth_position)
            && self.scene.has_sinks()
        {
            self.scene.log_with_meta(
                &convert::staircase_scene(g, now_ns, &self.clock),
                self.meta(now_ns),
            );
        }
        if self.status.has_sinks() {
            let server = &crate::cmd::view::SERVER;
            let status = json!({
                "clients": health.clients,
                "client_messages_refused": server.refused(),
                "outbox_full_reports": server.outbox_full_reports(),
                "samples_lost": health.samples_lost,
                "logs": self.counters.logs,
                "transforms_paced_out": self.counters.transforms_skipped,
                "rejected": self.counters.rejected,
            });
            self.status
                .log_with_meta(status.to_string().as_bytes(), self.meta(now_ns));
        }
        if self.percentiles.has_sinks() {
            let histograms = rows(&self.latency.merged());
            if let Ok(bytes) = serde_json::to_vec(&json!({ "histograms": histograms })) {
                self.percentiles.log_with_meta(&bytes, self.meta(now_ns));
            }
        }
    }

    pub fn context(&self) -> &Arc<Context> {
        &self.ctx
    }
}

impl Sink for FoxgloveSink {
    /// Every topic's own view, JSON with its JSON Schema.
    fn add_channel(&mut self, topic: &str, view: &View) -> anyhow::Result<Option<usize>> {
        let schema = Schema::new(
            view.schema_name.clone(),
            "jsonschema",
            serde_json::to_vec(&view.schema)?,
        );
        let channel = self
            .ctx
            .channel_builder(format!("{topic}{}", view.suffix))
            .message_encoding("json")
            .schema(schema)
            .build_raw()?;
        self.raw.push(channel);
        Ok(Some(self.raw.len() - 1))
    }

    fn wants(&self, channel: usize) -> bool {
        self.raw[channel].has_sinks()
    }

    fn write(&mut self, channel: usize, header: &Header, json: &[u8]) -> anyhow::Result<()> {
        self.raw[channel].log_with_meta(json, self.meta(header.published_ns));
        Ok(())
    }

    fn observe(&mut self, topic: &'static str, sample: &dyn Any, header: &Header) -> bool {
        let t = header.acquired_ns;
        let meta = self.meta(header.published_ns);
        if topic == topics::LASER_SCAN.name {
            let Some(scan) = sample.downcast_ref::<LaserScan>() else {
                return false;
            };
            if !self.scan.has_sinks() {
                return false;
            }
            match convert::laser_scan(scan, t, &self.clock) {
                Ok(m) => self.scan.log_with_meta(&m, meta),
                Err(r) => {
                    self.reject(r);
                    return false;
                }
            }
        } else if topic == topics::CAMERA.name {
            let Some(frame) = sample.downcast_ref::<CameraFrame>() else {
                return false;
            };
            if !self.image.has_sinks() {
                return false;
            }
            match convert::raw_image(frame, t, &self.clock) {
                Ok(m) => self.image.log_with_meta(&m, meta),
                Err(r) => {
                    self.reject(r);
                    return false;
                }
            }
        } else if topic == topics::ATTITUDE.name {
            let Some(att) = sample.downcast_ref::<AttitudeEstimate>() else {
                return false;
            };
            if !self.transforms.has_sinks() {
                return false;
            }
            if self
                .last_transform_ns
                .is_some_and(|last| t.saturating_sub(last) < self.pacing.transform_period_ns)
            {
                self.counters.transforms_skipped += 1;
                return false;
            }
            self.last_transform_ns = Some(t);
            let position = self.truth_position.unwrap_or_default();
            let Some(body) = convert::body_transform(att, position, t, &self.clock) else {
                *self.counters.rejected.entry("attitude_not_finite").or_default() += 1;
                return false;
            };
            let mut transforms = convert::sensor_transforms(t, &self.clock);
            transforms.insert(0, body);
            self.transforms
                .log_with_meta(&FrameTransforms { transforms }, meta);
        } else if topic == topics::SIM_TRUTH.name {
            if let Some(truth) = sample.downcast_ref::<SimTruth>()
                && truth.position_m.iter().all(|v| v.is_finite())
            {
                self.truth_position = Some(truth.position_m);
            }
            return false;
        } else if topic == topics::HEARTBEAT.name {
            if let Some(hb) = sample.downcast_ref::<Heartbeat>() {
                self.heartbeat(hb, header.published_ns);
            }
            return false;
        } else {
            if topic == topics::LATENCY.name
                && let Some(s) = sample.downcast_ref::<LatencySnapshot>()
            {
                self.latency.add(s);
            }
            return false;
        }
        true
    }
}
