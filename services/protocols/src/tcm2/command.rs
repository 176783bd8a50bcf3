//! Host->TCM2 commands and the device's `:` responses.

use super::{ErrorCode, Tcm2Error};

/// An output-word field that can be switched on or off (`ec=e`, `ep=d`, ...).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum OutputField {
    Compass,
    Pitch,
    Roll,
    MagX,
    MagY,
    MagZ,
    Temperature,
    /// `ei`: listed in the manual's command summary; what it enables is UNVERIFIED.
    Ei,
}

impl OutputField {
    const ALL: [OutputField; 8] = [
        OutputField::Compass,
        OutputField::Pitch,
        OutputField::Roll,
        OutputField::MagX,
        OutputField::MagY,
        OutputField::MagZ,
        OutputField::Temperature,
        OutputField::Ei,
    ];

    fn mnemonic(self) -> &'static str {
        match self {
            OutputField::Compass => "ec",
            OutputField::Pitch => "ep",
            OutputField::Roll => "er",
            OutputField::MagX => "ex",
            OutputField::MagY => "ey",
            OutputField::MagZ => "ez",
            OutputField::Temperature => "et",
            OutputField::Ei => "ei",
        }
    }
}

/// Output sentence format (`sdo=`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum OutputFormat {
    /// `t`: standard output word.
    Standard,
    /// `n`: NMEA `$HCHDM`.
    Nmea,
    /// `m`: mouse mode.
    Mouse,
}

impl OutputFormat {
    fn letter(self) -> &'static str {
        match self {
            OutputFormat::Standard => "t",
            OutputFormat::Nmea => "n",
            OutputFormat::Mouse => "m",
        }
    }
}

/// A setting that can be queried with `<param>?`, answered by `:<param>=<value>`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Param {
    Enable(OutputField),
    SampleRate,
    OutputFormat,
}

impl Param {
    fn mnemonic(self) -> &'static str {
        match self {
            Param::Enable(f) => f.mnemonic(),
            Param::SampleRate => "sp",
            Param::OutputFormat => "sdo",
        }
    }

    fn from_mnemonic(s: &str) -> Option<Self> {
        match s {
            "sp" => Some(Param::SampleRate),
            "sdo" => Some(Param::OutputFormat),
            _ => OutputField::ALL
                .into_iter()
                .find(|f| f.mnemonic() == s)
                .map(Param::Enable),
        }
    }
}

/// A command the host sends (manual p.13; ARIA's and Syzygy's drivers). Each is sent as its
/// mnemonic followed by `\r`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Tcm2Command {
    /// `go`: continuous output at the sample rate.
    Go,
    /// `h`: halt output (standby).
    Halt,
    /// `s?`: one output word.
    SingleOutput,
    /// `c?`: compass only (`$C<h>[E..]*cs`).
    CompassOnly,
    /// `m?`: magnetometer only.
    MagnetometerOnly,
    /// `i?`: inclinometer only.
    InclinometerOnly,
    /// `t?`: temperature only.
    TemperatureOnly,
    /// `ax`: warm reboot.
    WarmReboot,
    /// `sp=<n>`: sample/send rate (ARIA: "maximum of 8hz").
    SampleRate(u8),
    /// `cc`: start user calibration.
    Calibrate,
    /// `mpcal=e|d`: multi-point calibration on/off.
    MultiPointCalibration(bool),
    /// `autocal=e|d`: automatic calibration on/off.
    AutoCalibration(bool),
    /// `ec=e|d`, `ep=..`, ...: include a field in the output word or not.
    Enable(OutputField, bool),
    /// `sdo=t|n|m`: output format.
    SetOutputFormat(OutputFormat),
    /// `<param>?`: ask a setting.
    Query(Param),
}

fn on_off(on: bool) -> &'static str {
    if on { "e" } else { "d" }
}

fn parse_on_off(v: &str) -> Result<bool, Tcm2Error> {
    match v {
        "e" => Ok(true),
        "d" => Ok(false),
        _ => Err(Tcm2Error::BadArgument),
    }
}

impl Tcm2Command {
    /// The command text without terminator.
    pub fn text(&self) -> String {
        match self {
            Tcm2Command::Go => "go".into(),
            Tcm2Command::Halt => "h".into(),
            Tcm2Command::SingleOutput => "s?".into(),
            Tcm2Command::CompassOnly => "c?".into(),
            Tcm2Command::MagnetometerOnly => "m?".into(),
            Tcm2Command::InclinometerOnly => "i?".into(),
            Tcm2Command::TemperatureOnly => "t?".into(),
            Tcm2Command::WarmReboot => "ax".into(),
            Tcm2Command::SampleRate(n) => format!("sp={n}"),
            Tcm2Command::Calibrate => "cc".into(),
            Tcm2Command::MultiPointCalibration(on) => format!("mpcal={}", on_off(*on)),
            Tcm2Command::AutoCalibration(on) => format!("autocal={}", on_off(*on)),
            Tcm2Command::Enable(field, on) => format!("{}={}", field.mnemonic(), on_off(*on)),
            Tcm2Command::SetOutputFormat(f) => format!("sdo={}", f.letter()),
            Tcm2Command::Query(p) => format!("{}?", p.mnemonic()),
        }
    }

    /// The wire bytes: text and `\r` (the device ignores `\n`).
    pub fn encode(&self) -> Vec<u8> {
        let mut out = self.text().into_bytes();
        out.push(b'\r');
        out
    }

    /// Parses one command line (without terminator). Commands are case-sensitive, as on the device.
    pub fn parse(line: &[u8]) -> Result<Self, Tcm2Error> {
        let text = std::str::from_utf8(line).map_err(|_| Tcm2Error::NonPrintable)?;
        Ok(match text {
            "go" => Tcm2Command::Go,
            "h" => Tcm2Command::Halt,
            "s?" => Tcm2Command::SingleOutput,
            "c?" => Tcm2Command::CompassOnly,
            "m?" => Tcm2Command::MagnetometerOnly,
            "i?" => Tcm2Command::InclinometerOnly,
            "t?" => Tcm2Command::TemperatureOnly,
            "ax" => Tcm2Command::WarmReboot,
            "cc" => Tcm2Command::Calibrate,
            _ => {
                if let Some(name) = text.strip_suffix('?') {
                    return Param::from_mnemonic(name)
                        .map(Tcm2Command::Query)
                        .ok_or(Tcm2Error::UnknownCommand);
                }
                let (name, value) = text.split_once('=').ok_or(Tcm2Error::UnknownCommand)?;
                match name {
                    "sp" => {
                        if value.is_empty() || value.len() > 3 || !value.bytes().all(|c| c.is_ascii_digit()) {
                            return Err(Tcm2Error::BadArgument);
                        }
                        Tcm2Command::SampleRate(value.parse().map_err(|_| Tcm2Error::BadArgument)?)
                    }
                    "mpcal" => Tcm2Command::MultiPointCalibration(parse_on_off(value)?),
                    "autocal" => Tcm2Command::AutoCalibration(parse_on_off(value)?),
                    "sdo" => Tcm2Command::SetOutputFormat(match value {
                        "t" => OutputFormat::Standard,
                        "n" => OutputFormat::Nmea,
                        "m" => OutputFormat::Mouse,
                        _ => return Err(Tcm2Error::BadArgument),
                    }),
                    _ => match Param::from_mnemonic(name) {
                        Some(Param::Enable(field)) => Tcm2Command::Enable(field, parse_on_off(value)?),
                        _ => return Err(Tcm2Error::UnknownCommand),
                    },
                }
            }
        })
    }
}

/// A `:` line the device sends in answer to a command.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Tcm2Response {
    /// `:` alone: accepted.
    Ok,
    /// `:<param>=<value>`: answer to a query, kept as text (`:sp=8`, `:ec=e`).
    Value { param: String, value: String },
    /// `:E<eee>`: rejected (e.g. E010 command invalid, E040 parameter invalid).
    Error(ErrorCode),
}

impl Tcm2Response {
    /// The wire bytes, `:` through `\r\n`.
    pub fn encode(&self) -> Vec<u8> {
        let mut out = vec![b':'];
        match self {
            Tcm2Response::Ok => {}
            Tcm2Response::Value { param, value } => {
                out.extend_from_slice(param.as_bytes());
                out.push(b'=');
                out.extend_from_slice(value.as_bytes());
            }
            Tcm2Response::Error(code) => {
                out.push(b'E');
                code.write(&mut out);
            }
        }
        out.extend_from_slice(b"\r\n");
        out
    }

    /// Parses a `:` line without terminator.
    pub fn parse(line: &[u8]) -> Result<Self, Tcm2Error> {
        let rest = line.strip_prefix(b":").ok_or(Tcm2Error::NoStart)?;
        if rest.is_empty() {
            return Ok(Tcm2Response::Ok);
        }
        if let Some(code) = rest.strip_prefix(b"E") {
            return ErrorCode::parse(code).map(Tcm2Response::Error);
        }
        let text = std::str::from_utf8(rest).map_err(|_| Tcm2Error::BadResponse)?;
        let (param, value) = text.split_once('=').ok_or(Tcm2Error::BadResponse)?;
        let word = |s: &str| {
            !s.is_empty()
                && s.bytes()
                    .all(|c| c.is_ascii_alphanumeric() || c == b'.' || c == b'-')
        };
        if !word(param) || !word(value) {
            return Err(Tcm2Error::BadResponse);
        }
        Ok(Tcm2Response::Value {
            param: param.into(),
            value: value.into(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_command_round_trips() {
        let mut all = vec![
            Tcm2Command::Go,
            Tcm2Command::Halt,
            Tcm2Command::SingleOutput,
            Tcm2Command::CompassOnly,
            Tcm2Command::MagnetometerOnly,
            Tcm2Command::InclinometerOnly,
            Tcm2Command::TemperatureOnly,
            Tcm2Command::WarmReboot,
            Tcm2Command::SampleRate(8),
            Tcm2Command::Calibrate,
            Tcm2Command::MultiPointCalibration(true),
            Tcm2Command::AutoCalibration(false),
            Tcm2Command::SetOutputFormat(OutputFormat::Nmea),
            Tcm2Command::Query(Param::SampleRate),
            Tcm2Command::Query(Param::OutputFormat),
        ];
        for f in OutputField::ALL {
            all.push(Tcm2Command::Enable(f, true));
            all.push(Tcm2Command::Enable(f, false));
            all.push(Tcm2Command::Query(Param::Enable(f)));
        }
        for c in all {
            let wire = c.encode();
            assert_eq!(wire.last(), Some(&b'\r'));
            assert_eq!(Tcm2Command::parse(&wire[..wire.len() - 1]), Ok(c), "{}", c.text());
        }
    }

    #[test]
    fn aria_init_commands_parse() {
        assert_eq!(Tcm2Command::parse(b"sp=8"), Ok(Tcm2Command::SampleRate(8)));
        assert_eq!(
            Tcm2Command::parse(b"sdo=n"),
            Ok(Tcm2Command::SetOutputFormat(OutputFormat::Nmea))
        );
        assert_eq!(Tcm2Command::parse(b"GO"), Err(Tcm2Error::UnknownCommand));
        assert_eq!(Tcm2Command::parse(b"sp=x"), Err(Tcm2Error::BadArgument));
        assert_eq!(Tcm2Command::parse(b"sp=999"), Err(Tcm2Error::BadArgument));
        assert_eq!(Tcm2Command::parse(b"ec=q"), Err(Tcm2Error::BadArgument));
        assert_eq!(Tcm2Command::parse(b"zz?"), Err(Tcm2Error::UnknownCommand));
    }

    #[test]
    fn responses_round_trip() {
        for r in [
            Tcm2Response::Ok,
            Tcm2Response::Error(ErrorCode(0x010)),
            Tcm2Response::Value {
                param: "sp".into(),
                value: "8".into(),
            },
        ] {
            let wire = r.encode();
            assert_eq!(Tcm2Response::parse(&wire[..wire.len() - 2]), Ok(r));
        }
        assert_eq!(Tcm2Response::parse(b":sp"), Err(Tcm2Error::BadResponse));
        assert_eq!(Tcm2Response::parse(b":E01"), Err(Tcm2Error::BadErrorCode));
    }
}
