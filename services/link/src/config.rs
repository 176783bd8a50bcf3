//! The link's settings (`config/link.toml`).

use std::path::PathBuf;

use serde::Deserialize;
use stair_config::{Validate, Validator};

use crate::keys::valid_robot_name;

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkConfig {
    /// The robot's name, the `<robot>` of `stair/<robot>/...`; empty: the host name.
    pub robot: String,
    /// Zenoh endpoints the link listens on (a robot sets its own address).
    pub listen: Vec<String>,
    /// Zenoh's user-password dictionary (`user:password` lines) of the clients allowed in,
    /// relative to the configuration directory. Required: the link never serves anyone
    /// unauthenticated, and a missing file stops it with an error naming the path.
    pub credentials_file: PathBuf,
    /// What the link may send per second, bytes of payload; what does not fit is dropped
    /// (attitude first, then heartbeats and latency; events and the status last) and counted.
    pub budget_bytes_per_s: u64,
    /// The status object is published this often (and answered to queries at any time).
    pub status_period_ms: u64,
    /// Each process's heartbeat row at most this often.
    pub heartbeat_hz: f64,
    /// The attitude estimate at most this often.
    pub attitude_hz: f64,
    /// The merged latency percentiles this often.
    pub latency_period_ms: u64,
    /// An operator command the supervisor has not answered within this long is answered as
    /// timed out (the supervisor may be down: nothing then drives the robot anyway).
    pub command_timeout_ms: u64,
}

impl LinkConfig {
    /// The robot's name: `robot`, or the host name when it is empty.
    pub fn robot_name(&self) -> String {
        if !self.robot.is_empty() {
            return self.robot.clone();
        }
        std::fs::read_to_string("/proc/sys/kernel/hostname")
            .map(|h| h.trim().to_string())
            .ok()
            .filter(|h| valid_robot_name(h))
            .unwrap_or_else(|| "robot".to_string())
    }
}

impl Validate for LinkConfig {
    fn validate(&self, v: &mut Validator) {
        v.ensure(
            "robot",
            self.robot.is_empty() || valid_robot_name(&self.robot),
            format!(
                "{:?} must be empty (the host name) or 1 to 64 characters of [A-Za-z0-9_.-]",
                self.robot
            ),
        );
        v.ensure("listen", !self.listen.is_empty(), "needs at least one endpoint");
        for (i, e) in self.listen.iter().enumerate() {
            v.ensure(
                &format!("listen[{i}]"),
                e.starts_with("tcp/") && e.rsplit_once(':').is_some_and(|(_, p)| p.parse::<u16>().is_ok()),
                format!("{e:?} must be a Zenoh TCP endpoint tcp/HOST:PORT (the link is built with TCP only)"),
            );
        }
        v.ensure(
            "credentials_file",
            !self.credentials_file.as_os_str().is_empty(),
            "must name the user-password dictionary",
        );
        v.range_int("budget_bytes_per_s", self.budget_bytes_per_s, 1_024, 100_000_000);
        v.range_int("status_period_ms", self.status_period_ms, 100, 60_000);
        v.range("heartbeat_hz", self.heartbeat_hz, 0.1, 50.0);
        v.range("attitude_hz", self.attitude_hz, 0.1, 200.0);
        v.range_int("latency_period_ms", self.latency_period_ms, 200, 600_000);
        v.range_int("command_timeout_ms", self.command_timeout_ms, 50, 60_000);
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;

    const FILE: &str = include_str!("../../../config/link.toml");

    #[test]
    fn the_shipped_file_is_valid() {
        let c: LinkConfig = stair_config::parse(Path::new("link.toml"), FILE).unwrap();
        assert_eq!(c.listen, ["tcp/127.0.0.1:7447"]);
        assert!(stair_config::parse::<LinkConfig>(Path::new("link.toml"), FILE).is_ok());
    }

    #[test]
    fn errors_name_the_key() {
        let bad = FILE.replace("robot = \"\"", "robot = \"a/*\"");
        let e = stair_config::parse::<LinkConfig>(Path::new("link.toml"), &bad).unwrap_err();
        assert!(e.to_string().contains("robot"), "{e}");
        let bad = FILE.replace("tcp/127.0.0.1:7447", "udp/127.0.0.1:7447");
        let e = stair_config::parse::<LinkConfig>(Path::new("link.toml"), &bad).unwrap_err();
        assert!(e.to_string().contains("listen[0]"), "{e}");
        let bad = format!("{FILE}\nsurprise = 1\n");
        assert!(stair_config::parse::<LinkConfig>(Path::new("link.toml"), &bad).is_err());
    }
}
