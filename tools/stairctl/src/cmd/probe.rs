//! `stairctl probe lms200|tcm2 --device PATH [--baud B] [--count N] [--json]`: open a serial
//! device, bring it up exactly as the acquisition driver does, print N decoded samples (the laser:
//! every range in mm) and the driver's counters. `stairctl probe camera --device /dev/videoN`: a
//! V4L2 capture node brought up as `acq-camera` does, with its format, rate, jitter and drops
//! ([`camera`]).
//!
//! It runs the production driver (`acquisition::laser`, `acquisition::tilt`), so it answers "does
//! the driver work with this device" for a real scanner, the simulator's pty devices, or any
//! program speaking the protocol on a pty.

mod camera;
mod can;

use std::path::PathBuf;
use std::time::{Duration, Instant};

use acquisition::AcquisitionConfig;
use acquisition::laser::{self, Lms200Driver};
use acquisition::tilt::{self, Tcm2Driver};
use clap::ValueEnum;
use serde_json::json;
use stair_config::ConfigDir;
use stair_config::robot::RobotModel;
use stair_protocols::lms200::{BaudRate, Scan};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Kind {
    Lms200,
    Tcm2,
    /// A V4L2 capture node (`--device /dev/videoN`; `--count` frames, say 100 for the jitter).
    Camera,
    /// A kernel CAN interface (`--interface can0`; `--count` frames): decoded frames by node and
    /// kind, error frames, the protocol audit ([`can`]).
    Can,
}

#[derive(Debug, clap::Args)]
pub struct Args {
    #[arg(value_enum)]
    kind: Kind,
    /// The serial device (a UART, a USB adapter, a pty), or the camera's capture node.
    #[arg(
        long,
        default_value = "",
        hide_default_value = true,
        value_parser = any_path
    )]
    device: PathBuf,
    /// The CAN interface (probe can).
    #[arg(long)]
    interface: Option<String>,
    /// Rate: for the LMS-200 the one to switch it to (default robot.toml), for the TCM2 the line's.
    #[arg(long)]
    baud: Option<u32>,
    /// Samples to print.
    #[arg(long, default_value_t = 1)]
    count: usize,
    /// One JSON document instead of text.
    #[arg(long)]
    json: bool,
}

/// A path as given, the empty default too (clap's own path parser refuses an empty value; `run`
/// says which probe needs `--device`).
fn any_path(s: &str) -> Result<PathBuf, std::convert::Infallible> {
    Ok(PathBuf::from(s))
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let dir = ConfigDir::discover(None)?;
    let robot: RobotModel = dir.load("robot.toml")?;
    let cfg: AcquisitionConfig = dir.load("acquisition.toml")?;
    if args.kind != Kind::Can {
        anyhow::ensure!(
            !args.device.as_os_str().is_empty(),
            "probe {:?} needs --device PATH",
            args.kind
        );
    }
    match args.kind {
        Kind::Can => {
            let interface = args.interface.as_deref();
            can::probe(
                &dir,
                interface.ok_or_else(|| anyhow::anyhow!("probe can needs --interface IF"))?,
                args.count,
                args.json,
            )
        }
        Kind::Lms200 => probe_lms200(&args, &robot, &cfg),
        Kind::Tcm2 => probe_tcm2(&args, &robot, &cfg),
        Kind::Camera => camera::probe(
            &args.device,
            args.count,
            args.json,
            &cfg,
            robot.sensors.camera.rate_hz,
        ),
    }
}

/// How long to wait for the samples asked for: the stream timeout per sample, at least.
fn patience(stream_timeout: Duration, count: usize) -> Duration {
    stream_timeout * (count as u32 + 1)
}

fn probe_lms200(args: &Args, robot: &RobotModel, cfg: &AcquisitionConfig) -> anyhow::Result<()> {
    let mut settings = laser::settings(&robot.sensors.laser, &cfg.laser).map_err(anyhow::Error::msg)?;
    if let Some(b) = args.baud {
        settings.baud = BaudRate::from_bits_per_second(b)
            .ok_or_else(|| anyhow::anyhow!("{b} is not an LMS-200 rate (9600, 19200, 38400, 500000)"))?;
    }
    let mut d = Lms200Driver::open(&args.device, settings.clone())?;
    d.bring_up(&mut || true)?;
    let end = Instant::now() + patience(settings.stream_timeout, args.count);
    let mut samples = Vec::new();
    while samples.len() < args.count && Instant::now() < end {
        match d.poll_scan(Duration::from_millis(50)) {
            Ok(Some(s)) => samples.push(s),
            Ok(None) => {}
            Err(laser::LaserError::StreamTimeout(_)) => {}
            Err(e) => return Err(e.into()),
        }
    }
    let _ = d.stop_stream(&mut || true);
    let c = d.counters();
    let ranges = |s: &Scan| -> Vec<Option<u16>> {
        s.ranges_mm
            .iter()
            .map(|&r| (r != Scan::NO_ECHO).then_some(r))
            .collect()
    };
    let counters = json!({
        "frames_ok": c.parser.telegrams_ok,
        "checksum_errors": c.parser.crc_errors,
        "resyncs": c.parser.resyncs,
        "bytes_skipped": c.parser.bytes_skipped,
        "oversize_lengths": c.parser.oversize_lengths,
        "truncated": c.parser.truncated,
        "scans": c.scans,
        "rejected": c.rejected,
        "stream_timeouts": c.stream_timeouts,
    });
    if args.json {
        let list: Vec<_> = samples
            .iter()
            .map(|s| {
                json!({
                    "t_ns": s.t_ns,
                    "beams": s.scan.ranges_mm.len(),
                    "status": s.scan.status.0,
                    "ranges_mm": ranges(&s.scan),
                })
            })
            .collect();
        let doc = json!({"device": "lms200", "baud": d.baud(), "samples": list, "counters": counters});
        println!("{}", serde_json::to_string_pretty(&doc)?);
    } else {
        println!("LMS-200 on {} at {} baud", args.device.display(), d.baud());
        for (i, s) in samples.iter().enumerate() {
            println!(
                "scan {i}: {} beams, status 0x{:02X}, ranges in mm (- = no echo):",
                s.scan.ranges_mm.len(),
                s.scan.status.0
            );
            let text: Vec<String> = ranges(&s.scan)
                .iter()
                .map(|r| r.map_or("-".to_string(), |v| v.to_string()))
                .collect();
            for row in text.chunks(19) {
                println!("  {}", row.join(" "));
            }
        }
        println!("counters: {counters}");
    }
    anyhow::ensure!(
        samples.len() == args.count,
        "{} of {} scans arrived",
        samples.len(),
        args.count
    );
    Ok(())
}

fn probe_tcm2(args: &Args, robot: &RobotModel, cfg: &AcquisitionConfig) -> anyhow::Result<()> {
    let mut settings = tilt::settings(&robot.sensors.tilt, &cfg.tilt);
    if let Some(b) = args.baud {
        settings.baud = b;
    }
    let mut d = Tcm2Driver::open(&args.device, settings.clone())?;
    d.bring_up(&mut || true)?;
    let end = Instant::now() + patience(settings.stream_timeout, args.count);
    let mut samples = Vec::new();
    while samples.len() < args.count && Instant::now() < end {
        match d.poll_word(Duration::from_millis(50)) {
            Ok(Some(w)) => samples.push(w),
            Ok(None) => {}
            Err(tilt::TiltError::StreamTimeout(_)) => {}
            Err(e) => return Err(e.into()),
        }
    }
    let _ = d.halt();
    let c = d.counters();
    let counters = json!({
        "frames_ok": c.parser.sentences_ok,
        "checksum_errors": c.parser.checksum_errors,
        "malformed": c.parser.malformed,
        "garbled": c.parser.garbled,
        "truncated": c.parser.truncated,
        "resyncs": c.parser.resyncs,
        "bytes_skipped": c.parser.bytes_skipped,
        "no_tilt_fields": c.no_tilt,
        "stream_timeouts": c.stream_timeouts,
    });
    let list: Vec<_> = samples
        .iter()
        .map(|w| {
            json!({
                "t_ns": w.t_ns,
                "pitch_deg": w.word.pitch_deg,
                "roll_deg": w.word.roll_deg,
                "heading_deg": w.word.heading_deg,
                "temperature": w.word.temperature,
                "error": w.word.error.map(|e| format!("E{:03X}", e.0)),
                "tilt_valid": w.word.valid_tilt_deg().is_some(),
            })
        })
        .collect();
    if args.json {
        let doc = json!({"device": "tcm2", "baud": settings.baud, "samples": list, "counters": counters});
        println!("{}", serde_json::to_string_pretty(&doc)?);
    } else {
        println!("TCM2 on {} at {} baud", args.device.display(), settings.baud);
        for (i, s) in list.iter().enumerate() {
            println!("word {i}: {s}");
        }
        println!("counters: {counters}");
    }
    anyhow::ensure!(
        samples.len() == args.count,
        "{} of {} words arrived",
        samples.len(),
        args.count
    );
    Ok(())
}
