//! [`replay`]: a recording's messages through the processes' own tasks, a third runner beside the
//! process set and [`crate::Stack`], for debugging a robot's log after the fact.
//!
//! Each task is replayed on the inputs its process received, as they were recorded, and its
//! outputs are produced for comparison with the ones it published:
//! - perception's laser task on the recorded scans (with their sequence numbers, which seed its
//!   sampling), giving `perception/laser`;
//! - the estimator on the recorded gyro, tilt and drive samples and the recorded perception
//!   results, giving `estimator/attitude`;
//! - the controller on the recorded estimates and perception results, stepping where the recorded
//!   commands say it stepped (a command's header carries its step's time as its acquisition time,
//!   its origin names the estimate it was computed from), giving `control/tracks`.
//!
//! Replayed this way, unit by unit, a difference points at the one task that differs, not at
//! everything downstream of it. What makes it reproducible: the tasks apply the inputs that arrive
//! between their ticks at times fixed by the inputs' headers (`shm_types::align`), and the messages
//! are fed in publish order, so every input is handed over before the tick that is due to apply it.
//! Vision is not replayed: camera frames are recorded decimated, as images.

use std::collections::{HashSet, VecDeque};

use controller::task::ControllerTask;
use estimator::task::EstimatorTask;
use perception::task::PerceptionTask;
use shm_types::{
    AttitudeEstimate, ControlMode, GyroSample, Header, LaserScan, LaserWalls, MotorFeedback, TiltSample,
    TrackCommand, VisionEdges,
};
use stair_config::robot::RobotModel;

use crate::run::Profile;

/// One recorded message: a task's input, or an output of a replayed task.
#[derive(Debug, Clone)]
pub enum Message {
    /// Boxed, as the estimate: 736 and 408 bytes, the rest 48 or less.
    Scan(Box<LaserScan>),
    Gyro(GyroSample),
    Tilt(TiltSample),
    MotorFeedback(MotorFeedback),
    Walls(LaserWalls),
    Edges(VisionEdges),
    Attitude(Box<AttitudeEstimate>),
    Tracks(TrackCommand),
}

/// A recorded message with its header.
#[derive(Debug, Clone)]
pub struct Recorded {
    pub header: Header,
    pub message: Message,
}

/// What the tasks produced, each output with the header its process would have stamped (times
/// only: `acquired_ns` and `origin_ns`; `seq` counts the replayed outputs).
#[derive(Debug, Clone, Default)]
pub struct Replayed {
    pub walls: Vec<(Header, LaserWalls)>,
    pub attitudes: Vec<(Header, AttitudeEstimate)>,
    pub commands: Vec<(Header, TrackCommand)>,
    /// Recorded commands at which the replayed controller was not due to step (its decimation
    /// disagreed with the recording's: a sign the estimates it was fed differ).
    pub steps_not_due: u64,
    /// Inputs the replayed tasks could not hold for their due tick (`input_late`, ...): in a
    /// replay fed in publish order there should be none.
    pub not_held: u64,
    /// The recorded gyro samples before the process's estimator began, left out.
    pub gyro_samples_before_start: usize,
}

fn stamped(seq: usize, acquired_ns: u64, origin_ns: u64) -> Header {
    Header {
        seq: seq as u64 + 1,
        acquired_ns,
        origin_ns,
        ..Header::default()
    }
}

/// Replay `recorded` (in any order) through the tasks of `profile` on `robot`. Fails only if the
/// controller's design fails.
pub fn replay(
    profile: &Profile,
    robot: &RobotModel,
    recorded: &[Recorded],
) -> Result<Replayed, controller::DesignError> {
    let mut perception = PerceptionTask::new(robot, &profile.perception);
    // Every estimate is produced; the recorded ones (published while the process was active) are
    // the ones compared.
    let mut estimator = EstimatorTask::new(&profile.estimator, robot, None, 0);
    estimator.set_active(true);
    let mut controller = ControllerTask::new(robot, &profile.controller)?;

    let mut order: Vec<&Recorded> = recorded.iter().collect();
    order.sort_by_key(|r| r.header.published_ns);
    let gyro_times: HashSet<u64> = recorded
        .iter()
        .filter(|r| matches!(r.message, Message::Gyro(_)))
        .map(|r| r.header.acquired_ns)
        .collect();

    // Where the process's estimator began: its first recorded estimate says how many gyro
    // samples it had taken (a process started after the recorder never saw the first ones).
    let gyros: Vec<&Header> = order
        .iter()
        .filter(|r| matches!(r.message, Message::Gyro(_)))
        .map(|r| &r.header)
        .collect();
    let first_estimate = order.iter().find_map(|r| match &r.message {
        Message::Attitude(a) if a.gyro_samples > 0 => Some((r.header.acquired_ns, a.gyro_samples)),
        _ => None,
    });
    let estimator_from_ns = first_estimate
        .and_then(|(at, n)| {
            let i = gyros.iter().position(|g| g.acquired_ns == at)?;
            gyros.get((i + 1).checked_sub(n as usize)?)
        })
        .map_or(0, |g| g.published_ns);

    let mut out = Replayed {
        gyro_samples_before_start: gyros
            .iter()
            .filter(|g| g.published_ns < estimator_from_ns)
            .count(),
        ..Replayed::default()
    };
    // Estimates wait here until a recorded command says the controller stepped on them.
    let mut estimates: VecDeque<(Header, AttitudeEstimate)> = VecDeque::new();
    for r in order {
        let h = &r.header;
        match &r.message {
            Message::Scan(scan) => {
                if let Ok(Some(o)) = perception.on_scan(scan, h.seq) {
                    out.walls
                        .push((stamped(out.walls.len(), h.acquired_ns, h.origin_ns), o.message));
                }
            }
            Message::Gyro(_) if h.published_ns < estimator_from_ns => {}
            Message::Gyro(g) => {
                if let Ok(Some(o)) = estimator.on_gyro(g, h)
                    && let Some(a) = o.attitude
                {
                    out.attitudes
                        .push((stamped(out.attitudes.len(), h.acquired_ns, h.origin_ns), a));
                }
            }
            Message::Tilt(s) => estimator.on_tilt(s, h),
            Message::MotorFeedback(fb) => estimator.on_motor_feedback(fb, h),
            Message::Walls(w) => {
                estimator.on_laser(w, h);
                controller.on_laser(w, h);
            }
            Message::Edges(e) => {
                estimator.on_vision(e, h);
                controller.on_vision(e, h);
            }
            Message::Attitude(a) => {
                // Published without a gyro sample of its time: the estimator coasted.
                if !gyro_times.contains(&h.acquired_ns)
                    && let Some(a) = estimator.on_gyro_silent(h.acquired_ns)
                {
                    out.attitudes
                        .push((stamped(out.attitudes.len(), h.acquired_ns, h.acquired_ns), a));
                }
                estimates.push_back((*h, **a));
            }
            Message::Tracks(c) => {
                let now = h.acquired_ns;
                controller.set_active(c.mode != ControlMode::INACTIVE);
                let from = estimates.iter().position(|(eh, _)| eh.origin_ns == h.origin_ns);
                let published = match from {
                    Some(k) => {
                        for (eh, a) in estimates.drain(..=k) {
                            controller.on_attitude(&a, &eh);
                        }
                        controller.step_if_due(now)
                    }
                    None => {
                        // Computed without an estimate: the attitude had fallen silent.
                        while estimates.front().is_some_and(|(eh, _)| eh.published_ns <= now)
                            && let Some((eh, a)) = estimates.pop_front()
                        {
                            controller.on_attitude(&a, &eh);
                        }
                        Some(controller.on_attitude_silent(now))
                    }
                };
                match published {
                    Some(p) => out
                        .commands
                        .push((stamped(out.commands.len(), p.at_ns, p.origin_ns()), p.command)),
                    None => out.steps_not_due += 1,
                }
            }
        }
    }
    out.not_held = estimator
        .drain_not_held()
        .chain(controller.drain_not_held())
        .filter(|(why, _)| *why != estimator::task::BEFORE_START)
        .map(|(_, n)| n)
        .sum();
    Ok(out)
}
