//! The PNI TCM2-50 as its serial line sees it: a pure state machine fed with the host's bytes and
//! the current attitude, producing output words and `:` responses.
//!
//! Behaviour (manual p.13 where known; the rest is a stated choice, since the manual pages found do
//! not say): `go` starts continuous output at the sample rate, `h` halts it, `s?` sends one output
//! word, `c?`/`m?`/`i?`/`t?` one word of those fields only; these answer with output, not with a
//! `:` line. Every other command answers `:` (accepted), `:<param>=<value>` (a query), `:E010`
//! (invalid command) or `:E040` (invalid parameter). `sp=` is taken as the output rate in Hz, 1 to
//! 8 (ARIA: "maximum of 8hz"). At power-on the device streams standard words with every field on,
//! as drivers that send `h` first expect. When |pitch| or |roll| exceeds the inclinometer's range
//! the word carries `E002` and the tilt fields are pinned at the range.

use std::collections::VecDeque;

use stair_protocols::tcm2::{
    ErrorCode, NmeaHeading, OutputField, OutputFormat, OutputWord, Param, Tcm2Command, Tcm2CommandParser,
    Tcm2Error, Tcm2Response,
};

use super::{Chunk, SerialDevice};

/// What the TCM2 measures now, as plain numbers from the physics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tcm2Input {
    pub heading_deg: f64,
    /// Positive nose up.
    pub pitch_deg: f64,
    /// Positive right side down.
    pub roll_deg: f64,
    pub magnetic_ut: [f64; 3],
    pub temperature_c: f64,
}

impl Default for Tcm2Input {
    fn default() -> Self {
        Self {
            heading_deg: 0.0,
            pitch_deg: 0.0,
            roll_deg: 0.0,
            magnetic_ut: [20.0, 0.0, -40.0],
            temperature_c: 22.0,
        }
    }
}

/// Device settings that differ between units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tcm2Params {
    /// Inclinometer range, deg (robot.toml `sensors.tilt.range_deg`, TCM2-50: 50).
    pub range_deg: f64,
    /// Output rate at power-on, Hz.
    pub power_on_rate_hz: u8,
    pub baud: u32,
}

impl Default for Tcm2Params {
    fn default() -> Self {
        Self {
            range_deg: 50.0,
            power_on_rate_hz: 8,
            baud: 9600,
        }
    }
}

/// Fields in `OutputField` order; `Ei` has no field of its own.
const FIELDS: [OutputField; 8] = [
    OutputField::Compass,
    OutputField::Pitch,
    OutputField::Roll,
    OutputField::MagX,
    OutputField::MagY,
    OutputField::MagZ,
    OutputField::Temperature,
    OutputField::Ei,
];

/// The emulated TCM2.
#[derive(Debug, Clone)]
pub struct Tcm2Device {
    params: Tcm2Params,
    continuous: bool,
    rate_hz: u8,
    enabled: [bool; 8],
    format: OutputFormat,
    multipoint: bool,
    autocal: bool,
    parser: Tcm2CommandParser,
    out: VecDeque<Vec<u8>>,
    input: Tcm2Input,
    next_output_ns: u64,
    /// Output words sent (continuous and single).
    pub words: u64,
    /// Commands answered with an error code.
    pub errors: u64,
}

impl Tcm2Device {
    pub fn new(params: Tcm2Params) -> Self {
        Self {
            params,
            continuous: true,
            rate_hz: params.power_on_rate_hz.clamp(1, 8),
            enabled: [true; 8],
            format: OutputFormat::Standard,
            multipoint: false,
            autocal: false,
            parser: Tcm2CommandParser::new(),
            out: VecDeque::new(),
            input: Tcm2Input::default(),
            next_output_ns: 0,
            words: 0,
            errors: 0,
        }
    }

    pub fn is_continuous(&self) -> bool {
        self.continuous
    }

    pub fn rate_hz(&self) -> u8 {
        self.rate_hz
    }

    pub fn set_input(&mut self, input: Tcm2Input) {
        self.input = input;
    }

    fn on(&self, f: OutputField) -> bool {
        self.enabled[FIELDS.iter().position(|&x| x == f).unwrap_or(7)]
    }

    /// The word the device would send now with the fields in `only` (or all enabled ones).
    fn word(&self, only: Option<&[OutputField]>) -> Vec<u8> {
        if self.format == OutputFormat::Nmea && only.is_none() {
            return NmeaHeading {
                heading_deg: self.input.heading_deg.rem_euclid(360.0),
            }
            .encode();
        }
        let want = |f: OutputField| match only {
            Some(list) => list.contains(&f),
            None => self.on(f),
        };
        let range = self.params.range_deg;
        let tilt_out = self.input.pitch_deg.abs() > range || self.input.roll_deg.abs() > range;
        let tilt_shown = want(OutputField::Pitch) || want(OutputField::Roll);
        let mut w = OutputWord::default();
        let pick = |f, v: f64| want(f).then_some(v);
        w.heading_deg = pick(OutputField::Compass, self.input.heading_deg.rem_euclid(360.0));
        w.pitch_deg = pick(OutputField::Pitch, self.input.pitch_deg.clamp(-range, range));
        w.roll_deg = pick(OutputField::Roll, self.input.roll_deg.clamp(-range, range));
        w.magnetic_ut = [OutputField::MagX, OutputField::MagY, OutputField::MagZ]
            .iter()
            .zip(self.input.magnetic_ut)
            .map(|(&f, v)| pick(f, v))
            .collect::<Vec<_>>()
            .try_into()
            .unwrap_or([None; 3]);
        w.temperature = pick(OutputField::Temperature, self.input.temperature_c);
        if tilt_out && (tilt_shown || w.heading_deg.is_some()) {
            w.error = Some(ErrorCode(ErrorCode::INCLINOMETER_OUT_OF_RANGE));
        }
        w.encode()
    }

    fn respond(&mut self, r: Tcm2Response) {
        if matches!(r, Tcm2Response::Error(_)) {
            self.errors += 1;
        }
        self.out.push_back(r.encode());
    }

    fn value(&self, p: Param) -> String {
        let on_off = |b: bool| if b { "e" } else { "d" };
        match p {
            Param::SampleRate => self.rate_hz.to_string(),
            Param::OutputFormat => match self.format {
                OutputFormat::Standard => "t",
                OutputFormat::Nmea => "n",
                OutputFormat::Mouse => "m",
            }
            .into(),
            Param::Enable(f) => on_off(self.on(f)).into(),
        }
    }

    fn param_name(p: Param) -> String {
        // The command text of the query is `<name>?`.
        let text = Tcm2Command::Query(p).text();
        text.trim_end_matches('?').to_string()
    }

    fn handle(&mut self, command: Result<Tcm2Command, Tcm2Error>, now_ns: u64) {
        use Tcm2Command::*;
        let cmd = match command {
            Ok(c) => c,
            Err(Tcm2Error::BadArgument) => {
                return self.respond(Tcm2Response::Error(ErrorCode(
                    ErrorCode::COMMAND_PARAMETER_INVALID,
                )));
            }
            Err(_) => return self.respond(Tcm2Response::Error(ErrorCode(ErrorCode::COMMAND_INVALID))),
        };
        let ok = Tcm2Response::Ok;
        match cmd {
            Go => {
                self.continuous = true;
                self.next_output_ns = now_ns;
            }
            Halt => self.continuous = false,
            SingleOutput => self.emit(None),
            CompassOnly => self.emit(Some(&[OutputField::Compass])),
            MagnetometerOnly => self.emit(Some(&[OutputField::MagX, OutputField::MagY, OutputField::MagZ])),
            InclinometerOnly => self.emit(Some(&[OutputField::Pitch, OutputField::Roll])),
            TemperatureOnly => self.emit(Some(&[OutputField::Temperature])),
            WarmReboot => {
                let (words, errors, input) = (self.words, self.errors, self.input);
                *self = Self::new(self.params);
                (self.words, self.errors, self.input) = (words, errors, input);
                self.next_output_ns = now_ns;
                self.respond(ok);
            }
            SampleRate(n) if (1..=8).contains(&n) => {
                self.rate_hz = n;
                self.respond(ok);
            }
            SampleRate(_) => self.respond(Tcm2Response::Error(ErrorCode(
                ErrorCode::COMMAND_PARAMETER_INVALID,
            ))),
            Calibrate => self.respond(ok),
            MultiPointCalibration(on) => {
                self.multipoint = on;
                self.respond(ok);
            }
            AutoCalibration(on) => {
                self.autocal = on;
                self.respond(ok);
            }
            Enable(f, on) => {
                if let Some(i) = FIELDS.iter().position(|&x| x == f) {
                    self.enabled[i] = on;
                }
                self.respond(ok);
            }
            SetOutputFormat(f) => {
                self.format = f;
                self.respond(ok);
            }
            Query(p) => {
                let value = self.value(p);
                self.respond(Tcm2Response::Value {
                    param: Self::param_name(p),
                    value,
                });
            }
        }
    }

    fn emit(&mut self, only: Option<&[OutputField]>) {
        let w = self.word(only);
        self.words += 1;
        self.out.push_back(w);
    }
}

impl SerialDevice for Tcm2Device {
    fn receive(&mut self, bytes: &[u8], now_ns: u64) {
        let commands: Vec<_> = self.parser.push(bytes).collect();
        for c in commands {
            self.handle(c, now_ns);
        }
    }

    fn transmit(&mut self, now_ns: u64, _line_idle: bool) -> Option<Chunk> {
        if self.continuous && now_ns >= self.next_output_ns {
            let period = 1_000_000_000 / u64::from(self.rate_hz.max(1));
            // Keep the rate exact; after a long stall restart the schedule instead of bursting.
            self.next_output_ns = if now_ns - self.next_output_ns > period {
                now_ns + period
            } else {
                self.next_output_ns + period
            };
            self.emit(None);
        }
        self.out.pop_front().map(|bytes| Chunk {
            bytes,
            baud: self.params.baud,
        })
    }

    fn baud(&self) -> u32 {
        self.params.baud
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use stair_protocols::tcm2::{Tcm2Event, Tcm2Parser};

    fn drain(dev: &mut Tcm2Device, now_ns: u64) -> Vec<Tcm2Event> {
        let mut p = Tcm2Parser::new();
        let mut ev = Vec::new();
        while let Some(c) = dev.transmit(now_ns, true) {
            ev.extend(p.push(&c.bytes));
        }
        ev
    }

    #[test]
    fn halt_configure_and_stream() {
        let mut dev = Tcm2Device::new(Tcm2Params::default());
        assert!(dev.is_continuous(), "streams at power-on");
        dev.receive(b"h\rsp=4\rsdo=t\rsp?\rbogus\rsp=9\r", 0);
        let ev = drain(&mut dev, 0);
        let responses: Vec<_> = ev
            .iter()
            .filter_map(|e| match e {
                Tcm2Event::Response(r) => Some(r.clone()),
                _ => None,
            })
            .collect();
        assert_eq!(
            responses,
            vec![
                Tcm2Response::Ok,
                Tcm2Response::Ok,
                Tcm2Response::Value {
                    param: "sp".into(),
                    value: "4".into()
                },
                Tcm2Response::Error(ErrorCode(ErrorCode::COMMAND_INVALID)),
                Tcm2Response::Error(ErrorCode(ErrorCode::COMMAND_PARAMETER_INVALID)),
            ]
        );
        assert!(!dev.is_continuous());
        assert!(drain(&mut dev, 10_000_000_000).is_empty(), "halted");
        dev.set_input(Tcm2Input {
            pitch_deg: 12.34,
            roll_deg: -3.0,
            ..Tcm2Input::default()
        });
        dev.receive(b"go\r", 0);
        let mut words = 0;
        for ms in (0..1000).step_by(5) {
            for e in drain(&mut dev, ms * 1_000_000) {
                let Tcm2Event::Output(w) = e else { panic!() };
                assert_eq!(w.valid_tilt_deg(), Some((12.3, -3.0)));
                words += 1;
            }
        }
        assert_eq!(words, 4, "4 Hz for one second");
    }

    #[test]
    fn out_of_range_tilt_is_flagged() {
        let mut dev = Tcm2Device::new(Tcm2Params::default());
        dev.set_input(Tcm2Input {
            pitch_deg: 61.0,
            ..Tcm2Input::default()
        });
        dev.receive(b"h\rs?\r", 0);
        let ev = drain(&mut dev, 0);
        let Some(Tcm2Event::Output(w)) = ev.last() else {
            panic!("{ev:?}")
        };
        assert_eq!(w.error, Some(ErrorCode(0x002)));
        assert_eq!(w.pitch_deg, Some(50.0));
        assert_eq!(w.valid_tilt_deg(), None);
    }

    #[test]
    fn partial_words_and_nmea() {
        let mut dev = Tcm2Device::new(Tcm2Params::default());
        dev.set_input(Tcm2Input {
            heading_deg: 370.0,
            ..Tcm2Input::default()
        });
        dev.receive(b"h\ri?\rc?\rsdo=n\rs?\r", 0);
        let ev = drain(&mut dev, 0);
        let Tcm2Event::Output(tilt) = &ev[0] else { panic!() };
        assert!(tilt.heading_deg.is_none() && tilt.pitch_deg.is_some());
        let Tcm2Event::Output(compass) = &ev[1] else {
            panic!()
        };
        assert_eq!(compass.heading_deg, Some(10.0));
        assert!(matches!(ev[3], Tcm2Event::Heading(h) if h.heading_deg == 10.0));
    }
}
