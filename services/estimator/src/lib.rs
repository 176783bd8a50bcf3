//! The attitude estimator of Helmick et al. (IROS 2002), section 5: an indirect (error-state) Kalman
//! filter on a JPL quaternion and the gyro biases.

pub mod propagation;
pub mod quat;
pub mod update;
