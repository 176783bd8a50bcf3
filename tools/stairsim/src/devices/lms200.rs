//! The SICK LMS-200 as its serial line sees it: a pure state machine fed with the host's bytes and
//! the current ranges, producing the bytes the scanner would send and the rate it sends them at.
//!
//! Power-on state as a real LMS: 9600 baud, values on request (mode 0x25), variant 180 deg / 1 deg,
//! centimetre units, so a driver has to do the whole bring-up. Every host telegram is answered with
//! ACK 0x06 and the reply telegram (request code + 0x80), or NAK 0x15 for a bad CRC or a command or
//! mode the device does not know. In continuous mode (0x24) it sends a 0xB0 telegram with the SICK
//! CRC whenever the line is free and a new scan is complete (one rotation per 1/75 s, two for the
//! interleaved 0.5 deg variant), so the scan rate is what the baud rate allows: 732 bytes at 38400
//! baud is 190 ms per scan. A baud change takes effect after its reply has been sent.

use std::collections::VecDeque;

use stair_protocols::lms200::{
    ACK, BaudRate, ConfigBlock, DEFAULT_PASSWORD, HostCommand, Lms200Parser, LmsReply, ModeSwitchResult, NAK,
    OperatingMode, RangeFormat, RangeUnit, Scan, StatusByte, StatusReport,
};

use super::{Chunk, SerialDevice};

/// The type string of reply 0xBA (an LMS 200-30106, the indoor model).
pub const TYPE_STRING: &[u8] = b"LMS200;30106";
/// Length of the configuration block this device keeps (sicktoolbox's firmware: 34).
const CONFIG_BLOCK_LEN: usize = 34;
/// One mirror rotation, ns (75 Hz).
const ROTATION_NS: u64 = 1_000_000_000 / 75;
/// The status byte real LMS replies carry.
const STATUS: StatusByte = StatusByte(0x10);

/// Ranges handed in by the physics: `ranges_mm[i]` at `-90 + i * resolution` degrees; a value at or
/// above 8191 (or [`Scan::NO_ECHO`]) means no echo.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LaserInput {
    pub ranges_mm: Vec<u16>,
    pub resolution_cdeg: u16,
}

impl Default for LaserInput {
    /// Nothing in range: every one of 361 beams without echo.
    fn default() -> Self {
        Self {
            ranges_mm: vec![Scan::NO_ECHO; 361],
            resolution_cdeg: 50,
        }
    }
}

impl LaserInput {
    /// The range the input has nearest to `angle_cdeg` (centidegrees from straight ahead).
    fn at(&self, angle_cdeg: i32) -> u16 {
        let res = i32::from(self.resolution_cdeg.max(1));
        let i = ((angle_cdeg + 9000) + res / 2).div_euclid(res);
        match usize::try_from(i).ok().and_then(|i| self.ranges_mm.get(i)) {
            Some(&r) if r < 8191 => r,
            _ => Scan::NO_ECHO,
        }
    }
}

/// Operating mode the device is in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LmsMode {
    OnRequest,
    Streaming,
}

/// The emulated LMS-200.
#[derive(Debug, Clone)]
pub struct Lms200Device {
    baud: BaudRate,
    mode: LmsMode,
    installation: bool,
    angle_deg: u16,
    resolution_cdeg: u16,
    config: ConfigBlock,
    parser: Lms200Parser,
    out: VecDeque<Chunk>,
    input: LaserInput,
    next_scan_ns: u64,
    /// Replies sent, NAKs sent, scans sent.
    pub replies: u64,
    pub naks: u64,
    pub scans: u64,
}

impl Default for Lms200Device {
    fn default() -> Self {
        Self::new()
    }
}

impl Lms200Device {
    /// A device just powered on.
    pub fn new() -> Self {
        Self {
            baud: BaudRate::B9600,
            mode: LmsMode::OnRequest,
            installation: false,
            angle_deg: 180,
            resolution_cdeg: 100,
            config: ConfigBlock::new(&[0; CONFIG_BLOCK_LEN]).expect("34-byte block"),
            parser: Lms200Parser::for_commands(),
            out: VecDeque::new(),
            input: LaserInput::default(),
            next_scan_ns: 0,
            replies: 0,
            naks: 0,
            scans: 0,
        }
    }

    /// Power cycle: back to the power-on state (what a driver meets after the scanner rebooted).
    pub fn power_cycle(&mut self) {
        let (replies, naks, scans, input) = (self.replies, self.naks, self.scans, self.input.clone());
        *self = Self::new();
        (self.replies, self.naks, self.scans, self.input) = (replies, naks, scans, input);
    }

    pub fn mode(&self) -> LmsMode {
        self.mode
    }

    pub fn variant(&self) -> (u16, u16) {
        (self.angle_deg, self.resolution_cdeg)
    }

    pub fn units(&self) -> Option<RangeUnit> {
        self.config.units()
    }

    /// The newest ranges from the physics (or a test).
    pub fn set_input(&mut self, input: LaserInput) {
        self.input = input;
    }

    fn format(&self) -> RangeFormat {
        self.config.range_format().unwrap_or(RangeFormat::Bits13)
    }

    fn beams(&self) -> usize {
        usize::from(self.angle_deg * 100 / self.resolution_cdeg) + 1
    }

    /// The scan the device measures now, in its variant and units.
    pub fn current_scan(&self) -> Scan {
        let n = self.beams();
        let start = -i32::from(self.angle_deg) * 50;
        let format = self.format();
        let max = format.no_echo_raw() - 1;
        let unit = self.config.units().unwrap_or(RangeUnit::Centimetre);
        let ranges_mm = (0..n)
            .map(|i| {
                let r = self.input.at(start + i as i32 * i32::from(self.resolution_cdeg));
                let top = if unit == RangeUnit::Millimetre {
                    max
                } else {
                    max.saturating_mul(10)
                };
                if r == Scan::NO_ECHO || r > top {
                    Scan::NO_ECHO
                } else {
                    r
                }
            })
            .collect();
        Scan {
            ranges_mm,
            flags: vec![0; n],
            unit,
            partial_scan_index: 0,
            realtime_index: None,
            status: STATUS,
        }
    }

    fn reply(&mut self, reply: LmsReply) {
        // Every reply this device builds is within the telegram limits.
        if let Ok(bytes) = reply.encode(self.format()) {
            let mut data = vec![ACK];
            data.extend_from_slice(&bytes);
            self.out.push_back(Chunk {
                bytes: data,
                baud: self.baud.bits_per_second(),
            });
            self.replies += 1;
        }
    }

    fn nak(&mut self) {
        self.naks += 1;
        self.out.push_back(Chunk {
            bytes: vec![NAK],
            baud: self.baud.bits_per_second(),
        });
    }

    fn mode_switched(&mut self, result: ModeSwitchResult) {
        self.reply(LmsReply::ModeSwitch {
            result,
            status: STATUS,
        });
    }

    fn handle(&mut self, command: HostCommand) {
        match command {
            HostCommand::SwitchMode(OperatingMode::Installation { password }) => {
                let ok = password == DEFAULT_PASSWORD;
                self.installation |= ok;
                self.mode_switched(if ok {
                    ModeSwitchResult::Ok
                } else {
                    ModeSwitchResult::BadPassword
                });
            }
            HostCommand::SwitchMode(OperatingMode::StreamAllValues) => {
                self.installation = false;
                self.mode = LmsMode::Streaming;
                self.mode_switched(ModeSwitchResult::Ok);
            }
            HostCommand::SwitchMode(OperatingMode::ValuesOnRequest) => {
                self.installation = false;
                self.mode = LmsMode::OnRequest;
                self.mode_switched(ModeSwitchResult::Ok);
            }
            HostCommand::SwitchMode(OperatingMode::Baud(b)) => {
                // The reply goes out at the old rate; everything after at the new one.
                self.mode_switched(ModeSwitchResult::Ok);
                self.baud = b;
            }
            HostCommand::RequestScan => {
                let scan = self.current_scan();
                self.scans += 1;
                self.reply(LmsReply::Scan(scan));
            }
            HostCommand::RequestStatus => {
                let code = if self.mode == LmsMode::Streaming {
                    0x24
                } else {
                    0x25
                };
                let unit = self.config.units().unwrap_or(RangeUnit::Centimetre);
                self.reply(LmsReply::Status(StatusReport::for_simulator(
                    code,
                    self.config.measuring_mode(),
                    self.angle_deg,
                    self.resolution_cdeg,
                    unit,
                )));
            }
            HostCommand::RequestType => self.reply(LmsReply::Type {
                type_string: TYPE_STRING.to_vec(),
                status: STATUS,
            }),
            HostCommand::SetVariant {
                angle_deg,
                resolution_cdeg,
            } => {
                // The LMS-200 has 100 and 180 deg fields at 1, 0.5 and 0.25 deg, but not 180/0.25.
                let accepted = matches!(
                    (angle_deg, resolution_cdeg),
                    (100, 25 | 50 | 100) | (180, 50 | 100)
                );
                if accepted {
                    (self.angle_deg, self.resolution_cdeg) = (angle_deg, resolution_cdeg);
                }
                self.reply(LmsReply::Variant {
                    accepted,
                    angle_deg: self.angle_deg,
                    resolution_cdeg: self.resolution_cdeg,
                    status: STATUS,
                });
            }
            HostCommand::RequestConfig => self.reply(LmsReply::Config {
                block: self.config.clone(),
                status: STATUS,
            }),
            HostCommand::Configure(block) => {
                let accepted = self.installation
                    && block.units().is_some()
                    && block.range_format().is_some()
                    && block.bytes().len() == CONFIG_BLOCK_LEN;
                if accepted {
                    self.config = block;
                }
                self.reply(LmsReply::ConfigWritten {
                    accepted,
                    block: self.config.clone(),
                    status: STATUS,
                });
            }
        }
    }
}

impl SerialDevice for Lms200Device {
    fn receive(&mut self, bytes: &[u8], _now_ns: u64) {
        let before = self.parser.counters().crc_errors;
        let telegrams: Vec<_> = self.parser.push(bytes).collect();
        let crc_errors = self.parser.counters().crc_errors - before;
        for _ in 0..crc_errors {
            self.nak();
        }
        for event in telegrams {
            let stair_protocols::lms200::Lms200Event::Telegram(t) = event else {
                continue;
            };
            match HostCommand::decode(&t.payload) {
                Ok(cmd) => self.handle(cmd),
                Err(_) => self.nak(),
            }
        }
    }

    fn transmit(&mut self, now_ns: u64, line_idle: bool) -> Option<Chunk> {
        if let Some(chunk) = self.out.pop_front() {
            return Some(chunk);
        }
        if self.mode != LmsMode::Streaming || !line_idle || now_ns < self.next_scan_ns {
            return None;
        }
        let rotations = (100 / u64::from(self.resolution_cdeg)).max(1);
        self.next_scan_ns = now_ns + rotations * ROTATION_NS;
        let bytes = LmsReply::Scan(self.current_scan()).encode(self.format()).ok()?;
        self.scans += 1;
        Some(Chunk {
            bytes,
            baud: self.baud.bits_per_second(),
        })
    }

    fn baud(&self) -> u32 {
        self.baud.bits_per_second()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use stair_protocols::lms200::{Lms200Event, RangeFormat};

    fn replies(dev: &mut Lms200Device, cmd: HostCommand) -> Vec<Lms200Event> {
        dev.receive(&cmd.encode(), 0);
        let mut p = Lms200Parser::for_replies();
        let mut events = Vec::new();
        while let Some(c) = dev.transmit(0, false) {
            events.extend(p.push(&c.bytes));
        }
        events
    }

    fn decoded(events: &[Lms200Event], format: RangeFormat) -> LmsReply {
        assert_eq!(events[0], Lms200Event::Ack, "{events:?}");
        let Lms200Event::Telegram(t) = &events[1] else {
            panic!("{events:?}")
        };
        LmsReply::decode(&t.payload, format).unwrap()
    }

    #[test]
    fn bring_up_like_a_driver() {
        let mut dev = Lms200Device::new();
        assert_eq!(dev.baud(), 9600);
        let r = replies(
            &mut dev,
            HostCommand::SwitchMode(OperatingMode::Baud(BaudRate::B38400)),
        );
        assert!(matches!(
            decoded(&r, RangeFormat::Bits13),
            LmsReply::ModeSwitch {
                result: ModeSwitchResult::Ok,
                ..
            }
        ));
        assert_eq!(dev.baud(), 38_400);
        let r = replies(
            &mut dev,
            HostCommand::SetVariant {
                angle_deg: 180,
                resolution_cdeg: 50,
            },
        );
        assert!(matches!(
            decoded(&r, RangeFormat::Bits13),
            LmsReply::Variant { accepted: true, .. }
        ));
        // Units need installation mode.
        let mut block = dev.config.clone();
        block.set_units(RangeUnit::Millimetre);
        let r = replies(&mut dev, HostCommand::Configure(block.clone()));
        assert!(matches!(
            decoded(&r, RangeFormat::Bits13),
            LmsReply::ConfigWritten { accepted: false, .. }
        ));
        replies(
            &mut dev,
            HostCommand::SwitchMode(OperatingMode::Installation {
                password: DEFAULT_PASSWORD,
            }),
        );
        let r = replies(&mut dev, HostCommand::Configure(block));
        assert!(matches!(
            decoded(&r, RangeFormat::Bits13),
            LmsReply::ConfigWritten { accepted: true, .. }
        ));
        assert_eq!(dev.units(), Some(RangeUnit::Millimetre));
        dev.set_input(LaserInput {
            ranges_mm: (0..361).map(|i| 1000 + i as u16).collect(),
            resolution_cdeg: 50,
        });
        let r = replies(&mut dev, HostCommand::SwitchMode(OperatingMode::StreamAllValues));
        assert_eq!(r.len(), 2);
        let scan = dev.transmit(0, true).expect("a scan when the line is idle");
        assert_eq!(scan.bytes.len(), 732);
        assert!(
            dev.transmit(1, true).is_none(),
            "next scan only after two rotations"
        );
        let mut p = Lms200Parser::for_replies();
        let Some(Lms200Event::Telegram(t)) = p.push(&scan.bytes).next() else {
            panic!()
        };
        let LmsReply::Scan(s) = LmsReply::decode(&t.payload, RangeFormat::Bits13).unwrap() else {
            panic!()
        };
        assert_eq!(s.ranges_mm.len(), 361);
        assert_eq!((s.ranges_mm[0], s.ranges_mm[360]), (1000, 1360));
        assert_eq!(s.unit, RangeUnit::Millimetre);
        replies(&mut dev, HostCommand::SwitchMode(OperatingMode::ValuesOnRequest));
        assert!(
            dev.transmit(u64::MAX / 2, true).is_none(),
            "0x25 stops the stream"
        );
    }

    #[test]
    fn bad_crc_and_unknown_commands_get_nak() {
        let mut dev = Lms200Device::new();
        let mut t = HostCommand::RequestStatus.encode();
        *t.last_mut().unwrap() ^= 1;
        dev.receive(&t, 0);
        assert_eq!(dev.transmit(0, true).unwrap().bytes, vec![NAK]);
        dev.receive(
            &stair_protocols::lms200::encode_telegram(0x00, &[0x20, 0x27]).unwrap(),
            0,
        );
        assert_eq!(dev.transmit(0, true).unwrap().bytes, vec![NAK]);
        assert_eq!(dev.naks, 2);
        assert!(matches!(
            decoded(&replies(&mut dev, HostCommand::RequestType), RangeFormat::Bits13),
            LmsReply::Type { .. }
        ));
    }

    #[test]
    fn centimetre_mode_and_the_100_degree_field() {
        let mut dev = Lms200Device::new();
        dev.set_input(LaserInput {
            ranges_mm: (0..361).map(|i| 2000 + 10 * i as u16).collect(),
            resolution_cdeg: 50,
        });
        replies(
            &mut dev,
            HostCommand::SetVariant {
                angle_deg: 100,
                resolution_cdeg: 100,
            },
        );
        let s = dev.current_scan();
        assert_eq!(s.ranges_mm.len(), 101);
        // Beam 0 of the 100 deg field is at -50 deg: input index 80.
        assert_eq!(s.ranges_mm[0], 2800);
        assert_eq!(s.unit, RangeUnit::Centimetre);
        let rejected = replies(
            &mut dev,
            HostCommand::SetVariant {
                angle_deg: 180,
                resolution_cdeg: 25,
            },
        );
        assert!(matches!(
            decoded(&rejected, RangeFormat::Bits13),
            LmsReply::Variant {
                accepted: false,
                angle_deg: 100,
                ..
            }
        ));
    }
}
