//! Typed configuration for every process and tool of the stair-climbing stack.
//!
//! One TOML file per concern lives in the project's `config/` directory (or wherever
//! `STAIR_CONFIG_DIR` points on a robot). Each file deserialises into a typed struct that rejects
//! unknown keys (`#[serde(deny_unknown_fields)]`) and then checks its ranges through [`Validate`].
//! Whatever goes wrong, the error names the file, the dotted key and the reason, because the person
//! reading it is usually standing next to a robot that refused to start.
//!
//! Library crates (perception, estimator, controller, simulator) own their parameter structs and
//! implement [`Validate`] for them; this crate owns only the loader and the types several crates share.

mod error;
mod extends;
pub mod ipc;
pub mod locate;
pub mod processes;
pub mod robot;
mod validate;

use std::path::Path;

use serde::de::DeserializeOwned;

pub use error::ConfigError;
pub use extends::EXTENDS_KEY;
pub use locate::ConfigDir;
pub use validate::{Validate, Validator, Violation, check};

/// Parse `text` (the contents of `file`) into `T` and validate it.
///
/// `file` names the source in errors, so tests can check parsing without a disk; a file that
/// `extends` another (see [`EXTENDS_KEY`]) has its base read relative to `file`.
pub fn parse<T: DeserializeOwned + Validate>(file: &Path, text: &str) -> Result<T, ConfigError> {
    let merged = extends::resolve(file, text)?;
    let text = merged.as_deref().unwrap_or(text);
    let deserializer = toml::de::Deserializer::parse(text).map_err(|e| ConfigError::syntax(file, &e))?;
    let value: T =
        serde_path_to_error::deserialize(deserializer).map_err(|e| ConfigError::from_serde(file, e))?;
    let violations = check(&value);
    if violations.is_empty() {
        Ok(value)
    } else {
        Err(ConfigError::invalid(file, violations))
    }
}

/// The text of the TOML file at `path` with its `extends` chain merged in ([`EXTENDS_KEY`]): what a
/// loader of that file reads. A file that extends nothing is returned as written.
pub fn resolved_text(path: &Path) -> Result<String, ConfigError> {
    let text = std::fs::read_to_string(path).map_err(|e| ConfigError::io(path, e))?;
    Ok(extends::resolve(path, &text)?.unwrap_or(text))
}

/// Read, parse and validate the TOML file at `path`.
pub fn load<T: DeserializeOwned + Validate>(path: &Path) -> Result<T, ConfigError> {
    let text = std::fs::read_to_string(path).map_err(|e| ConfigError::io(path, e))?;
    parse(path, &text)
}
