//! The protocol parameters taken from config/robot.toml are ones the codecs accept.

use stair_config::ConfigDir;
use stair_config::robot::RobotModel;
use stair_protocols::can::GyroFrameFormat;
use stair_protocols::lms200::BaudRate;

fn robot() -> RobotModel {
    ConfigDir::discover(None)
        .unwrap()
        .load::<RobotModel>("robot.toml")
        .unwrap()
}

#[test]
fn gyro_frame_format_from_robot_toml() {
    let gyro = robot().sensors.gyro;
    let format = GyroFrameFormat::new(gyro.can_node_id, gyro.resolution_deg_s).unwrap();
    assert_eq!(format.cob_id(), 0x180 + u16::from(gyro.can_node_id));
    // The sensor's whole range must fit the 16-bit words without saturating.
    let full_scale = gyro.range_deg_s / gyro.resolution_deg_s;
    assert!(
        full_scale < f64::from(i16::MAX),
        "range {} deg/s needs {full_scale} counts",
        gyro.range_deg_s
    );
    let s = format.sample_from_rates(0, [gyro.range_deg_s, -gyro.range_deg_s, 0.0]);
    assert_eq!(s.saturated, [false; 3]);
}

#[test]
fn laser_baud_is_an_lms_rate() {
    let laser = robot().sensors.laser;
    assert!(
        BaudRate::from_bits_per_second(laser.baud).is_some(),
        "{} baud",
        laser.baud
    );
}
