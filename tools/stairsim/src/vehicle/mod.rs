//! The tracked vehicle: drives, traction and slip, support on the profile, wall contact,
//! disturbances, and the equations of motion that tie them together.

pub mod contact;
pub mod disturbance;
pub mod drives;
pub mod dynamics;
pub mod model;
pub mod slip;
pub mod support;

pub use dynamics::{Command, Phase, Vehicle, VehicleState};
pub use model::VehicleModel;
