//! The robot's devices at wire level, so the production drivers are what the simulation exercises.
//!
//! Each device is a pure state machine: it is fed the bytes or frames the host sends and the current
//! sensor values as plain numbers (ranges in mm, pitch and roll in degrees, rates in deg/s, drive
//! velocities in counts), and returns the bytes or frames the real device would send. All encoding
//! goes through `stair_protocols`, the crate the drivers decode with.
//!
//! * [`lms200::Lms200Device`]: SICK LMS-200 (mode switch and baud change, variant, units, status,
//!   type, configuration, continuous 0xB0 telegrams).
//! * [`tcm2::Tcm2Device`]: PNI TCM2 (`go`, `h`, `s?`, settings and queries, E002).
//! * [`gyro_board::GyroBoard`]: the gyro board's rate frames.
//! * [`drive::Cia402Drive`]: a CiA 402 drive with a consumer heartbeat on the bus master.
//! * [`faults`]: seeded line faults (bytes lost or garbled); each device has its own fault switches.
//!
//! The thin shells in [`shell`] put the serial devices on pseudo-terminals (paced to their baud
//! rate) and the CAN devices on the iceoryx2 bus (`shm_types::topics::CAN_BUS`).

pub mod drive;
pub mod faults;
pub mod gyro_board;
pub mod lms200;
pub mod shell;
pub mod tcm2;

use stair_config::robot::RobotModel;
use stair_protocols::can::{CanError, CanFrame};

use drive::Cia402Drive;
use gyro_board::GyroBoard;

/// Bytes a serial device sends, with the baud rate it sends them at (a baud switch changes the
/// rate only after its reply).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Chunk {
    pub bytes: Vec<u8>,
    pub baud: u32,
}

/// A device on a serial line, as the pty shell drives it.
pub trait SerialDevice: Send {
    /// Bytes from the host, as they arrived.
    fn receive(&mut self, bytes: &[u8], now_ns: u64);
    /// What the device sends next, if anything; `line_idle` says the previous chunk has gone out
    /// (a streaming LMS starts a new telegram only then).
    fn transmit(&mut self, now_ns: u64, line_idle: bool) -> Option<Chunk>;
    /// The rate the device currently listens at.
    fn baud(&self) -> u32;
}

/// Sensor values for the CAN devices at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CanInputs {
    /// Body rates about x, y, z, deg/s, as the gyros measure them.
    pub gyro_rates_deg_s: [f64; 3],
    /// Actual motor velocity of the left and right drive, counts.
    pub actual_counts: [i32; 2],
}

/// Everything on the robot's CAN bus apart from the master: the gyro board and the two drives.
#[derive(Debug, Clone)]
pub struct CanDevices {
    pub gyro: GyroBoard,
    /// Left, right.
    pub drives: [Cia402Drive; 2],
}

impl CanDevices {
    /// The robot's bus (robot.toml: gyro node, rate and resolution; drive node ids), powered on at
    /// `now_ns`.
    pub fn from_robot(robot: &RobotModel, now_ns: u64) -> Result<Self, CanError> {
        let g = &robot.sensors.gyro;
        Ok(Self {
            gyro: GyroBoard::new(g.can_node_id, g.resolution_deg_s, g.rate_hz, now_ns)?,
            drives: [
                Cia402Drive::new(robot.drives.left_node_id),
                Cia402Drive::new(robot.drives.right_node_id),
            ],
        })
    }

    /// A frame from the master; the devices' answers go to `out`.
    pub fn on_frame(&mut self, frame: &CanFrame, now_ns: u64, out: &mut Vec<CanFrame>) {
        for d in &mut self.drives {
            d.on_frame(frame, now_ns, out);
        }
    }

    /// Time passes: gyro frames and drive heartbeats as they fall due.
    pub fn tick(&mut self, now_ns: u64, inputs: &CanInputs, out: &mut Vec<CanFrame>) {
        for (d, &v) in self.drives.iter_mut().zip(&inputs.actual_counts) {
            d.set_actual_velocity(v);
            d.tick(now_ns, out);
        }
        if let Some(f) = self.gyro.tick(now_ns, inputs.gyro_rates_deg_s) {
            out.push(f);
        }
    }

    /// What each drive commands its motor now, counts (0 when it may not move).
    pub fn motor_commands(&self) -> [i32; 2] {
        self.drives.each_ref().map(Cia402Drive::motor_command)
    }
}

/// The bus message of a protocol frame.
pub fn to_bus(f: &CanFrame) -> shm_types::CanFrame {
    shm_types::CanFrame {
        id: f.id,
        len: f.len,
        _reserved: 0,
        data: f.data,
    }
}

/// The protocol frame of a bus message (the decoders re-check id and length).
pub fn from_bus(f: &shm_types::CanFrame) -> CanFrame {
    CanFrame {
        id: f.id,
        len: f.len,
        data: f.data,
    }
}
