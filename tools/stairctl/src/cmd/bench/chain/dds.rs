//! Cyclone DDS as the peer: `ddsperf ping` (on the source core) against `ddsperf pong` (on the
//! hot core), 12-byte samples at the chain's rate, over loopback only. One-way is half the round
//! trip; `ddsperf` prints percentiles per second, so the run's p50 and p99 are the medians of the
//! per-second ones and its max the largest (it gives no p99.9: reported as the p99).

use std::process::{Command, Stdio};

use super::Args;
use crate::cmd::latency::Percentiles;

/// Loopback only, unicast discovery: the bench reaches no network.
const LOOPBACK: &str = "<CycloneDDS><Domain><General><Interfaces><NetworkInterface name=\"lo\"/></Interfaces>\
<AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>auto</ParticipantIndex>\
<Peers><Peer address=\"127.0.0.1\"/></Peers></Discovery></Domain></CycloneDDS>";

/// `Err(why)` when `ddsperf` is not installed or printed nothing usable.
pub fn one_way(args: &Args) -> Result<Percentiles, String> {
    let absent = "ddsperf not found (Debian: apt-get install cyclonedds-tools)".to_string();
    if Command::new("ddsperf")
        .arg("-h")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_err()
    {
        return Err(absent);
    }
    let seconds = ((args.count as f64 / args.rate_hz).ceil() as u64).clamp(2, 60) + 1;
    let taskset = |core: usize| {
        let mut c = Command::new("taskset");
        c.args(["-c", &core.to_string(), "ddsperf"])
            .env("CYCLONEDDS_URI", LOOPBACK);
        c
    };
    let mut pong = taskset(args.hot_core)
        .args(["-D", &(seconds + 2).to_string(), "pong"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .map_err(|e| format!("ddsperf pong: {e}"))?;
    let rate = format!("{}Hz", args.rate_hz.round() as u64);
    let ping = taskset(args.source_core)
        .args(["-D", &seconds.to_string(), "ping", &rate, "size", "12"])
        .output()
        .map_err(|e| format!("ddsperf ping: {e}"));
    let _ = pong.kill();
    let _ = pong.wait();
    let out = String::from_utf8_lossy(&ping?.stdout).into_owned();
    parse(&out).ok_or_else(|| {
        format!(
            "ddsperf printed no round-trip lines: {}",
            out.lines().next().unwrap_or("")
        )
    })
}

/// The per-second round-trip lines of `ddsperf ping`, as one-way percentiles.
fn parse(out: &str) -> Option<Percentiles> {
    let mut p50 = Vec::new();
    let mut p99 = Vec::new();
    let (mut max, mut count) = (0.0f64, 0u64);
    for line in out
        .lines()
        .filter(|l| l.contains(" size 12 ") && l.contains(" cnt "))
    {
        let field = |key: &str| -> Option<f64> {
            let rest = &line[line.find(key)? + key.len()..];
            let word = rest.split_whitespace().next()?;
            word.trim_end_matches("us").parse().ok()
        };
        p50.push(field(" 50% ")?);
        p99.push(field(" 99% ")?);
        max = max.max(field(" max ")?);
        count += field(" cnt ")? as u64;
    }
    // The first second includes discovery: left out when there are others.
    if p50.len() > 2 {
        p50.remove(0);
        p99.remove(0);
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied()
    };
    let (p50, p99) = (median(&mut p50)?, median(&mut p99)?);
    Some(Percentiles {
        count,
        p50_us: p50 / 2.0,
        p99_us: p99 / 2.0,
        p999_us: p99 / 2.0,
        max_us: max / 2.0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ping_lines_become_one_way_percentiles() {
        let out = "\
[1] 1.000  vm:2 size 12 mean 90.0us min 30.0us 50% 80.000us 90% 90us 99% 400.0us max 900.0us cnt 990
[1] 1.000  rss:7.4MB vcsw:2007 ivcsw:3 ddsperf:0%+4% recvUC:2%+1%
[1] 2.000  vm:2 size 12 mean 65.280us min 33.042us 50% 49.973us 90% 70.191us 99% 505.623us max 809.597us cnt 999
[1] 3.000  vm:2 size 12 mean 60us min 30us 50% 60.000us 90% 70us 99% 300.000us max 2101.585us cnt 1000
[1] 4.000  vm:2 size 12 mean 60us min 30us 50% 55.000us 90% 70us 99% 200.000us max 700us cnt 1000
";
        let p = parse(out).unwrap();
        assert_eq!(p.count, 3989);
        assert!((p.p50_us - 27.5).abs() < 1e-9, "{p:?}");
        assert!((p.p99_us - 150.0).abs() < 1e-9, "{p:?}");
        assert!((p.max_us - 1050.7925).abs() < 1e-9, "{p:?}");
        assert!(parse("nothing here").is_none());
    }
}
