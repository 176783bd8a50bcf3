//! Hardware I/O of the stair-climbing robot: one acquisition process per device bus.
//!
//! * [`laser`]: the SICK LMS-200 driver (bring-up, stream, resynchronisation) -> `sensors/scan`.
//! * [`tilt`]: the PNI TCM2 driver -> `sensors/tilt`.
//! * [`can`]: the CAN bus (socketcan or the simulator's iceoryx2 bus), the gyro board ->
//!   `sensors/gyro`, the CiA 402 master of the track drives -> `sensors/motor_feedback`.
//! * [`gate`]: the actuator gate in the CAN process, a pure function of the newest command, the
//!   supervisor's permit and the drives' state.
//! * [`camera`]: frames from a V4L2 capture node or the simulator's frame grabber topic ->
//!   `sensors/image`, zero-copy.
//!
//! The drivers' decoding is `stair_protocols`, the same code the simulator's device emulators
//! encode with; the drivers add the I/O, the timeouts and the recovery.

pub mod camera;
pub mod can;
pub mod config;
pub mod gate;
pub mod housekeeping;
pub mod laser;
pub mod serial;
pub mod serial_process;
pub mod tilt;

pub use config::AcquisitionConfig;
