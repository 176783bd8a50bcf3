//! Output words (`$C..*cs`) and the NMEA heading sentence (`$HCHDM,..*cs`).

use std::io::Write as _;

use super::{ErrorCode, Tcm2Error, hex_digit};

/// XOR of every byte of `body` (the bytes strictly between '$' and '*'), as the manual defines it.
pub fn checksum(body: &[u8]) -> u8 {
    body.iter().fold(0, |acc, &b| acc ^ b)
}

/// One standard output word. Every field is optional because each can be disabled on the device
/// (`ec=d`, `ep=d`, ...); the error code is present only when the device reports one.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OutputWord {
    /// Compass heading, degrees, 0..360.
    pub heading_deg: Option<f64>,
    /// Pitch, degrees, positive nose up (as the device reports it; the body-frame sign convention
    /// is applied by the driver, not here).
    pub pitch_deg: Option<f64>,
    pub roll_deg: Option<f64>,
    /// Magnetometer X, Y, Z in microtesla.
    pub magnetic_ut: [Option<f64>; 3],
    /// Temperature in the unit the device is set to (degC by default).
    pub temperature: Option<f64>,
    pub error: Option<ErrorCode>,
}

/// Field letters in the order the device sends them, with the decimals it prints.
const FIELDS: [(u8, usize); 7] = [
    (b'C', 1),
    (b'P', 1),
    (b'R', 1),
    (b'X', 2),
    (b'Y', 2),
    (b'Z', 2),
    (b'T', 1),
];

impl OutputWord {
    fn field(&self, i: usize) -> Option<f64> {
        match i {
            0 => self.heading_deg,
            1 => self.pitch_deg,
            2 => self.roll_deg,
            3..=5 => self.magnetic_ut[i - 3],
            _ => self.temperature,
        }
    }

    fn field_mut(&mut self, i: usize) -> &mut Option<f64> {
        match i {
            0 => &mut self.heading_deg,
            1 => &mut self.pitch_deg,
            2 => &mut self.roll_deg,
            3..=5 => &mut self.magnetic_ut[i - 3],
            _ => &mut self.temperature,
        }
    }

    /// Pitch and roll, if present and not flagged invalid by the error code.
    pub fn valid_tilt_deg(&self) -> Option<(f64, f64)> {
        if self.error.is_some_and(|e| !e.tilt_valid()) {
            return None;
        }
        Some((self.pitch_deg?, self.roll_deg?))
    }

    /// Heading, if present and not flagged invalid by the error code.
    pub fn valid_heading_deg(&self) -> Option<f64> {
        if self.error.is_some_and(|e| !e.heading_valid()) {
            return None;
        }
        self.heading_deg
    }

    /// The wire bytes, `$` through `\r\n`, with the precision the device prints.
    pub fn encode(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(64);
        out.push(b'$');
        for (i, &(letter, decimals)) in FIELDS.iter().enumerate() {
            if let Some(v) = self.field(i) {
                out.push(letter);
                write!(out, "{v:.decimals$}").expect("write to Vec");
            }
        }
        if let Some(e) = self.error {
            out.push(b'E');
            e.write(&mut out);
        }
        finish(out)
    }

    /// Parses the fields of a body (between '$' and '*') that starts with a field letter.
    fn parse_body(body: &[u8]) -> Result<Self, Tcm2Error> {
        let mut word = OutputWord::default();
        let mut next_slot = 0usize; // index into FIELDS (7 = E)
        let mut rest = body;
        if rest.is_empty() {
            return Err(Tcm2Error::NoFields);
        }
        while let Some((&letter, after)) = rest.split_first() {
            // The error code's hex digits may be uppercase letters, so it is three bytes long by
            // definition; a number ends at the next field letter.
            let end = if letter == b'E' {
                after.len().min(3)
            } else {
                after
                    .iter()
                    .position(|c| c.is_ascii_uppercase())
                    .unwrap_or(after.len())
            };
            let (value, tail) = after.split_at(end);
            let slot = match FIELDS.iter().position(|&(l, _)| l == letter) {
                Some(s) => s,
                None if letter == b'E' => 7,
                None => return Err(Tcm2Error::UnknownField(char::from(letter))),
            };
            if slot < next_slot {
                return Err(Tcm2Error::FieldOrder(char::from(letter)));
            }
            next_slot = slot + 1;
            if slot == 7 {
                word.error = Some(ErrorCode::parse(value)?);
            } else {
                let v = parse_decimal(value).ok_or(Tcm2Error::BadField(char::from(letter)))?;
                if !in_physical_range(letter, v) {
                    return Err(Tcm2Error::OutOfRange(char::from(letter)));
                }
                *word.field_mut(slot) = Some(v);
            }
            rest = tail;
        }
        Ok(word)
    }
}

/// The 8-bit XOR checksum lets about one corrupted line in 256 through; values no TCM2 can produce
/// are rejected so such a line cannot become a measurement.
fn in_physical_range(letter: u8, v: f64) -> bool {
    match letter {
        b'C' => (0.0..=360.0).contains(&v),
        b'P' | b'R' => (-90.0..=90.0).contains(&v),
        b'X' | b'Y' | b'Z' => v.abs() <= 1000.0,
        _ => (-100.0..=200.0).contains(&v), // temperature, degC or degF
    }
}

/// Heading from the NMEA form `$HCHDM,<heading>,M*cs` (output mode `sdo=n`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NmeaHeading {
    pub heading_deg: f64,
}

impl NmeaHeading {
    pub fn encode(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(24);
        write!(out, "$HCHDM,{:.1},M", self.heading_deg).expect("write to Vec");
        finish(out)
    }

    fn parse_body(body: &[u8]) -> Result<Self, Tcm2Error> {
        let fields = body.strip_prefix(b"HCHDM,").ok_or(Tcm2Error::BadNmea)?;
        let value = fields.strip_suffix(b",M").ok_or(Tcm2Error::BadNmea)?;
        let heading_deg = parse_decimal(value).ok_or(Tcm2Error::BadNmea)?;
        if !in_physical_range(b'C', heading_deg) {
            return Err(Tcm2Error::OutOfRange('C'));
        }
        Ok(NmeaHeading { heading_deg })
    }
}

/// Appends `*<checksum>\r\n` to a sentence that starts with '$'.
fn finish(mut out: Vec<u8>) -> Vec<u8> {
    let cs = checksum(&out[1..]);
    write!(out, "*{cs:02X}\r\n").expect("write to Vec");
    out
}

/// A `$` sentence: output word or NMEA heading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Sentence {
    Output(OutputWord),
    Heading(NmeaHeading),
}

/// Parses one `$` line without its terminator: checksum first, then fields.
pub(crate) fn parse_sentence(line: &[u8]) -> Result<Sentence, Tcm2Error> {
    let inner = line.strip_prefix(b"$").ok_or(Tcm2Error::NoStart)?;
    let star = inner
        .iter()
        .rposition(|&c| c == b'*')
        .ok_or(Tcm2Error::NoChecksum)?;
    let (body, cs_field) = (&inner[..star], &inner[star + 1..]);
    let sent = match cs_field {
        [h, l] => {
            (hex_digit(*h).ok_or(Tcm2Error::BadChecksumField)? << 4)
                | hex_digit(*l).ok_or(Tcm2Error::BadChecksumField)?
        }
        _ => return Err(Tcm2Error::BadChecksumField),
    };
    let computed = checksum(body);
    if sent != computed {
        return Err(Tcm2Error::ChecksumMismatch { sent, computed });
    }
    if body.starts_with(b"HCHDM") {
        NmeaHeading::parse_body(body).map(Sentence::Heading)
    } else {
        OutputWord::parse_body(body).map(Sentence::Output)
    }
}

/// Strict decimal: optional sign, digits, optional '.' and digits; at most 15 digits so the value
/// is exact before the single (correctly rounded) division. Rejects what `str::parse` would let in
/// ("inf", "1e3", "").
fn parse_decimal(s: &[u8]) -> Option<f64> {
    const POW10: [f64; 16] = [
        1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15,
    ];
    let (negative, digits) = match s.first()? {
        b'-' => (true, &s[1..]),
        b'+' => (false, &s[1..]),
        _ => (false, s),
    };
    let mut mantissa: i64 = 0;
    let (mut int_digits, mut frac_digits, mut seen_dot) = (0usize, 0usize, false);
    for &c in digits {
        match c {
            b'0'..=b'9' => {
                mantissa = mantissa * 10 + i64::from(c - b'0');
                if seen_dot {
                    frac_digits += 1;
                } else {
                    int_digits += 1;
                }
                if int_digits + frac_digits > 15 {
                    return None;
                }
            }
            b'.' if !seen_dot => seen_dot = true,
            _ => return None,
        }
    }
    if int_digits == 0 || (seen_dot && frac_digits == 0) {
        return None;
    }
    let v = mantissa as f64 / POW10[frac_digits];
    Some(if negative { -v } else { v })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimals_are_strict() {
        assert_eq!(parse_decimal(b"-12.4"), Some(-12.4));
        assert_eq!(parse_decimal(b"328.3"), Some(328.3));
        assert_eq!(parse_decimal(b"+5"), Some(5.0));
        for bad in [
            &b""[..],
            b"-",
            b".5",
            b"5.",
            b"1e3",
            b"inf",
            b"1.2.3",
            b"1234567890123456",
        ] {
            assert_eq!(parse_decimal(bad), None, "{:?}", std::str::from_utf8(bad));
        }
    }

    #[test]
    fn fields_in_order_once() {
        assert_eq!(
            OutputWord::parse_body(b"P1.0C2.0"),
            Err(Tcm2Error::FieldOrder('C'))
        );
        assert_eq!(
            OutputWord::parse_body(b"C1.0C2.0"),
            Err(Tcm2Error::FieldOrder('C'))
        );
        assert_eq!(
            OutputWord::parse_body(b"C1.0Q2.0"),
            Err(Tcm2Error::UnknownField('Q'))
        );
        assert_eq!(OutputWord::parse_body(b"C361.0"), Err(Tcm2Error::OutOfRange('C')));
        assert_eq!(OutputWord::parse_body(b"P-91.0"), Err(Tcm2Error::OutOfRange('P')));
        assert_eq!(OutputWord::parse_body(b"C1.0P"), Err(Tcm2Error::BadField('P')));
        assert_eq!(OutputWord::parse_body(b""), Err(Tcm2Error::NoFields));
        assert_eq!(
            OutputWord::parse_body(b"C1.0E0AB").unwrap().error,
            Some(ErrorCode(0x0AB))
        );
        assert_eq!(OutputWord::parse_body(b"C1.0E0A"), Err(Tcm2Error::BadErrorCode));
        assert_eq!(
            OutputWord::parse_body(b"E0ABC1.0"),
            Err(Tcm2Error::FieldOrder('C'))
        );
    }

    #[test]
    fn tilt_invalid_when_inclinometer_out_of_range() {
        // The Syzygy driver's example with an E002 suffix; checksum computed here.
        let Ok(Sentence::Output(w)) = parse_sentence(b"$C93.3P-4.2R12.8E002*31") else {
            panic!("not an output word")
        };
        assert_eq!(w.pitch_deg, Some(-4.2));
        assert_eq!(w.valid_tilt_deg(), None);
        assert_eq!(w.valid_heading_deg(), None);
    }
}
