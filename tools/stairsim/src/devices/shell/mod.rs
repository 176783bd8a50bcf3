//! Thin I/O shells around the pure devices: pseudo-terminals for the serial ones, the iceoryx2 bus
//! for the CAN ones.

pub mod bus;
pub mod pty;

pub use bus::run_can_devices;
pub use pty::{Line, PtyDevice};
