//! The project's iceoryx2 configuration, built explicitly from `config/ipc.toml`.

use std::time::Duration;

use iceoryx2::config::Config;
use iceoryx2::prelude::*;
use stair_config::ipc::IpcConfig;

use crate::RuntimeError;

/// iceoryx2 logs to stderr on its own; keep it to errors unless `IOX2_LOG_LEVEL` asks for more (it
/// otherwise warns on every start that no `iceoryx2.toml` was found, which is by design here).
pub fn quiet_logging() {
    set_log_level_from_env_or(LogLevel::Error);
}

/// iceoryx2's [`Config`] with the given prefix, root path and timeouts (see [`IpcConfig::load`] for the
/// `$STAIR_IPC_PREFIX` override).
pub fn iceoryx2_config(ipc: &IpcConfig) -> Result<Config, RuntimeError> {
    quiet_logging();
    let prefix = ipc.prefix.clone();
    if !stair_config::ipc::prefix_is_valid(&prefix) {
        return Err(RuntimeError::IpcSetting {
            setting: "prefix",
            reason: format!("{prefix:?} must be 1 to 32 characters of [A-Za-z0-9_-]"),
        });
    }
    let mut cfg = Config::default();
    cfg.global.prefix = FileName::new(prefix.as_bytes()).map_err(|e| RuntimeError::IpcSetting {
        setting: "prefix",
        reason: format!("{e:?}"),
    })?;
    let root = Path::new(ipc.root_path.as_bytes()).map_err(|e| RuntimeError::IpcSetting {
        setting: "root_path",
        reason: format!("{e:?}"),
    })?;
    cfg.global.set_root_path(&root);
    cfg.global.creation_timeout = Duration::from_millis(ipc.creation_timeout_ms);
    cfg.global.node.cleanup_dead_nodes_on_creation = ipc.cleanup_dead_nodes;
    cfg.global.node.cleanup_dead_nodes_on_destruction = ipc.cleanup_dead_nodes;
    cfg.global.service.cleanup_dead_nodes_on_open = ipc.cleanup_dead_nodes;
    Ok(cfg)
}

/// Event id of "new data on the paired topic".
pub const DATA_EVENT: EventId = EventId::new(0);
/// Event id iceoryx2 emits when a dead publisher's node is cleaned up.
pub const PUBLISHER_DEAD_EVENT: EventId = EventId::new(1);

/// Remove what iceoryx2 leaves under `prefix` after every process of that prefix has exited: its
/// segments in `/dev/shm` (one version-tagged management segment per prefix stays by design), and
/// in the default root path (`config/ipc.toml`, [`DEFAULT_ROOT`]) the files of ports and nodes that
/// were killed: a listener's socket (`<prefix>...event`), a service's details
/// (`services/<prefix>...`), a node's directory (`nodes/<id>/`, which holds `<prefix>node.details`).
/// Left there, they pile up by the thousand over test runs, and every process that lists the nodes
/// (the supervisor, ten times a second) reads them all. Only for a namespace that is finished:
/// tests, benches, the end of a simulated climb. Returns what was removed.
pub fn remove_prefix_leftovers(prefix: &str) -> std::io::Result<Vec<std::path::PathBuf>> {
    let mut removed = Vec::new();
    if !stair_config::ipc::prefix_is_valid(prefix) {
        return Ok(removed);
    }
    let ours = |e: &std::fs::DirEntry| e.file_name().to_string_lossy().starts_with(prefix);
    for entry in std::fs::read_dir("/dev/shm")? {
        let entry = entry?;
        if ours(&entry) {
            std::fs::remove_file(entry.path())?;
            removed.push(entry.path());
        }
    }
    let root = std::path::Path::new(DEFAULT_ROOT);
    for dir in [root.to_path_buf(), root.join("services")] {
        for entry in std::fs::read_dir(&dir).into_iter().flatten().flatten() {
            if ours(&entry) && std::fs::remove_file(entry.path()).is_ok() {
                removed.push(entry.path());
            }
        }
    }
    for node in std::fs::read_dir(root.join("nodes"))
        .into_iter()
        .flatten()
        .flatten()
    {
        // Only this prefix's tags are in a node's directory: the node's own.
        let details = node.path().join(format!("{prefix}node.details"));
        if details.exists() && std::fs::remove_dir_all(node.path()).is_ok() {
            removed.push(node.path());
        }
    }
    Ok(removed)
}

/// iceoryx2's root path as `config/ipc.toml` ships it, where the tests' namespaces live.
pub const DEFAULT_ROOT: &str = "/tmp/iceoryx2/";

/// A namespace of its own for one of this crate's unit tests (`tag` and the test process's pid),
/// in the default root.
#[cfg(test)]
pub(crate) fn test_ipc(tag: &str) -> IpcConfig {
    IpcConfig {
        prefix: format!("{tag}{}_", std::process::id()),
        root_path: DEFAULT_ROOT.into(),
        creation_timeout_ms: 500,
        cleanup_dead_nodes: true,
    }
}
