//! The stair controller of Helmick et al., IROS 2002, section 6: a model-based heading controller
//! (the robot's yaw on the slope is an inverted pendulum; the model is discretised with a zero-order
//! hold at the control rate, augmented with an integrator and its poles placed by Ackermann's formula
//! at start-up), a centering controller with hysteresis on ln(d_L/d_R) that sets the heading
//! reference, and the climb sequence (approach, mount, climb, arms flat, top, stop), plus a slow-down
//! before the landing. The paper's previous algorithm (its reference \[3\]) is selectable beside it.
//!
//! A plain deterministic library: no clock, no I/O. Build a [`Controller`] from the robot model
//! (`config/robot.toml`) and [`ControllerParams`] (`config/controller.toml`), then call
//! [`Controller::step`] once per control period with the latest inputs.
//!
//! Conventions: heading theta and yaw rate CCW positive (rad, rad/s); the yaw rate is
//! `(V_R - V_L) / b`, so a positive command makes the right track faster; ln(d_L/d_R) > 0 means the
//! robot is right of the centre line; pitch nose-up positive; track speeds in m/s.

pub mod baseline;
pub mod centering;
pub mod controller;
pub mod discretize;
pub mod heading;
pub mod inputs;
pub mod model;
pub mod params;
pub mod poles;
pub mod rejection;
pub mod sequencer;
pub mod task;

pub use baseline::{BaselineController, Decimator};
pub use centering::{CenteringController, CenteringState, CentreObservation};
pub use controller::{Command, CommandStatus, Controller};
pub use heading::{HeadingController, HeadingDesign};
pub use inputs::{Attitude, Inputs, WallAhead};
pub use model::HeadingModel;
pub use params::{Algorithm, ControllerParams};
pub use poles::DesignError;
pub use rejection::{Rejection, RejectionCounts};
pub use sequencer::{AbortReason, LandingReport, Phase};

/// The file the controller's parameters live in, inside the configuration directory.
pub const CONFIG_FILE: &str = "controller.toml";
