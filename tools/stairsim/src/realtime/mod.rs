//! The realtime simulator: the world stepped against the wall clock, with the robot's devices at
//! wire level, so the production process set climbs it exactly as it would the robot.
//!
//! * The SICK LMS-200 and the PNI TCM2 run as device emulators on pseudo-terminals paced to their
//!   baud rates; their slave paths go out on `topics::SIM_DEVICES` (again every second, for an
//!   acquisition process that restarts and waits for them).
//! * The gyro board and the two CiA 402 drives are on the simulated CAN bus (`topics::CAN_BUS`), in
//!   the same loop as the physics: each physics gyro sample becomes one gyro board frame, stamped
//!   with its sample instant; the drives answer the bus master and keep their heartbeats.
//! * The tracks follow what the drives command their motors (`motor_command()` counts through
//!   `RobotModel::drive_counts_per_m_s`, the one factor the CAN master converts with too), and the
//!   drives report the physics' track speeds back as their actual velocity. A drive that is not
//!   enabled, has lost the master's heartbeat or was never started commands zero: the robot stops
//!   the way the real one would.
//! * Camera frames go to `topics::SIM_CAMERA` (the frame grabber `acq-camera` reads), rendered only
//!   while someone subscribes, stamped with the exposure instant; or, with `--camera-output`, to a
//!   V4L2 output node ([`camera_sink`]) that loops into the capture node `acq-camera` reads.
//! * Ground truth goes to `topics::SIM_TRUTH` at the scenario's truth period.
//! * Faults arrive on `topics::SIM_FAULT` ([`faults`]).
//!
//! **The one place the simulator reads the software's output directly**: the arm set-point. The
//! robot model has no arm drive on the CAN bus (robot.toml `[drives]` has the two track drives
//! only), so there is no wire to emulate; the simulator takes `arm_angle_rad` (and nothing else)
//! from the newest `topics::TRACK_COMMAND` sample and holds it, starting from the scenario's
//! power-on arm angle. The track speeds in the same message are ignored: they reach the physics
//! only through the actuator gate, the CAN master and the drives. A consequence: the arms still
//! follow the controller while the gate holds the tracks (permit revoked).
//!
//! Clock: simulated t = 0 is the monotonic time the loop starts. Every 1 ms wake-up steps the
//! physics until it has caught up with the wall clock, at most [`world::MAX_CATCH_UP_STEPS`] steps;
//! beyond that the simulated clock slips (an overrun, counted with the slip). Monotonic stamps of
//! simulated instants include the slip, so they stay consistent with the wall clock.
//!
//! End: the [`crate::ending::Referee`] the fast mode uses, with the stuck clock waiting for the
//! robot's first motion (the process set takes seconds to start and converge) and the time bound
//! replaced by the whole run's; a termination signal ends the run as `Interrupted`.
//!
//! The serial lines' delays are not modelled in the physics here (`set_serial_line_delays(false)`):
//! the paced ptys take that time themselves.

pub mod camera_sink;
pub mod faults;
pub mod outputs;
pub mod shell;
pub mod wiring;
pub mod world;

pub use outputs::{MetricsFile, RealtimeStats, TRUTH_CSV_HEADER, write_truth_csv};
pub use shell::{RealtimeOptions, RealtimeResult, run, sim_devices};
pub use world::World;
