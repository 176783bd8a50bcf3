//! The key expressions of a robot, `stair/<robot>/...`: the one place that spells them, for the
//! link that serves them and every client that reads them (`stairctl --remote`, the tests).

/// The first chunk of every key of the stack.
pub const ROOT: &str = "stair";

/// The keys of one robot.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RobotKeys {
    robot: String,
}

impl RobotKeys {
    /// The keys of `robot`, which must be a valid name ([`valid_robot_name`]).
    pub fn new(robot: &str) -> Self {
        Self {
            robot: robot.to_string(),
        }
    }

    pub fn robot(&self) -> &str {
        &self.robot
    }

    fn key(&self, rest: &str) -> String {
        format!("{ROOT}/{}/{rest}", self.robot)
    }

    /// The status object of `stairctl status --json`, published every status period and answered
    /// to queries.
    pub fn status(&self) -> String {
        self.key("status")
    }

    /// The merged latency percentiles of `stairctl latency --json`, published and queryable.
    pub fn latency(&self) -> String {
        self.key("latency")
    }

    /// One process's status row, at the heartbeat rate of the link.
    pub fn heartbeat(&self, process: &str) -> String {
        self.key(&format!("heartbeat/{process}"))
    }

    /// Every process's heartbeat key.
    pub fn heartbeats(&self) -> String {
        self.key("heartbeat/*")
    }

    /// The attitude estimate, at the link's reduced rate.
    pub fn attitude(&self) -> String {
        self.key("attitude")
    }

    /// Faults, restarts, state changes and permit changes, as they happen.
    pub fn events(&self) -> String {
        self.key("events")
    }

    /// The link's own counters (budget, refusals), with the status.
    pub fn link(&self) -> String {
        self.key("link")
    }

    /// An operator command (`stop`, `climb`), as a query: the reply is the supervisor's answer.
    pub fn command(&self, command: &str) -> String {
        self.key(&format!("command/{command}"))
    }

    /// Every command key, for the link's queryable.
    pub fn commands(&self) -> String {
        self.key("command/*")
    }

    /// Everything of this robot.
    pub fn all(&self) -> String {
        self.key("**")
    }

    /// The command named by a key of [`commands`](Self::commands).
    pub fn command_of<'a>(&self, key: &'a str) -> Option<&'a str> {
        key.strip_prefix(&self.key("command/"))
            .filter(|c| !c.is_empty() && !c.contains('/'))
    }
}

/// A robot name usable as one chunk of a key expression: 1 to 64 of `[A-Za-z0-9_.-]`, so no
/// wildcard, separator or verbatim marker can widen what it names.
pub fn valid_robot_name(name: &str) -> bool {
    (1..=64).contains(&name.len())
        && name
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'_' | b'-' | b'.'))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_are_under_the_robots_name() {
        let k = RobotKeys::new("rover-2");
        assert_eq!(k.status(), "stair/rover-2/status");
        assert_eq!(k.heartbeat("estimator"), "stair/rover-2/heartbeat/estimator");
        assert_eq!(k.command("stop"), "stair/rover-2/command/stop");
        assert_eq!(k.command_of("stair/rover-2/command/climb"), Some("climb"));
        assert_eq!(k.command_of("stair/rover-2/command/"), None);
        assert_eq!(k.command_of("stair/rover-2/command/a/b"), None);
        assert_eq!(k.command_of("stair/other/command/stop"), None);
    }

    #[test]
    fn names_that_would_widen_a_key_are_invalid() {
        for bad in ["", "a/b", "*", "**", "a*", "$*", "x?", "a#b", &"x".repeat(65)] {
            assert!(!valid_robot_name(bad), "{bad:?}");
        }
        for good in ["rover", "rover-2", "lab_robot.1"] {
            assert!(valid_robot_name(good), "{good:?}");
        }
    }
}
