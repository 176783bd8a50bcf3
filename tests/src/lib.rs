//! What the system tests share: an iceoryx2 namespace of their own per test, and child processes
//! that are always stopped and cleaned up, whatever the test's outcome.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

use stair_config::ConfigDir;
use stair_config::ipc::{IpcConfig, PREFIX_ENV};

/// The project's configuration directory.
pub fn config_dir() -> ConfigDir {
    ConfigDir::at(Path::new(env!("CARGO_MANIFEST_DIR")).join("../config"))
}

/// Copy the directory tree `from` to `to` (a configuration to patch for one test), each directory
/// readable by every user (a test may run a process as `nobody`).
pub fn copy_tree(from: &Path, to: &Path) {
    use std::os::unix::fs::PermissionsExt;
    std::fs::create_dir_all(to).expect("create the copy");
    std::fs::set_permissions(to, std::fs::Permissions::from_mode(0o755)).expect("chmod the copy");
    for e in std::fs::read_dir(from)
        .expect("read the tree")
        .filter_map(Result::ok)
    {
        let target = to.join(e.file_name());
        if e.path().is_dir() {
            copy_tree(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), target).expect("copy a file");
        }
    }
}

/// A binary of the workspace, built beside the test executables.
///
/// `cargo test --workspace` builds every package's binaries before any test runs (each service
/// package has integration tests, and cargo builds a package's binaries for those), so the process
/// set is found in the target directory next to `deps/`.
pub fn binary(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let dir = exe
        .parent()
        .and_then(Path::parent)
        .expect("target/<profile>/deps/<test>");
    let path = dir.join(name);
    assert!(
        path.is_file(),
        "{} is missing: run `cargo test --workspace` (or `cargo build`) so every binary is built",
        path.display()
    );
    path
}

/// A private iceoryx2 namespace (prefix) and the processes started in it.
///
/// Dropping it kills every child still running, reaps it, and removes the namespace's shared memory,
/// so a failing test leaves nothing behind either.
#[derive(Debug)]
pub struct Namespace {
    pub ipc: IpcConfig,
    children: Vec<Child>,
}

impl Namespace {
    pub fn new(tag: &str) -> Self {
        static NEXT: AtomicU32 = AtomicU32::new(0);
        let n = NEXT.fetch_add(1, Ordering::Relaxed);
        let mut ipc: IpcConfig = config_dir().load("ipc.toml").expect("config/ipc.toml loads");
        ipc.prefix = format!("t{}{}{n}_", std::process::id(), tag);
        Self {
            ipc,
            children: Vec::new(),
        }
    }

    pub fn prefix(&self) -> &str {
        &self.ipc.prefix
    }

    /// A command for a binary, set up to run in this namespace.
    pub fn command(&self, exe: impl AsRef<Path>) -> Command {
        let mut c = Command::new(exe.as_ref());
        c.env(PREFIX_ENV, self.prefix())
            .env("STAIR_CONFIG_DIR", config_dir().root())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        c
    }

    /// Start `cmd` as a child owned by the namespace; returns its index.
    pub fn spawn(&mut self, mut cmd: Command) -> usize {
        self.children.push(cmd.spawn().expect("child process starts"));
        self.children.len() - 1
    }

    pub fn child(&mut self, i: usize) -> &mut Child {
        &mut self.children[i]
    }

    pub fn pid(&self, i: usize) -> i32 {
        self.children[i].id() as i32
    }

    /// Send `signal` to child `i`.
    pub fn signal(&self, i: usize, signal: i32) {
        // SAFETY: kill with our child's pid and a valid signal number.
        unsafe { libc::kill(self.pid(i), signal) };
    }

    /// Wait for child `i` to exit, up to `timeout`; its stdout, stderr and exit code.
    pub fn wait(&mut self, i: usize, timeout: Duration) -> Option<(String, String, Option<i32>)> {
        let end = Instant::now() + timeout;
        loop {
            if let Some(status) = self.children[i].try_wait().expect("try_wait") {
                let read = |r: Option<&mut dyn std::io::Read>| {
                    let mut s = String::new();
                    if let Some(r) = r {
                        let _ = r.read_to_string(&mut s);
                    }
                    s
                };
                let c = &mut self.children[i];
                let out = read(c.stdout.as_mut().map(|r| r as &mut dyn std::io::Read));
                let err = read(c.stderr.as_mut().map(|r| r as &mut dyn std::io::Read));
                return Some((out, err, status.code()));
            }
            if Instant::now() > end {
                return None;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// The shared-memory files that exist under this namespace's prefix.
    pub fn shm_files(&self) -> Vec<PathBuf> {
        std::fs::read_dir("/dev/shm")
            .map(|d| {
                d.filter_map(Result::ok)
                    .filter(|e| e.file_name().to_string_lossy().starts_with(self.prefix()))
                    .map(|e| e.path())
                    .collect()
            })
            .unwrap_or_default()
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

/// Poll `cond` every few milliseconds until it holds or `timeout` passes.
pub fn eventually(timeout: Duration, mut cond: impl FnMut() -> bool) -> bool {
    let end = Instant::now() + timeout;
    while Instant::now() < end {
        if cond() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    cond()
}
