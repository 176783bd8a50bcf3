//! Where the configuration directory is.
//!
//! In order: `--config DIR`, `$STAIR_CONFIG_DIR`, the nearest `config/` above the current directory
//! (a checkout: `cargo run`, tests and the tools read the same files without flags), then
//! [`DEPLOYED_DIR`], where a deployed robot keeps its configuration. A directory given explicitly
//! (flag or environment) is the only one tried: a typo there must not silently read another set of
//! files. Nothing falls back to the build machine's source tree: a deployed binary never reads a
//! developer's checkout. Where none is found, the error names every place looked.

use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;

use crate::{ConfigError, Validate};

/// Environment variable that overrides the configuration directory.
pub const CONFIG_DIR_ENV: &str = "STAIR_CONFIG_DIR";

/// The configuration directory of a deployed robot (deploy/: the units set nothing else).
pub const DEPLOYED_DIR: &str = "/etc/stair";

/// A marker file that identifies a configuration directory when searching upwards.
const MARKER: &str = "robot.toml";

/// The subdirectory that holds the profiles' overlays (`profiles/<name>/<file>.toml`).
pub const PROFILES_DIR: &str = "profiles";

/// The directory holding the project's TOML files.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConfigDir {
    root: PathBuf,
}

/// Where [`ConfigDir::discover`] looks: the inputs of the search, so it can be tested without
/// touching the process's environment.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Search<'a> {
    /// `--config`.
    pub explicit: Option<&'a Path>,
    /// `$STAIR_CONFIG_DIR`.
    pub env: Option<PathBuf>,
    /// The current directory (`None`: unknown).
    pub cwd: Option<PathBuf>,
    /// The deployed default, [`DEPLOYED_DIR`].
    pub deployed: PathBuf,
}

impl Search<'_> {
    /// Every directory tried, in order, and the one found.
    pub fn run(&self) -> Result<ConfigDir, ConfigError> {
        if let Some(p) = self.explicit {
            return ConfigDir::checked(p.to_path_buf(), "--config");
        }
        if let Some(p) = &self.env {
            return ConfigDir::checked(p.clone(), CONFIG_DIR_ENV);
        }
        let mut looked = Vec::new();
        let upwards = self
            .cwd
            .iter()
            .flat_map(|c| c.ancestors().map(|d| d.join("config")));
        for candidate in upwards.chain([self.deployed.clone()]) {
            if candidate.join(MARKER).is_file() {
                return Ok(ConfigDir::at(candidate));
            }
            looked.push(candidate);
        }
        Err(ConfigError::not_found(looked))
    }
}

impl ConfigDir {
    /// Use exactly this directory.
    pub fn at(root: impl Into<PathBuf>) -> Self {
        Self { root: root.into() }
    }

    /// `explicit` (`--config`) if given, else `$STAIR_CONFIG_DIR`, else the nearest `config/` above
    /// the current directory, else [`DEPLOYED_DIR`].
    pub fn discover(explicit: Option<&Path>) -> Result<Self, ConfigError> {
        Search {
            explicit,
            env: std::env::var_os(CONFIG_DIR_ENV).map(PathBuf::from),
            cwd: std::env::current_dir().ok(),
            deployed: PathBuf::from(DEPLOYED_DIR),
        }
        .run()
    }

    /// `root`, given by `given_by`, if it is a configuration directory; else why not, in one line.
    fn checked(root: PathBuf, given_by: &str) -> Result<Self, ConfigError> {
        if root.join(MARKER).is_file() {
            return Ok(Self::at(root));
        }
        let reason = if !root.exists() {
            format!("no such directory (given by {given_by})")
        } else if !root.is_dir() {
            format!("not a directory (given by {given_by})")
        } else {
            format!("not a configuration directory: no {MARKER} (given by {given_by})")
        };
        Err(ConfigError::io(
            &root,
            std::io::Error::new(std::io::ErrorKind::NotFound, reason),
        ))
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

    /// The file `name` as profile `profile` has it: `profiles/<profile>/<name>` when the profile
    /// overlays that file (usually `extends`-ing the base one), else the base `name` itself.
    ///
    /// A profile (`paper`, `baseline`, `beyond`) is a set of such overlays on the owning crates'
    /// files: the one vocabulary `stairctl climb --algorithm` stages for the process set and
    /// `stairctl eval` loads for the fast-mode harness.
    pub fn profile_path(&self, profile: &str, name: &str) -> PathBuf {
        let overlay = self.root.join(PROFILES_DIR).join(profile).join(name);
        if overlay.is_file() {
            overlay
        } else {
            self.path(name)
        }
    }

    /// Load and validate `name` as profile `profile` has it ([`ConfigDir::profile_path`]).
    pub fn load_profile<T: DeserializeOwned + Validate>(
        &self,
        profile: &str,
        name: &str,
    ) -> Result<T, ConfigError> {
        crate::load(&self.profile_path(profile, name))
    }

    /// The profiles this directory defines (the names of `profiles/`' subdirectories), sorted.
    pub fn profiles(&self) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(self.root.join(PROFILES_DIR))
            .into_iter()
            .flatten()
            .flatten()
            .filter(|e| e.file_type().is_ok_and(|t| t.is_dir()))
            .filter_map(|e| e.file_name().into_string().ok())
            .collect();
        names.sort();
        names
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config_in(dir: &Path) -> PathBuf {
        let c = dir.join("config");
        std::fs::create_dir_all(&c).unwrap();
        std::fs::write(c.join(MARKER), "").unwrap();
        c
    }

    fn search<'a>(explicit: Option<&'a Path>, env: Option<&Path>, cwd: &Path, deployed: &Path) -> Search<'a> {
        Search {
            explicit,
            env: env.map(Path::to_path_buf),
            cwd: Some(cwd.to_path_buf()),
            deployed: deployed.to_path_buf(),
        }
    }

    #[test]
    fn the_order_is_flag_environment_nearest_then_deployed() {
        let t = tempfile::tempdir().unwrap();
        let (flag, env, deployed) = (
            config_in(&t.path().join("f")),
            config_in(&t.path().join("e")),
            config_in(&t.path().join("etc")),
        );
        let near = config_in(&t.path().join("repo"));
        let cwd = t.path().join("repo/a/b");
        std::fs::create_dir_all(&cwd).unwrap();
        let found = |s: Search<'_>| s.run().unwrap().root().to_path_buf();
        assert_eq!(found(search(Some(&flag), Some(&env), &cwd, &deployed)), flag);
        assert_eq!(found(search(None, Some(&env), &cwd, &deployed)), env);
        assert_eq!(found(search(None, None, &cwd, &deployed)), near);
        assert_eq!(found(search(None, None, t.path(), &deployed)), deployed);
    }

    #[test]
    fn an_explicit_directory_is_the_only_one_tried() {
        let t = tempfile::tempdir().unwrap();
        let near = config_in(t.path());
        let missing = t.path().join("typo");
        let e = search(Some(&missing), None, t.path(), &near).run().unwrap_err();
        let line = e.to_string();
        assert!(
            line.contains("typo") && line.contains("no such directory (given by --config)"),
            "{line}"
        );
        let e = search(None, Some(t.path()), t.path(), &near).run().unwrap_err();
        let line = e.to_string();
        assert!(
            line.contains("no robot.toml (given by STAIR_CONFIG_DIR)"),
            "{line}"
        );
        assert_eq!(line.lines().count(), 1);
    }

    #[test]
    fn nothing_found_names_every_place_looked() {
        let t = tempfile::tempdir().unwrap();
        let cwd = t.path().join("x/y");
        std::fs::create_dir_all(&cwd).unwrap();
        let deployed = t.path().join("etc-stair");
        let e = search(None, None, &cwd, &deployed).run().unwrap_err();
        let line = e.to_string();
        assert_eq!(line.lines().count(), 1, "{line}");
        for place in [
            cwd.join("config"),
            t.path().join("x/config"),
            PathBuf::from("/config"),
            deployed,
        ] {
            assert!(line.contains(&place.display().to_string()), "{place:?} in {line}");
        }
        assert!(
            line.contains("--config") && line.contains(CONFIG_DIR_ENV),
            "{line}"
        );
    }
}
