//! A recorded bus checked against the robot's CAN protocol: the CiA 402 drive profile as the
//! master uses it, and the gyro board's frame.
//!
//! An independent recorder (can-utils' `candump -L`) sees every frame on the wire; feeding its log
//! through this audit with the project's own decoders checks both sides of the bus from outside:
//!
//! - every frame on an id the robot uses decodes (right length, defined bits, known states);
//! - each drive's reported CiA 402 state follows from its previous one by the controlwords the
//!   master sent it (RPDO1 and SDO writes of 0x6040), an automatic transition, or a fault;
//! - no RPDO1 commands a non-zero velocity to a drive whose newest report is not Operation
//!   enabled, for longer than a grace time (one report may be in flight);
//! - every SDO answer answers the request the master sent that node last.
//!
//! Foreign frames (ids the robot does not use) and kernel error reports are counted, not
//! violations: a bus may carry other nodes, and errors are the wire's, not the protocol's.
//! Pure: lines in, a report out.

use std::collections::BTreeMap;

use super::candump::{LoggedFrame, parse_line};
use super::canopen::{
    CobFunction, NmtCommand, NmtState, SdoRequest, SdoResponse, decode_heartbeat, decode_nmt,
    decode_sdo_request, decode_sdo_response,
};
use super::cia402::{Cia402State, Rpdo1, Tpdo1, objects};
use super::gyro::{GyroFrameFormat, GyroSample};
use super::{CanError, CanFrame};

/// What the audit knows about the bus (robot.toml and acquisition.toml).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AuditParams {
    pub gyro: GyroFrameFormat,
    /// Node ids of the two drives.
    pub drives: [u8; 2],
    /// The master's node id (its heartbeat is 0x700 + id).
    pub master_node: u8,
    /// How long a drive may be commanded to move after its newest report left Operation enabled
    /// (the master learns it from that very report).
    pub motion_grace_ns: u64,
}

/// What a frame is, for counting by kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum FrameKind {
    Gyro,
    Tpdo,
    Rpdo,
    Heartbeat,
    SdoRequest,
    SdoResponse,
    Emergency,
    Nmt,
    Sync,
    /// A kernel error report.
    Error,
    Remote,
    Extended,
    Fd,
    /// An 11-bit id the robot does not use.
    Foreign,
}

impl FrameKind {
    pub fn name(self) -> &'static str {
        match self {
            FrameKind::Gyro => "gyro",
            FrameKind::Tpdo => "tpdo",
            FrameKind::Rpdo => "rpdo",
            FrameKind::Heartbeat => "heartbeat",
            FrameKind::SdoRequest => "sdo_request",
            FrameKind::SdoResponse => "sdo_response",
            FrameKind::Emergency => "emcy",
            FrameKind::Nmt => "nmt",
            FrameKind::Sync => "sync",
            FrameKind::Error => "error",
            FrameKind::Remote => "remote",
            FrameKind::Extended => "extended",
            FrameKind::Fd => "fd",
            FrameKind::Foreign => "foreign",
        }
    }
}

/// The kind and node of a standard frame under `params` (node `None` for broadcast services and
/// foreign ids).
pub fn classify(params: &AuditParams, frame: &CanFrame) -> (FrameKind, Option<u8>) {
    if frame.id == params.gyro.cob_id() {
        return (FrameKind::Gyro, None);
    }
    match CobFunction::of(frame.id) {
        Some(CobFunction::Nmt) => (FrameKind::Nmt, None),
        Some(CobFunction::Sync) => (FrameKind::Sync, None),
        Some(CobFunction::Heartbeat(n)) => (FrameKind::Heartbeat, Some(n)),
        Some(CobFunction::Emergency(n)) => (FrameKind::Emergency, Some(n)),
        Some(CobFunction::Tpdo(_, n)) => (FrameKind::Tpdo, Some(n)),
        Some(CobFunction::Rpdo(_, n)) => (FrameKind::Rpdo, Some(n)),
        Some(CobFunction::SdoRequest(n)) => (FrameKind::SdoRequest, Some(n)),
        Some(CobFunction::SdoResponse(n)) => (FrameKind::SdoResponse, Some(n)),
        None => (FrameKind::Foreign, None),
    }
}

/// One line saying what a standard frame carries, decoded by the project's decoders (or why it
/// does not decode), for the operator's probe.
pub fn describe(params: &AuditParams, frame: &CanFrame) -> String {
    let (kind, node) = classify(params, frame);
    let n = node.unwrap_or(0);
    let text = match kind {
        FrameKind::Gyro => params.gyro.decode(frame).map(|s| {
            let r = params
                .gyro
                .rates_deg_s(&s)
                .map(|r| r.map_or("invalid".into(), |v| format!("{v:.3}")));
            format!(
                "gyro seq {} rates [{}, {}, {}] deg/s",
                s.sequence, r[0], r[1], r[2]
            )
        }),
        FrameKind::Tpdo if frame.id == 0x180 + u16::from(n) => Tpdo1::decode(frame, n).map(|p| {
            let state = p.state().map_or("undefined".into(), |s| format!("{s:?}"));
            format!(
                "node {n} TPDO1 statusword 0x{:04X} ({state}) actual velocity {}",
                p.statusword, p.actual_velocity
            )
        }),
        FrameKind::Rpdo if frame.id == 0x200 + u16::from(n) => Rpdo1::decode(frame, n).map(|p| {
            format!(
                "node {n} RPDO1 controlword 0x{:04X} target velocity {}",
                p.controlword, p.target_velocity
            )
        }),
        FrameKind::Heartbeat => decode_heartbeat(frame).map(|(_, s)| format!("node {n} heartbeat {s:?}")),
        FrameKind::SdoRequest => {
            decode_sdo_request(frame).map(|(_, r)| format!("node {n} SDO request {r:?}"))
        }
        FrameKind::SdoResponse => {
            decode_sdo_response(frame).map(|(_, r)| format!("node {n} SDO answer {r:?}"))
        }
        FrameKind::Nmt => decode_nmt(frame).map(|(c, to)| format!("NMT {c:?} to node {to}")),
        FrameKind::Emergency => Ok(format!("node {n} EMCY {:02X?}", frame.payload().unwrap_or(&[]))),
        other => Ok(format!(
            "{} id 0x{:03X} len {}",
            other.name(),
            frame.id,
            frame.len
        )),
    };
    text.unwrap_or_else(|e| format!("{} of node {n}: does not decode: {e}", kind.name()))
}

/// A protocol violation, with where it was found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Violation {
    /// 1-based line of the log.
    pub line: usize,
    pub time_ns: u64,
    pub what: String,
}

/// A drive state change seen in its reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Transition {
    pub time_ns: u64,
    pub from: Option<Cia402State>,
    pub to: Cia402State,
}

/// One drive's part of the report.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DriveReport {
    pub node: u8,
    pub transitions: Vec<Transition>,
    pub rpdos: u64,
    pub moving_rpdos: u64,
    pub min_target_velocity: Option<i32>,
    pub max_target_velocity: Option<i32>,
    pub last_target_velocity: Option<i32>,
    pub emergencies: u64,
    pub boot_ups: u64,
}

/// The gyro board's part of the report.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct GyroReport {
    pub samples: u64,
    /// Places where the sequence counter skipped.
    pub gaps: u64,
    /// Samples missing in those gaps.
    pub lost: u64,
    pub first_time_ns: Option<u64>,
    pub last_time_ns: Option<u64>,
}

impl GyroReport {
    /// Samples per second between the first and the last sample.
    pub fn rate_hz(&self) -> Option<f64> {
        let (a, b) = (self.first_time_ns?, self.last_time_ns?);
        (b > a && self.samples > 1).then(|| (self.samples - 1) as f64 / ((b - a) as f64 * 1e-9))
    }
}

/// Unanswered SDO requests remembered per drive. Generous: in the emulated guest (25x slower than
/// the host) the master retried configuration requests faster than the drives answered, and with 8
/// remembered an answer outlived its request and was flagged as unasked.
const MAX_PENDING_SDO: usize = 64;

/// Violations kept in full; beyond that they are only counted.
const MAX_KEPT: usize = 200;

/// The whole report.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct AuditReport {
    pub lines: usize,
    pub frames: u64,
    /// Frames by (kind, node).
    pub by_kind: BTreeMap<(FrameKind, Option<u8>), u64>,
    /// Lines that are not `candump -L` frames, by reason.
    pub malformed_lines: BTreeMap<&'static str, u64>,
    /// Error reports by class name.
    pub error_classes: BTreeMap<&'static str, u64>,
    pub interfaces: Vec<String>,
    pub gyro: GyroReport,
    pub drives: Vec<DriveReport>,
    pub violations: Vec<Violation>,
    pub violation_count: u64,
    pub first_time_ns: Option<u64>,
    pub last_time_ns: Option<u64>,
}

impl AuditReport {
    /// The log keeps to the protocol: no violation and no line that is not a frame.
    pub fn passed(&self) -> bool {
        self.violation_count == 0 && self.malformed_lines.is_empty()
    }
}

/// The set of CiA 402 states a drive may be in, as a bit set over [`STATES`].
type StateSet = u8;

const STATES: [Cia402State; 8] = [
    Cia402State::NotReadyToSwitchOn,
    Cia402State::SwitchOnDisabled,
    Cia402State::ReadyToSwitchOn,
    Cia402State::SwitchedOn,
    Cia402State::OperationEnabled,
    Cia402State::QuickStopActive,
    Cia402State::FaultReactionActive,
    Cia402State::Fault,
];
const ANY_STATE: StateSet = 0xFF;

fn bit(s: Cia402State) -> StateSet {
    1 << STATES.iter().position(|&x| x == s).unwrap_or(0)
}

/// The states reachable without a command: a fault at any time, the profile's automatic
/// transitions (0 -> 1 after self-test, 13 -> 14 fault reaction done, quick stop completed), and
/// an enabled drive's own quick stop on a communication error (0x6007 abort connection option
/// code 3: the reaction to a lost master heartbeat).
fn with_automatic(set: StateSet) -> StateSet {
    use Cia402State::*;
    let mut out = set | bit(FaultReactionActive) | bit(Fault);
    if set & bit(OperationEnabled) != 0 {
        out |= bit(QuickStopActive);
    }
    if set & bit(NotReadyToSwitchOn) != 0 {
        out |= bit(SwitchOnDisabled);
    }
    if set & bit(QuickStopActive) != 0 {
        out |= bit(SwitchOnDisabled);
    }
    out
}

#[derive(Debug, Clone)]
struct DriveTrack {
    report: DriveReport,
    possible: StateSet,
    last: Option<(Cia402State, u64)>,
    last_controlword: u16,
    seen_request: bool,
    /// SDO requests not answered yet, oldest first (a few: the master may move on before a
    /// late answer arrives).
    pending_sdo: Vec<(u16, u8)>,
}

/// Feeds log lines, one at a time; [`BusAudit::finish`] gives the report.
#[derive(Debug, Clone)]
pub struct BusAudit {
    params: AuditParams,
    report: AuditReport,
    drives: [DriveTrack; 2],
    last_gyro: Option<GyroSample>,
}

impl BusAudit {
    pub fn new(params: AuditParams) -> Self {
        let track = |node| DriveTrack {
            report: DriveReport {
                node,
                ..DriveReport::default()
            },
            possible: ANY_STATE,
            last: None,
            last_controlword: 0,
            seen_request: false,
            pending_sdo: Vec::new(),
        };
        Self {
            params,
            report: AuditReport::default(),
            drives: params.drives.map(track),
            last_gyro: None,
        }
    }

    /// Audits a whole log text.
    pub fn run(params: AuditParams, text: &str) -> AuditReport {
        let mut a = Self::new(params);
        for line in text.lines() {
            a.line(line);
        }
        a.finish()
    }

    fn violation(&mut self, time_ns: u64, what: String) {
        self.report.violation_count += 1;
        if self.report.violations.len() < MAX_KEPT {
            self.report.violations.push(Violation {
                line: self.report.lines,
                time_ns,
                what,
            });
        }
    }

    /// One line of the log.
    pub fn line(&mut self, text: &str) {
        self.report.lines += 1;
        let parsed = match parse_line(text) {
            Ok(Some(l)) => l,
            Ok(None) => return,
            Err(e) => {
                *self.report.malformed_lines.entry(e.reason()).or_default() += 1;
                return;
            }
        };
        if !self.report.interfaces.iter().any(|i| i == parsed.interface) {
            self.report.interfaces.push(parsed.interface.to_string());
        }
        let t = parsed.time_ns;
        self.report.first_time_ns.get_or_insert(t);
        self.report.last_time_ns = Some(t);
        self.report.frames += 1;
        let (kind, node) = match parsed.frame {
            LoggedFrame::Standard(f) => {
                let (kind, node) = classify(&self.params, &f);
                self.frame(kind, node, &f, t);
                (kind, node)
            }
            LoggedFrame::Error(e) => {
                for c in e.classes() {
                    *self.report.error_classes.entry(c.name()).or_default() += 1;
                }
                (FrameKind::Error, None)
            }
            LoggedFrame::Remote { .. } => (FrameKind::Remote, None),
            LoggedFrame::Extended { .. } => (FrameKind::Extended, None),
            LoggedFrame::Fd { .. } => (FrameKind::Fd, None),
        };
        *self.report.by_kind.entry((kind, node)).or_default() += 1;
    }

    fn drive_index(&self, node: Option<u8>) -> Option<usize> {
        let n = node?;
        self.params.drives.iter().position(|&d| d == n)
    }

    fn bad(&mut self, t: u64, what: &str, e: CanError) {
        self.violation(t, format!("{what}: {e}"));
    }

    fn frame(&mut self, kind: FrameKind, node: Option<u8>, f: &CanFrame, t: u64) {
        let drive = self.drive_index(node);
        match (kind, drive) {
            (FrameKind::Gyro, _) => self.gyro(f, t),
            (FrameKind::Tpdo, Some(d)) if f.id == 0x180 + u16::from(self.params.drives[d]) => {
                match Tpdo1::decode(f, self.params.drives[d]) {
                    Ok(p) => self.observed(d, p.statusword, t),
                    Err(e) => self.bad(t, &format!("drive {} TPDO1", self.params.drives[d]), e),
                }
            }
            (FrameKind::Rpdo, Some(d)) if f.id == 0x200 + u16::from(self.params.drives[d]) => {
                match Rpdo1::decode(f, self.params.drives[d]) {
                    Ok(p) => self.rpdo(d, p, t),
                    Err(e) => self.bad(t, &format!("drive {} RPDO1", self.params.drives[d]), e),
                }
            }
            (FrameKind::Heartbeat, _) if node == Some(self.params.master_node) || drive.is_some() => {
                match decode_heartbeat(f) {
                    Ok((_, NmtState::BootUp)) => {
                        if let Some(d) = drive {
                            let tr = &mut self.drives[d];
                            tr.report.boot_ups += 1;
                            tr.possible = ANY_STATE;
                            tr.pending_sdo.clear();
                        }
                    }
                    Ok(_) => {}
                    Err(e) => self.bad(t, &format!("heartbeat of node {}", node.unwrap_or(0)), e),
                }
            }
            (FrameKind::Emergency, Some(d)) => self.drives[d].report.emergencies += 1,
            (FrameKind::SdoRequest, Some(d)) => match decode_sdo_request(f) {
                Ok((_, r)) => self.sdo_request(d, r),
                Err(e) => self.bad(t, &format!("SDO request to drive {}", self.params.drives[d]), e),
            },
            (FrameKind::SdoResponse, Some(d)) => match decode_sdo_response(f) {
                Ok((_, r)) => self.sdo_response(d, r, t),
                Err(e) => self.bad(t, &format!("SDO response of drive {}", self.params.drives[d]), e),
            },
            (FrameKind::Nmt, _) => match decode_nmt(f) {
                Ok((NmtCommand::ResetNode | NmtCommand::ResetCommunication, n)) => {
                    for tr in &mut self.drives {
                        if n == 0 || n == tr.report.node {
                            tr.possible = ANY_STATE;
                        }
                    }
                }
                Ok(_) => {}
                Err(e) => self.bad(t, "NMT", e),
            },
            _ => {}
        }
    }

    fn gyro(&mut self, f: &CanFrame, t: u64) {
        match self.params.gyro.decode(f) {
            Ok(s) => {
                let g = &mut self.report.gyro;
                g.samples += 1;
                g.first_time_ns.get_or_insert(t);
                g.last_time_ns = Some(t);
                if let Some(prev) = self.last_gyro {
                    let lost = s.lost_since(&prev);
                    if lost != 0 && lost != u8::MAX {
                        g.gaps += 1;
                        g.lost += u64::from(lost);
                    }
                }
                self.last_gyro = Some(s);
            }
            Err(e) => self.bad(t, "gyro frame", e),
        }
    }

    /// A reported statusword (TPDO1, or an SDO upload of 0x6041).
    fn observed(&mut self, d: usize, statusword: u16, t: u64) {
        let node = self.params.drives[d];
        let state = match Cia402State::from_statusword(statusword) {
            Ok(s) => s,
            Err(e) => return self.bad(t, &format!("drive {node} statusword"), e),
        };
        let tr = &mut self.drives[d];
        let allowed = with_automatic(tr.possible);
        let previous = tr.last.map(|(s, _)| s);
        let illegal = allowed & bit(state) == 0;
        if previous != Some(state) {
            tr.report.transitions.push(Transition {
                time_ns: t,
                from: previous,
                to: state,
            });
            tr.last = Some((state, t));
        }
        tr.possible = bit(state);
        if illegal {
            self.violation(
                t,
                format!(
                    "drive {node}: {state:?} after {previous:?} is no CiA 402 transition for the controlwords sent"
                ),
            );
        }
    }

    fn controlword(&mut self, d: usize, cw: u16) {
        let tr = &mut self.drives[d];
        let mut next = tr.possible;
        for (i, s) in STATES.iter().enumerate() {
            if tr.possible & (1 << i) != 0 {
                next |= bit(s.on_controlword(tr.last_controlword, cw));
            }
        }
        tr.possible = next;
        tr.last_controlword = cw;
    }

    fn rpdo(&mut self, d: usize, p: Rpdo1, t: u64) {
        let node = self.params.drives[d];
        self.controlword(d, p.controlword);
        let grace = self.params.motion_grace_ns;
        let tr = &mut self.drives[d];
        let r = &mut tr.report;
        r.rpdos += 1;
        let v = p.target_velocity;
        r.min_target_velocity = Some(r.min_target_velocity.map_or(v, |m| m.min(v)));
        r.max_target_velocity = Some(r.max_target_velocity.map_or(v, |m| m.max(v)));
        r.last_target_velocity = Some(v);
        if v != 0 {
            r.moving_rpdos += 1;
            if let Some((state, since)) = tr.last
                && !state.is_enabled()
                && t.saturating_sub(since) > grace
            {
                self.violation(
                    t,
                    format!("drive {node}: target velocity {v} commanded while it reports {state:?}"),
                );
            }
        }
    }

    fn sdo_request(&mut self, d: usize, r: SdoRequest) {
        match r {
            SdoRequest::Download {
                index,
                subindex,
                data,
            } => {
                self.asked(d, (index, subindex));
                if index == objects::CONTROLWORD && subindex == 0 {
                    self.controlword(d, data.as_u32() as u16);
                }
            }
            SdoRequest::Upload { index, subindex } => self.asked(d, (index, subindex)),
            SdoRequest::Abort { .. } => {}
        }
    }

    fn asked(&mut self, d: usize, object: (u16, u8)) {
        let tr = &mut self.drives[d];
        tr.seen_request = true;
        // Every request a drive receives is answered once: a request repeated after a timeout may
        // be answered twice (the first answer late), so each one is pending on its own.
        if tr.pending_sdo.len() >= MAX_PENDING_SDO {
            tr.pending_sdo.remove(0);
        }
        tr.pending_sdo.push(object);
    }

    fn sdo_response(&mut self, d: usize, r: SdoResponse, t: u64) {
        let node = self.params.drives[d];
        let (index, subindex) = match r {
            SdoResponse::Downloaded { index, subindex }
            | SdoResponse::Uploaded { index, subindex, .. }
            | SdoResponse::Abort { index, subindex, .. } => (index, subindex),
        };
        // The answer must be to a request the master sent the node and that is not answered yet
        // (a late answer may come after the master moved on, and a repeated request is answered
        // again); a log that starts mid-transfer sees answers before any request.
        let pending = &mut self.drives[d].pending_sdo;
        if let Some(i) = pending.iter().position(|&p| p == (index, subindex)) {
            pending.remove(i);
        } else if self.drives[d].seen_request {
            self.violation(
                t,
                format!("drive {node}: SDO answer for 0x{index:04X}:{subindex}, which was not asked"),
            );
        }
        if let SdoResponse::Uploaded {
            index: objects::STATUSWORD,
            subindex: 0,
            data,
        } = r
        {
            self.observed(d, data.as_u32() as u16, t);
        }
    }

    pub fn finish(mut self) -> AuditReport {
        self.report.drives = self.drives.into_iter().map(|t| t.report).collect();
        self.report
    }
}

#[cfg(test)]
mod tests;
