//! What each injected fault did to the set, measured from outside: when the tracks stopped, when
//! the killed process came back, when the robot moved again.
//!
//! The stop is measured from the newest track command before the fault (the command stream stopped
//! there, and the gate's deadline runs from it) to the first ground-truth instant at which both
//! drives command zero; for a fault that cannot stop the command stream, it is simply when the
//! tracks stopped, if they did.

use serde::Serialize;

use super::plan::Action;

#[derive(Debug, Clone, Serialize)]
pub struct EventRecord {
    /// Index in the plan.
    pub index: usize,
    pub what: String,
    pub action: Action,
    pub service: Option<String>,
    /// Monotonic ns at which it was injected.
    pub at_ns: u64,
    /// Simulated time at injection, s (when truth was available).
    pub at_sim_s: Option<f64>,
    /// The pid signalled.
    pub pid: Option<u32>,
    /// Why the injection failed, if it did.
    pub error: Option<String>,
    /// The newest track command's publication before the injection, monotonic ns.
    #[serde(skip)]
    pub last_command_ns: Option<u64>,
    /// Last command (or the injection, without one) to both drives commanding zero, ms.
    pub tracks_stopped_ms: Option<f64>,
    /// The injection to both drives commanding zero, ms: the measure for the CAN owner itself,
    /// whose frames to the drives stop at its death, not at the controller's last command.
    pub tracks_stopped_after_fault_ms: Option<f64>,
    /// Injection to the first heartbeat of a new instance of the service, ms.
    pub restarted_ms: Option<f64>,
    /// Injection to the drives commanding motion again after the stop, ms.
    pub resumed_ms: Option<f64>,
    #[serde(skip)]
    stopped_ns: Option<u64>,
}

impl EventRecord {
    pub fn new(index: usize, what: String, action: Action, service: Option<String>, at_ns: u64) -> Self {
        Self {
            index,
            what,
            action,
            service,
            at_ns,
            at_sim_s: None,
            pid: None,
            error: None,
            last_command_ns: None,
            tracks_stopped_ms: None,
            tracks_stopped_after_fault_ms: None,
            restarted_ms: None,
            resumed_ms: None,
            stopped_ns: None,
        }
    }

    /// A ground-truth instant: `ns` monotonic, the drives' motor commands.
    pub fn observe_truth(&mut self, ns: u64, motor_commands: [i32; 2]) {
        if ns < self.at_ns {
            return;
        }
        let still = motor_commands == [0, 0];
        match self.stopped_ns {
            None if still => {
                self.stopped_ns = Some(ns);
                let from = self.last_command_ns.unwrap_or(self.at_ns);
                self.tracks_stopped_ms = Some(ns.saturating_sub(from) as f64 / 1e6);
                self.tracks_stopped_after_fault_ms = Some(ns.saturating_sub(self.at_ns) as f64 / 1e6);
            }
            Some(_) if !still && self.resumed_ms.is_none() => {
                self.resumed_ms = Some(ns.saturating_sub(self.at_ns) as f64 / 1e6);
            }
            _ => {}
        }
    }

    /// A process heartbeating under a pid not seen before.
    pub fn observe_new_instance(&mut self, process: &str, pid: u32, ns: u64) {
        if self.restarted_ms.is_none()
            && ns >= self.at_ns
            && self.service.as_deref() == Some(process)
            && Some(pid) != self.pid
        {
            self.restarted_ms = Some((ns - self.at_ns) as f64 / 1e6);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stop_restart_and_resume_are_timed_from_the_right_instants() {
        let ms = 1_000_000;
        let mut r = EventRecord::new(
            0,
            "kill controller".into(),
            Action::Kill,
            Some("controller".into()),
            1000 * ms,
        );
        r.pid = Some(7);
        r.last_command_ns = Some(980 * ms);
        r.observe_truth(990 * ms, [0, 0]); // before the injection: ignored
        r.observe_truth(1010 * ms, [500, 500]);
        r.observe_truth(1070 * ms, [0, 0]);
        r.observe_truth(1080 * ms, [0, 0]);
        r.observe_new_instance("controller", 7, 1090 * ms); // same pid: not a restart
        r.observe_new_instance("estimator", 9, 1100 * ms);
        r.observe_new_instance("controller", 8, 1150 * ms);
        r.observe_truth(1400 * ms, [300, 310]);
        assert_eq!(r.tracks_stopped_ms, Some(90.0));
        assert_eq!(r.tracks_stopped_after_fault_ms, Some(70.0));
        assert_eq!(r.restarted_ms, Some(150.0));
        assert_eq!(r.resumed_ms, Some(400.0));
    }
}
