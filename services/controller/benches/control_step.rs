//! One control step of the stair controller (model-based and baseline), in the climbing phase with
//! every input present: the per-step cost the 30 Hz..1 kHz control loop pays. Also the start-up
//! design (ZOH exponential + Ackermann), which runs once.

use std::hint::black_box;

use controller::heading::HeadingDesign;
use controller::{
    Algorithm, Attitude, CentreObservation, Controller, ControllerParams, HeadingModel, Inputs, Phase,
    WallAhead,
};
use criterion::{Criterion, criterion_group, criterion_main};
use stair_config::ConfigDir;
use stair_config::robot::RobotModel;

fn load() -> (RobotModel, ControllerParams) {
    let dir = ConfigDir::discover(None).expect("config directory");
    (
        dir.load("robot.toml").expect("robot.toml"),
        dir.load(controller::CONFIG_FILE).expect("controller.toml"),
    )
}

fn inputs(t: f64) -> Inputs {
    Inputs {
        time_s: t,
        attitude: Some(Attitude {
            pitch_rad: 0.46,
            heading_rad: 0.02 * (t * 3.0).sin(),
            yaw_rate_rad_s: 0.01,
            age_s: 0.004,
        }),
        centre: Some(CentreObservation {
            ln_ratio: 0.3,
            age_s: 0.05,
        }),
        wall_ahead: Some(WallAhead {
            distance_m: 6.0,
            age_s: 0.05,
        }),
    }
}

fn climbing(robot: &RobotModel, p: &ControllerParams, algorithm: Algorithm) -> (Controller, f64) {
    let mut c = Controller::with_algorithm(robot, p, algorithm).expect("design");
    let mut t = 0.0;
    while c.phase() != Phase::Climb {
        c.step(&inputs(t));
        t += p.period_s(robot.sensors.gyro.rate_hz);
    }
    (c, t)
}

fn bench(cr: &mut Criterion) {
    let (robot, p) = load();
    for (name, algorithm) in [
        ("step_model_based", Algorithm::ModelBased),
        ("step_baseline", Algorithm::Baseline),
    ] {
        let (start, t0) = climbing(&robot, &p, algorithm);
        let (mut c, mut t) = (start.clone(), t0);
        let dt = p.period_s(robot.sensors.gyro.rate_hz);
        cr.bench_function(name, |b| {
            b.iter(|| {
                t += dt;
                let cmd = c.step(black_box(&inputs(t)));
                // Stay on the flight for the whole measurement (the climb times out after 120 s).
                if t > t0 + 100.0 {
                    c = start.clone();
                    t = t0;
                }
                black_box(cmd)
            })
        });
    }
    cr.bench_function("design_at_startup", |b| {
        let model = HeadingModel::new(&robot, p.stair_inclination_deg.to_radians());
        b.iter(|| {
            HeadingDesign::new(
                black_box(&model),
                &p.heading,
                p.period_s(robot.sensors.gyro.rate_hz),
            )
            .expect("design")
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
