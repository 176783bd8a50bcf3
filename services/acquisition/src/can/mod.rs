//! The CAN bus: one small bus trait with a socketcan and an iceoryx2 backend, the gyro board
//! decoder, the CiA 402 master of the two track drives, and the process that also hosts the
//! actuator gate.

pub mod bus;
pub mod drive_link;
pub mod gyro;
pub mod master;
pub mod process;

pub use bus::{BusError, CanBus, IceoryxBus, SocketCanBus};
pub use drive_link::{DriveLink, LinkCounters, LinkParams, Phase};
pub use gyro::GyroDecoder;
pub use master::{CanMaster, MasterParams, Track};
