//! Reading BROAD IMU logs (`shared/data/broad`, see its README): CSV, optionally gzip-compressed.
//!
//! Columns `t_s,gyr_x,gyr_y,gyr_z,acc_x,acc_y,acc_z,mag_x,mag_y,mag_z,opt_qw,opt_qx,opt_qy,opt_qz,movement`
//! at 285.714 Hz; gyro rad/s, accelerometer m/s² (specific force), magnetometer µT; `opt_q*` the
//! optical reference orientation of the sensor in ENU, Hamilton, scalar first (`nan` where lost).
//! Columns are found by name, so their order does not matter.

use std::io::{BufRead, BufReader, Read};
use std::path::Path;

use nalgebra::{Quaternion, UnitQuaternion};

/// One row of a BROAD log.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuSample {
    pub t_s: f64,
    pub gyr_rad_s: [f64; 3],
    pub acc_m_s2: [f64; 3],
    /// Reference `q_ES` (sensor -> ENU, Hamilton), `None` where the optical tracking was lost.
    pub reference: Option<UnitQuaternion<f64>>,
    /// Scored by the benchmark.
    pub movement: bool,
}

#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    #[error("{path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("{path}: header lacks column `{column}`")]
    MissingColumn { path: String, column: &'static str },
    #[error("{path}:{line}: {reason}")]
    Row {
        path: String,
        line: usize,
        reason: String,
    },
}

const COLUMNS: [&str; 12] = [
    "t_s", "gyr_x", "gyr_y", "gyr_z", "acc_x", "acc_y", "acc_z", "opt_qw", "opt_qx", "opt_qy", "opt_qz",
    "movement",
];

/// Read a whole log (`.csv` or `.csv.gz`).
pub fn read_log(path: &Path) -> Result<Vec<ImuSample>, ReadError> {
    let name = path.display().to_string();
    let file = std::fs::File::open(path).map_err(|source| ReadError::Io {
        path: name.clone(),
        source,
    })?;
    let reader: Box<dyn Read> = if path.extension().is_some_and(|e| e == "gz") {
        Box::new(flate2::read::GzDecoder::new(file))
    } else {
        Box::new(file)
    };
    parse(&name, BufReader::new(reader))
}

/// Parse CSV text; `name` only labels errors.
pub fn parse(name: &str, reader: impl BufRead) -> Result<Vec<ImuSample>, ReadError> {
    let mut lines = reader.lines().enumerate();
    let io = |source| ReadError::Io {
        path: name.to_string(),
        source,
    };
    let header = match lines.next() {
        Some((_, line)) => line.map_err(io)?,
        None => String::new(),
    };
    let names: Vec<&str> = header.trim().split(',').collect();
    let mut index = [0usize; COLUMNS.len()];
    for (slot, column) in index.iter_mut().zip(COLUMNS) {
        *slot = names
            .iter()
            .position(|n| *n == column)
            .ok_or(ReadError::MissingColumn {
                path: name.to_string(),
                column,
            })?;
    }
    let mut out = Vec::new();
    let mut fields: Vec<f64> = Vec::with_capacity(names.len());
    for (i, line) in lines {
        let line = line.map_err(io)?;
        if line.trim().is_empty() {
            continue;
        }
        let row_err = |reason: String| ReadError::Row {
            path: name.to_string(),
            line: i + 1,
            reason,
        };
        fields.clear();
        for f in line.trim().split(',') {
            let v = f
                .trim()
                .parse::<f64>()
                .map_err(|_| row_err(format!("`{f}` is not a number")))?;
            fields.push(v);
        }
        if fields.len() != names.len() {
            return Err(row_err(format!(
                "{} fields, header has {}",
                fields.len(),
                names.len()
            )));
        }
        let v = |k: usize| fields[index[k]];
        let q = [v(7), v(8), v(9), v(10)];
        let reference = q
            .iter()
            .all(|x| x.is_finite())
            .then(|| Quaternion::new(q[0], q[1], q[2], q[3]))
            .filter(|q| q.norm() > 0.5)
            .map(UnitQuaternion::new_normalize);
        out.push(ImuSample {
            t_s: v(0),
            gyr_rad_s: [v(1), v(2), v(3)],
            acc_m_s2: [v(4), v(5), v(6)],
            reference,
            movement: v(11) == 1.0,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_rows_and_nan_references() {
        let text = "t_s,gyr_x,gyr_y,gyr_z,acc_x,acc_y,acc_z,mag_x,mag_y,mag_z,opt_qw,opt_qx,opt_qy,opt_qz,movement\n\
                    0,0.1,0.2,0.3,0,0,9.8,1,2,3,nan,nan,nan,nan,0\n\
                    0.0035,0.1,0.2,0.3,0,0,9.8,1,2,3,-1,0,0,0,1\n";
        let rows = parse("t", text.as_bytes()).unwrap();
        assert_eq!(rows.len(), 2);
        assert!(rows[0].reference.is_none() && !rows[0].movement);
        assert!(rows[1].reference.is_some() && rows[1].movement);
        assert_eq!(rows[1].gyr_rad_s, [0.1, 0.2, 0.3]);
    }

    #[test]
    fn names_the_line_of_a_bad_row_and_a_missing_column() {
        let text = "t_s,gyr_x,gyr_y,gyr_z,acc_x,acc_y,acc_z,opt_qw,opt_qx,opt_qy,opt_qz,movement\n0,x,0,0,0,0,0,1,0,0,0,0\n";
        let e = parse("log.csv", text.as_bytes()).unwrap_err().to_string();
        assert!(e.starts_with("log.csv:2:"), "{e}");
        let e = parse("log.csv", "t_s,gyr_x\n".as_bytes())
            .unwrap_err()
            .to_string();
        assert!(e.contains("gyr_y"), "{e}");
    }
}
