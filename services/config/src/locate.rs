//! Where the configuration directory is.
//!
//! On the robot the set is deployed with `STAIR_CONFIG_DIR=/etc/stair` (or `--config`); in a checkout
//! the `config/` directory of the workspace is found by walking up from the current directory, so
//! `cargo run`, tests and the tools all read the same files without flags.

use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;

use crate::{ConfigError, Validate};

/// Environment variable that overrides the configuration directory.
pub const CONFIG_DIR_ENV: &str = "STAIR_CONFIG_DIR";

/// A marker file that identifies a configuration directory when searching upwards.
const MARKER: &str = "robot.toml";

/// The directory holding the project's TOML files.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConfigDir {
    root: PathBuf,
}

impl ConfigDir {
    /// Use exactly this directory.
    pub fn at(root: impl Into<PathBuf>) -> Self {
        Self { root: root.into() }
    }

    /// `explicit` if given, else `$STAIR_CONFIG_DIR`, else the nearest `config/` above the current
    /// directory, else the workspace's own `config/` (known at build time).
    pub fn discover(explicit: Option<&Path>) -> Result<Self, ConfigError> {
        if let Some(p) = explicit {
            return Self::checked(p.to_path_buf());
        }
        if let Some(p) = std::env::var_os(CONFIG_DIR_ENV) {
            return Self::checked(PathBuf::from(p));
        }
        if let Ok(cwd) = std::env::current_dir() {
            for dir in cwd.ancestors() {
                let candidate = dir.join("config");
                if candidate.join(MARKER).is_file() {
                    return Ok(Self::at(candidate));
                }
            }
        }
        let built_in = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config");
        Self::checked(built_in)
    }

    fn checked(root: PathBuf) -> Result<Self, ConfigError> {
        if root.join(MARKER).is_file() {
            Ok(Self::at(root))
        } else {
            let marker = root.join(MARKER);
            Err(ConfigError::io(
                &marker,
                std::io::Error::new(
                    std::io::ErrorKind::NotFound,
                    format!(
                        "not a configuration directory (no {MARKER}); set {CONFIG_DIR_ENV} or pass --config"
                    ),
                ),
            ))
        }
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The path of `name` (relative to the directory).
    pub fn path(&self, name: &str) -> PathBuf {
        self.root.join(name)
    }

    /// Load and validate `name` (for example `"robot.toml"`).
    pub fn load<T: DeserializeOwned + Validate>(&self, name: &str) -> Result<T, ConfigError> {
        crate::load(&self.path(name))
    }
}
