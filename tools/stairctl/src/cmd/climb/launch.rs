//! Starting and stopping what a simulated climb runs: the simulator (the world, outside the set) and
//! the supervisor (which starts the set), in a namespace and with a configuration of the run's own.
//!
//! The run's configuration is a copy of the configuration directory in the run directory, with the
//! chosen algorithm's profile written into it: the run records exactly what it ran with, and a rerun
//! with `STAIR_CONFIG_DIR=RUN/config` repeats it.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::Context;
use stair_config::ConfigDir;
use stair_config::ipc::PREFIX_ENV;
use stair_runtime::clock;

/// The algorithm a climb runs: one of the profiles of `config/profiles/`, the same ones
/// `stairctl eval` scores.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ClimbAlgorithm {
    /// The paper's new algorithm as published (sections 3 to 6).
    Paper,
    /// The paper's previous algorithm (its reference [3]), the baseline of Table 1.
    Baseline,
    /// What this implementation adds: every frame, headings at their own time, the landing
    /// slow-down, the roll fitted on the nosings, a faster climb.
    Beyond,
}

impl ClimbAlgorithm {
    /// The profile's name (its directory under `config/profiles/`).
    pub fn profile(self) -> &'static str {
        match self {
            Self::Paper => "paper",
            Self::Baseline => "baseline",
            Self::Beyond => "beyond",
        }
    }
}

/// Copy the configuration directory (its TOML files, `scenarios/` and `profiles/`) into
/// `run_dir/config`, with `algorithm`'s profile written over the files it overlays (each merged
/// with the base file it extends, so the run's configuration is flat and says what ran).
pub fn stage_config(
    source: &ConfigDir,
    run_dir: &Path,
    algorithm: ClimbAlgorithm,
) -> anyhow::Result<ConfigDir> {
    let target = run_dir.join("config");
    copy_toml_tree(source.root(), &target)?;
    let staged = ConfigDir::at(target);
    let profile = algorithm.profile();
    let overlays = source
        .root()
        .join(stair_config::locate::PROFILES_DIR)
        .join(profile);
    let entries = std::fs::read_dir(&overlays)
        .with_context(|| format!("profile {profile}: reading {}", overlays.display()))?;
    for entry in entries {
        let path = entry?.path();
        let Some(name) = path
            .file_name()
            .filter(|_| path.extension().is_some_and(|e| e == "toml"))
        else {
            continue;
        };
        let merged = stair_config::resolved_text(&path)?;
        let header = format!(
            "# stairctl climb --algorithm {profile}: {} merged over its base (config/profiles/{profile}/)\n",
            name.to_string_lossy()
        );
        let out = staged.root().join(name);
        std::fs::write(&out, header + &merged).with_context(|| format!("writing {}", out.display()))?;
    }
    // The copy must load as the original does (each process checks its own files when it starts;
    // the supervisor's set is checked here, before anything runs).
    staged.load::<stair_config::processes::ProcessSet>("processes.toml")?;
    Ok(staged)
}

/// Set `key` (in `[table]`, or at the top level for `None`) of `file` in a staged configuration to
/// the string `value`, keeping the file's comments and layout, and mark the line as set by climb.
///
/// Only an existing key is replaced: a misspelt key or table is an error here rather than a file
/// the process would refuse later (every configuration file denies unknown keys).
pub fn patch_staged_key(
    staged: &ConfigDir,
    file: &str,
    table: Option<&str>,
    key: &str,
    value: &str,
) -> anyhow::Result<()> {
    let path = staged.root().join(file);
    let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let mut doc: toml_edit::DocumentMut = text
        .parse()
        .with_context(|| format!("{}: not TOML", path.display()))?;
    let where_ = table.map_or_else(|| key.to_string(), |t| format!("{t}.{key}"));
    let parent = match table {
        Some(t) => doc
            .get_mut(t)
            .and_then(toml_edit::Item::as_table_like_mut)
            .with_context(|| format!("{}: no table [{t}]", path.display()))?,
        None => doc.as_table_mut() as &mut dyn toml_edit::TableLike,
    };
    let item = parent
        .get_mut(key)
        .with_context(|| format!("{}: no key {where_} to set", path.display()))?;
    let mut new = toml_edit::Value::from(value);
    new.decor_mut().set_suffix("    # set by stairctl climb");
    *item = toml_edit::Item::Value(new);
    std::fs::write(&path, doc.to_string()).with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

fn copy_toml_tree(from: &Path, to: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(to).with_context(|| format!("creating {}", to.display()))?;
    for entry in std::fs::read_dir(from).with_context(|| format!("reading {}", from.display()))? {
        let entry = entry?;
        let path = entry.path();
        if entry.file_type()?.is_dir() {
            copy_toml_tree(&path, &to.join(entry.file_name()))?;
        } else if path.extension().is_some_and(|e| e == "toml") {
            std::fs::copy(&path, to.join(entry.file_name()))
                .with_context(|| format!("copying {}", path.display()))?;
        }
    }
    Ok(())
}

/// An executable of the stack: `$ENV` if set, else beside stairctl, else on PATH.
pub fn sibling_executable(name: &str, env: &str) -> Option<PathBuf> {
    if let Some(p) = std::env::var_os(env) {
        return Some(PathBuf::from(p));
    }
    let beside = std::env::current_exe()
        .ok()
        .and_then(|e| e.parent().map(|d| d.join(name)));
    let on_path = std::env::var_os("PATH")
        .map(|p| {
            std::env::split_paths(&p)
                .map(|d| d.join(name))
                .collect::<Vec<_>>()
        })
        .unwrap_or_default();
    beside
        .into_iter()
        .chain(on_path)
        .find(|p| p.metadata().is_ok_and(|m| m.is_file()))
}

fn executable(name: &str, env: &str) -> anyhow::Result<PathBuf> {
    sibling_executable(name, env).with_context(|| {
        format!(
            "the {name} executable was found neither beside stairctl nor on PATH \
             (build it with `cargo build --release --workspace`, or set {env})"
        )
    })
}

/// The simulator's core and SCHED_FIFO priority: it stands in for the hardware, whose clocks no
/// software delays, so it runs above every process of the set (processes.toml: 50 to 80), on the
/// core of perception and the serial lines rather than the hot chain's. Unpinned at the normal
/// priority it delivered gyro samples up to 12 ms late under load, and the controller's period
/// jitter measured the simulator instead of the set.
const SIMULATOR_CORE: usize = 0;
const SIMULATOR_PRIORITY: u8 = 85;

/// What the run starts, in start order.
#[derive(Debug)]
pub struct Launched {
    pub simulator: Child,
    pub supervisor: Child,
    log_dir: PathBuf,
}

/// What to start the simulator with.
#[derive(Debug, Clone)]
pub struct SimulatorArgs {
    pub seed: u64,
    pub scenario: Option<PathBuf>,
    pub max_time_s: Option<f64>,
    /// `stairsim --camera-output`: the V4L2 capture node whose looping output gets the frames.
    pub camera_output: Option<PathBuf>,
    /// `stairsim --can`: the kernel CAN interface the simulated gyro board and drives sit on.
    pub can: Option<String>,
}

impl Launched {
    /// Start the simulator, then the supervisor (which starts the set). Both run in `prefix` with
    /// `config`; their logs go to `run_dir/logs/`. The simulator writes its metrics and truth into
    /// `run_dir`.
    pub fn start(
        config: &ConfigDir,
        prefix: &str,
        run_dir: &Path,
        sim: &SimulatorArgs,
    ) -> anyhow::Result<Self> {
        let log_dir = run_dir.join("logs");
        std::fs::create_dir_all(&log_dir)?;
        let log = |name: &str| -> anyhow::Result<Stdio> {
            let path = log_dir.join(format!("{name}.log"));
            Ok(std::fs::File::create(&path)
                .with_context(|| format!("creating {}", path.display()))?
                .into())
        };
        let env = |c: &mut Command| {
            c.env(PREFIX_ENV, prefix)
                .env("STAIR_CONFIG_DIR", config.root())
                .env(stair_runtime::LOG_ENV, run_log_filter())
                .env("STAIR_SIM", "1")
                .envs(clock::child_env())
                .stdin(Stdio::null());
        };
        let mut s = Command::new(executable("stairsim", "STAIR_SIMULATOR")?);
        env(&mut s);
        s.arg("--seed")
            .arg(sim.seed.to_string())
            .arg("--metrics")
            .arg(run_dir.join("sim_metrics.json"))
            .arg("--truth-csv")
            .arg(run_dir.join("truth.csv"))
            .arg("--core")
            .arg(SIMULATOR_CORE.to_string())
            .arg("--priority")
            .arg(SIMULATOR_PRIORITY.to_string())
            .stdout(log("stairsim")?)
            .stderr(log("stairsim.err")?);
        if let Some(p) = &sim.scenario {
            s.arg("--scenario").arg(p);
        }
        if let Some(t) = sim.max_time_s {
            s.arg("--max-time-s").arg(t.to_string());
        }
        if let Some(interface) = &sim.can {
            s.arg("--can").arg(interface);
        }
        if let Some(node) = &sim.camera_output {
            s.arg("--camera-output").arg(node);
        }
        let simulator = s.spawn().context("starting the simulator")?;
        let mut v = Command::new(executable("supervisor", "STAIR_SUPERVISOR")?);
        env(&mut v);
        v.arg("--sim")
            .stdout(log("supervisor")?)
            .stderr(log("supervisor.err")?);
        let supervisor = match v.spawn() {
            Ok(c) => c,
            Err(e) => {
                let mut simulator = simulator;
                let _ = simulator.kill();
                let _ = simulator.wait();
                return Err(e).context("starting the supervisor");
            }
        };
        Ok(Self {
            simulator,
            supervisor,
            log_dir,
        })
    }

    pub fn log_dir(&self) -> &Path {
        &self.log_dir
    }

    /// The simulator has ended (its exit code), without waiting.
    pub fn simulator_exit(&mut self) -> Option<i32> {
        self.simulator
            .try_wait()
            .ok()
            .flatten()
            .map(|s| s.code().unwrap_or(-1))
    }

    /// The supervisor's pid now (a chaos plan may have replaced it).
    pub fn supervisor_pid(&self) -> u32 {
        self.supervisor.id()
    }

    /// Replace the supervisor child after a chaos plan killed and restarted it.
    pub fn adopt_supervisor(&mut self, child: Child) {
        let _ = self.supervisor.try_wait();
        self.supervisor = child;
    }

    /// Stop everything: the supervisor by SIGTERM (it stops the set in order), the simulator by
    /// SIGTERM (it writes its files), each killed if it has not ended within `timeout` of world
    /// time (a slowed run's supervisor stops its set as slowly).
    pub fn stop(&mut self, timeout: Duration) {
        let timeout = clock::real_duration(timeout);
        for child in [&mut self.supervisor, &mut self.simulator] {
            terminate(child, timeout);
        }
    }
}

impl Drop for Launched {
    fn drop(&mut self) {
        self.stop(Duration::from_secs(5));
    }
}

fn terminate(child: &mut Child, timeout: Duration) {
    if child.try_wait().ok().flatten().is_some() {
        return;
    }
    // SAFETY: kill with our own child's pid and a valid signal number.
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    let end = Instant::now() + timeout;
    while Instant::now() < end {
        if child.try_wait().ok().flatten().is_some() {
            return;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let _ = child.kill();
    let _ = child.wait();
}

/// The log filter of the run's simulator and set: `$STAIR_LOG` if set, else `info` (not the
/// binaries' default `warn`): their logs are the run directory's record of what happened (permits,
/// restarts, adoptions), read after the climb.
fn run_log_filter() -> String {
    std::env::var(stair_runtime::LOG_ENV).unwrap_or_else(|_| "info".into())
}

/// Start one more supervisor in the run's namespace (a chaos plan that killed the first).
pub fn restart_supervisor(config: &ConfigDir, prefix: &str, log_dir: &Path, n: u32) -> anyhow::Result<Child> {
    let out = std::fs::File::create(log_dir.join(format!("supervisor.{n}.log")))?;
    let err = std::fs::File::create(log_dir.join(format!("supervisor.{n}.err.log")))?;
    Command::new(executable("supervisor", "STAIR_SUPERVISOR")?)
        .arg("--sim")
        .env(PREFIX_ENV, prefix)
        .env("STAIR_CONFIG_DIR", config.root())
        .env(stair_runtime::LOG_ENV, run_log_filter())
        .env("STAIR_SIM", "1")
        .envs(clock::child_env())
        .stdin(Stdio::null())
        .stdout(out)
        .stderr(err)
        .spawn()
        .context("restarting the supervisor")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_staged_key_is_set_with_its_comments_kept_and_a_missing_one_refused() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("acquisition.toml");
        std::fs::write(
            &file,
            "# head\n[can]\nbackend = \"iceoryx\"   # the bus\ninterface = \"can0\"\n\n[camera]\nsource = \"sim\"\n",
        )
        .unwrap();
        let staged = ConfigDir::at(dir.path());
        patch_staged_key(&staged, "acquisition.toml", Some("can"), "interface", "vcan0").unwrap();
        let text = std::fs::read_to_string(&file).unwrap();
        assert!(
            text.starts_with("# head\n[can]\nbackend = \"iceoryx\"   # the bus\n"),
            "{text}"
        );
        assert!(
            text.contains("interface = \"vcan0\"    # set by stairctl climb"),
            "{text}"
        );
        let doc: toml::Table = text.parse().unwrap();
        assert_eq!(doc["can"]["interface"].as_str(), Some("vcan0"));
        assert_eq!(doc["camera"]["source"].as_str(), Some("sim"));
        let e = patch_staged_key(&staged, "acquisition.toml", Some("can"), "interfac", "x").unwrap_err();
        assert!(e.to_string().contains("no key can.interfac"), "{e}");
        let e = patch_staged_key(&staged, "acquisition.toml", Some("cam"), "source", "x").unwrap_err();
        assert!(e.to_string().contains("no table [cam]"), "{e}");
    }
}
