//! The serial line under the LMS-200 and TCM2 drivers: `serialport` with the few operations the
//! drivers need, reads bounded by a timeout so a driver never blocks longer than it chose.

use std::io::{Read, Write};
use std::path::Path;
use std::time::Duration;

use serialport::{ClearBuffer, SerialPort, TTYPort};

/// How long `bytes` take on a line at `baud` bits per second, 8N1 (10 bits a byte): what a sample
/// stamped at its last byte is late by. At the LMS-200's 38400 baud a 361-beam scan telegram takes
/// 190 ms, at the TCM2's 9600 baud an output word about 30 ms: far more than any process hop.
pub fn line_time_ns(bytes: usize, baud: u32) -> u64 {
    (bytes as u64 * 10 * 1_000_000_000) / u64::from(baud.max(1))
}

/// Why the serial line failed.
#[derive(Debug, thiserror::Error)]
pub enum SerialError {
    #[error("{path}: {source}")]
    Open {
        path: String,
        #[source]
        source: serialport::Error,
    },
    #[error("serial port: {0}")]
    Port(#[from] serialport::Error),
    #[error("serial I/O: {0}")]
    Io(#[from] std::io::Error),
}

/// An open serial port (a real UART, a USB adapter or a pseudo-terminal).
#[derive(Debug)]
pub struct SerialLine {
    port: TTYPort,
    baud: u32,
}

impl SerialLine {
    /// Open `path` at `baud`, 8N1, no flow control, and drop whatever the input buffer held.
    ///
    /// The port is opened non-exclusive: one process per line is the supervisor's guarantee, and
    /// the TIOCEXCL flag would outlive a killed driver on a pseudo-terminal the simulator keeps
    /// open, so its restart (as a normal user) could not reopen the line.
    pub fn open(path: &Path, baud: u32) -> Result<Self, SerialError> {
        let name = path.to_string_lossy().into_owned();
        let mut port = serialport::new(&name, baud)
            .data_bits(serialport::DataBits::Eight)
            .parity(serialport::Parity::None)
            .stop_bits(serialport::StopBits::One)
            .flow_control(serialport::FlowControl::None)
            .timeout(Duration::from_millis(20))
            .open_native()
            .map_err(|source| SerialError::Open { path: name, source })?;
        port.set_exclusive(false)?;
        port.clear(ClearBuffer::Input)?;
        Ok(Self { port, baud })
    }

    pub fn baud(&self) -> u32 {
        self.baud
    }

    /// Change the host's rate (after the device confirmed it changes too).
    pub fn set_baud(&mut self, baud: u32) -> Result<(), SerialError> {
        self.port.set_baud_rate(baud)?;
        self.baud = baud;
        Ok(())
    }

    /// Drop unread input (stale bytes from before a rate change).
    pub fn clear_input(&mut self) -> Result<(), SerialError> {
        Ok(self.port.clear(ClearBuffer::Input)?)
    }

    /// Write all of `bytes` (a short command: the whole telegram goes out back to back, as the
    /// LMS's 55 us inter-byte limit requires).
    pub fn write_all(&mut self, bytes: &[u8]) -> Result<(), SerialError> {
        self.port.write_all(bytes)?;
        self.port.flush()?;
        Ok(())
    }

    /// Read what arrives within `timeout` of world time (at least one byte, or 0 when nothing came).
    pub fn read_some(&mut self, buf: &mut [u8], timeout: Duration) -> Result<usize, SerialError> {
        let wait = stair_runtime::clock::real_duration(timeout);
        self.port.set_timeout(wait.max(Duration::from_millis(1)))?;
        match self.port.read(buf) {
            Ok(n) => Ok(n),
            Err(e) if e.kind() == std::io::ErrorKind::TimedOut => Ok(0),
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => Ok(0),
            Err(e) => Err(e.into()),
        }
    }
}

/// What a driver does while it waits on the line: the process publishes its heartbeat and checks
/// for a termination request. Returns `false` to abandon the wait (the process is stopping).
pub type Idle<'a> = &'a mut dyn FnMut() -> bool;

#[cfg(test)]
mod line_time_tests {
    use super::line_time_ns;

    #[test]
    fn a_scan_telegram_takes_190_ms_at_38400_baud() {
        // 361 beams x 2 bytes + 7 more payload bytes + 4 header + 2 CRC (the 100 deg field is shorter).
        let ms = line_time_ns(361 * 2 + 7 + 6, 38_400) as f64 / 1e6;
        assert!((ms - 191.4).abs() < 0.01, "{ms}");
        assert_eq!(line_time_ns(96, 9_600), 100_000_000);
    }
}
