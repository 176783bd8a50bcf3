//! What the tests that run stairctl against a private iceoryx2 namespace share.

use std::path::{Path, PathBuf};
use std::process::Child;
use std::time::{Duration, Instant};

use stair_config::ConfigDir;
use stair_config::ipc::IpcConfig;
use stair_runtime::Publisher;

/// The repository's root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

pub fn config_dir() -> ConfigDir {
    ConfigDir::at(root().join("config"))
}

/// The test's children and the namespace's shared memory, cleaned up whatever the outcome.
pub struct Namespace {
    pub ipc: IpcConfig,
    pub children: Vec<Child>,
}

impl Namespace {
    /// The project's ipc.toml under a prefix of this test's own (`t<pid><tag>_`).
    pub fn new(tag: &str) -> Self {
        let mut ipc: IpcConfig = config_dir().load("ipc.toml").unwrap();
        ipc.prefix = format!("t{}{tag}_", std::process::id());
        Self {
            ipc,
            children: Vec::new(),
        }
    }
}

impl Drop for Namespace {
    fn drop(&mut self) {
        for c in &mut self.children {
            let _ = c.kill();
            let _ = c.wait();
        }
        let _ = stair_runtime::iceoryx::remove_prefix_leftovers(&self.ipc.prefix);
    }
}

/// Wait until `who` (the recorder, the view) has subscribed to `p`'s topic.
pub fn wait_connected<T: shm_types::Message>(p: &Publisher<T>, who: &str) {
    let end = Instant::now() + Duration::from_secs(10);
    while Instant::now() < end {
        p.update_connections().unwrap();
        if p.connected_subscribers() > 0 {
            return;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    panic!("{who} never subscribed to {}", p.topic());
}
