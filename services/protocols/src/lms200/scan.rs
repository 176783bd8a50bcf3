//! Measured-values reply 0xB0: the scan itself.

use super::LmsError;

/// How a 16-bit value word splits into range and flag bits. The telegram does not say: it depends
/// on the measuring mode set in the configuration block (0x77), so the driver passes the mode it
/// configured (sicktoolbox `_extractSickMeasurementValues`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RangeFormat {
    /// Measuring modes 0x00-0x02 (8 m in mm, 80 m in cm; the default): 13-bit range, 3 flags
    /// (field A, field B, field C or dazzle).
    Bits13,
    /// Modes 0x03-0x04 (16 m): 14-bit range, 2 flags.
    Bits14,
    /// Modes 0x05-0x06 (32 m): 15-bit range, 1 flag.
    Bits15,
    /// Mode 0x0F (immediate): 16-bit range, no flags.
    Bits16,
}

impl RangeFormat {
    /// The format for a measuring-mode byte of the configuration block, if it is a range mode.
    pub fn from_measuring_mode(mode: u8) -> Option<Self> {
        Some(match mode {
            0x00..=0x02 => RangeFormat::Bits13,
            0x03 | 0x04 => RangeFormat::Bits14,
            0x05 | 0x06 => RangeFormat::Bits15,
            0x0F => RangeFormat::Bits16,
            _ => return None,
        })
    }

    /// Number of range bits.
    pub fn range_bits(self) -> u8 {
        match self {
            RangeFormat::Bits13 => 13,
            RangeFormat::Bits14 => 14,
            RangeFormat::Bits15 => 15,
            RangeFormat::Bits16 => 16,
        }
    }

    /// The all-ones range value: the LMS sends it when a beam got no echo (8191 in 13-bit mode,
    /// visible as 81.91 m in cm-mode logs).
    pub fn no_echo_raw(self) -> u16 {
        ((1u32 << self.range_bits()) - 1) as u16
    }
}

/// Unit of the range field, bits 14-15 of the count word (set with the 0x77 configuration).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RangeUnit {
    Centimetre,
    Millimetre,
}

/// The status byte that ends every LMS reply. Only bits 0-2 (severity) and 0x80 (pollution) have a
/// sourced meaning; real replies carry 0x10, whose bit 4 is unexplained, so it is kept but not read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct StatusByte(pub u8);

impl StatusByte {
    /// Bits 0-2: 0 ok, 1 info, 2 warning, 3 error, 4 fatal error (gearbox `STATUS_GENERAL_MASK`).
    pub fn severity(self) -> u8 {
        self.0 & 0x07
    }

    /// Whether the LMS reports an error or fatal error (severity 3 or 4; 5-7 are undefined and
    /// treated as errors too, since nothing says they are harmless).
    pub fn is_error(self) -> bool {
        self.severity() >= 3
    }

    /// Front screen polluted (bit 7).
    pub fn pollution(self) -> bool {
        self.0 & 0x80 != 0
    }
}

/// The real-time index a scan may carry, in the width it was sent.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RealtimeIndex {
    U8(u8),
    U16(u16),
}

/// One decoded scan (reply 0xB0).
///
/// `ranges_mm[i]` is beam `i` (beam 0 points to the robot's right, `-90 + i * resolution` degrees);
/// centimetre telegrams are converted to millimetres. A beam without echo is [`Scan::NO_ECHO`], not
/// a distance, whatever the unit and bit width.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Scan {
    pub ranges_mm: Vec<u16>,
    /// Per beam, the bits above the range field (bit 0 = field A, bit 1 = field B, bit 2 = field C
    /// or dazzle in the default 13-bit format); always 0 in 16-bit format.
    pub flags: Vec<u8>,
    /// The unit the LMS transmitted in (ranges are in mm regardless).
    pub unit: RangeUnit,
    /// Count word bits 11-12: index of a partial scan (0 for full scans).
    pub partial_scan_index: u8,
    /// Bytes between the values and the status byte, present only when the availability level
    /// enables real-time indices. Their width is UNVERIFIED (sicktoolbox reads one byte), so one
    /// or two bytes are kept exactly as sent.
    pub realtime_index: Option<RealtimeIndex>,
    pub status: StatusByte,
}

impl Scan {
    /// Marker for a beam without echo.
    pub const NO_ECHO: u16 = u16::MAX;

    /// Range of beam `i` in metres, `None` for no echo or an index beyond the scan.
    pub fn range_m(&self, i: usize) -> Option<f64> {
        match self.ranges_mm.get(i) {
            Some(&r) if r != Self::NO_ECHO => Some(f64::from(r) * 1e-3),
            _ => None,
        }
    }

    /// Decodes the data of a 0xB0 payload (everything after the command byte, status included).
    pub(crate) fn decode(data: &[u8], format: RangeFormat) -> Result<Self, LmsError> {
        // count word (2) + status (1) at least.
        if data.len() < 3 {
            return Err(LmsError::CountMismatch {
                count: 0,
                payload: data.len() + 1,
            });
        }
        let count_word = u16::from_le_bytes([data[0], data[1]]);
        let count = usize::from(count_word & 0x03FF);
        let partial_scan_index = ((count_word >> 11) & 0x03) as u8;
        let unit = match count_word >> 14 {
            0b00 => RangeUnit::Centimetre,
            0b01 => RangeUnit::Millimetre,
            other => return Err(LmsError::UnknownUnit(other as u8)),
        };
        let values_end = 2 + 2 * count;
        let status_at = data.len() - 1;
        if values_end > status_at || status_at - values_end > 2 {
            return Err(LmsError::CountMismatch {
                count,
                payload: data.len() + 1,
            });
        }
        let realtime_index = match &data[values_end..status_at] {
            [] => None,
            [a] => Some(RealtimeIndex::U8(*a)),
            [a, b] => Some(RealtimeIndex::U16(u16::from_le_bytes([*a, *b]))),
            _ => unreachable!("checked above"),
        };
        let bits = format.range_bits();
        let mask = format.no_echo_raw();
        let mut ranges_mm = Vec::with_capacity(count);
        let mut flags = Vec::with_capacity(count);
        for word in data[2..values_end].chunks_exact(2) {
            let w = u16::from_le_bytes([word[0], word[1]]);
            let raw = w & mask;
            flags.push(if bits == 16 { 0 } else { (w >> bits) as u8 });
            ranges_mm.push(if raw == mask {
                Scan::NO_ECHO
            } else {
                match unit {
                    RangeUnit::Millimetre => raw,
                    RangeUnit::Centimetre => raw
                        .checked_mul(10)
                        .ok_or(LmsError::RangeNotRepresentable { value: raw })?,
                }
            });
        }
        Ok(Scan {
            ranges_mm,
            flags,
            unit,
            partial_scan_index,
            realtime_index,
            status: StatusByte(data[status_at]),
        })
    }

    /// Appends the data of a 0xB0 payload (count word, values, index, status) to `out`.
    pub(crate) fn encode_into(&self, format: RangeFormat, out: &mut Vec<u8>) -> Result<(), LmsError> {
        let n = self.ranges_mm.len();
        if n > 0x03FF {
            return Err(LmsError::TooManyValues(n));
        }
        if self.flags.len() != n {
            return Err(LmsError::FlagsLength {
                ranges: n,
                flags: self.flags.len(),
            });
        }
        let unit_bits: u16 = match self.unit {
            RangeUnit::Centimetre => 0,
            RangeUnit::Millimetre => 1,
        };
        let count_word = n as u16 | (u16::from(self.partial_scan_index & 0x03) << 11) | (unit_bits << 14);
        out.extend_from_slice(&count_word.to_le_bytes());
        let bits = format.range_bits();
        let no_echo = format.no_echo_raw();
        for (&r, &f) in self.ranges_mm.iter().zip(&self.flags) {
            let raw = if r == Scan::NO_ECHO {
                no_echo
            } else {
                let v = match self.unit {
                    RangeUnit::Millimetre => u32::from(r),
                    RangeUnit::Centimetre => (u32::from(r) + 5) / 10,
                };
                // The all-ones value means "no echo", so the largest distance is one less.
                if v >= u32::from(no_echo) {
                    return Err(LmsError::RangeTooLarge { value: v, bits });
                }
                v as u16
            };
            let flag_word = if bits == 16 {
                if f != 0 {
                    return Err(LmsError::FlagsTooLarge { flags: f, bits });
                }
                0
            } else {
                if u32::from(f) >= 1u32 << (16 - bits) {
                    return Err(LmsError::FlagsTooLarge { flags: f, bits });
                }
                u16::from(f) << bits
            };
            out.extend_from_slice(&(raw | flag_word).to_le_bytes());
        }
        match self.realtime_index {
            None => {}
            Some(RealtimeIndex::U8(i)) => out.push(i),
            Some(RealtimeIndex::U16(i)) => out.extend_from_slice(&i.to_le_bytes()),
        }
        out.push(self.status.0);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scan(ranges: Vec<u16>, unit: RangeUnit) -> Scan {
        let n = ranges.len();
        Scan {
            ranges_mm: ranges,
            flags: vec![0; n],
            unit,
            partial_scan_index: 0,
            realtime_index: None,
            status: StatusByte(0x10),
        }
    }

    #[test]
    fn no_echo_survives_both_units() {
        for unit in [RangeUnit::Millimetre, RangeUnit::Centimetre] {
            let s = scan(vec![Scan::NO_ECHO, 1000], unit);
            let mut out = Vec::new();
            s.encode_into(RangeFormat::Bits13, &mut out).unwrap();
            assert_eq!(&out[2..4], &8191u16.to_le_bytes());
            let back = Scan::decode(&out, RangeFormat::Bits13).unwrap();
            assert_eq!(back.ranges_mm, vec![Scan::NO_ECHO, 1000]);
            assert_eq!(back.range_m(0), None);
            assert_eq!(back.range_m(1), Some(1.0));
        }
    }

    #[test]
    fn range_limits_are_enforced() {
        let mut out = Vec::new();
        assert_eq!(
            scan(vec![8191], RangeUnit::Millimetre).encode_into(RangeFormat::Bits13, &mut out),
            Err(LmsError::RangeTooLarge {
                value: 8191,
                bits: 13
            })
        );
        out.clear();
        assert!(
            scan(vec![8190], RangeUnit::Millimetre)
                .encode_into(RangeFormat::Bits13, &mut out)
                .is_ok()
        );
        // 7000 cm is 70 m: fine on the wire, not as u16 millimetres.
        let data = [0x01, 0x00, 0x58, 0x1B, 0x10];
        assert_eq!(
            Scan::decode(&data, RangeFormat::Bits13),
            Err(LmsError::RangeNotRepresentable { value: 7000 })
        );
    }

    #[test]
    fn flags_split_by_format() {
        // 0xE123: 13-bit -> range 0x0123, flags 0b111; 16-bit -> range 0xE123, no flags.
        let data = [0x01, 0x40, 0x23, 0xE1, 0x00];
        let s13 = Scan::decode(&data, RangeFormat::Bits13).unwrap();
        assert_eq!((s13.ranges_mm[0], s13.flags[0]), (0x0123, 0b111));
        let s14 = Scan::decode(&data, RangeFormat::Bits14).unwrap();
        assert_eq!((s14.ranges_mm[0], s14.flags[0]), (0x2123, 0b11));
        let s16 = Scan::decode(&data, RangeFormat::Bits16).unwrap();
        assert_eq!((s16.ranges_mm[0], s16.flags[0]), (0xE123, 0));
    }

    #[test]
    fn count_and_unit_are_checked() {
        // Count 2 but only one value.
        assert!(matches!(
            Scan::decode(&[0x02, 0x40, 0x10, 0x00, 0x10], RangeFormat::Bits13),
            Err(LmsError::CountMismatch { count: 2, .. })
        ));
        // Three stray bytes before the status.
        assert!(matches!(
            Scan::decode(&[0x00, 0x40, 1, 2, 3, 0x10], RangeFormat::Bits13),
            Err(LmsError::CountMismatch { count: 0, .. })
        ));
        assert_eq!(
            Scan::decode(&[0x00, 0x80, 0x10], RangeFormat::Bits13),
            Err(LmsError::UnknownUnit(2))
        );
        let with_index = Scan::decode(&[0x00, 0x40, 0x34, 0x12, 0x10], RangeFormat::Bits13).unwrap();
        assert_eq!(with_index.realtime_index, Some(RealtimeIndex::U16(0x1234)));
    }

    #[test]
    fn status_byte_meaning() {
        assert!(!StatusByte(0x10).is_error());
        assert!(StatusByte(0x03).is_error());
        assert!(StatusByte(0x84).pollution());
        assert_eq!(StatusByte(0x12).severity(), 2);
    }
}
