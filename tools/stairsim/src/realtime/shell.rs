//! The I/O shell of the realtime simulator: the ptys, the iceoryx2 topics and the one event loop
//! that drives the [`World`].

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::Context;
use shm_types::{FixedName, ProcessState, SimDevices, SourceId, topics};
use stair_config::robot::RobotModel;
use stair_runtime::{Exit, Flow, Runtime, Stamp, Wake, clock};
use tracing::{info, warn};

use super::camera_sink::{self, V4l2Sink};
use super::faults::{FaultState, FaultTable};
use super::outputs::{MetricsFile, RealtimeStats};
use super::wiring::{laser_input, set_line_faults, tilt_input};
use super::world::{Outputs, TruthRecord, World};
use crate::devices::lms200::Lms200Device;
use crate::devices::shell::{PtyDevice, SocketCanPort, device_filters};
use crate::devices::tcm2::{Tcm2Device, Tcm2Params};
use crate::devices::{from_bus, to_bus};
use crate::metrics::Outcome;
use crate::scenario::Scenario;
use crate::simulator::sub_seed;

/// The physics timer: a quarter of the 1 ms physics step. A sample due at a step goes out at the
/// first wake after its instant, so the wake period is the simulated hardware's delivery jitter:
/// at 1 ms it alone made the controller's period jitter ~1 ms at p99 (a real gyro board's
/// crystal has none of it).
const PHYSICS_TICK: Duration = Duration::from_micros(250);
/// How often the device paths are republished, for an acquisition process that restarted.
const DEVICES_PERIOD: Duration = Duration::from_secs(1);
/// Past the simulated-time bound, the wall clock ends the run this much later at the latest
/// (the simulated clock lags the wall clock only by the overrun slip).
const WALL_MARGIN_S: f64 = 2.0;

/// How a realtime run is set up.
#[derive(Debug, Clone, PartialEq)]
pub struct RealtimeOptions {
    pub seed: u64,
    /// The whole run's bound, simulated seconds from the simulator's start (startup included).
    pub max_time_s: f64,
    /// Write the camera frames to this V4L2 node (`camera_sink`) instead of `topics::SIM_CAMERA`:
    /// a capture node (the output node looping into it is found) or an output node.
    pub camera_output: Option<PathBuf>,
    /// Put the gyro board and the drives on this kernel CAN interface (`shell::socketcan`)
    /// instead of `topics::CAN_BUS`.
    pub can: Option<String>,
}

/// What a realtime run produced.
#[derive(Debug, Clone)]
pub struct RealtimeResult {
    pub metrics: MetricsFile,
    pub series: Vec<TruthRecord>,
}

/// The device-path message; a path that does not fit the 64-byte field is an error.
pub fn sim_devices(laser: &Path, tilt: &Path, simulator: &str) -> anyhow::Result<SimDevices> {
    let field = |p: &Path| -> anyhow::Result<[u8; 64]> {
        let s = p.to_str().context("pty path is not UTF-8")?;
        anyhow::ensure!(s.len() < 64, "pty path {s} does not fit the 64-byte field");
        let mut out = [0u8; 64];
        out[..s.len()].copy_from_slice(s.as_bytes());
        Ok(out)
    };
    Ok(SimDevices {
        laser_tty: field(laser)?,
        tilt_tty: field(tilt)?,
        simulator: FixedName::new(simulator),
    })
}

/// CPU time (user + system) of this process so far, s.
fn cpu_time_s() -> f64 {
    // SAFETY: getrusage fills the struct we own.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) } != 0 {
        return 0.0;
    }
    let tv = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    tv(u.ru_utime) + tv(u.ru_stime)
}

/// Run the world of `scenario` in real time on `rt`'s namespace until the climb ends or a
/// termination signal arrives.
pub fn run(
    rt: &Runtime,
    robot: &RobotModel,
    scenario: &Scenario,
    opts: &RealtimeOptions,
) -> anyhow::Result<RealtimeResult> {
    let wall_start = Instant::now();
    let cpu_start = cpu_time_s();
    let tilt_cfg = &robot.sensors.tilt;
    let laser = PtyDevice::spawn(Lms200Device::new(), sub_seed(opts.seed, 100)).context("LMS-200 pty")?;
    let tilt = PtyDevice::spawn(
        Tcm2Device::new(Tcm2Params {
            range_deg: tilt_cfg.range_deg,
            power_on_rate_hz: (tilt_cfg.rate_hz.round() as u8).clamp(1, 8),
            baud: tilt_cfg.baud,
        }),
        sub_seed(opts.seed, 101),
    )
    .context("TCM2 pty")?;
    let devices = sim_devices(laser.path(), tilt.path(), rt.name())?;
    info!(laser = %laser.path().display(), tilt = %tilt.path().display(), "devices on ptys");

    let devices_tx = rt.publisher(&topics::SIM_DEVICES)?;
    let truth_tx = rt.publisher(&topics::SIM_TRUTH)?;
    let camera_tx = rt.publisher(&topics::SIM_CAMERA)?;
    let mut camera_sink = match &opts.camera_output {
        Some(node) => {
            let output = camera_sink::loop_output_for(node)
                .with_context(|| format!("camera output {}", node.display()))?;
            let sink =
                V4l2Sink::open(&output).with_context(|| format!("camera output {}", output.display()))?;
            info!(capture = %node.display(), output = %output.display(), "camera frames to V4L2");
            Some(sink)
        }
        None => None,
    };
    let can_tx = rt.publisher(&topics::CAN_BUS)?;
    let can_rx = rt.subscriber(&topics::CAN_BUS, None)?;
    let mut can_socket = match &opts.can {
        Some(interface) => Some(SocketCanPort::open(interface, device_filters(robot))?),
        None => None,
    };
    let fault_rx = rt.subscriber(&topics::SIM_FAULT, None)?;
    let command_rx = rt.subscriber(&topics::TRACK_COMMAND, None)?;
    devices_tx.send(Stamp::sensor(clock::monotonic_ns()), &devices)?;

    let own = SourceId::of(rt.name());
    let start_ns = clock::monotonic_ns();
    let mut world = World::new(scenario, robot, opts.seed, start_ns, opts.max_time_s)
        .map_err(|e| anyhow::anyhow!("CAN devices: {e:?}"))?;
    let flight_length = world.flight_length_m();
    let mut faults = FaultTable::default();
    let mut fault_state = FaultState::default();
    let mut out = Outputs::default();
    let (mut frames_published, mut truth_published, mut frame_number) = (0u64, 0u64, 0u32);
    rt.set_state(ProcessState::ACTIVE);

    // The bus's frames and the track commands (the arm angle) are read at each physics step, as
    // the devices on socketcan are, rather than woken for: a listener never drained stays
    // notified, so a publish on the hot chain's core costs no syscall to wake this process (5-25
    // us on a VM, twice for each gate write of the CAN owner, once for each command). A drive
    // then takes a frame up to one step (250 us) after it was written, as a drive sampling its
    // RPDOs at its own cycle does.
    let exit = rt.run(&[&fault_rx], &[PHYSICS_TICK, DEVICES_PERIOD], |wake| {
        let now = clock::monotonic_ns();
        let mut faults_changed = false;
        match wake {
            Wake::Data(i) if i.is(&fault_rx) => {
                while let Some(f) = fault_rx.receive()? {
                    match faults.request(&f, now) {
                        Ok(()) => {
                            info!(device = %f.device, fault = shm_types::SimFaultCode::name(f.fault), "fault");
                            faults_changed = true;
                        }
                        Err(e) => {
                            warn!("fault request refused: {e}");
                            rt.telemetry().reject(e.reason());
                        }
                    }
                }
            }
            Wake::Timer(1) => devices_tx.send(Stamp::sensor(now), &devices)?,
            Wake::Timer(_) => {
                if let Some(c) = command_rx.receive_latest()?
                    && !world.set_arm(c.arm_angle_rad)
                {
                    rt.telemetry().reject("arm_not_finite");
                }
                while let Some(s) = can_rx.receive()? {
                    if s.header().source != own {
                        world.on_can_frame(&from_bus(&s), now, &mut out);
                    }
                }
                if let Some(port) = can_socket.as_mut() {
                    port.maintain(now);
                    port.drain(now, |f| world.on_can_frame(f, now, &mut out));
                }
                faults_changed |= faults.expire(now);
                let wants_frames = !fault_state.camera_dropout
                    && (camera_sink.is_some() || camera_tx.connected_subscribers() > 0);
                world.advance(now, wants_frames, &mut out);
                let truth = world.simulator().truth();
                if let Some(s) = out.tilt.take() {
                    tilt.line().device.set_input(tilt_input(&s, &truth, tilt_cfg.range_deg));
                }
                if let Some(s) = out.scan.take() {
                    laser.line().device.set_input(laser_input(&s));
                }
                for (at, frame) in out.frames.drain(..) {
                    if let Some(sink) = camera_sink.as_mut() {
                        if !fault_state.camera_dropout {
                            sink.write(&frame.pixels)
                                .with_context(|| format!("camera output {}", sink.path().display()))?;
                            frames_published += 1;
                        }
                    } else if !fault_state.camera_dropout {
                        let mut loan = camera_tx.loan()?;
                        loan.width = frame.width;
                        loan.height = frame.height;
                        frame_number = frame_number.wrapping_add(1);
                        loan.frame_number = frame_number;
                        loan.pixels.copy_from_slice(&frame.pixels);
                        camera_tx.publish(loan, Stamp::sensor(at))?;
                        frames_published += 1;
                    }
                    world.recycle_frame(frame);
                }
                for r in &out.truth {
                    truth_tx.send(Stamp::sensor(r.at_ns), &r.to_message(flight_length))?;
                    truth_published += 1;
                }
                let wall_s = now.saturating_sub(start_ns) as f64 * 1e-9;
                if wall_s > opts.max_time_s + WALL_MARGIN_S {
                    world.end(Outcome::TimedOut);
                }
            }
            Wake::Data(_) | Wake::Deadline(_) => return Err(wake.unrouted()),
        }
        if faults_changed {
            fault_state = faults.state();
            apply_faults(&fault_state, &laser, &tilt, &mut world);
        }
        for (at, f) in out.can.drain(..) {
            match can_socket.as_mut() {
                Some(port) => port.send(&f, now),
                None => can_tx.send(Stamp::sensor(at), &to_bus(&f))?,
            }
        }
        out.clear();
        Ok(if world.outcome().is_some() {
            Flow::Stop
        } else {
            Flow::Continue
        })
    })?;
    if exit == Exit::Signal {
        world.end(Outcome::Interrupted);
    }
    rt.set_state(ProcessState::STOPPING);
    if let Some(port) = &can_socket {
        let c = port.counts;
        info!(
            sent = c.sent,
            received = c.received,
            dropped = c.dropped,
            reopens = c.reopens,
            "CAN devices on socketcan"
        );
    }
    if let Some(sink) = &camera_sink {
        info!(output = %sink.path().display(), written = sink.stats.written, busy = sink.stats.busy,
            failed = sink.stats.failed, "camera frames to V4L2");
    }
    let stats = RealtimeStats {
        loop_stats: world.stats,
        faults_applied: faults.applied,
        faults_rejected: faults.rejected,
        faults_expired: faults.expired,
        frames_published,
        truth_published,
        wall_time_s: wall_start.elapsed().as_secs_f64(),
        cpu_time_s: cpu_time_s() - cpu_start,
    };
    Ok(RealtimeResult {
        metrics: MetricsFile::new(world.report(), stats),
        series: world.series().to_vec(),
    })
}

/// Put the devices into the fault state.
fn apply_faults(
    s: &FaultState,
    laser: &PtyDevice<Lms200Device>,
    tilt: &PtyDevice<Tcm2Device>,
    world: &mut World,
) {
    {
        let mut l = laser.line();
        l.dropout = s.laser.dropout;
        let l = &mut *l;
        set_line_faults(&mut l.tx_faults, &mut l.rx_faults, &s.laser);
    }
    {
        let mut l = tilt.line();
        l.dropout = s.tilt.dropout;
        let l = &mut *l;
        set_line_faults(&mut l.tx_faults, &mut l.rx_faults, &s.tilt);
    }
    world.can.gyro.faults = s.gyro;
    for (d, &mute) in world.can.drives.iter_mut().zip(&s.drive_mute) {
        d.faults.mute = mute;
    }
}
