use std::fmt;
use std::path::{Path, PathBuf};

use crate::Violation;

/// A configuration that could not be used, with the file, the key and the reason.
///
/// `Display` prints one line per problem as `FILE: KEY: REASON`, the form editors and CI logs link.
#[derive(Debug, thiserror::Error)]
pub struct ConfigError {
    pub file: PathBuf,
    pub kind: ConfigErrorKind,
}

#[derive(Debug)]
pub enum ConfigErrorKind {
    /// The file could not be read.
    Io(std::io::Error),
    /// Not valid TOML at all.
    Syntax { reason: String },
    /// Valid TOML, but a key is unknown, missing or of the wrong type.
    Schema { key: String, reason: String },
    /// Well-formed, but values are out of range or inconsistent.
    Invalid(Vec<Violation>),
    /// No configuration directory in any of these places.
    NotFound { looked: Vec<PathBuf> },
}

impl ConfigError {
    pub fn io(file: &Path, e: std::io::Error) -> Self {
        Self {
            file: file.to_path_buf(),
            kind: ConfigErrorKind::Io(e),
        }
    }

    pub(crate) fn syntax(file: &Path, e: &toml::de::Error) -> Self {
        Self {
            file: file.to_path_buf(),
            kind: ConfigErrorKind::Syntax {
                reason: one_line(e.message()),
            },
        }
    }

    pub(crate) fn from_serde(file: &Path, e: serde_path_to_error::Error<toml::de::Error>) -> Self {
        let path = e.path().to_string();
        let inner = e.into_inner();
        let reason = one_line(inner.message());
        // serde_path_to_error already ends the path with an unknown key; a missing key is reported at
        // the table that lacks it, with its name only in the reason: name it in the key too.
        let missing = reason
            .strip_prefix("missing field `")
            .and_then(|r| r.split('`').next())
            .filter(|name| !name.is_empty());
        let root = path.is_empty() || path == ".";
        let key = match (root, missing) {
            (true, Some(name)) => name.to_string(),
            (false, Some(name)) => format!("{path}.{name}"),
            (true, None) => ".".to_string(),
            (false, None) => path,
        };
        Self {
            file: file.to_path_buf(),
            kind: ConfigErrorKind::Schema { key, reason },
        }
    }

    pub(crate) fn schema(file: &Path, key: &str, reason: &str) -> Self {
        Self {
            file: file.to_path_buf(),
            kind: ConfigErrorKind::Schema {
                key: key.to_string(),
                reason: reason.to_string(),
            },
        }
    }

    pub(crate) fn not_found(looked: Vec<PathBuf>) -> Self {
        Self {
            file: PathBuf::new(),
            kind: ConfigErrorKind::NotFound { looked },
        }
    }

    /// A file whose values are refused, for checks made outside [`crate::parse`] (a file another one
    /// names, such as a credentials file).
    pub fn invalid(file: &Path, violations: Vec<Violation>) -> Self {
        Self {
            file: file.to_path_buf(),
            kind: ConfigErrorKind::Invalid(violations),
        }
    }

    /// Every (key, reason) pair this error reports; I/O and syntax errors report the key ".".
    pub fn problems(&self) -> Vec<(String, String)> {
        match &self.kind {
            ConfigErrorKind::Io(e) => vec![(".".into(), e.to_string())],
            ConfigErrorKind::Syntax { reason } => vec![(".".into(), reason.clone())],
            ConfigErrorKind::Schema { key, reason } => vec![(key.clone(), reason.clone())],
            ConfigErrorKind::Invalid(v) => v.iter().map(|v| (v.key.clone(), v.reason.clone())).collect(),
            ConfigErrorKind::NotFound { .. } => vec![(".".into(), self.to_string())],
        }
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let ConfigErrorKind::NotFound { looked } = &self.kind {
            let places: Vec<String> = looked.iter().map(|p| p.display().to_string()).collect();
            return write!(
                f,
                "no configuration directory (one with robot.toml) in {}; pass --config DIR or set {}",
                places.join(", "),
                crate::locate::CONFIG_DIR_ENV
            );
        }
        let file = self.file.display();
        for (i, (key, reason)) in self.problems().iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{file}: {key}: {reason}")?;
        }
        Ok(())
    }
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}
