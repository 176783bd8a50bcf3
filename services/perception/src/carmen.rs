//! Reader of CARMEN robot logs (the Radish data sets): the `FLASER` lines, i.e. front laser scans.
//!
//! Line format: `FLASER n r_0 .. r_{n-1} x y theta odom_x odom_y odom_theta ipc_timestamp host
//! logger_timestamp`, ranges in metres, beam 0 at -90 deg; 180/181 beams step 1 deg and 360/361
//! step 0.5 deg. Every other kind of line (ODOM, PARAM, comments, ...) is skipped. A malformed
//! FLASER line does not end the read: it keeps its index and carries the reason, so that indices
//! always count the log's FLASER lines and a replay can report it like any other refused scan.
//! Files starting with the gzip magic are decompressed on the fly.

use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};

use flate2::read::MultiGzDecoder;
use serde::Serialize;

/// One FLASER line.
#[derive(Debug, Clone, PartialEq)]
pub struct CarmenScan {
    /// Index among the log's FLASER lines, from 0.
    pub index: usize,
    /// Line number in the file, from 1.
    pub line: usize,
    /// The ranges and their resolution, or why the line could not be read.
    pub data: Result<CarmenRanges, MalformedLine>,
}

/// The laser part of a well-formed FLASER line.
#[derive(Debug, Clone, PartialEq)]
pub struct CarmenRanges {
    pub ranges: Vec<f64>,
    pub resolution_deg: f64,
    /// The logger's timestamp, when present and numeric.
    pub logger_timestamp_s: Option<f64>,
}

/// Why a FLASER line was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, thiserror::Error)]
#[serde(rename_all = "snake_case")]
pub enum MalformedLine {
    #[error("beam count missing or not a number")]
    BadBeamCount,
    #[error("beam count is not 180, 181, 360 or 361")]
    UnsupportedBeamCount,
    #[error("fewer ranges than the beam count says")]
    MissingRanges,
    #[error("a range is not a number")]
    BadRange,
}

/// Failure to read the log file itself.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {source}")]
pub struct CarmenReadError {
    pub path: PathBuf,
    pub source: std::io::Error,
}

/// Beam spacing of a CARMEN scan with `n` beams, if it is a known layout.
pub fn resolution_for_beams(n: usize) -> Option<f64> {
    match n {
        180 | 181 => Some(1.0),
        360 | 361 => Some(0.5),
        _ => None,
    }
}

/// Parse the fields after the `FLASER` keyword.
pub fn parse_flaser_fields<'a>(
    mut fields: impl Iterator<Item = &'a str>,
) -> Result<CarmenRanges, MalformedLine> {
    let n: usize = fields
        .next()
        .and_then(|t| t.parse().ok())
        .ok_or(MalformedLine::BadBeamCount)?;
    let resolution_deg = resolution_for_beams(n).ok_or(MalformedLine::UnsupportedBeamCount)?;
    let mut ranges = Vec::with_capacity(n);
    for _ in 0..n {
        let token = fields.next().ok_or(MalformedLine::MissingRanges)?;
        ranges.push(token.parse::<f64>().map_err(|_| MalformedLine::BadRange)?);
    }
    // x y theta odom_x odom_y odom_theta ipc_timestamp hostname logger_timestamp
    let logger_timestamp_s = fields
        .nth(8)
        .and_then(|t| t.parse::<f64>().ok())
        .filter(|t| t.is_finite());
    Ok(CarmenRanges {
        ranges,
        resolution_deg,
        logger_timestamp_s,
    })
}

/// Read every FLASER line of a CARMEN log from `reader` (plain text).
pub fn parse_log(reader: impl BufRead) -> std::io::Result<Vec<CarmenScan>> {
    let mut scans = Vec::new();
    for (i, line) in reader.split(b'\n').enumerate() {
        let line = line?;
        // Logs are ASCII; anything else on a line makes it unreadable, not the file.
        let text = String::from_utf8_lossy(&line);
        let mut fields = text.split_ascii_whitespace();
        if fields.next() != Some("FLASER") {
            continue;
        }
        scans.push(CarmenScan {
            index: scans.len(),
            line: i + 1,
            data: parse_flaser_fields(fields),
        });
    }
    Ok(scans)
}

/// Read every FLASER line of the log at `path`, gzip-compressed or not.
pub fn read_log(path: &Path) -> Result<Vec<CarmenScan>, CarmenReadError> {
    let err = |source| CarmenReadError {
        path: path.to_path_buf(),
        source,
    };
    let file = std::fs::File::open(path).map_err(err)?;
    let mut reader = BufReader::new(file);
    let gz = reader.fill_buf().map_err(err)?.starts_with(&[0x1f, 0x8b]);
    let boxed: Box<dyn Read> = if gz {
        Box::new(MultiGzDecoder::new(reader))
    } else {
        Box::new(reader)
    };
    parse_log(BufReader::new(boxed)).map_err(err)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(n: usize, count: usize) -> String {
        let ranges: Vec<String> = (0..count)
            .map(|i| format!("{:.2}", 1.0 + i as f64 * 0.01))
            .collect();
        format!("FLASER {n} {} 1 2 0.1 1 2 0.1 12.5 host 13.25", ranges.join(" "))
    }

    #[test]
    fn flaser_lines_are_read_and_others_skipped() {
        let text = format!(
            "# comment\nODOM 1 2 3\n{}\nPARAM x y\n{}\n",
            line(180, 180),
            line(361, 361)
        );
        let scans = parse_log(text.as_bytes()).unwrap();
        assert_eq!(scans.len(), 2);
        assert_eq!((scans[0].index, scans[0].line), (0, 3));
        assert_eq!((scans[1].index, scans[1].line), (1, 5));
        let a = scans[0].data.as_ref().unwrap();
        assert_eq!(a.ranges.len(), 180);
        assert_eq!(a.resolution_deg, 1.0);
        assert_eq!(a.logger_timestamp_s, Some(13.25));
        assert!((a.ranges[179] - 2.79).abs() < 1e-12);
        assert_eq!(scans[1].data.as_ref().unwrap().resolution_deg, 0.5);
    }

    #[test]
    fn malformed_lines_keep_their_index_and_say_why() {
        let text = format!(
            "FLASER\nFLASER 100 1 2 3\nFLASER 180 1 2 3\n{}\nFLASER 2x\n{}\n",
            line(180, 180).replace(" 1.05 ", " one "),
            line(360, 360)
        );
        let scans = parse_log(text.as_bytes()).unwrap();
        let reasons: Vec<_> = scans.iter().map(|s| s.data.as_ref().err().copied()).collect();
        assert_eq!(
            reasons,
            [
                Some(MalformedLine::BadBeamCount),
                Some(MalformedLine::UnsupportedBeamCount),
                Some(MalformedLine::MissingRanges),
                Some(MalformedLine::BadRange),
                Some(MalformedLine::BadBeamCount),
                None
            ]
        );
        assert_eq!(scans[5].index, 5);
    }

    #[test]
    fn gzip_logs_are_decompressed() {
        use std::io::Write;
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("log.gz");
        let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
        gz.write_all(format!("{}\n", line(181, 181)).as_bytes()).unwrap();
        std::fs::write(&path, gz.finish().unwrap()).unwrap();
        let scans = read_log(&path).unwrap();
        assert_eq!(scans.len(), 1);
        assert_eq!(scans[0].data.as_ref().unwrap().ranges.len(), 181);
        assert!(read_log(&dir.path().join("missing.log")).is_err());
    }
}
