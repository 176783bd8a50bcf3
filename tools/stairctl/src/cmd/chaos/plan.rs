//! A chaos plan: a timed schedule of process faults and simulator sensor faults, in TOML.
//!
//! ```toml
//! [[event]]
//! at_x_m = 1.2            # when the robot's progress up the flight passes 1.2 m (simulator only)
//! action = "kill"         # kill | stop | cont | sim_fault | restart_supervisor
//! service = "controller"
//!
//! [[event]]
//! at_s = 4.0              # 4 s after the plan's clock started (the robot's first motion in a climb)
//! action = "sim_fault"
//! device = "laser"        # laser | camera | tilt | gyro | drive-left | drive-right
//! fault = "dropout"       # dropout | garble | lose-bytes | stuck-axis | bias-step | clear
//!                         # (shm_types::SimFaultCode; which device has which: shm_types::SimFault)
//! duration_s = 0          # 0: until cleared
//! ```

use serde::Deserialize;
use shm_types::SimFaultCode;
use stair_config::{Validate, Validator};

use crate::cmd::fault::Fault;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChaosPlan {
    #[serde(rename = "event", default)]
    pub events: Vec<PlannedEvent>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Action {
    /// SIGKILL the service.
    Kill,
    /// SIGSTOP the service (it hangs).
    Stop,
    /// SIGCONT a stopped service.
    Cont,
    /// A sensor or device fault the simulator injects.
    SimFault,
    /// Start a supervisor again (after one was killed); it adopts the running set.
    RestartSupervisor,
}

impl Action {
    pub fn signal(self) -> Option<Fault> {
        match self {
            Action::Kill => Some(Fault::Kill),
            Action::Stop => Some(Fault::Stop),
            Action::Cont => Some(Fault::Cont),
            Action::SimFault | Action::RestartSupervisor => None,
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannedEvent {
    /// Seconds after the plan's clock started.
    pub at_s: Option<f64>,
    /// When the robot's position up the flight (truth x, m, from the foot of the first riser)
    /// passes this.
    pub at_x_m: Option<f64>,
    pub action: Action,
    /// The process (kill, stop, cont): a name of processes.toml, or "supervisor".
    pub service: Option<String>,
    /// The simulated device (sim_fault).
    pub device: Option<String>,
    /// The simulator's fault (sim_fault).
    pub fault: Option<String>,
    /// How long a simulator fault lasts, s (0 or absent: until cleared).
    #[serde(default)]
    pub duration_s: f64,
    /// Garble or loss probability, bias step in rad/s (where the fault has a magnitude).
    #[serde(default)]
    pub magnitude: f64,
    /// Gyro axis 0..2 (stuck axis, bias step).
    #[serde(default)]
    pub axis: u8,
}

impl PlannedEvent {
    /// What the event does, for logs and the summary.
    pub fn describe(&self) -> String {
        match self.action {
            Action::SimFault => format!(
                "sim_fault {} {}",
                self.device.as_deref().unwrap_or("?"),
                self.fault.as_deref().unwrap_or("?")
            ),
            Action::RestartSupervisor => "restart_supervisor".into(),
            a => format!("{a:?} {}", self.service.as_deref().unwrap_or("?")).to_lowercase(),
        }
    }
}

impl Validate for PlannedEvent {
    fn validate(&self, v: &mut Validator) {
        v.ensure(
            "at_s",
            self.at_s.is_some() != self.at_x_m.is_some(),
            "give exactly one of at_s and at_x_m",
        );
        if let Some(t) = self.at_s {
            v.range("at_s", t, 0.0, 3600.0);
        }
        if let Some(x) = self.at_x_m {
            v.range("at_x_m", x, -10.0, 100.0);
        }
        match self.action {
            Action::Kill | Action::Stop | Action::Cont => v.ensure(
                "service",
                self.service.is_some(),
                "required for kill, stop and cont",
            ),
            Action::SimFault => {
                v.ensure("device", self.device.is_some(), "required for sim_fault");
                v.ensure(
                    "fault",
                    self.fault
                        .as_deref()
                        .is_some_and(|f| SimFaultCode::from_name(f).is_some()),
                    format!(
                        "required for sim_fault, one of {}",
                        SimFaultCode::NAMES.map(|(_, n)| n).join(", ")
                    ),
                );
            }
            Action::RestartSupervisor => {}
        }
        v.range("duration_s", self.duration_s, 0.0, 3600.0);
        v.range_int("axis", self.axis, 0, 2);
    }
}

impl Validate for ChaosPlan {
    fn validate(&self, v: &mut Validator) {
        v.each("event", &self.events);
    }
}

/// The plan's events, each fired once when due.
#[derive(Debug)]
pub struct Schedule {
    events: Vec<(PlannedEvent, bool)>,
}

impl Schedule {
    pub fn new(plan: ChaosPlan) -> Self {
        Self {
            events: plan.events.into_iter().map(|e| (e, false)).collect(),
        }
    }

    /// The events due at `elapsed_s` on the plan's clock (None: not started) with the robot at
    /// `x_m` (None: no truth), each returned once, in plan order.
    pub fn due(&mut self, elapsed_s: Option<f64>, x_m: Option<f64>) -> Vec<(usize, PlannedEvent)> {
        let mut out = Vec::new();
        for (i, (e, fired)) in self.events.iter_mut().enumerate() {
            let due = match (e.at_s, e.at_x_m) {
                (Some(t), _) => elapsed_s.is_some_and(|now| now >= t),
                (None, Some(x)) => x_m.is_some_and(|now| now >= x),
                (None, None) => false,
            };
            if due && !*fired {
                *fired = true;
                out.push((i, e.clone()));
            }
        }
        out
    }

    pub fn finished(&self) -> bool {
        self.events.iter().all(|(_, fired)| *fired)
    }

    pub fn len(&self) -> usize {
        self.events.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan(text: &str) -> Result<ChaosPlan, stair_config::ConfigError> {
        stair_config::parse(std::path::Path::new("plan.toml"), text)
    }

    #[test]
    fn events_fire_once_when_due_by_time_or_position() {
        let p = plan(
            "[[event]]\nat_s = 1.0\naction = \"kill\"\nservice = \"controller\"\n\
             [[event]]\nat_x_m = 0.5\naction = \"stop\"\nservice = \"estimator\"\n",
        )
        .unwrap();
        let mut s = Schedule::new(p);
        assert!(s.due(None, None).is_empty());
        assert!(s.due(Some(0.5), Some(0.2)).is_empty());
        let d = s.due(Some(1.0), Some(0.2));
        assert_eq!(d.len(), 1);
        assert_eq!(d[0].0, 0);
        assert!(s.due(Some(2.0), Some(0.4)).is_empty());
        assert_eq!(s.due(Some(2.0), Some(0.6))[0].0, 1);
        assert!(s.finished());
    }

    #[test]
    fn a_plan_with_a_mistake_is_refused_naming_the_key() {
        let e = plan("[[event]]\nat_s = 1.0\nat_x_m = 2.0\naction = \"kill\"\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("at_s"), "{e}");
        assert!(e.contains("service"), "{e}");
        let e = plan("[[event]]\nat_s = 1.0\naction = \"sim_fault\"\ndevice = \"laser\"\nfault = \"melt\"\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("fault"), "{e}");
        assert!(plan("[[event]]\nat_s = 1.0\naction = \"explode\"\n").is_err());
    }
}
