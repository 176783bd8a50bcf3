//! The wire protocols of the robot's devices, encoded and decoded in one place.
//!
//! The simulator (which emulates the devices) and the acquisition drivers (which talk to the real
//! ones) both use this crate, so the two sides agree by construction: a byte the simulator writes is
//! a byte the driver's parser was tested against.
//!
//! Pure library: no I/O, no clock, no threads. Stream parsers take bytes as they arrive (any split),
//! emit only frames whose checksum and structure are valid, count every rejection by reason and
//! resynchronise on the next frame start.
//!
//! * [`lms200`]: SICK LMS-200 serial telegrams (CRC-16, host commands, replies, streaming parser).
//! * [`tcm2`]: PNI TCM2 ASCII output words, NMEA heading, commands and responses, line parser.
//! * [`can`]: a plain CAN frame value, CANopen (NMT, heartbeat, SYNC, expedited SDO), CiA 402
//!   drive objects, state machine and PDOs, and the gyro board's rate frame.

pub mod can;
pub mod lms200;
pub mod tcm2;
