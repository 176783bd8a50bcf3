//! Speed of the simulator: one simulated second of climbing with every sensor at its rate (camera
//! at 30 Hz included), and one rendered camera frame.

use criterion::{Criterion, criterion_group, criterion_main};
use stair_config::ConfigDir;
use stair_config::robot::RobotModel;
use stairsim::sensors::camera::CameraModel;
use stairsim::{Command, Delivery, Scenario, Simulator};

fn inputs() -> (RobotModel, Scenario) {
    let dir = ConfigDir::at(concat!(env!("CARGO_MANIFEST_DIR"), "/../../config"));
    (
        dir.load("robot.toml").unwrap(),
        dir.load("scenarios/paper_staircase.toml").unwrap(),
    )
}

/// A simulator on the flight, arms flat, climbing at 0.5 m/s.
fn on_the_flight(robot: &RobotModel, scenario: &Scenario) -> Simulator {
    let mut sim = Simulator::new(scenario, robot, 1);
    let mut out = Vec::new();
    while sim.truth().x < 0.8 {
        let arm = if sim.truth().x < 0.3 {
            35f64.to_radians()
        } else {
            0.0
        };
        let cmd = Command {
            left_m_s: 0.5,
            right_m_s: 0.5,
            arm_rad: arm,
        };
        sim.step(&cmd, &mut |_| false, &mut out);
        out.clear();
    }
    sim
}

fn one_second_of_climbing(c: &mut Criterion) {
    let (robot, scenario) = inputs();
    let start = on_the_flight(&robot, &scenario);
    let cmd = Command {
        left_m_s: 0.5,
        right_m_s: 0.5,
        arm_rad: 0.0,
    };
    c.bench_function(
        "one simulated second: physics 1 kHz + gyro, tilt, laser, camera 30 Hz",
        |b| {
            b.iter_batched_ref(
                || (clone_sim(&start, &robot, &scenario), Vec::with_capacity(8)),
                |(sim, out)| {
                    let mut pixels = 0u64;
                    for _ in 0..1000 {
                        sim.step(&cmd, &mut |_| true, out);
                        for d in out.drain(..) {
                            if let Delivery::Frame(f) = d {
                                pixels += f.pixels[1000] as u64;
                                sim.recycle_frame(f);
                            }
                        }
                    }
                    pixels
                },
                criterion::BatchSize::LargeInput,
            )
        },
    );
}

/// The simulator is not Clone (it owns sensor RNG streams); rebuilding the same flight state is
/// deterministic, so each batch starts from an identical state.
fn clone_sim(_start: &Simulator, robot: &RobotModel, scenario: &Scenario) -> Simulator {
    on_the_flight(robot, scenario)
}

fn one_frame(c: &mut Criterion) {
    let (robot, scenario) = inputs();
    let sim = on_the_flight(&robot, &scenario);
    let mut cam = CameraModel::new(
        &robot.sensors.camera,
        &scenario.sensors.camera,
        sim.staircase(),
        3,
    );
    let mut frame = cam.blank_frame();
    let pose = sim.pose();
    c.bench_function("render one 640x480 frame", |b| {
        b.iter(|| cam.render(0.0, &pose, &mut frame))
    });
}

criterion_group!(benches, one_second_of_climbing, one_frame);
criterion_main!(benches);
