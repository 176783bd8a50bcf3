//! The CAN bus: one small bus trait with a socketcan backend (kernel filters and timestamps,
//! error frames, link loss and reopen) and an iceoryx2 one, the gyro board
//! decoder, the CiA 402 master of the two track drives, and the process that also hosts the
//! actuator gate.

pub mod bus;
pub mod drive_link;
pub mod filters;
pub mod gyro;
pub mod link;
pub mod master;
pub mod process;
pub mod socket;

pub use bus::{BusError, CanBus, IceoryxBus, Received};
pub use drive_link::{DriveLink, LinkCounters, LinkParams, Phase};
pub use filters::ReceiveFilter;
pub use gyro::GyroDecoder;
pub use master::{CanMaster, MasterParams, Track};
pub use socket::SocketCanBus;
