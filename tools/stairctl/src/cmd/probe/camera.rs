//! `stairctl probe camera --device DEV [--count N] [--json]`: bring a V4L2 capture node up exactly
//! as `acq-camera` does (`acquisition::camera::v4l2::Capture`: the same format negotiation, mmap
//! buffers and checks), capture N frames and report the format, the driver's nominal and the
//! measured frame rate, the timestamp jitter (intervals between the driver's buffer timestamps:
//! p50, p99, max; the dequeue times' intervals beside them), the delivery latency (dequeue less
//! stamp: negative for a driver that stamps ahead, as vivid does), drops (sequence gaps) and the
//! counters the process would carry.

use std::path::Path;
use std::time::{Duration, Instant};

use acquisition::AcquisitionConfig;
use acquisition::camera::format::{self, SequenceGaps, TimeSource};
use acquisition::camera::v4l2::Capture;
use serde_json::json;
use shm_types::{FRAME_HEIGHT, FRAME_WIDTH};

/// One captured frame's facts.
#[derive(Debug, Clone, Copy)]
struct Sample {
    sequence: u32,
    /// The driver's own stamp, unclamped (the dequeue time where it is not CLOCK_MONOTONIC): the
    /// timestamp jitter is its intervals'.
    stamp_ns: u64,
    dequeued_ns: u64,
    source: TimeSource,
    /// Dequeue time less the acquisition time: the driver's delivery latency (negative for a
    /// driver that stamps a frame ahead of delivering it).
    delivery_ns: i64,
}

/// p50, p99 and max of a series, ns (nearest-rank percentiles); `None` for an empty series.
fn spread<T: Ord + Copy>(values: &[T]) -> Option<(T, T, T)> {
    let mut v = values.to_vec();
    v.sort_unstable();
    let rank = |p: f64| v[((p * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1];
    (!v.is_empty()).then(|| (rank(0.50), rank(0.99), v[v.len() - 1]))
}

/// Intervals between consecutive times, ns.
fn intervals(times: impl Iterator<Item = u64>) -> Vec<u64> {
    let t: Vec<u64> = times.collect();
    t.windows(2).map(|w| w[1].saturating_sub(w[0])).collect()
}

/// `rate_hz`: the rate acq-camera asks for (robot.toml), asked for here too.
pub fn probe(
    device: &Path,
    count: usize,
    json_out: bool,
    cfg: &AcquisitionConfig,
    rate_hz: f64,
) -> anyhow::Result<()> {
    let mut cap = Capture::open(device, cfg.camera.buffers, Some(rate_hz))
        .map_err(|e| anyhow::anyhow!("{}: {e:#}", device.display()))?;
    let f = cap.format();
    let layout = cap.layout();
    let nominal = cap.frame_interval();
    let info = cap.info().clone();
    let patience =
        Duration::from_millis(cfg.camera.stall_timeout_ms) + cfg.camera.frame_deadline() * count as u32;
    let end = Instant::now() + patience;
    let mut samples = Vec::with_capacity(count);
    let mut gaps = SequenceGaps::default();
    let (mut dropped, mut refused, mut from_dequeue, mut ahead) = (0u64, 0u64, 0u64, 0u64);
    let mut luma = vec![0u8; FRAME_WIDTH * FRAME_HEIGHT];
    while samples.len() < count && Instant::now() < end {
        if !cap.wait(Duration::from_millis(50))? {
            continue;
        }
        while samples.len() < count {
            let got = cap.dequeue(|fr| {
                dropped += u64::from(gaps.observe(fr.sequence));
                if fr.flags & format::BUF_FLAG_ERROR != 0
                    || format::copy_luma(&layout, fr.data, &mut luma).is_err()
                {
                    refused += 1;
                    return;
                }
                let (_, source) = format::acquired_ns(fr.flags, fr.tv_sec, fr.tv_usec, fr.dequeued_ns);
                match source {
                    TimeSource::Driver => {}
                    TimeSource::Dequeue => from_dequeue += 1,
                    TimeSource::DriverAhead => ahead += 1,
                }
                let stamp_ns = match source {
                    TimeSource::Dequeue => fr.dequeued_ns,
                    _ => (fr.tv_sec * 1_000_000_000 + fr.tv_usec * 1_000) as u64,
                };
                samples.push(Sample {
                    sequence: fr.sequence,
                    stamp_ns,
                    dequeued_ns: fr.dequeued_ns,
                    source,
                    delivery_ns: fr.dequeued_ns as i64 - stamp_ns as i64,
                });
            })?;
            if got.is_none() {
                break;
            }
        }
    }
    drop(cap);
    let iv = intervals(samples.iter().map(|s| s.stamp_ns));
    let dequeue_iv = intervals(samples.iter().map(|s| s.dequeued_ns));
    let ms = |ns: u64| ns as f64 * 1e-6;
    let ms_signed = |ns: i64| ns as f64 * 1e-6;
    let measured_fps = match (samples.first(), samples.last()) {
        (Some(a), Some(b)) if samples.len() > 1 && b.stamp_ns > a.stamp_ns => {
            Some((samples.len() - 1) as f64 / ((b.stamp_ns - a.stamp_ns) as f64 * 1e-9))
        }
        _ => None,
    };
    let nominal_fps = nominal.map(|(n, d)| f64::from(d) / f64::from(n));
    let jitter = spread(&iv);
    let dequeue_jitter = spread(&dequeue_iv);
    let delivery = spread(&samples.iter().map(|s| s.delivery_ns).collect::<Vec<_>>());
    let clock = match samples.iter().all(|s| s.source == TimeSource::Driver) {
        true if !samples.is_empty() => "driver CLOCK_MONOTONIC",
        _ if ahead > 0 && from_dequeue == 0 => "driver CLOCK_MONOTONIC, some ahead of the dequeue (clamped)",
        _ if from_dequeue > 0 => "dequeue time (driver timestamps not CLOCK_MONOTONIC)",
        _ => "none",
    };
    let doc = json!({
        "device": device.display().to_string(),
        "driver": info.driver,
        "card": info.card,
        "bus_info": info.bus_info,
        "format": {
            "width": f.width, "height": f.height, "pixelformat": format::fourcc_name(f.pixelformat),
            "bytesperline": f.bytesperline, "sizeimage": f.sizeimage,
        },
        "nominal_fps": nominal_fps,
        "measured_fps": measured_fps,
        "timestamps": clock,
        "frames": samples.len(),
        "first_sequence": samples.first().map(|s| s.sequence),
        "last_sequence": samples.last().map(|s| s.sequence),
        "interval_ms": jitter.map(|(p50, p99, max)| json!({"p50": ms(p50), "p99": ms(p99), "max": ms(max)})),
        "dequeue_interval_ms": dequeue_jitter.map(|(p50, p99, max)| json!({"p50": ms(p50), "p99": ms(p99), "max": ms(max)})),
        "delivery_ms": delivery.map(|(p50, p99, max)| json!({"p50": ms_signed(p50), "p99": ms_signed(p99), "max": ms_signed(max)})),
        "counters": {
            "frames_dropped": dropped,
            "frames_refused": refused,
            "time_from_dequeue": from_dequeue,
            "time_ahead": ahead,
        },
    });
    if json_out {
        println!("{}", serde_json::to_string_pretty(&doc)?);
    } else {
        println!(
            "{} ({}, {}, {}): {}x{} {} stride {}, {} buffers",
            device.display(),
            info.driver,
            info.card,
            info.bus_info,
            f.width,
            f.height,
            format::fourcc_name(f.pixelformat),
            f.bytesperline,
            cfg.camera.buffers
        );
        let fps = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.2}"));
        println!(
            "frames {} in {}; fps nominal {} measured {}; timestamps: {clock}",
            samples.len(),
            count,
            fps(nominal_fps),
            fps(measured_fps)
        );
        if let Some((p50, p99, max)) = jitter {
            println!(
                "stamp interval ms: p50 {:.3} p99 {:.3} max {:.3}",
                ms(p50),
                ms(p99),
                ms(max)
            );
        }
        if let Some((p50, p99, max)) = dequeue_jitter {
            println!(
                "dequeue interval ms: p50 {:.3} p99 {:.3} max {:.3}",
                ms(p50),
                ms(p99),
                ms(max)
            );
        }
        if let Some((p50, p99, max)) = delivery {
            println!(
                "delivery (dequeue - stamp) ms: p50 {:.3} p99 {:.3} max {:.3}",
                ms_signed(p50),
                ms_signed(p99),
                ms_signed(max)
            );
        }
        println!("counters: {}", doc["counters"]);
    }
    anyhow::ensure!(
        samples.len() == count,
        "{} of {} frames arrived",
        samples.len(),
        count
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spread_is_nearest_rank() {
        assert_eq!(spread::<u64>(&[]), None);
        assert_eq!(spread(&[5]), Some((5, 5, 5)));
        let v: Vec<u64> = (1..=100).collect();
        assert_eq!(spread(&v), Some((50, 99, 100)));
    }

    #[test]
    fn intervals_between_stamps() {
        assert_eq!(intervals([10, 43, 77].into_iter()), vec![33, 34]);
        assert!(intervals([1].into_iter()).is_empty());
    }
}
