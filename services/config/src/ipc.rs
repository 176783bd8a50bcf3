//! iceoryx2 settings (`config/ipc.toml`).
//!
//! The project keeps its own small, validated file instead of an `iceoryx2.toml`: iceoryx2 itself
//! would pick up `$PWD/config/iceoryx2.toml` implicitly, and an implicit config is the last thing a
//! realtime system wants. The runtime applies these values onto iceoryx2's defaults explicitly.

use serde::Deserialize;

use crate::{ConfigDir, ConfigError, Validate, Validator, Violation};

/// Environment variable that replaces `prefix`, so every test and CI run gets its own namespace.
pub const PREFIX_ENV: &str = "STAIR_IPC_PREFIX";

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IpcConfig {
    /// Prefix of every shared-memory object and socket; processes see each other only under the same one.
    pub prefix: String,
    /// Directory for iceoryx2's node, service and lock files.
    pub root_path: String,
    /// How long opening a service waits for a concurrent creator to finish.
    pub creation_timeout_ms: u64,
    /// Remove the resources of dead nodes when a node is created or dropped.
    pub cleanup_dead_nodes: bool,
}

impl IpcConfig {
    /// `ipc.toml` of `dir`, with `$STAIR_IPC_PREFIX` replacing the prefix when it is set: what every
    /// process of a set uses, so one variable moves the whole set into another namespace.
    pub fn load(dir: &ConfigDir) -> Result<Self, ConfigError> {
        let mut ipc: Self = dir.load("ipc.toml")?;
        if let Ok(prefix) = std::env::var(PREFIX_ENV) {
            if !prefix_is_valid(&prefix) {
                return Err(ConfigError::invalid(
                    std::path::Path::new(&format!("${PREFIX_ENV}")),
                    vec![Violation {
                        key: PREFIX_ENV.into(),
                        reason: format!("{prefix:?} must be 1 to 32 characters of [A-Za-z0-9_-]"),
                    }],
                ));
            }
            ipc.prefix = prefix;
        }
        Ok(ipc)
    }
}

/// iceoryx2 file names are limited to 255 bytes and a safe character set; keep prefixes short and plain.
pub fn prefix_is_valid(prefix: &str) -> bool {
    !prefix.is_empty()
        && prefix.len() <= 32
        && prefix
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
}

impl Validate for IpcConfig {
    fn validate(&self, v: &mut Validator) {
        v.ensure(
            "prefix",
            prefix_is_valid(&self.prefix),
            format!("{:?} must be 1 to 32 characters of [A-Za-z0-9_-]", self.prefix),
        );
        v.ensure(
            "root_path",
            self.root_path.starts_with('/') && self.root_path.ends_with('/'),
            format!(
                "{:?} must be an absolute directory path ending in '/'",
                self.root_path
            ),
        );
        v.range_int("creation_timeout_ms", self.creation_timeout_ms, 1, 60_000);
    }
}
