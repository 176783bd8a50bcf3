//! `config/acquisition.toml`: how the drivers talk to the devices and how the actuator gate decides.
//!
//! Robot facts (sensor rates, node ids, speed and acceleration limits) stay in `robot.toml`; this
//! file only holds what the acquisition processes alone need.

use std::time::Duration;

use serde::Deserialize;
use stair_config::{Validate, Validator};

/// The whole file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AcquisitionConfig {
    pub gate: GateParams,
    pub can: CanParams,
    pub laser: SerialDeviceParams,
    pub tilt: TiltParams,
    pub camera: CameraParams,
}

/// The actuator gate (safety chain: nothing stale, inactive or unpermitted reaches the tracks).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GateParams {
    /// A track command older than this (since its publication) is stale.
    pub command_deadline_ms: u64,
    /// Period of the RPDO refresh, gate re-evaluation and motor feedback.
    pub can_cycle_ms: u64,
}

impl GateParams {
    pub fn command_deadline(&self) -> Duration {
        Duration::from_millis(self.command_deadline_ms)
    }

    pub fn can_cycle(&self) -> Duration {
        Duration::from_millis(self.can_cycle_ms)
    }
}

/// Which CAN backend carries the frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CanBackend {
    /// The simulator's bus: `shm_types::topics::CAN_BUS` over iceoryx2.
    Iceoryx,
    /// A kernel CAN interface (the robot).
    Socketcan,
}

/// The CAN bus and the CANopen master.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CanParams {
    pub backend: CanBackend,
    pub interface: String,
    /// First delay before reopening a socketcan interface that is missing or vanished; doubled
    /// after each failed attempt up to `reopen_backoff_max_ms`, so a missing interface is
    /// retried quickly at first without a busy loop of failing opens later.
    pub reopen_backoff_min_ms: u64,
    pub reopen_backoff_max_ms: u64,
    /// A gyro frame more than this many samples ahead of the previous one is held until the next
    /// frame follows it (`can::gyro`): a stray frame on the board's id is not published.
    pub gyro_max_gap: u8,
    pub master_node_id: u8,
    pub master_heartbeat_ms: u64,
    pub drive_heartbeat_ms: u16,
    pub drive_consumer_timeout_ms: u16,
    pub drive_silent_ms: u64,
    pub sdo_timeout_ms: u64,
    pub sdo_retries: u32,
}

/// A serial device with a request/response bring-up followed by a stream (the LMS-200).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SerialDeviceParams {
    /// Device path on the robot, or `"sim"` for the path the simulator publishes on `sim/devices`.
    pub device: String,
    pub response_timeout_ms: u64,
    pub mode_switch_timeout_ms: u64,
    pub baud_settle_ms: u64,
    pub stream_timeout_ms: u64,
    pub request_retries: u32,
}

/// The TCM2 line.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TiltParams {
    pub device: String,
    pub response_timeout_ms: u64,
    pub stream_timeout_ms: u64,
    pub request_retries: u32,
}

/// Where camera frames come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CameraSource {
    /// The simulator's frame grabber topic `sim/camera`.
    Sim,
    /// A V4L2 capture node (`device`): the robot's frame grabber, or the simulator's frames
    /// through a loopback node.
    V4l2,
}

/// The camera process (`acq-camera`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraParams {
    pub source: CameraSource,
    /// No frame for this long is a missed deadline (counted; the process reports DEGRADED).
    pub frame_deadline_ms: u64,
    /// The V4L2 capture node (`source = "v4l2"`).
    pub device: String,
    /// mmap buffers requested from the driver: enough that a late wake-up does not make the
    /// driver drop a frame, few enough that the newest frame is not queued behind old ones.
    pub buffers: u32,
    /// Streaming but no frame for this long: the device is taken as hung and reopened.
    pub stall_timeout_ms: u64,
    /// First wait before reopening a failed or missing device; doubles up to `backoff_max_ms`.
    pub backoff_initial_ms: u64,
    pub backoff_max_ms: u64,
}

impl CameraParams {
    pub fn frame_deadline(&self) -> Duration {
        Duration::from_millis(self.frame_deadline_ms)
    }
}

impl Validate for AcquisitionConfig {
    fn validate(&self, v: &mut Validator) {
        v.section("gate", &self.gate);
        v.section("can", &self.can);
        v.section("laser", &self.laser);
        v.section("tilt", &self.tilt);
        v.section("camera", &self.camera);
    }
}

impl Validate for GateParams {
    fn validate(&self, v: &mut Validator) {
        v.range_int("command_deadline_ms", self.command_deadline_ms, 5, 2_000);
        v.range_int("can_cycle_ms", self.can_cycle_ms, 1, 100);
        v.ensure(
            "can_cycle_ms",
            self.can_cycle_ms <= self.command_deadline_ms,
            "the CAN cycle must not be longer than the command deadline it enforces",
        );
    }
}

impl Validate for CanParams {
    fn validate(&self, v: &mut Validator) {
        v.ensure(
            "interface",
            !self.interface.is_empty() && self.interface.len() < 16,
            "a network interface name of 1 to 15 bytes",
        );
        v.range_int("gyro_max_gap", self.gyro_max_gap, 1, 254);
        v.range_int("reopen_backoff_min_ms", self.reopen_backoff_min_ms, 10, 10_000);
        v.range_int("reopen_backoff_max_ms", self.reopen_backoff_max_ms, 10, 60_000);
        v.ensure(
            "reopen_backoff_max_ms",
            self.reopen_backoff_max_ms >= self.reopen_backoff_min_ms,
            "must not be shorter than reopen_backoff_min_ms",
        );
        v.range_int("master_node_id", self.master_node_id, 1, 127);
        v.range_int("master_heartbeat_ms", self.master_heartbeat_ms, 5, 1_000);
        v.range_int("drive_heartbeat_ms", self.drive_heartbeat_ms, 5, 1_000);
        v.range_int(
            "drive_consumer_timeout_ms",
            self.drive_consumer_timeout_ms,
            10,
            5_000,
        );
        v.ensure(
            "drive_consumer_timeout_ms",
            u64::from(self.drive_consumer_timeout_ms) >= 2 * self.master_heartbeat_ms,
            "must cover at least two master heartbeats, or one late heartbeat stops the drives",
        );
        v.range_int("drive_silent_ms", self.drive_silent_ms, 10, 5_000);
        v.ensure(
            "drive_silent_ms",
            self.drive_silent_ms >= 2 * u64::from(self.drive_heartbeat_ms),
            "must cover at least two drive heartbeats",
        );
        v.range_int("sdo_timeout_ms", self.sdo_timeout_ms, 5, 5_000);
        v.range_int("sdo_retries", self.sdo_retries, 0, 20);
    }
}

impl Validate for SerialDeviceParams {
    fn validate(&self, v: &mut Validator) {
        v.ensure("device", !self.device.is_empty(), "a device path or \"sim\"");
        v.range_int("response_timeout_ms", self.response_timeout_ms, 10, 10_000);
        v.range_int("mode_switch_timeout_ms", self.mode_switch_timeout_ms, 10, 30_000);
        v.range_int("baud_settle_ms", self.baud_settle_ms, 0, 2_000);
        v.range_int("stream_timeout_ms", self.stream_timeout_ms, 50, 60_000);
        v.range_int("request_retries", self.request_retries, 0, 20);
    }
}

impl Validate for TiltParams {
    fn validate(&self, v: &mut Validator) {
        v.ensure("device", !self.device.is_empty(), "a device path or \"sim\"");
        v.range_int("response_timeout_ms", self.response_timeout_ms, 10, 10_000);
        v.range_int("stream_timeout_ms", self.stream_timeout_ms, 50, 60_000);
        v.range_int("request_retries", self.request_retries, 0, 20);
    }
}

impl Validate for CameraParams {
    fn validate(&self, v: &mut Validator) {
        v.range_int("frame_deadline_ms", self.frame_deadline_ms, 10, 10_000);
        v.ensure(
            "device",
            !self.device.is_empty(),
            "a V4L2 capture node such as /dev/video0",
        );
        v.range_int("buffers", self.buffers, 2, 32);
        v.range_int("stall_timeout_ms", self.stall_timeout_ms, 100, 60_000);
        v.ensure(
            "stall_timeout_ms",
            self.stall_timeout_ms >= self.frame_deadline_ms,
            "must not be shorter than frame_deadline_ms: a late frame is overdue before the device is reopened",
        );
        v.range_int("backoff_initial_ms", self.backoff_initial_ms, 10, 10_000);
        v.range_int("backoff_max_ms", self.backoff_max_ms, 10, 60_000);
        v.ensure(
            "backoff_max_ms",
            self.backoff_max_ms >= self.backoff_initial_ms,
            "must not be shorter than backoff_initial_ms",
        );
    }
}
