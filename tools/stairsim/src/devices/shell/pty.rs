//! A serial device on a pseudo-terminal: the driver opens the slave path like a real port.
//!
//! A pty has no physical rate, so the shell paces the device's output to the baud rate the device
//! is at (10 bits per byte, 8N1): a 732-byte LMS telegram at 38400 baud takes 190 ms, as on the
//! robot. It also reads the rate the host set on its end (the slave's termios) and, when the two
//! differ, scrambles what crosses the line, as a UART at the wrong rate would: a driver that
//! forgets a baud switch fails here as it would on the robot.
//!
//! The shell keeps the slave open itself, so the pty stays raw and readable between driver
//! restarts; what it sends while no driver reads stays in the pty buffer until that is full and is
//! then dropped (a driver flushes its input on open).

use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::Duration;

use serialport::{SerialPort, TTYPort};
use stair_runtime::clock;

use crate::devices::faults::{LineFaults, rate_mismatch};
use crate::devices::{Chunk, SerialDevice};

/// Loop period of the shell: the granularity of pacing and of reading the host's bytes.
const TICK: Duration = Duration::from_millis(1);
/// Most bytes sent in one burst after the line was idle (a UART has no credit to spend).
const MAX_BURST: f64 = 16.0;

/// The device, its line faults and the line's statistics, shared with the shell's thread.
#[derive(Debug)]
pub struct Line<D> {
    pub device: D,
    /// Device -> host.
    pub tx_faults: LineFaults,
    /// Host -> device.
    pub rx_faults: LineFaults,
    /// The device is gone (unplugged, powered off): it neither hears nor sends.
    pub dropout: bool,
    pub bytes_sent: u64,
    pub bytes_received: u64,
    /// Bytes that crossed while host and device rates differed.
    pub bytes_mismatched: u64,
    /// Bytes dropped because nobody read the line and the pty buffer was full.
    pub bytes_unread: u64,
}

/// A running pty device; dropping it stops the shell and closes the pty.
#[derive(Debug)]
pub struct PtyDevice<D: SerialDevice + 'static> {
    path: PathBuf,
    line: Arc<Mutex<Line<D>>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

/// serialport's `TTYPort::pair` is marked "not threadsafe"; open pairs one at a time.
static PAIR_LOCK: Mutex<()> = Mutex::new(());

impl<D: SerialDevice + 'static> PtyDevice<D> {
    /// Put `device` on a new pty; `seed` seeds its line faults.
    pub fn spawn(device: D, seed: u64) -> std::io::Result<Self> {
        let (mut master, slave) = {
            let _guard = PAIR_LOCK.lock().unwrap_or_else(|e| e.into_inner());
            TTYPort::pair().map_err(std::io::Error::other)?
        };
        let path = PathBuf::from(
            slave
                .name()
                .ok_or_else(|| std::io::Error::other("pty slave without a name"))?,
        );
        master
            .set_timeout(Duration::from_millis(5))
            .map_err(std::io::Error::other)?;
        let line = Arc::new(Mutex::new(Line {
            device,
            tx_faults: LineFaults::new(seed),
            rx_faults: LineFaults::new(seed ^ 0x5EED),
            dropout: false,
            bytes_sent: 0,
            bytes_received: 0,
            bytes_mismatched: 0,
            bytes_unread: 0,
        }));
        let stop = Arc::new(AtomicBool::new(false));
        let thread = {
            let (line, stop) = (line.clone(), stop.clone());
            std::thread::Builder::new()
                .name("pty-device".into())
                .spawn(move || serve(master, slave, &line, &stop))?
        };
        Ok(Self {
            path,
            line,
            stop,
            thread: Some(thread),
        })
    }

    /// The path a driver opens.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The device and its line, to feed sensor values and switch faults.
    pub fn line(&self) -> MutexGuard<'_, Line<D>> {
        self.line.lock().unwrap_or_else(|e| e.into_inner())
    }
}

impl<D: SerialDevice + 'static> Drop for PtyDevice<D> {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn lock<D>(line: &Mutex<Line<D>>) -> MutexGuard<'_, Line<D>> {
    line.lock().unwrap_or_else(|e| e.into_inner())
}

fn serve<D: SerialDevice>(mut master: TTYPort, slave: TTYPort, line: &Mutex<Line<D>>, stop: &AtomicBool) {
    // World time (`stair_runtime::clock`): in a run slowed by a real-time factor the line is paced
    // in the slowed world, so a telegram takes as long, in world time, as on the robot.
    let start = clock::monotonic_ns();
    let mut pending: Vec<u8> = Vec::new();
    let mut pending_baud = 9600u32;
    let mut credit = 0.0f64;
    let mut last = start;
    let mut buf = [0u8; 512];
    while !stop.load(Ordering::Relaxed) {
        std::thread::sleep(TICK);
        let now = clock::monotonic_ns();
        let now_ns = now - start;
        let host_baud = slave.baud_rate().unwrap_or(0);
        // Host -> device.
        let available = master.bytes_to_read().unwrap_or(0) as usize;
        if available > 0
            && let Ok(n) = master.read(&mut buf[..available.min(512)])
        {
            let mut l = lock(line);
            l.bytes_received += n as u64;
            if l.dropout {
                // Nobody there.
            } else if host_baud != l.device.baud() {
                l.bytes_mismatched += n as u64;
            } else {
                let bytes = l.rx_faults.apply(&buf[..n]);
                l.device.receive(&bytes, now_ns);
            }
        }
        // Device -> host, paced.
        {
            let mut l = lock(line);
            if pending.is_empty() {
                credit = credit.min(MAX_BURST);
            }
            if pending.is_empty()
                && let Some(Chunk { bytes, baud }) = l.device.transmit(now_ns, true)
            {
                pending = bytes;
                pending_baud = baud;
            }
            credit += (now - last) as f64 * 1e-9 * f64::from(pending_baud) / 10.0;
            last = now;
            let n = (credit.floor() as usize).min(pending.len());
            if n == 0 {
                continue;
            }
            credit -= n as f64;
            let piece: Vec<u8> = pending.drain(..n).collect();
            if l.dropout {
                continue;
            }
            let mut out = l.tx_faults.apply(&piece);
            if host_baud != pending_baud {
                l.bytes_mismatched += out.len() as u64;
                out = rate_mismatch(&out);
            }
            drop(l);
            let written = master.write(&out).unwrap_or(0);
            let mut l = lock(line);
            l.bytes_sent += written as u64;
            l.bytes_unread += (out.len() - written) as u64;
        }
    }
}
