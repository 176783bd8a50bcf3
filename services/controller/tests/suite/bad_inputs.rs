//! Bad input never panics, never gives a NaN command, is counted with its reason, and is held
//! briefly, then stopped on, then recovered from.

use crate::common;

use controller::{Attitude, CentreObservation, CommandStatus, Controller, Inputs, Rejection, WallAhead};
use proptest::prelude::*;

fn good(t: f64) -> Inputs {
    Inputs {
        time_s: t,
        attitude: Some(Attitude {
            pitch_rad: 0.0,
            heading_rad: 0.05,
            yaw_rate_rad_s: 0.0,
            age_s: 0.005,
        }),
        centre: Some(CentreObservation {
            ln_ratio: 0.1,
            age_s: 0.05,
        }),
        wall_ahead: None,
    }
}

fn controller() -> Controller {
    Controller::new(&common::robot(), &common::params()).unwrap()
}

#[test]
fn bad_attitude_is_held_for_the_configured_time_then_stopped_then_recovered() {
    let p = common::params();
    let mut c = controller();
    let dt = c.period_s();
    let mut last_good = None;
    for k in 0..60 {
        last_good = Some(c.step(&good(k as f64 * dt)));
    }
    let last_good = last_good.unwrap();
    assert_eq!(last_good.status, CommandStatus::Active);
    assert!(last_good.forward_speed_m_s > 0.0);
    let held_steps = (p.inputs.hold_last_command_s * p.rate_hz).floor() as usize;
    for k in 60..70 {
        let mut i = good(k as f64 * dt);
        i.attitude.as_mut().unwrap().heading_rad = f64::NAN;
        let cmd = c.step(&i);
        assert_eq!(cmd.fault, Some(Rejection::AttitudeNotFinite));
        if k - 60 < held_steps {
            assert_eq!(cmd.status, CommandStatus::Holding);
            assert_eq!(
                (cmd.left_m_s, cmd.right_m_s),
                (last_good.left_m_s, last_good.right_m_s)
            );
        } else {
            assert_eq!(cmd.status, CommandStatus::Stopped, "step {k}");
            assert_eq!((cmd.left_m_s, cmd.right_m_s), (0.0, 0.0));
        }
    }
    assert_eq!(c.rejections().get(Rejection::AttitudeNotFinite), 10);
    // Good input again: driving again, speeding up from standstill under the slew limit.
    let cmd = c.step(&good(70.0 * dt));
    assert_eq!((cmd.status, cmd.fault), (CommandStatus::Active, None));
    assert!(cmd.forward_speed_m_s <= p.speeds.accel_m_s2 * 10.0 * dt + 1e-12);
}

#[test]
fn each_kind_of_bad_step_is_counted_under_its_reason() {
    let mut c = controller();
    c.step(&good(1.0));
    c.step(&Inputs {
        time_s: 0.5,
        ..good(0.5)
    });
    c.step(&Inputs {
        time_s: f64::NAN,
        ..good(0.0)
    });
    c.step(&Inputs {
        attitude: None,
        ..good(1.1)
    });
    let mut stale = good(1.2);
    stale.attitude.as_mut().unwrap().age_s = 1.0;
    c.step(&stale);
    let mut spinning = good(1.3);
    spinning.attitude.as_mut().unwrap().yaw_rate_rad_s = 100.0;
    c.step(&spinning);
    c.step(&Inputs {
        wall_ahead: Some(WallAhead {
            distance_m: -1.0,
            age_s: 0.0,
        }),
        ..good(1.4)
    });
    let r = c.rejections();
    for why in [
        Rejection::TimeWentBackwards,
        Rejection::TimeNotFinite,
        Rejection::AttitudeMissing,
        Rejection::AttitudeStale,
        Rejection::YawRateOutOfRange,
        Rejection::WallAheadOutOfRange,
    ] {
        assert_eq!(r.get(why), 1, "{}", why.name());
    }
}

fn wild() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -2.0..2.0f64,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => -1e300..1e300f64,
        1 => Just(0.0),
    ]
}

fn wild_inputs() -> impl Strategy<
    Value = (
        f64,
        Option<Attitude>,
        Option<CentreObservation>,
        Option<WallAhead>,
    ),
> {
    let attitude = (wild(), wild(), wild(), wild()).prop_map(|(p, h, w, a)| Attitude {
        pitch_rad: p,
        heading_rad: h,
        yaw_rate_rad_s: w,
        age_s: a.abs() * 0.05,
    });
    let centre = (wild(), wild()).prop_map(|(c, a)| CentreObservation {
        ln_ratio: c,
        age_s: a,
    });
    let wall = (wild(), wild()).prop_map(|(d, a)| WallAhead {
        distance_m: d * 3.0,
        age_s: a,
    });
    (
        0.0..0.1f64,
        proptest::option::weighted(0.9, attitude),
        proptest::option::of(centre),
        proptest::option::of(wall),
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn no_input_sequence_gives_a_non_finite_command(steps in proptest::collection::vec(wild_inputs(), 1..400)) {
        let mut c = controller();
        let robot = common::robot();
        let mut t = 0.0;
        for (dt, attitude, centre, wall_ahead) in steps {
            t += dt;
            let cmd = c.step(&Inputs { time_s: t, attitude, centre, wall_ahead });
            for v in [cmd.left_m_s, cmd.right_m_s, cmd.arm_angle_deg, cmd.forward_speed_m_s, cmd.yaw_rate_cmd_rad_s, cmd.heading_reference_rad] {
                prop_assert!(v.is_finite());
            }
            prop_assert!(cmd.left_m_s.abs() <= robot.tracks.max_speed_m_s + 1e-12);
            prop_assert!(cmd.right_m_s.abs() <= robot.tracks.max_speed_m_s + 1e-12);
            prop_assert!(c.heading_integral().is_finite());
        }
    }
}
