//! `stairctl probe can --interface IF [--count N] [--json]`: listen to a kernel CAN interface as
//! the CAN owner's socket does (the kernel's receive times, error frames on), but to every id,
//! and print each frame decoded by the project's decoders, then the frames by node and kind, the
//! error frames by class, the gyro board's rate and gaps, the drives' states and the protocol
//! audit's verdict (the same report as `stairctl replay can`), with the socket's counters.
//!
//! It only listens: nothing is sent, so it can run beside the set on the robot's bus.

use std::time::{Duration, Instant};

use acquisition::can::link::Backoff;
use acquisition::can::{CanBus, ReceiveFilter, Received, SocketCanBus};
use serde_json::json;
use stair_config::ConfigDir;
use stair_protocols::can::audit::{BusAudit, describe};
use stair_protocols::can::candump::format_standard;
use stair_protocols::can::kernel_error::CAN_ERR_FLAG;

use crate::cmd::replay::can::{audit_params, print_text, report_json};

/// How long to listen for `count` frames: a quiet bus must not hang the probe.
fn patience(count: usize) -> Duration {
    Duration::from_secs(2) + Duration::from_millis(20) * count as u32
}

pub fn probe(dir: &ConfigDir, interface: &str, count: usize, json_out: bool) -> anyhow::Result<()> {
    let params = audit_params(dir, None)?;
    let filter = ReceiveFilter::everything();
    // A missing interface is the answer, not something to wait for.
    SocketCanBus::open_socket(interface, &filter)
        .map_err(|e| anyhow::anyhow!("CAN interface {interface}: {e}"))?;
    let bus = SocketCanBus::new(
        interface,
        filter,
        Backoff {
            min_ns: 100_000_000,
            max_ns: 1_000_000_000,
        },
    )?;
    let mut audit = BusAudit::new(params);
    let (mut frames, mut errors, mut foreign) = (Vec::new(), 0u64, 0u64);
    let end = Instant::now() + patience(count);
    let mut taken = 0;
    while taken < count && Instant::now() < end {
        bus.maintain(stair_runtime::clock::monotonic_ns());
        let Some(r) = bus.receive()? else {
            std::thread::sleep(Duration::from_millis(1));
            continue;
        };
        taken += 1;
        match r {
            Received::Frame(f, at) => {
                let text = describe(&params, &f);
                if !json_out {
                    println!("{:>14.6} {:03X} [{}] {text}", at as f64 * 1e-9, f.id, f.len);
                }
                frames.push(json!({"at_ns": at, "id": f.id, "len": f.len, "decoded": text}));
                audit.line(&format_standard(at, interface, &f));
            }
            Received::Error(e) => {
                errors += 1;
                if !json_out {
                    println!("{:>14} error frame: {}", "", e.describe());
                }
                let data: String = e.data.iter().map(|b| format!("{b:02X}")).collect();
                // Error frames carry no receive time through the bus; now is within a poll of it.
                let t = stair_runtime::clock::monotonic_ns();
                audit.line(&format!(
                    "({}.{:06}) {interface} {:08X}#{data}",
                    t / 1_000_000_000,
                    t % 1_000_000_000 / 1_000,
                    CAN_ERR_FLAG | e.class_bits
                ));
            }
            Received::Foreign => foreign += 1,
        }
    }
    let report = audit.finish();
    let link = bus.link_counts();
    let counters = json!({
        "received": taken,
        "error_frames": errors,
        "extended_or_remote": foreign,
        "link_downs": link.downs,
        "link_down_ms": link.down_ns / 1_000_000,
        "reopens": link.reopens,
        "link_up": bus.link_up(),
    });
    if json_out {
        let out = json!({
            "interface": interface,
            "frames": frames,
            "report": report_json(&report),
            "counters": counters,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        println!();
        print_text(&report);
        println!("socket: {counters}");
    }
    anyhow::ensure!(
        taken > 0,
        "CAN interface {interface}: nothing received in {:?}",
        patience(count)
    );
    Ok(())
}
