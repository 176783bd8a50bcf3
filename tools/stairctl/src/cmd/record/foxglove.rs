//! Foxglove's own message types for the two streams its panels draw: camera frames as
//! `foxglove.RawImage` (the Image panel) and laser scans as `foxglove.LaserScan` (the 3D panel).
//!
//! The schemas are the subset of Foxglove's published JSON Schemas that these messages fill; the
//! panels match on the schema name.

use base64::Engine;
use serde_json::{Value, json};
use shm_types::{CameraFrame, FRAME_HEIGHT, FRAME_WIDTH, LASER_BEAMS, LaserScan};

use super::codec::Rejected;

/// The coordinate frames the sensors' messages are drawn in.
pub const CAMERA_FRAME_ID: &str = "camera";
pub const LASER_FRAME_ID: &str = "laser";

/// Foxglove's `Time`: CLOCK_MONOTONIC ns split into seconds and nanoseconds.
fn timestamp(ns: u64) -> Value {
    json!({ "sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000 })
}

fn timestamp_schema() -> Value {
    json!({
        "type": "object",
        "properties": { "sec": { "type": "integer" }, "nsec": { "type": "integer" } }
    })
}

pub fn raw_image_schema() -> Value {
    json!({
        "title": "foxglove.RawImage",
        "type": "object",
        "properties": {
            "timestamp": timestamp_schema(),
            "frame_id": { "type": "string" },
            "width": { "type": "integer" },
            "height": { "type": "integer" },
            "encoding": { "type": "string" },
            "step": { "type": "integer" },
            "data": { "type": "string", "contentEncoding": "base64" }
        }
    })
}

/// A mono8 frame as `foxglove.RawImage`, stamped with its exposure (acquisition) time.
pub fn raw_image(frame: &CameraFrame, acquired_ns: u64) -> Result<Value, Rejected> {
    let (w, h) = (frame.width as usize, frame.height as usize);
    if w == 0 || h == 0 || w > FRAME_WIDTH || h > FRAME_HEIGHT {
        return Err(Rejected::FrameSize);
    }
    Ok(json!({
        "timestamp": timestamp(acquired_ns),
        "frame_id": CAMERA_FRAME_ID,
        "width": w,
        "height": h,
        "encoding": "mono8",
        "step": w,
        "data": base64::engine::general_purpose::STANDARD.encode(&frame.pixels[..w * h]),
    }))
}

pub fn laser_scan_schema() -> Value {
    let vector = |names: &[&str]| {
        let props: serde_json::Map<String, Value> = names
            .iter()
            .map(|n| (n.to_string(), json!({ "type": "number" })))
            .collect();
        json!({ "type": "object", "properties": props })
    };
    json!({
        "title": "foxglove.LaserScan",
        "type": "object",
        "properties": {
            "timestamp": timestamp_schema(),
            "frame_id": { "type": "string" },
            "pose": {
                "type": "object",
                "properties": {
                    "position": vector(&["x", "y", "z"]),
                    "orientation": vector(&["x", "y", "z", "w"])
                }
            },
            "start_angle": { "type": "number" },
            "end_angle": { "type": "number" },
            "ranges": { "type": "array", "items": { "type": ["number", "null"] } },
            "intensities": { "type": "array", "items": { "type": "number" } }
        }
    })
}

/// A scan as `foxglove.LaserScan`, ranges in metres, in the laser's own frame (beam 0 to the right,
/// counterclockwise). A beam with no echo, or beyond the scanner's reported maximum, is `null`:
/// there is no range to draw, and none is invented.
pub fn laser_scan(scan: &LaserScan, acquired_ns: u64) -> Result<Value, Rejected> {
    let n = scan.count as usize;
    if n == 0 || n > LASER_BEAMS {
        return Err(Rejected::BeamCount);
    }
    if !scan.start_angle_rad.is_finite() || !scan.resolution_rad.is_finite() {
        return Err(Rejected::ScanGeometry);
    }
    let ranges: Vec<Value> = scan.ranges_mm[..n]
        .iter()
        .map(|&mm| {
            if mm == LaserScan::NO_ECHO_MM || mm > scan.max_range_mm {
                Value::Null
            } else {
                json!(f64::from(mm) / 1000.0)
            }
        })
        .collect();
    let start = f64::from(scan.start_angle_rad);
    let end = start + f64::from(scan.resolution_rad) * (n - 1) as f64;
    Ok(json!({
        "timestamp": timestamp(acquired_ns),
        "frame_id": LASER_FRAME_ID,
        "pose": {
            "position": { "x": 0.0, "y": 0.0, "z": 0.0 },
            "orientation": { "x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0 }
        },
        "start_angle": start,
        "end_angle": end,
        "ranges": ranges,
        "intensities": [],
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use shm_types::Message;

    #[test]
    fn frame_becomes_mono8_raw_image_of_its_pixels() {
        let mut f = CameraFrame::zeroed();
        f.width = 2;
        f.height = 2;
        f.pixels[..4].copy_from_slice(&[0, 1, 2, 255]);
        let v = raw_image(&f, 3_000_000_007).unwrap();
        assert_eq!(v["timestamp"], json!({ "sec": 3, "nsec": 7 }));
        assert_eq!(v["encoding"], "mono8");
        assert_eq!(v["step"], 2);
        assert_eq!(v["data"], "AAEC/w==");
        f.width = FRAME_WIDTH as u32 + 1;
        assert_eq!(raw_image(&f, 0), Err(Rejected::FrameSize));
    }

    #[test]
    fn scan_ranges_in_metres_with_no_echo_as_null() {
        let mut s = LaserScan::zeroed();
        s.count = 3;
        s.start_angle_rad = -std::f32::consts::FRAC_PI_2;
        s.resolution_rad = std::f32::consts::FRAC_PI_2;
        s.max_range_mm = 8000;
        s.ranges_mm[..3].copy_from_slice(&[1500, LaserScan::NO_ECHO_MM, 8100]);
        let v = laser_scan(&s, 0).unwrap();
        assert_eq!(v["ranges"], json!([1.5, null, null]));
        let end = v["end_angle"].as_f64().unwrap();
        assert!((end - std::f64::consts::FRAC_PI_2).abs() < 1e-6, "{end}");
        s.count = 362;
        assert_eq!(laser_scan(&s, 0), Err(Rejected::BeamCount));
    }
}
