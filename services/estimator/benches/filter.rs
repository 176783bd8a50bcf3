//! Speed of the hot path: one gyro propagation (target <= 1 µs) and one measurement update
//! (target <= 2 µs), both through the public filter (input checks, history and health included),
//! plus the bare math for reference.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use estimator::params::{EstimatorParams, FilterSettings, SensorLimits};
use estimator::propagation::{
    GyroNoise, Matrix6, Matrix9, propagate_covariance, propagate_covariance_full, transition,
};
use estimator::update::{self, HeadingModel};
use estimator::{
    AttitudeFilter, HeadingMeasurement, HeadingSource, JplQuat, TiltMeasurement, TiltObservation,
};
use nalgebra::Vector3;
use stair_config::ConfigDir;
use stair_config::robot::RobotModel;

const DT: f64 = 0.005;

fn settings() -> FilterSettings {
    let dir = ConfigDir::discover(None).unwrap();
    let p: EstimatorParams = dir.load("estimator.toml").unwrap();
    let robot: RobotModel = dir.load("robot.toml").unwrap();
    FilterSettings::new(&p, SensorLimits::from_robot(&robot))
}

fn rates(k: u64) -> [f64; 3] {
    let x = k as f64 * 0.01;
    // About 20 deg/s of turning; pitch oscillates (a bench running for minutes must stay in range).
    [0.01 * x.sin(), 0.3 * x.cos(), -0.35 + 0.01 * (2.0 * x).sin()]
}

/// A filter that has been running for 2 s (a full history), with 10 Hz tilt updates.
fn running() -> (AttitudeFilter, f64, u64) {
    let mut f = AttitudeFilter::new(settings());
    let q = JplQuat::from_yaw_pitch_roll(0.1, 0.5, 0.0);
    let (_, pitch, roll) = q.yaw_pitch_roll();
    let tilt = TiltMeasurement {
        t: 0.0,
        observation: TiltObservation::Angles {
            pitch_rad: pitch,
            roll_rad: roll,
            variance_rad2: 1e-5,
        },
    };
    f.update_tilt(&tilt).unwrap();
    f.update_heading(&heading(0.0, 0.1)).unwrap();
    let mut t = 0.0;
    let mut k = 0;
    while t < 2.0 {
        k += 1;
        t += DT;
        f.propagate(t, rates(k)).unwrap();
        if k % 20 == 0 {
            f.update_tilt(&tilt_from_estimate(&f, t)).unwrap();
        }
    }
    (f, t, k)
}

/// An accelerometer sample that agrees with the current estimate (so the gate never interferes).
fn tilt_from_estimate(f: &AttitudeFilter, t: f64) -> TiltMeasurement {
    let up = f.estimate().unwrap().q.rotation_matrix() * Vector3::z() * 9.8;
    TiltMeasurement {
        t,
        observation: TiltObservation::SpecificForce {
            body_m_s2: up.into(),
            variance_rad2: 1e-4,
        },
    }
}

fn heading(t: f64, h: f64) -> HeadingMeasurement {
    HeadingMeasurement {
        t,
        heading_rad: h,
        variance_rad2: 1e-4,
        source: HeadingSource::Laser,
        model: HeadingModel::Yaw,
    }
}

/// CPU time consumed by this thread.
fn thread_cpu_time() -> Duration {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime only writes the timespec we pass it.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    assert_eq!(rc, 0);
    Duration::new(ts.tv_sec as u64, ts.tv_nsec as u32)
}

fn benches(c: &mut Criterion) {
    let (mut f, mut t, mut k) = running();
    c.bench_function("filter/propagate one gyro sample", |b| {
        b.iter(|| {
            k += 1;
            t += DT;
            black_box(f.propagate(black_box(t), black_box(rates(k)))).ok()
        })
    });

    // Updates are timed alone (iter_custom) on a live filter that keeps running between them, so
    // the measurement sees a steady-state history instead of a fresh clone.
    // The closure gets the time and the estimated heading 80 ms (16 samples) earlier.
    let mut timed_update = |name: &str, every: u64, update: &dyn Fn(&mut AttitudeFilter, f64, f64)| {
        let (mut f, mut t, mut k) = running();
        let mut past = std::collections::VecDeque::new();
        c.bench_function(name, |b| {
            b.iter_custom(|iters| {
                let mut total = Duration::ZERO;
                for _ in 0..iters {
                    for _ in 0..every {
                        k += 1;
                        t += DT;
                        f.propagate(t, rates(k)).unwrap();
                        past.push_back(f.estimate().unwrap().heading_rad);
                        if past.len() > 17 {
                            past.pop_front();
                        }
                    }
                    let start = Instant::now();
                    update(&mut f, t, past[0]);
                    total += start.elapsed();
                }
                total
            })
        });
    };
    timed_update("filter/heading update (on time)", 20, &|f, t, _| {
        let h = f.estimate().unwrap().heading_rad;
        black_box(f.update_heading(&heading(t, h + 0.001))).unwrap();
    });
    timed_update("filter/accelerometer tilt update (on time)", 20, &|f, t, _| {
        let m = tilt_from_estimate(f, t);
        black_box(f.update_tilt(&m)).unwrap();
    });
    timed_update(
        "filter/heading update 80 ms late (16 gyro samples re-applied)",
        20,
        &|f, t, h_then| {
            black_box(f.update_heading(&heading(t - 0.08, h_then))).unwrap();
        },
    );

    // The same two targets in THREAD CPU time: on a shared 2-core machine wall time mostly measures
    // the other engineers' builds. Updates here are back to back at one time stamp (each one a full
    // linearise, gate, Joseph update, health check and history append).
    let (mut f, mut t, mut k) = running();
    c.bench_function("cpu/propagate one gyro sample", |b| {
        b.iter_custom(|iters| {
            let start = thread_cpu_time();
            for _ in 0..iters {
                k += 1;
                t += DT;
                black_box(f.propagate(black_box(t), black_box(rates(k)))).unwrap();
            }
            thread_cpu_time() - start
        })
    });
    let (mut f, t, _) = running();
    let h = f.estimate().unwrap().heading_rad;
    c.bench_function("cpu/heading update (on time)", |b| {
        b.iter_custom(|iters| {
            let start = thread_cpu_time();
            for _ in 0..iters {
                black_box(f.update_heading(black_box(&heading(t, h)))).unwrap();
            }
            thread_cpu_time() - start
        })
    });
    let (mut f, t, _) = running();
    let m = tilt_from_estimate(&f, t);
    c.bench_function("cpu/accelerometer tilt update (on time)", |b| {
        b.iter_custom(|iters| {
            let start = thread_cpu_time();
            for _ in 0..iters {
                black_box(f.update_tilt(black_box(&m))).unwrap();
            }
            thread_cpu_time() - start
        })
    });

    let noise = GyroNoise {
        rate_density: 3e-4,
        bias_walk_density: 7e-5,
    };
    let w = Vector3::new(0.01, 0.3, -0.2);
    c.bench_function("math/transition (Phi, Qd)", |b| {
        b.iter(|| transition(black_box(&w), black_box(DT), &noise))
    });
    let (phi, qd) = transition(&w, DT, &noise);
    let p = Matrix6::identity() * 1e-4;
    c.bench_function("math/propagate covariance", |b| {
        b.iter(|| propagate_covariance(black_box(&p), black_box(&phi), black_box(&qd)))
    });
    let p9 = Matrix9::identity() * 1e-4;
    c.bench_function("math/propagate covariance with velocity (9 states)", |b| {
        b.iter(|| propagate_covariance_full(black_box(&p9), black_box(&phi), black_box(&qd)))
    });
    let x = update::Nominal {
        q: JplQuat::from_yaw_pitch_roll(0.1, 0.5, 0.0),
        bias: Vector3::zeros(),
        velocity: Vector3::zeros(),
    };
    c.bench_function("math/heading linearise + Joseph update", |b| {
        b.iter_batched_ref(
            || (x, p9),
            |(x, p)| {
                let lin = update::heading(&x.q, 0.101, 1e-4, HeadingModel::Yaw, 0.25).unwrap();
                black_box(update::apply(x, p, &lin, Some(10.8))).ok()
            },
            BatchSize::SmallInput,
        )
    });
}

criterion_group!(filter, benches);
criterion_main!(filter);
