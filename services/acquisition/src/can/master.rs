//! The CANopen bus master of the two track drives: its own heartbeat, one [`DriveLink`] per drive,
//! and the conversion between track speeds and drive velocity counts.
//!
//! Pure: frames in, frames out, times in nanoseconds.

use stair_protocols::can::{CanFrame, NmtState, encode_heartbeat};

use super::drive_link::{DriveLink, LinkCounters, LinkParams, Phase};

/// Which track a drive moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Track {
    Left = 0,
    Right = 1,
}

/// The master's parameters (acquisition.toml `[can]`, robot.toml `[drives]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MasterParams {
    pub link: LinkParams,
    pub master_heartbeat_ns: u64,
    /// Node ids of the left and right drive.
    pub nodes: [u8; 2],
    /// Drive velocity counts per m/s of track speed (`RobotModel::drive_counts_per_m_s`).
    pub counts_per_m_s: f64,
}

/// The bus master.
#[derive(Debug, Clone)]
pub struct CanMaster {
    params: MasterParams,
    drives: [DriveLink; 2],
    next_heartbeat_ns: u64,
}

impl CanMaster {
    pub fn new(params: MasterParams, now_ns: u64) -> Self {
        Self {
            drives: params.nodes.map(|n| DriveLink::new(n, params.link)),
            params,
            next_heartbeat_ns: now_ns,
        }
    }

    pub fn drive(&self, track: Track) -> &DriveLink {
        &self.drives[track as usize]
    }

    /// Both drives heard and enabled: the only state in which the gate may forward commands.
    pub fn drives_ready(&self) -> bool {
        self.drives.iter().all(DriveLink::is_ready)
    }

    /// Take a frame off the bus; `true` if it came from one of the drives.
    pub fn on_frame(&mut self, frame: &CanFrame, now_ns: u64) -> bool {
        self.drives.iter_mut().any(|d| d.on_frame(frame, now_ns))
    }

    /// The master heartbeat when due, then each drive's SDO steps and timeouts.
    pub fn poll(&mut self, now_ns: u64, out: &mut Vec<CanFrame>) {
        if now_ns >= self.next_heartbeat_ns {
            // A heartbeat that fell far behind is sent once, not as a burst.
            self.next_heartbeat_ns = (self.next_heartbeat_ns + self.params.master_heartbeat_ns)
                .max(now_ns + self.params.master_heartbeat_ns / 2);
            if let Ok(f) = encode_heartbeat(self.params.link.master_node_id, NmtState::Operational) {
                out.push(f);
            }
        }
        for d in &mut self.drives {
            d.poll(now_ns, out);
        }
    }

    /// The cyclic RPDOs for track speeds `speeds_m_s` (left, right), already through the gate.
    pub fn rpdos(&mut self, speeds_m_s: [f64; 2], out: &mut Vec<CanFrame>) {
        let counts = speeds_m_s.map(|v| self.counts(v));
        for (d, c) in self.drives.iter_mut().zip(counts) {
            if let Some(f) = d.rpdo(c) {
                out.push(f);
            }
        }
    }

    /// Track speed to drive counts, rounded and saturated (the gate already bounded the speed).
    fn counts(&self, v_m_s: f64) -> i32 {
        let c = (v_m_s * self.params.counts_per_m_s).round();
        if c.is_finite() {
            c.clamp(f64::from(i32::MIN), f64::from(i32::MAX)) as i32
        } else {
            0
        }
    }

    /// Actual track speed of a drive, m/s, from its newest TPDO1.
    pub fn actual_m_s(&self, track: Track) -> f64 {
        f64::from(self.drives[track as usize].actual_velocity()) / self.params.counts_per_m_s
    }

    /// The two links' counters added up.
    pub fn counters(&self) -> LinkCounters {
        let [a, b] = self.drives.each_ref().map(DriveLink::counters);
        LinkCounters {
            silent: a.silent + b.silent,
            sdo_timeouts: a.sdo_timeouts + b.sdo_timeouts,
            sdo_aborts: a.sdo_aborts + b.sdo_aborts,
            faults: a.faults + b.faults,
            enables: a.enables + b.enables,
            bad_frames: a.bad_frames + b.bad_frames,
        }
    }

    /// Phases of the two links, for logs.
    pub fn phases(&self) -> [Phase; 2] {
        self.drives.each_ref().map(DriveLink::phase)
    }
}
