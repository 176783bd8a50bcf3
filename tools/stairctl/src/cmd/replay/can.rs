//! `stairctl replay can --candump FILE [--json]`: a `candump -L` recording of the robot's bus
//! checked against the CiA 402 drive profile as the master uses it and the gyro board's frame,
//! with the project's decoders (`stair_protocols::can::audit`): frames by kind and node,
//! malformed lines, gyro sequence gaps, the drives' state transitions and commanded velocities,
//! error frames. Exits non-zero if the log violates the protocol.
//!
//! The report's rendering is shared with `stairctl probe can`, which audits what it hears live.

use std::path::PathBuf;

use acquisition::AcquisitionConfig;
use anyhow::Context;
use serde_json::{Value, json};
use stair_config::ConfigDir;
use stair_config::robot::RobotModel;
use stair_protocols::can::GyroFrameFormat;
use stair_protocols::can::audit::{AuditParams, AuditReport, BusAudit};

#[derive(Debug, clap::Args)]
pub struct CanArgs {
    /// A `candump -L` log: `(1700000000.123456) vcan0 123#DEADBEEF` per line.
    #[arg(long)]
    candump: PathBuf,
    /// How long a drive may be commanded to move after it reported another state than Operation
    /// enabled, ms (default: five CAN cycles of acquisition.toml; a real-time factor F below 1
    /// stretches the recorder's clock by 1/F, so scale it likewise).
    #[arg(long)]
    grace_ms: Option<u64>,
    #[arg(long)]
    json: bool,
    #[arg(long)]
    config: Option<PathBuf>,
}

/// The audit's view of the bus from the configuration: node ids and frame format from
/// robot.toml, the master's node id and the CAN cycle from acquisition.toml.
pub fn audit_params(dir: &ConfigDir, grace_ms: Option<u64>) -> anyhow::Result<AuditParams> {
    let robot: RobotModel = dir.load("robot.toml")?;
    let cfg: AcquisitionConfig = dir.load("acquisition.toml")?;
    let g = &robot.sensors.gyro;
    Ok(AuditParams {
        gyro: GyroFrameFormat::new(g.can_node_id, g.resolution_deg_s)?,
        drives: [robot.drives.left_node_id, robot.drives.right_node_id],
        master_node: cfg.can.master_node_id,
        motion_grace_ns: grace_ms.unwrap_or(5 * cfg.gate.can_cycle_ms) * 1_000_000,
    })
}

pub fn run(args: CanArgs) -> anyhow::Result<()> {
    let dir = ConfigDir::discover(args.config.as_deref())?;
    let params = audit_params(&dir, args.grace_ms)?;
    let text = std::fs::read_to_string(&args.candump).with_context(|| args.candump.display().to_string())?;
    let report = BusAudit::run(params, &text);
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report_json(&report))?);
    } else {
        print_text(&report);
    }
    anyhow::ensure!(
        report.passed(),
        "{}: the log violates the protocol ({} violations, {} malformed lines)",
        args.candump.display(),
        report.violation_count,
        report.malformed_lines.values().sum::<u64>()
    );
    Ok(())
}

fn node_key(kind: &str, node: Option<u8>) -> String {
    match node {
        Some(n) => format!("{kind}/{n}"),
        None => kind.to_string(),
    }
}

/// The report as one JSON object.
pub fn report_json(r: &AuditReport) -> Value {
    let by_kind: serde_json::Map<String, Value> = r
        .by_kind
        .iter()
        .map(|((k, n), c)| (node_key(k.name(), *n), json!(c)))
        .collect();
    let drives: Vec<Value> = r
        .drives
        .iter()
        .map(|d| {
            json!({
                "node": d.node,
                "transitions": d.transitions.iter().map(|t| json!({
                    "time_ns": t.time_ns,
                    "from": t.from.map(|s| format!("{s:?}")),
                    "to": format!("{:?}", t.to),
                })).collect::<Vec<_>>(),
                "rpdos": d.rpdos,
                "moving_rpdos": d.moving_rpdos,
                "target_velocity": {
                    "min": d.min_target_velocity,
                    "max": d.max_target_velocity,
                    "last": d.last_target_velocity,
                },
                "emergencies": d.emergencies,
                "boot_ups": d.boot_ups,
            })
        })
        .collect();
    json!({
        "passed": r.passed(),
        "lines": r.lines,
        "frames": r.frames,
        "interfaces": r.interfaces,
        "duration_s": match (r.first_time_ns, r.last_time_ns) {
            (Some(a), Some(b)) => Some((b.saturating_sub(a)) as f64 * 1e-9),
            _ => None,
        },
        "by_kind": by_kind,
        "malformed_lines": r.malformed_lines,
        "error_frames": r.error_classes,
        "gyro": {
            "samples": r.gyro.samples,
            "gaps": r.gyro.gaps,
            "lost": r.gyro.lost,
            "rate_hz": r.gyro.rate_hz(),
        },
        "drives": drives,
        "violation_count": r.violation_count,
        "violations": r.violations.iter().map(|v| json!({
            "line": v.line, "time_ns": v.time_ns, "what": v.what,
        })).collect::<Vec<_>>(),
    })
}

/// The report as tables.
pub fn print_text(r: &AuditReport) {
    let duration = match (r.first_time_ns, r.last_time_ns) {
        (Some(a), Some(b)) => b.saturating_sub(a) as f64 * 1e-9,
        _ => 0.0,
    };
    println!(
        "{} lines, {} frames over {duration:.2} s on {}",
        r.lines,
        r.frames,
        r.interfaces.join(", ")
    );
    println!("frames by kind/node:");
    for ((k, n), c) in &r.by_kind {
        println!("  {:<20} {c}", node_key(k.name(), *n));
    }
    if !r.error_classes.is_empty() {
        println!("error frames by class:");
        for (k, c) in &r.error_classes {
            println!("  {k:<20} {c}");
        }
    }
    let g = &r.gyro;
    println!(
        "gyro: {} samples, {} gaps ({} lost), {}",
        g.samples,
        g.gaps,
        g.lost,
        g.rate_hz().map_or("rate -".into(), |h| format!("{h:.1} Hz"))
    );
    for d in &r.drives {
        let states: Vec<String> = d.transitions.iter().map(|t| format!("{:?}", t.to)).collect();
        println!(
            "drive {}: states {} | {} RPDOs ({} moving), target velocity min {:?} max {:?} last {:?}; {} EMCY, {} boot-ups",
            d.node,
            if states.is_empty() {
                "-".into()
            } else {
                states.join(" -> ")
            },
            d.rpdos,
            d.moving_rpdos,
            d.min_target_velocity,
            d.max_target_velocity,
            d.last_target_velocity,
            d.emergencies,
            d.boot_ups
        );
    }
    if !r.malformed_lines.is_empty() {
        println!("malformed lines: {:?}", r.malformed_lines);
    }
    println!("violations: {}", r.violation_count);
    for v in r.violations.iter().take(20) {
        println!("  line {}: {}", v.line, v.what);
    }
    println!("{}", if r.passed() { "PASS" } else { "FAIL" });
}
