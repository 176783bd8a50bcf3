//! Watching a running set from outside: an observer node that reads the system topics for a while.

use std::path::Path;
use std::time::{Duration, Instant};

use shm_types::Message;
use stair_config::ConfigDir;
use stair_config::ipc::IpcConfig;
use stair_runtime::{Received, Runtime, Subscriber};

/// An observer runtime in the set's namespace (the config's prefix or `$STAIR_IPC_PREFIX`).
pub fn observer(config: Option<&Path>, what: &str) -> anyhow::Result<Runtime> {
    let dir = ConfigDir::discover(config)?;
    let ipc = IpcConfig::load(&dir)?;
    Ok(Runtime::observer(
        &format!("stairctl-{what}-{}", std::process::id()),
        &ipc,
    )?)
}

/// Receive from `sub` for `window`, handing every sample to `f`.
pub fn collect<T: Message>(
    sub: &Subscriber<T>,
    window: Duration,
    mut f: impl FnMut(&Received<T>),
) -> anyhow::Result<()> {
    let end = Instant::now() + window;
    while Instant::now() < end {
        while let Some(s) = sub.receive()? {
            f(&s);
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    Ok(())
}
