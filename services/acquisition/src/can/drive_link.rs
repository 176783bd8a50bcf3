//! The master's view of one CiA 402 drive: configuration and enabling by SDO, then cyclic RPDOs,
//! with the drive's liveness watched from every frame it sends.
//!
//! Phases:
//! 1. *Unheard*: nothing received from the drive lately. The master asks for its device type
//!    (SDO upload 0x1000) every SDO timeout; any frame from the drive moves on.
//! 2. *Configuring*: SDO downloads, each confirmed before the next: target velocity 0 (0x60FF, so
//!    an enable never starts the motor with a stale target), producer heartbeat (0x1017), consumer
//!    heartbeat of the master (0x1016:01, so the drive stops by itself when the master dies), mode
//!    of operation profile velocity (0x6060 = 3); then NMT start.
//! 3. *Enabling*: read the statusword (0x6041) and write the controlword CiA 402 prescribes for the
//!    state it reports ([`next_controlword`]), until the drive reports Operation enabled.
//! 4. *Enabled*: the master sends RPDO1 (controlword 0x0F + target velocity) every CAN cycle; the
//!    drive answers with TPDO1 (statusword + actual velocity). A TPDO1 that reports any other
//!    state (a fault, a quick stop) sends the link back to enabling; a heartbeat that reports an
//!    NMT state other than operational (the drive dropped to pre-operational) back to configuring.
//!
//! A drive silent for longer than the silence limit is a fault: counted, reported, and while it
//! lasts the master sends it quick stop with zero target each cycle (it may still be listening).
//!
//! Pure: frames in, frames out, times in nanoseconds.

use stair_protocols::can::{
    CanFrame, Cia402State, CobFunction, NmtCommand, NmtState, SdoData, SdoRequest, SdoResponse, Tpdo1,
    controlword, decode_heartbeat, decode_sdo_response, encode_nmt, encode_sdo_request, next_controlword,
    objects,
};

/// Device type object, read to find out whether a drive is there.
const DEVICE_TYPE: u16 = 0x1000;
const CONSUMER_HEARTBEAT: u16 = 0x1016;
const PRODUCER_HEARTBEAT: u16 = 0x1017;
/// CiA 402 profile velocity: the mode whose target is 0x60FF, the object RPDO1 carries.
const PROFILE_VELOCITY: i8 = 3;
/// Controlword steps tried before the enable is given up and the configuration restarted.
const MAX_ENABLE_STEPS: u32 = 8;

/// What the master needs to know to run a drive.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LinkParams {
    pub master_node_id: u8,
    pub drive_heartbeat_ms: u16,
    pub drive_consumer_timeout_ms: u16,
    pub silent_ns: u64,
    pub sdo_timeout_ns: u64,
    pub sdo_retries: u32,
}

/// Where the link is; see the module documentation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    Unheard,
    Configuring { step: usize },
    Enabling { steps: u32 },
    Enabled,
}

/// Events a link counts, for the process's heartbeat.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkCounters {
    /// Times the drive fell silent past the limit.
    pub silent: u64,
    pub sdo_timeouts: u64,
    pub sdo_aborts: u64,
    /// Times an enabled drive reported another state (fault, quick stop) or left operational.
    pub faults: u64,
    /// Times the link reached Operation enabled.
    pub enables: u64,
    /// Frames from this drive that did not decode.
    pub bad_frames: u64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Pending {
    request: SdoRequest,
    deadline_ns: u64,
    tries: u32,
}

/// The master's state for one drive node.
#[derive(Debug, Clone)]
pub struct DriveLink {
    node: u8,
    params: LinkParams,
    phase: Phase,
    pending: Option<Pending>,
    last_heard_ns: Option<u64>,
    /// Silent now (past the limit), and counted.
    silent: bool,
    /// NMT start was sent at least once: the drive may be running and must get quick stop if lost.
    started: bool,
    last_controlword: u16,
    statusword: u16,
    actual_velocity: i32,
    next_probe_ns: u64,
    counters: LinkCounters,
}

impl DriveLink {
    pub fn new(node: u8, params: LinkParams) -> Self {
        Self {
            node,
            params,
            phase: Phase::Unheard,
            pending: None,
            last_heard_ns: None,
            silent: false,
            started: false,
            last_controlword: 0,
            statusword: 0,
            actual_velocity: 0,
            next_probe_ns: 0,
            counters: LinkCounters::default(),
        }
    }

    /// The frames the master takes from drive `node`: its heartbeat, SDO answers, TPDO1 and
    /// emergencies. The one list both [`DriveLink::on_frame`] and the kernel's receive filters
    /// (`can::filters`) are built from, so a socket never drops a frame the master needs.
    pub fn consumed(node: u8) -> [CobFunction; 4] {
        [
            CobFunction::Heartbeat(node),
            CobFunction::SdoResponse(node),
            CobFunction::Tpdo(1, node),
            CobFunction::Emergency(node),
        ]
    }

    pub fn node(&self) -> u8 {
        self.node
    }

    pub fn phase(&self) -> Phase {
        self.phase
    }

    pub fn counters(&self) -> LinkCounters {
        self.counters
    }

    /// The drive reports Operation enabled and is heard: it follows velocity targets.
    pub fn is_ready(&self) -> bool {
        self.phase == Phase::Enabled && !self.silent
    }

    /// Silent past the limit (a fault).
    pub fn is_silent(&self) -> bool {
        self.silent
    }

    /// The newest statusword the drive reported (0 before any).
    pub fn statusword(&self) -> u16 {
        self.statusword
    }

    /// The newest actual velocity (0x606C counts) the drive reported.
    pub fn actual_velocity(&self) -> i32 {
        self.actual_velocity
    }

    /// Take a frame off the bus; `true` if it was from this drive.
    pub fn on_frame(&mut self, frame: &CanFrame, now_ns: u64) -> bool {
        let from_us = CobFunction::of(frame.id).is_some_and(|f| Self::consumed(self.node).contains(&f));
        if !from_us {
            return false;
        }
        self.last_heard_ns = Some(now_ns);
        self.silent = false;
        if self.phase == Phase::Unheard {
            self.begin_configuring();
        }
        match CobFunction::of(frame.id) {
            Some(CobFunction::Heartbeat(_)) => self.on_heartbeat(frame),
            Some(CobFunction::SdoResponse(_)) => self.on_sdo_response(frame, now_ns),
            Some(CobFunction::Tpdo(..)) => self.on_tpdo1(frame),
            _ => {} // Emergency: the state change it announces arrives in the next TPDO1.
        }
        true
    }

    fn begin_configuring(&mut self) {
        self.phase = Phase::Configuring { step: 0 };
        self.pending = None;
    }

    fn on_heartbeat(&mut self, frame: &CanFrame) {
        match decode_heartbeat(frame) {
            Ok((_, NmtState::Operational)) => {}
            Ok((_, NmtState::BootUp)) => self.begin_configuring(),
            Ok(_) => {
                // Pre-operational or stopped: PDOs are off, so the drive cannot be driven; if we
                // thought it running, it left on its own (a fault reaction).
                if matches!(self.phase, Phase::Enabled | Phase::Enabling { .. }) {
                    self.counters.faults += 1;
                    self.begin_configuring();
                }
            }
            Err(_) => self.counters.bad_frames += 1,
        }
    }

    fn on_tpdo1(&mut self, frame: &CanFrame) {
        let Ok(pdo) = Tpdo1::decode(frame, self.node) else {
            self.counters.bad_frames += 1;
            return;
        };
        self.statusword = pdo.statusword;
        self.actual_velocity = pdo.actual_velocity;
        if self.phase == Phase::Enabled && !matches!(pdo.state(), Ok(Cia402State::OperationEnabled)) {
            self.counters.faults += 1;
            self.phase = Phase::Enabling { steps: 0 };
            self.pending = None;
        }
    }

    fn on_sdo_response(&mut self, frame: &CanFrame, now_ns: u64) {
        let Ok((_, response)) = decode_sdo_response(frame) else {
            self.counters.bad_frames += 1;
            return;
        };
        let Some(pending) = self.pending else {
            return; // late answer to a request given up on
        };
        let (index, subindex) = match pending.request {
            SdoRequest::Download { index, subindex, .. } | SdoRequest::Upload { index, subindex } => {
                (index, subindex)
            }
            SdoRequest::Abort { .. } => return,
        };
        match response {
            SdoResponse::Abort {
                index: i,
                subindex: s,
                ..
            } if (i, s) == (index, subindex) => {
                self.counters.sdo_aborts += 1;
                self.pending = None;
                // Nothing to gain from repeating what the drive refused: start over after a pause.
                self.phase = Phase::Unheard;
                self.next_probe_ns = now_ns + self.params.sdo_timeout_ns;
            }
            SdoResponse::Downloaded {
                index: i,
                subindex: s,
            } if (i, s) == (index, subindex) => {
                self.pending = None;
                self.advance(None);
            }
            SdoResponse::Uploaded {
                index: i,
                subindex: s,
                data,
            } if (i, s) == (index, subindex) => {
                self.pending = None;
                self.advance(Some(data));
            }
            _ => {} // an answer to something else: keep waiting
        }
    }

    /// The request confirmed: move to the next step.
    fn advance(&mut self, uploaded: Option<SdoData>) {
        match self.phase {
            Phase::Configuring { step } => self.phase = Phase::Configuring { step: step + 1 },
            Phase::Enabling { steps } => {
                if let Some(data) = uploaded {
                    let sw = data.as_u32() as u16;
                    self.statusword = sw;
                    if matches!(
                        Cia402State::from_statusword(sw),
                        Ok(Cia402State::OperationEnabled)
                    ) {
                        self.phase = Phase::Enabled;
                        self.counters.enables += 1;
                        return;
                    }
                }
                self.phase = Phase::Enabling { steps: steps + 1 };
            }
            _ => {}
        }
    }

    fn configuration_step(&self, step: usize) -> Option<SdoRequest> {
        let p = &self.params;
        let consumer = (u32::from(p.master_node_id) << 16) | u32::from(p.drive_consumer_timeout_ms);
        let download = |index, subindex, data| SdoRequest::Download {
            index,
            subindex,
            data,
        };
        Some(match step {
            0 => download(objects::TARGET_VELOCITY, 0, SdoData::i32(0)),
            1 => download(PRODUCER_HEARTBEAT, 0, SdoData::u16(p.drive_heartbeat_ms)),
            2 => download(CONSUMER_HEARTBEAT, 1, SdoData::u32(consumer)),
            3 => download(objects::MODES_OF_OPERATION, 0, SdoData::i8(PROFILE_VELOCITY)),
            _ => return None,
        })
    }

    /// Timeouts, silence and the next SDO step; frames to send go to `out`.
    pub fn poll(&mut self, now_ns: u64, out: &mut Vec<CanFrame>) {
        if let Some(last) = self.last_heard_ns
            && now_ns.saturating_sub(last) > self.params.silent_ns
            && !self.silent
        {
            self.silent = true;
            self.counters.silent += 1;
            self.phase = Phase::Unheard;
            self.pending = None;
        }
        if let Some(p) = self.pending {
            if now_ns < p.deadline_ns {
                return;
            }
            self.counters.sdo_timeouts += 1;
            if p.tries > self.params.sdo_retries {
                self.pending = None;
                self.phase = Phase::Unheard;
                self.next_probe_ns = now_ns;
            } else {
                self.send_sdo(p.request, p.tries + 1, now_ns, out);
                return;
            }
        }
        match self.phase {
            Phase::Unheard => {
                if now_ns >= self.next_probe_ns {
                    self.next_probe_ns = now_ns + self.params.sdo_timeout_ns;
                    let probe = SdoRequest::Upload {
                        index: DEVICE_TYPE,
                        subindex: 0,
                    };
                    if let Ok(f) = encode_sdo_request(self.node, &probe) {
                        out.push(f);
                    }
                }
            }
            Phase::Configuring { step } => match self.configuration_step(step) {
                Some(request) => self.send_sdo(request, 1, now_ns, out),
                None => {
                    if let Ok(f) = encode_nmt(NmtCommand::Start, self.node) {
                        out.push(f);
                    }
                    self.started = true;
                    self.phase = Phase::Enabling { steps: 0 };
                }
            },
            Phase::Enabling { steps } => self.enable_step(steps, now_ns, out),
            Phase::Enabled => {}
        }
    }

    /// Even steps read the statusword, odd steps write the controlword it calls for.
    fn enable_step(&mut self, steps: u32, now_ns: u64, out: &mut Vec<CanFrame>) {
        if steps >= 2 * MAX_ENABLE_STEPS {
            self.counters.faults += 1;
            self.begin_configuring();
            return;
        }
        let request = if steps.is_multiple_of(2) {
            SdoRequest::Upload {
                index: objects::STATUSWORD,
                subindex: 0,
            }
        } else {
            let state = Cia402State::from_statusword(self.statusword);
            let cw = match state
                .ok()
                .and_then(|s| next_controlword(s, self.last_controlword))
            {
                Some(cw) => cw,
                // Not ready or fault reaction: the drive moves on its own; read again.
                None => {
                    self.phase = Phase::Enabling { steps: steps + 1 };
                    return;
                }
            };
            self.last_controlword = cw;
            SdoRequest::Download {
                index: objects::CONTROLWORD,
                subindex: 0,
                data: SdoData::u16(cw),
            }
        };
        self.send_sdo(request, 1, now_ns, out);
    }

    fn send_sdo(&mut self, request: SdoRequest, tries: u32, now_ns: u64, out: &mut Vec<CanFrame>) {
        if let Ok(f) = encode_sdo_request(self.node, &request) {
            out.push(f);
        }
        self.pending = Some(Pending {
            request,
            deadline_ns: now_ns + self.params.sdo_timeout_ns,
            tries,
        });
    }

    /// The cyclic RPDO1 for this drive: the target while enabled, quick stop with zero target while
    /// silent after having been started, nothing otherwise (SDOs own the controlword then).
    pub fn rpdo(&mut self, target_counts: i32) -> Option<CanFrame> {
        let pdo = if self.is_ready() {
            stair_protocols::can::Rpdo1 {
                controlword: controlword::ENABLE_OPERATION,
                target_velocity: target_counts,
            }
        } else if self.silent && self.started {
            stair_protocols::can::Rpdo1 {
                controlword: controlword::QUICK_STOP,
                target_velocity: 0,
            }
        } else {
            return None;
        };
        self.last_controlword = pdo.controlword;
        pdo.encode(self.node).ok()
    }
}
