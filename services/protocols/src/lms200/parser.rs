//! Streaming telegram parser for both directions of the LMS line.

use super::{
    ACK, HEADER_LEN, HOST_TO_LMS_ADDRESS, LMS_TO_HOST_ADDRESS, MAX_PAYLOAD_LEN, NAK, STX, TRAILER_LEN,
    Telegram, crc16,
};

/// What the parser found in the byte stream.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Lms200Event {
    /// Handshake 0x06 outside a telegram: the LMS accepted the last command.
    Ack,
    /// Handshake 0x15 outside a telegram: the LMS rejected the last command.
    Nak,
    /// A telegram with the expected address, a sane length and a matching CRC.
    Telegram(Telegram),
}

/// Running totals of what the parser accepted and threw away, for the driver's heartbeat.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Lms200Counters {
    pub telegrams_ok: u64,
    pub acks: u64,
    pub naks: u64,
    /// Candidates (STX, address, sane length, all bytes present) whose CRC did not match.
    pub crc_errors: u64,
    /// Candidates whose LEN was impossible: 0 (no command byte) or more than 812.
    pub oversize_lengths: u64,
    /// Partial candidates abandoned by [`Lms200Parser::flush`] (the line went idle mid-telegram).
    pub truncated: u64,
    /// Times the parser lost sync and had to hunt for the next STX + address.
    pub resyncs: u64,
    /// Bytes discarded while hunting.
    pub bytes_skipped: u64,
}

/// Finds telegrams in an LMS serial byte stream, however the bytes are split across reads.
///
/// Only a candidate that starts with STX and the expected address, has a LEN in 1..=812 and a
/// matching CRC is emitted. After any failure the parser moves one byte past the failed STX and
/// searches again *inside the bytes it already holds*, so a telegram that began inside a truncated
/// or corrupted one is still found. Corrupted data is never emitted: a rejected candidate is
/// counted and dropped whole.
///
/// A candidate whose LEN promises more bytes than have arrived is held until they do; if the line
/// goes idle instead (the shell knows, from its read timeout), [`Lms200Parser::flush`] gives up on
/// it and rescans what is buffered.
#[derive(Debug, Clone)]
pub struct Lms200Parser {
    address: u8,
    handshakes: bool,
    buf: Vec<u8>,
    pos: usize,
    hunting: bool,
    counters: Lms200Counters,
}

impl Lms200Parser {
    /// Parser for the host side: LMS->host telegrams (address 0x80) and ACK/NAK bytes.
    pub fn for_replies() -> Self {
        Self::new(LMS_TO_HOST_ADDRESS, true)
    }

    /// Parser for the simulated LMS: host->LMS telegrams (address 0x00). The host sends no
    /// handshake bytes, so 0x06 and 0x15 outside a telegram are garbage there.
    pub fn for_commands() -> Self {
        Self::new(HOST_TO_LMS_ADDRESS, false)
    }

    /// Parser accepting telegrams with `address`, with or without handshake bytes.
    pub fn new(address: u8, handshakes: bool) -> Self {
        Lms200Parser {
            address,
            handshakes,
            buf: Vec::with_capacity(2 * (HEADER_LEN + MAX_PAYLOAD_LEN + TRAILER_LEN)),
            pos: 0,
            hunting: false,
            counters: Lms200Counters::default(),
        }
    }

    /// Adds received bytes; the returned iterator yields the events they complete. Events not taken
    /// from the iterator stay queued for the next call.
    pub fn push(&mut self, bytes: &[u8]) -> Events<'_> {
        if self.pos > 0 {
            self.buf.drain(..self.pos);
            self.pos = 0;
        }
        self.buf.extend_from_slice(bytes);
        Events {
            parser: self,
            idle: false,
        }
    }

    /// The line went idle: nothing buffered will be completed. Yields whatever complete telegrams
    /// the buffer still holds and drops the rest (counted as truncated or skipped).
    pub fn flush(&mut self) -> Events<'_> {
        Events {
            parser: self,
            idle: true,
        }
    }

    pub fn counters(&self) -> Lms200Counters {
        self.counters
    }

    /// Bytes held for an incomplete telegram.
    pub fn buffered(&self) -> usize {
        self.buf.len() - self.pos
    }

    fn skip(&mut self, n: usize) {
        self.pos += n;
        self.counters.bytes_skipped += n as u64;
        if !self.hunting {
            self.hunting = true;
            self.counters.resyncs += 1;
        }
    }

    fn next_event(&mut self, idle: bool) -> Option<Lms200Event> {
        loop {
            let avail = &self.buf[self.pos..];
            let &first = avail.first()?;
            if self.handshakes && (first == ACK || first == NAK) {
                self.pos += 1;
                return Some(if first == ACK {
                    self.counters.acks += 1;
                    Lms200Event::Ack
                } else {
                    self.counters.naks += 1;
                    Lms200Event::Nak
                });
            }
            if first != STX {
                self.skip(1);
                continue;
            }
            if avail.len() < 2 {
                return self.incomplete(idle);
            }
            if avail[1] != self.address {
                self.skip(1);
                continue;
            }
            if avail.len() < HEADER_LEN {
                return self.incomplete(idle);
            }
            let len = usize::from(u16::from_le_bytes([avail[2], avail[3]]));
            if len == 0 || len > MAX_PAYLOAD_LEN {
                self.counters.oversize_lengths += 1;
                self.skip(1);
                continue;
            }
            let total = HEADER_LEN + len + TRAILER_LEN;
            if avail.len() < total {
                return self.incomplete(idle);
            }
            let body = &avail[..total - TRAILER_LEN];
            let sent = u16::from_le_bytes([avail[total - 2], avail[total - 1]]);
            if crc16(body) != sent {
                self.counters.crc_errors += 1;
                self.skip(1);
                continue;
            }
            let telegram = Telegram {
                address: self.address,
                payload: body[HEADER_LEN..].to_vec(),
            };
            self.pos += total;
            self.hunting = false;
            self.counters.telegrams_ok += 1;
            return Some(Lms200Event::Telegram(telegram));
        }
    }

    /// A candidate that has not fully arrived: wait, or (idle) abandon it and rescan after its STX.
    fn incomplete(&mut self, idle: bool) -> Option<Lms200Event> {
        if !idle {
            return None;
        }
        self.counters.truncated += 1;
        self.skip(1);
        self.next_event(idle)
    }
}

/// Events completed by the bytes pushed so far; see [`Lms200Parser::push`].
#[derive(Debug)]
#[must_use = "events stay queued in the parser until taken"]
pub struct Events<'a> {
    parser: &'a mut Lms200Parser,
    idle: bool,
}

impl Iterator for Events<'_> {
    type Item = Lms200Event;

    fn next(&mut self) -> Option<Lms200Event> {
        self.parser.next_event(self.idle)
    }
}

#[cfg(test)]
mod tests {
    use super::super::encode_telegram;
    use super::*;

    fn telegrams(events: impl Iterator<Item = Lms200Event>) -> Vec<Vec<u8>> {
        events
            .filter_map(|e| match e {
                Lms200Event::Telegram(t) => Some(t.payload),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn ack_then_reply() {
        let mut p = Lms200Parser::for_replies();
        let bytes = [0x06, 0x02, 0x80, 0x03, 0x00, 0xA0, 0x00, 0x10, 0x16, 0x0A];
        let ev: Vec<_> = p.push(&bytes).collect();
        assert_eq!(ev[0], Lms200Event::Ack);
        assert_eq!(
            ev[1],
            Lms200Event::Telegram(Telegram {
                address: 0x80,
                payload: vec![0xA0, 0x00, 0x10]
            })
        );
        assert_eq!(p.counters().resyncs, 0);
        assert_eq!(p.counters().bytes_skipped, 0);
    }

    #[test]
    fn telegram_inside_a_truncated_one_is_found() {
        let good = encode_telegram(0x80, &[0xA0, 0x00, 0x10]).unwrap();
        // A header promising 100 bytes, cut short by the real telegram.
        let mut stream = vec![0x02, 0x80, 100, 0x00, 0xB0];
        stream.extend_from_slice(&good);
        stream.extend(std::iter::repeat_n(0x55, 100));
        stream.extend_from_slice(&good);
        let mut p = Lms200Parser::for_replies();
        let got = telegrams(p.push(&stream));
        assert_eq!(got.len(), 2);
        assert_eq!(p.counters().crc_errors, 1);
    }

    #[test]
    fn flush_recovers_a_telegram_held_behind_a_false_length() {
        let good = encode_telegram(0x80, &[0xA0, 0x00, 0x10]).unwrap();
        let mut stream = vec![0x02, 0x80, 0x20, 0x03];
        stream.extend_from_slice(&good);
        let mut p = Lms200Parser::for_replies();
        assert!(telegrams(p.push(&stream)).is_empty());
        assert_eq!(telegrams(p.flush()).len(), 1);
        assert_eq!(p.counters().truncated, 1);
        assert_eq!(p.buffered(), 0);
    }

    #[test]
    fn wrong_address_and_oversize_are_skipped() {
        let good = encode_telegram(0x80, &[0xA0, 0x00, 0x10]).unwrap();
        let mut stream = encode_telegram(0x00, &[0x31]).unwrap(); // host telegram on the reply side
        stream.extend_from_slice(&[0x02, 0x80, 0x2D, 0x03]); // LEN 813
        stream.extend_from_slice(&good);
        let mut p = Lms200Parser::for_replies();
        assert_eq!(telegrams(p.push(&stream)).len(), 1);
        let c = p.counters();
        assert_eq!(c.oversize_lengths, 1);
        assert_eq!(c.telegrams_ok, 1);
        assert_eq!(c.resyncs, 1);
        // The host telegram's CRC byte 0x15 reads as a NAK outside any telegram: handshake bytes
        // are indistinguishable from garbage, which is why the driver matches them to its requests.
        assert_eq!(c.naks, 1);
        assert_eq!(c.bytes_skipped, 6 + 4);
    }

    #[test]
    fn command_side_ignores_handshake_bytes() {
        let mut p = Lms200Parser::for_commands();
        let mut stream = vec![0x06, 0x15];
        stream.extend_from_slice(&encode_telegram(0x00, &[0x31]).unwrap());
        let ev: Vec<_> = p.push(&stream).collect();
        assert_eq!(ev.len(), 1);
        assert_eq!(p.counters().bytes_skipped, 2);
    }
}
