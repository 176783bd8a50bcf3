//! Line parsers: device output (host side) and host commands (simulated device side).

use super::sentence::{NmeaHeading, OutputWord, Sentence, parse_sentence};
use super::{MAX_LINE_LEN, Tcm2Command, Tcm2Error, Tcm2Response};

/// A valid line from the device.
#[derive(Debug, Clone, PartialEq)]
pub enum Tcm2Event {
    Output(OutputWord),
    Heading(NmeaHeading),
    Response(Tcm2Response),
}

/// Parses one device line without its terminator (`$...*cs` or `:...`).
pub fn parse_line(line: &[u8]) -> Result<Tcm2Event, Tcm2Error> {
    match line.first() {
        Some(b'$') => parse_sentence(line).map(|s| match s {
            Sentence::Output(w) => Tcm2Event::Output(w),
            Sentence::Heading(h) => Tcm2Event::Heading(h),
        }),
        Some(b':') => Tcm2Response::parse(line).map(Tcm2Event::Response),
        _ => Err(Tcm2Error::NoStart),
    }
}

/// Running totals of the device-output parser.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Tcm2Counters {
    pub sentences_ok: u64,
    pub responses_ok: u64,
    pub checksum_errors: u64,
    /// Lines with a valid checksum (or none needed) whose content was rejected.
    pub malformed: u64,
    /// Lines longer than [`MAX_LINE_LEN`] or containing a non-printable byte.
    pub garbled: u64,
    /// Lines cut off by the next '$' before their terminator.
    pub truncated: u64,
    /// Times the parser lost sync and had to hunt for the next '$' or ':'.
    pub resyncs: u64,
    pub bytes_skipped: u64,
}

/// Finds valid lines in the TCM2's output stream, however it is split across reads.
///
/// A line starts at '$' (sentence) or, outside a line, ':' (response), and ends at '\r' or '\n'.
/// A '$' inside a line means the previous line was cut short: it is dropped and the new one starts
/// there. Only lines whose checksum and fields are valid are emitted; the rest are counted by
/// reason, and the most recent reason is kept for the driver's log.
#[derive(Debug, Clone, Default)]
pub struct Tcm2Parser {
    input: Vec<u8>,
    pos: usize,
    line: Vec<u8>,
    in_line: bool,
    hunting: bool,
    counters: Tcm2Counters,
    last_error: Option<Tcm2Error>,
}

impl Tcm2Parser {
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds received bytes; the iterator yields the events they complete (events not taken stay
    /// queued for the next call).
    pub fn push(&mut self, bytes: &[u8]) -> Tcm2Events<'_> {
        compact_and_extend(&mut self.input, &mut self.pos, bytes);
        Tcm2Events { parser: self }
    }

    pub fn counters(&self) -> Tcm2Counters {
        self.counters
    }

    /// Why the most recent rejected line was rejected.
    pub fn last_error(&self) -> Option<Tcm2Error> {
        self.last_error
    }

    fn lose_sync(&mut self) {
        if !self.hunting {
            self.hunting = true;
            self.counters.resyncs += 1;
        }
    }

    fn drop_line(&mut self, reason: Tcm2Error) {
        self.in_line = false;
        self.line.clear();
        self.last_error = Some(reason);
        self.lose_sync();
    }

    fn next_event(&mut self) -> Option<Tcm2Event> {
        while let Some(&b) = self.input.get(self.pos) {
            self.pos += 1;
            if b == b'$' {
                if self.in_line {
                    self.counters.truncated += 1;
                    self.drop_line(Tcm2Error::NoChecksum);
                }
                self.start_line(b);
                continue;
            }
            if !self.in_line {
                match b {
                    b':' => self.start_line(b),
                    b'\r' | b'\n' => {}
                    _ => {
                        self.counters.bytes_skipped += 1;
                        self.lose_sync();
                    }
                }
                continue;
            }
            match b {
                b'\r' | b'\n' => {
                    self.in_line = false;
                    let result = parse_line(&self.line);
                    self.line.clear();
                    match result {
                        Ok(event) => {
                            self.hunting = false;
                            match event {
                                Tcm2Event::Response(_) => self.counters.responses_ok += 1,
                                _ => self.counters.sentences_ok += 1,
                            }
                            return Some(event);
                        }
                        Err(e) => {
                            if matches!(e, Tcm2Error::ChecksumMismatch { .. }) {
                                self.counters.checksum_errors += 1;
                            } else {
                                self.counters.malformed += 1;
                            }
                            self.drop_line(e);
                        }
                    }
                }
                0x20..=0x7E if self.line.len() < MAX_LINE_LEN => self.line.push(b),
                0x20..=0x7E => {
                    self.counters.garbled += 1;
                    self.drop_line(Tcm2Error::LineTooLong);
                }
                _ => {
                    self.counters.garbled += 1;
                    self.drop_line(Tcm2Error::NonPrintable);
                }
            }
        }
        None
    }

    fn start_line(&mut self, first: u8) {
        self.in_line = true;
        self.line.clear();
        self.line.push(first);
    }
}

fn compact_and_extend(input: &mut Vec<u8>, pos: &mut usize, bytes: &[u8]) {
    if *pos > 0 {
        input.drain(..*pos);
        *pos = 0;
    }
    input.extend_from_slice(bytes);
}

/// Events completed by the bytes pushed so far; see [`Tcm2Parser::push`].
#[derive(Debug)]
#[must_use = "events stay queued in the parser until taken"]
pub struct Tcm2Events<'a> {
    parser: &'a mut Tcm2Parser,
}

impl Iterator for Tcm2Events<'_> {
    type Item = Tcm2Event;

    fn next(&mut self) -> Option<Tcm2Event> {
        self.parser.next_event()
    }
}

/// Running totals of the command parser.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Tcm2CommandCounters {
    pub commands_ok: u64,
    pub rejected: u64,
}

/// Splits the host's byte stream into commands for the simulated TCM2. A command ends at '\r'
/// ('\n' is ignored, as on the device). Unlike the output parser it yields rejected lines too,
/// because the device answers them (`:E010` for an invalid command).
#[derive(Debug, Clone, Default)]
pub struct Tcm2CommandParser {
    input: Vec<u8>,
    pos: usize,
    line: Vec<u8>,
    spoiled: Option<Tcm2Error>,
    counters: Tcm2CommandCounters,
}

impl Tcm2CommandParser {
    /// Longest command line accepted (the longest command, `autocal=e`, has 9 bytes).
    pub const MAX_COMMAND_LEN: usize = 32;

    pub fn new() -> Self {
        Self::default()
    }

    pub fn push(&mut self, bytes: &[u8]) -> Tcm2CommandEvents<'_> {
        compact_and_extend(&mut self.input, &mut self.pos, bytes);
        Tcm2CommandEvents { parser: self }
    }

    pub fn counters(&self) -> Tcm2CommandCounters {
        self.counters
    }

    fn next_command(&mut self) -> Option<Result<Tcm2Command, Tcm2Error>> {
        while let Some(&b) = self.input.get(self.pos) {
            self.pos += 1;
            match b {
                b'\r' => {
                    if self.line.is_empty() && self.spoiled.is_none() {
                        continue;
                    }
                    let result = match self.spoiled.take() {
                        Some(e) => Err(e),
                        None => Tcm2Command::parse(&self.line),
                    };
                    self.line.clear();
                    match result {
                        Ok(_) => self.counters.commands_ok += 1,
                        Err(_) => self.counters.rejected += 1,
                    }
                    return Some(result);
                }
                b'\n' => {}
                0x20..=0x7E if self.line.len() < Self::MAX_COMMAND_LEN => self.line.push(b),
                0x20..=0x7E => {
                    self.spoiled.get_or_insert(Tcm2Error::LineTooLong);
                }
                _ => {
                    self.spoiled.get_or_insert(Tcm2Error::NonPrintable);
                }
            }
        }
        None
    }
}

/// Commands completed by the bytes pushed so far; see [`Tcm2CommandParser::push`].
#[derive(Debug)]
#[must_use = "commands stay queued in the parser until taken"]
pub struct Tcm2CommandEvents<'a> {
    parser: &'a mut Tcm2CommandParser,
}

impl Iterator for Tcm2CommandEvents<'_> {
    type Item = Result<Tcm2Command, Tcm2Error>;

    fn next(&mut self) -> Option<Self::Item> {
        self.parser.next_command()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interrupted_line_is_dropped_and_next_taken() {
        let mut p = Tcm2Parser::new();
        let ev: Vec<_> = p.push(b"$C328.3T2$C255.5*6A\r\n").collect();
        assert_eq!(ev.len(), 1);
        assert_eq!(p.counters().truncated, 1);
        assert_eq!(p.counters().sentences_ok, 1);
    }

    #[test]
    fn checksum_error_counted_not_emitted() {
        let mut p = Tcm2Parser::new();
        assert_eq!(p.push(b"$C255.5*6B\r\n").count(), 0);
        assert_eq!(p.counters().checksum_errors, 1);
        assert_eq!(
            p.last_error(),
            Some(Tcm2Error::ChecksumMismatch {
                sent: 0x6B,
                computed: 0x6A
            })
        );
    }

    #[test]
    fn garbage_and_overlong_lines() {
        let mut p = Tcm2Parser::new();
        let mut stream = b"xx\x00".to_vec();
        stream.push(b'$');
        stream.extend(std::iter::repeat_n(b'C', MAX_LINE_LEN + 5));
        stream.extend_from_slice(b"\r\n$C1\x01.0*00\r\n:\r\n");
        let ev: Vec<_> = p.push(&stream).collect();
        assert_eq!(ev, vec![Tcm2Event::Response(Tcm2Response::Ok)]);
        let c = p.counters();
        assert_eq!(c.garbled, 2);
        // 3 garbage bytes, 5 'C's after the overlong line was dropped, ".0*00" after the bad byte.
        assert_eq!(c.bytes_skipped, 3 + 5 + 5);
    }

    #[test]
    fn command_parser_answers_everything() {
        let mut p = Tcm2CommandParser::new();
        let got: Vec<_> = p.push(b"h\r\nsp=8\rbogus\r\r\ngo").collect();
        assert_eq!(
            got,
            vec![
                Ok(Tcm2Command::Halt),
                Ok(Tcm2Command::SampleRate(8)),
                Err(Tcm2Error::UnknownCommand)
            ]
        );
        assert_eq!(p.push(b"\r").collect::<Vec<_>>(), vec![Ok(Tcm2Command::Go)]);
        let long = [b'a'; 40];
        assert_eq!(p.push(&long).count(), 0);
        assert_eq!(p.push(b"\r").next(), Some(Err(Tcm2Error::LineTooLong)));
        assert_eq!(
            p.counters(),
            Tcm2CommandCounters {
                commands_ok: 3,
                rejected: 2
            }
        );
    }
}
