//! Every message type as JSON with a JSON Schema, by one mechanism: each struct is listed once with
//! its fields, and the list is an exhaustive destructuring pattern, so a field added to a message in
//! `shm_types` fails to compile here instead of silently going unrecorded.
//!
//! JSON (with a `jsonschema` schema per type) is the MCAP encoding Foxglove Studio reads with no
//! generated code; serde's derive is not available on the shared-memory types (shm_types has no
//! serde dependency, and its arrays are longer than serde's 32).

use base64::Engine;
use serde_json::{Map, Value, json};
use shm_types::*;

/// A value that can be written as JSON and described by a JSON Schema.
///
/// `schema` takes `&self` only so that a field given as an expression (a byte prefix, a text
/// buffer) is described by the type of that expression; it never looks at the value.
pub trait Field {
    fn json(&self) -> Value;
    fn schema(&self) -> Value;
    /// Set the value from its JSON, the inverse of [`Field::json`] (`stairctl replay run` reads
    /// recorded messages back). Floats come back bit for bit (serde_json's `float_roundtrip`),
    /// `null` as NaN. A field written as an expression (a text buffer, histogram bytes) is not
    /// read back and stays as it was.
    fn read(&mut self, v: &Value) -> Result<(), String>;
}

fn expected(kind: &str, v: &Value) -> String {
    format!("expected {kind}, found {v}")
}

macro_rules! scalars {
    ($($t:ty => $kind:literal),* $(,)?) => {
        $(impl Field for $t {
            fn json(&self) -> Value {
                json!(self)
            }
            fn schema(&self) -> Value {
                json!({ "type": $kind })
            }
            fn read(&mut self, v: &Value) -> Result<(), String> {
                *self = <$t as ReadScalar>::read_scalar(v)
                    .ok_or_else(|| expected(concat!("a ", stringify!($t)), v))?;
                Ok(())
            }
        })*
    };
}
scalars!(u8 => "integer", u16 => "integer", u32 => "integer", u64 => "integer", i32 => "integer");

macro_rules! read_unsigned {
    ($($t:ty),*) => {
        $(impl ReadScalar for $t {
            fn read_scalar(v: &Value) -> Option<Self> {
                v.as_u64().and_then(|x| x.try_into().ok())
            }
        })*
    };
}

/// An integer from JSON, range-checked.
trait ReadScalar: Sized {
    fn read_scalar(v: &Value) -> Option<Self>;
}
read_unsigned!(u8, u16, u32, u64);

impl ReadScalar for i32 {
    fn read_scalar(v: &Value) -> Option<Self> {
        v.as_i64().and_then(|x| x.try_into().ok())
    }
}

macro_rules! floats {
    ($($t:ty),*) => {
        $(impl Field for $t {
            /// A non-finite value (never expected, but possible in a raw sample) becomes `null`.
            fn json(&self) -> Value {
                json!(self)
            }
            fn schema(&self) -> Value {
                json!({ "type": ["number", "null"] })
            }
            fn read(&mut self, v: &Value) -> Result<(), String> {
                *self = match v {
                    Value::Null => <$t>::NAN,
                    _ => v.as_f64().ok_or_else(|| expected("a number", v))? as $t,
                };
                Ok(())
            }
        })*
    };
}
floats!(f32, f64);

/// Arrays of any length (const generics: no 32-element limit).
impl<T: Field, const N: usize> Field for [T; N] {
    fn json(&self) -> Value {
        Value::Array(self.iter().map(Field::json).collect())
    }
    fn schema(&self) -> Value {
        let items = self.first().map(Field::schema).unwrap_or_else(|| json!({}));
        json!({ "type": "array", "items": items, "minItems": N, "maxItems": N })
    }
    fn read(&mut self, v: &Value) -> Result<(), String> {
        let items = v.as_array().filter(|a| a.len() == N);
        let items = items.ok_or_else(|| expected(&format!("an array of {N}"), v))?;
        for (i, (x, item)) in self.iter_mut().zip(items).enumerate() {
            x.read(item).map_err(|e| format!("[{i}]: {e}"))?;
        }
        Ok(())
    }
}

impl<T: Field + ?Sized> Field for &T {
    fn json(&self) -> Value {
        (**self).json()
    }
    fn schema(&self) -> Value {
        (**self).schema()
    }
    fn read(&mut self, _: &Value) -> Result<(), String> {
        Err("a borrowed value is not read back".into())
    }
}

impl Field for FixedName {
    fn json(&self) -> Value {
        json!(self.as_str())
    }
    fn schema(&self) -> Value {
        json!({ "type": "string" })
    }
    fn read(&mut self, v: &Value) -> Result<(), String> {
        *self = FixedName::new(v.as_str().ok_or_else(|| expected("a string", v))?);
        Ok(())
    }
}

/// Bytes as base64 (how Foxglove's JSON schemas carry `bytes`): latency histograms.
pub struct Base64<'a>(pub &'a [u8]);

impl Field for Base64<'_> {
    fn json(&self) -> Value {
        json!(base64::engine::general_purpose::STANDARD.encode(self.0))
    }
    fn schema(&self) -> Value {
        json!({ "type": "string", "contentEncoding": "base64" })
    }
    fn read(&mut self, _: &Value) -> Result<(), String> {
        Err("histogram bytes are not read back".into())
    }
}

/// A NUL-terminated text buffer (device paths) as a string; invalid UTF-8 is replaced, not dropped.
pub struct Text<'a>(pub &'a [u8]);

impl Field for Text<'_> {
    fn json(&self) -> Value {
        let end = self.0.iter().position(|&b| b == 0).unwrap_or(self.0.len());
        json!(String::from_utf8_lossy(&self.0[..end]))
    }
    fn schema(&self) -> Value {
        json!({ "type": "string" })
    }
    fn read(&mut self, _: &Value) -> Result<(), String> {
        Err("a text buffer is not read back".into())
    }
}

/// One-byte (or one-word) codes: their number, as the processes compare them.
macro_rules! newtypes {
    ($($t:ident),* $(,)?) => {
        $(impl Field for $t {
            fn json(&self) -> Value {
                self.0.json()
            }
            fn schema(&self) -> Value {
                self.0.schema()
            }
            fn read(&mut self, v: &Value) -> Result<(), String> {
                self.0.read(v)
            }
        })*
    };
}
newtypes!(
    SourceId,
    ControlMode,
    EstimatorStatus,
    ObservationStatus,
    ProcessState,
    LatencyKind,
    LifecycleCommand,
    OperatorCommand
);

/// The field's value: the field itself, or the expression given after `=>`.
macro_rules! pick {
    ($f:ident) => {
        $f
    };
    ($f:ident => $e:expr) => {
        $e
    };
}

/// Read one field of an object back; a field written as an expression is not.
macro_rules! read_field {
    ($m:ident, $f:ident) => {
        $f.read($m.get(stringify!($f)).unwrap_or(&Value::Null))
            .map_err(|e| format!("{}: {e}", stringify!($f)))?;
    };
    ($m:ident, $f:ident => $e:expr) => {
        let _ = $f;
    };
}

/// `objects!(Type { field, field => expr, ... } skip { _reserved }, ...)`: the struct as a JSON
/// object of its fields. The pattern is exhaustive, so every field is either written or skipped
/// by name.
macro_rules! objects {
    ($($t:ident { $($f:ident $(=> $e:expr)?),* $(,)? } $(skip { $($s:ident),* })?;)*) => {
        $(impl Field for $t {
            fn json(&self) -> Value {
                let $t { $($f,)* $($($s: _,)*)? } = self;
                let mut m = Map::new();
                $(m.insert(stringify!($f).into(), pick!($f $(=> $e)?).json());)*
                Value::Object(m)
            }
            fn schema(&self) -> Value {
                let $t { $($f,)* $($($s: _,)*)? } = self;
                let mut m = Map::new();
                $(m.insert(stringify!($f).into(), pick!($f $(=> $e)?).schema());)*
                json!({ "type": "object", "properties": Value::Object(m) })
            }
            fn read(&mut self, v: &Value) -> Result<(), String> {
                let $t { $($f,)* $($($s: _,)*)? } = self;
                let m = v.as_object().ok_or_else(|| expected("an object", v))?;
                $(read_field!(m, $f $(=> $e)?);)*
                Ok(())
            }
        })*
    };
}

/// The valid prefix of a latency snapshot's histogram bytes (a corrupt length is clamped).
fn encoded_prefix(encoded: &[u8], len: u32) -> Base64<'_> {
    Base64(&encoded[..(len as usize).min(encoded.len())])
}

objects! {
    Header { seq, acquired_ns, published_ns, origin_ns, source, flags };
    GyroSample { rates_rad_s, board_seq, flags };
    TiltSample { pitch_rad, roll_rad, error_code, valid } skip { _reserved };
    LaserScan { ranges_mm, count, start_angle_rad, resolution_rad, max_range_mm, status }
        skip { _reserved };
    CanFrame { id, len, data } skip { _reserved };
    MotorFeedback {
        left_m_s, right_m_s, commanded_left_m_s, commanded_right_m_s, statusword, faults
    };
    LaserWalls {
        heading_rad, heading_var_rad2, d_left_m, d_right_m, wall_ahead_m, segments, status, reason
    } skip { _reserved };
    VisionEdges { heading_rad, heading_var_rad2, merit, d_ratio, edges, status, reason }
        skip { _reserved };
    AttitudeEstimate {
        q_jpl, gyro_bias_rad_s, rates_rad_s, covariance, heading_rad, pitch_rad, roll_rad, status,
        gyro_samples
    } skip { _reserved };
    TrackCommand { left_m_s, right_m_s, arm_angle_rad, mode, phase } skip { _reserved };
    DrivePermit { valid_until_ns, epoch, granted } skip { _reserved };
    NamedCounter { name, value };
    PublisherLoss { topic, source, lost } skip { _reserved };
    ResourceUsage {
        page_faults_minor, page_faults_major, cpu_ns, hot_path_allocations, hot_path_loans,
        loop_allocations,
        allocations_counted, memory_locked, wait_strategy
    } skip { _reserved };
    Heartbeat {
        process, pid, state, started_ns, samples_in, samples_out, rejected, deadline_misses,
        core_mask, counters, losses, resources
    } skip { _reserved };
    LatencySnapshot {
        process, channel, kind, pid, started_ns, since_ns, taken_ns, encoded_len,
        encoded => encoded_prefix(encoded, *encoded_len)
    } skip { _reserved, _reserved2 };
    LifecycleRequest { target, request_id, command } skip { _reserved };
    LifecycleResponse { process, request_id, state, accepted } skip { _reserved };
    OperatorRequest { request_id, origin, command } skip { _reserved };
    OperatorResponse { request_id, command, accepted, held } skip { _reserved };
    SimTruth {
        t_s, position_m, heading_rad, pitch_rad, roll_rad, yaw_rate_rad_s, speed_m_s, d_left_m,
        d_right_m, progress_m, wall_contacts, phase, motor_command_counts
    } skip { _reserved };
    SimFault { device, fault, axis, magnitude, duration_ns } skip { _reserved };
    SimDevices { laser_tty => Text(laser_tty), tilt_tty => Text(tilt_tty), simulator };
    BenchSmall { seq, data };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn structs_become_objects_with_matching_schemas() {
        let g = GyroSample {
            rates_rad_s: [0.5, -0.25, 1e-9],
            board_seq: 7,
            flags: GyroSample::SATURATED_Y,
        };
        let v = g.json();
        assert_eq!(v["rates_rad_s"], json!([0.5, -0.25, 1e-9]));
        assert_eq!(v["board_seq"], 7);
        assert_eq!(v["flags"], 2);
        let s = g.schema();
        assert_eq!(s["properties"]["rates_rad_s"]["maxItems"], 3);
        assert_eq!(s["properties"]["board_seq"]["type"], "integer");
        assert_eq!(s["properties"].as_object().unwrap().len(), 3);
    }

    #[test]
    fn reserved_fields_are_skipped_and_long_arrays_kept_whole() {
        let mut scan = LaserScan::zeroed();
        scan.ranges_mm[360] = 1234;
        let v = scan.json();
        assert!(v.get("_reserved").is_none());
        assert_eq!(v["ranges_mm"].as_array().unwrap().len(), LASER_BEAMS);
        assert_eq!(v["ranges_mm"][360], 1234);
    }

    #[test]
    fn names_texts_and_histogram_bytes_are_strings() {
        let mut d = SimDevices {
            laser_tty: [0; 64],
            tilt_tty: [0; 64],
            simulator: FixedName::new("stairsim"),
        };
        d.laser_tty[..10].copy_from_slice(b"/dev/pts/3");
        let v = d.json();
        assert_eq!(v["laser_tty"], "/dev/pts/3");
        assert_eq!(v["tilt_tty"], "");
        assert_eq!(v["simulator"], "stairsim");

        let mut l = LatencySnapshot::zeroed();
        l.encoded[..3].copy_from_slice(&[1, 2, 3]);
        l.encoded_len = 3;
        assert_eq!(l.json()["encoded"], "AQID");
        l.encoded_len = u32::MAX; // corrupt: clamped to the buffer, not a panic
        assert_eq!(l.json()["encoded"].as_str().unwrap().len(), 8192 / 3 * 4 + 4);
    }

    #[test]
    fn messages_read_back_bit_for_bit() {
        let mut a = AttitudeEstimate::zeroed();
        a.q_jpl = [0.1, -0.2, 1.0 / 3.0, 0.9];
        a.covariance[7] = 1.234_567_890_123_456_7e-9;
        a.heading_rad = std::f64::consts::PI / 7.0;
        a.pitch_rad = f64::NAN;
        a.status = EstimatorStatus::DEGRADED;
        let text = serde_json::to_string(&a.json()).unwrap();
        let mut back = AttitudeEstimate::zeroed();
        back.read(&serde_json::from_str(&text).unwrap()).unwrap();
        assert_eq!(back.q_jpl.map(f64::to_bits), a.q_jpl.map(f64::to_bits));
        assert_eq!(back.covariance[7].to_bits(), a.covariance[7].to_bits());
        assert_eq!(back.heading_rad.to_bits(), a.heading_rad.to_bits());
        assert!(back.pitch_rad.is_nan());
        assert_eq!(back.status, a.status);

        let mut scan = LaserScan::zeroed();
        scan.ranges_mm[5] = 4321;
        scan.start_angle_rad = -1.570_796_4;
        let mut back = LaserScan::zeroed();
        back.read(&scan.json()).unwrap();
        assert_eq!(back.ranges_mm, scan.ranges_mm);
        assert_eq!(back.start_angle_rad.to_bits(), scan.start_angle_rad.to_bits());
    }

    #[test]
    fn a_malformed_message_is_refused_with_the_field_that_is_wrong() {
        let mut g = GyroSample::default();
        let err = g
            .read(&json!({ "rates_rad_s": [1.0, 2.0], "board_seq": 1, "flags": 0 }))
            .unwrap_err();
        assert!(err.starts_with("rates_rad_s: expected an array of 3"), "{err}");
        let err = g
            .read(&json!({ "rates_rad_s": [1.0, 2.0, 3.0], "board_seq": -1, "flags": 0 }))
            .unwrap_err();
        assert!(err.starts_with("board_seq: expected a u"), "{err}");
    }

    #[test]
    fn non_finite_floats_are_null_not_invented() {
        let t = TiltSample {
            pitch_rad: f64::NAN,
            ..TiltSample::default()
        };
        assert_eq!(t.json()["pitch_rad"], Value::Null);
    }
}
