//! Thin I/O shells around the pure devices: pseudo-terminals for the serial ones, the iceoryx2 bus
//! or a kernel CAN interface for the CAN ones.

pub mod bus;
pub mod pty;
pub mod socketcan;

pub use bus::run_can_devices;
pub use pty::{Line, PtyDevice};
pub use socketcan::{SocketCanPort, device_filters, run_can_devices_on_socket};
