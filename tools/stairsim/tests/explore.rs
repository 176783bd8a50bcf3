mod common;
use common::*;
use stairsim::run_climb;

#[test]
#[ignore]
fn explore() {
    let r = robot();
    for (name, s) in [("quiet", quiet_scenario()), ("paper", scenario())] {
        let mut a = OpenLoop::new(0.5);
        let rep = run_climb(&s, &r, 1, &mut a);
        println!(
            "{name} open: {:?} dur {:.2} ascent {:?} veff {:?} th {:?} ln {:?} walls {} land {:?}",
            rep.outcome,
            rep.duration_s,
            rep.ascent_time_s,
            rep.v_eff_cm_s,
            rep.theta_rms_deg,
            rep.ln_dl_dr_rms,
            rep.wall_contacts,
            rep.landing_speed_m_s
        );
        for tr in rep.truth.iter().step_by(50) {
            println!(
                "  t {:5.2} x {:6.3} y {:6.3} z {:5.3} th {:6.2} p {:6.2} r {:6.2} v {:5.3} {:?} arm {:4.1} ts {:.3} {:.3}",
                tr.t,
                tr.x,
                tr.y,
                tr.z,
                tr.heading.to_degrees(),
                tr.pitch.to_degrees(),
                tr.roll.to_degrees(),
                tr.speed,
                tr.phase,
                tr.arm.to_degrees(),
                tr.track_speed[0],
                tr.track_speed[1]
            );
        }
        let mut a = Proportional {
            base: OpenLoop::new(0.5),
            k_heading: 3.0,
        };
        let rep = run_climb(&s, &r, 1, &mut a);
        println!(
            "{name} P: {:?} dur {:.2} ascent {:?} veff {:?} th {:?} ln {:?} walls {} land {:?}",
            rep.outcome,
            rep.duration_s,
            rep.ascent_time_s,
            rep.v_eff_cm_s,
            rep.theta_rms_deg,
            rep.ln_dl_dr_rms,
            rep.wall_contacts,
            rep.landing_speed_m_s
        );
    }
}

#[test]
#[ignore]
fn dump_frames() {
    use stairsim::sensors::camera::CameraModel;
    let r = robot();
    let s = quiet_scenario();
    let mut sim = stairsim::Simulator::new(&s, &r, 1);
    let mut a = OpenLoop::new(0.5);
    let mut out = Vec::new();
    let mut cmd = stairsim::Command::default();
    use stairsim::Autonomy;
    let mut cam = CameraModel::new(&r.sensors.camera, &s.sensors.camera, sim.staircase(), 2);
    let mut frame = cam.blank_frame();
    for (i, until) in [0.0, 4.0, 9.0].iter().enumerate() {
        while sim.time() < *until {
            cmd = a.command(sim.time());
            sim.step(&cmd, &mut |_| false, &mut out);
            for d in out.drain(..) {
                if let stairsim::Delivery::Tilt(s) = d {
                    a.on_tilt(sim.time(), &s);
                }
            }
        }
        cam.render(0.0, &sim.pose(), &mut frame);
        let mut bytes = format!("P5 640 480 255\n").into_bytes();
        bytes.extend_from_slice(&frame.pixels);
        std::fs::write(format!("/tmp/frame{i}.pgm"), bytes).unwrap();
    }
}
