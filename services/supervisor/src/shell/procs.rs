//! Operating-system side of the supervisor: finding executables, starting children in their own
//! process group, reaping them, signalling, and telling a live process from a dead or zombie one.

use std::collections::BTreeMap;
use std::io;
use std::os::unix::fs::PermissionsExt;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use crate::Ended;

/// Where to find `executable`: a path is taken as it is; a bare name is looked up beside the
/// supervisor's own binary first (a deployed set, or a cargo target directory), then on `PATH`.
pub fn locate(executable: &str) -> Option<PathBuf> {
    let p = Path::new(executable);
    if p.components().count() > 1 {
        return is_executable(p).then(|| p.to_path_buf());
    }
    let beside = std::env::current_exe()
        .ok()
        .and_then(|e| e.parent().map(|d| d.join(executable)));
    let on_path = std::env::var_os("PATH")
        .map(|paths| {
            std::env::split_paths(&paths)
                .map(|d| d.join(executable))
                .collect::<Vec<_>>()
        })
        .unwrap_or_default();
    beside.into_iter().chain(on_path).find(|c| is_executable(c))
}

fn is_executable(p: &Path) -> bool {
    std::fs::metadata(p).is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
}

/// Start `exe` with `args` and `env`, in a process group of its own (a Ctrl-C meant for the
/// supervisor does not reach it, and it outlives the supervisor). Returns its pid; the child is
/// reaped later with [`reap`].
pub fn spawn(exe: &Path, args: &[&str], env: &[(&str, &str)]) -> io::Result<u32> {
    let mut cmd = Command::new(exe);
    cmd.args(args).stdin(Stdio::null()).process_group(0);
    // systemd's notification socket is the supervisor's, not its children's.
    for k in crate::notify::NOTIFY_ENV {
        cmd.env_remove(k);
    }
    for (k, v) in env {
        cmd.env(k, v);
    }
    // SAFETY: the closure runs in the forked child before exec and only makes async-signal-safe
    // system calls (close_range, fcntl).
    unsafe {
        cmd.pre_exec(|| {
            mark_inherited_fds_cloexec();
            Ok(())
        });
    }
    // The Child handle is dropped without waiting: reaping goes through waitpid(-1) in `reap`.
    Ok(cmd.spawn()?.id())
}

/// iceoryx2 opens its shared memory, sockets and lock files without O_CLOEXEC; a child must not
/// inherit the supervisor's (it would keep them alive after the supervisor is gone).
fn mark_inherited_fds_cloexec() {
    // SAFETY: close_range with CLOSE_RANGE_CLOEXEC only sets flags on descriptors of this process.
    let done = unsafe { libc::close_range(3, u32::MAX, libc::CLOSE_RANGE_CLOEXEC as i32) } == 0;
    if !done {
        for fd in 3..4096 {
            // SAFETY: fcntl on a descriptor number that may or may not be open; EBADF is harmless.
            unsafe { libc::fcntl(fd, libc::F_SETFD, libc::FD_CLOEXEC) };
        }
    }
}

/// Reap every child that has ended, without blocking: (pid, how it ended).
pub fn reap() -> Vec<(u32, Ended)> {
    let mut out = Vec::new();
    loop {
        let mut status = 0;
        // SAFETY: waitpid with a valid status pointer; WNOHANG never blocks.
        let pid = unsafe { libc::waitpid(-1, &mut status, libc::WNOHANG) };
        if pid <= 0 {
            return out;
        }
        let how = if libc::WIFEXITED(status) {
            Ended::Exited(libc::WEXITSTATUS(status))
        } else if libc::WIFSIGNALED(status) {
            Ended::Signalled(libc::WTERMSIG(status))
        } else {
            continue;
        };
        out.push((pid as u32, how));
    }
}

/// Send `signal` to `pid`; false when there is no such process.
pub fn signal(pid: u32, signal: i32) -> bool {
    let Ok(pid) = i32::try_from(pid) else { return false };
    if pid <= 0 {
        return false;
    }
    // SAFETY: kill with a positive pid (never a group or "all") and a valid signal number.
    unsafe { libc::kill(pid, signal) == 0 }
}

/// The process exists and is not a zombie (a zombie answers `kill(pid, 0)` but will never run
/// again; an adopted process that died is a zombie until its new parent reaps it).
pub fn is_alive(pid: u32) -> bool {
    if !signal(pid, 0) && io::Error::last_os_error().raw_os_error() != Some(libc::EPERM) {
        return false;
    }
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(stat) => !matches!(state_of(&stat), Some('Z' | 'X')),
        Err(_) => false,
    }
}

/// The state letter of a `/proc/PID/stat` line (after the parenthesised command, which may itself
/// contain spaces and parentheses).
fn state_of(stat: &str) -> Option<char> {
    stat.rsplit_once(')')?.1.trim_start().chars().next()
}

/// Live processes whose environment says they belong to the set in namespace `prefix`: name ->
/// pids. Catches an instance a previous supervisor started that has not created its iceoryx2 node
/// yet, so a restarted supervisor does not start it twice.
pub fn scan_environments(prefix: &str, names: &[&str]) -> BTreeMap<String, Vec<u32>> {
    let mut found: BTreeMap<String, Vec<u32>> = BTreeMap::new();
    let me = std::process::id();
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return found;
    };
    for entry in dir.filter_map(Result::ok) {
        let Some(pid) = entry.file_name().to_str().and_then(|s| s.parse::<u32>().ok()) else {
            continue;
        };
        if pid == me {
            continue;
        }
        let Ok(environ) = std::fs::read(entry.path().join("environ")) else {
            continue;
        };
        let (mut name, mut in_prefix) = (None, false);
        for var in environ.split(|&b| b == 0) {
            if let Some(v) = var.strip_prefix(b"STAIR_PROCESS_NAME=") {
                name = std::str::from_utf8(v).ok();
            } else if let Some(v) = var.strip_prefix(b"STAIR_IPC_PREFIX=") {
                in_prefix = v == prefix.as_bytes();
            }
        }
        if let Some(name) = name.filter(|n| in_prefix && names.contains(n))
            && is_alive(pid)
        {
            found.entry(name.to_string()).or_default().push(pid);
        }
    }
    found
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_state_letter_survives_odd_command_names() {
        assert_eq!(state_of("123 (fake) S 1 2 3"), Some('S'));
        assert_eq!(state_of("123 (a) b) Z 1 2 3"), Some('Z'));
        assert_eq!(state_of("garbage"), None);
    }

    #[test]
    fn this_process_is_alive_and_a_reaped_child_is_not() {
        assert!(is_alive(std::process::id()));
        let pid = spawn(Path::new("/bin/true"), &[], &[]).unwrap();
        let mut ended = Vec::new();
        for _ in 0..500 {
            ended.extend(reap().into_iter().filter(|e| e.0 == pid));
            if !ended.is_empty() {
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(2));
        }
        assert_eq!(ended, [(pid, Ended::Exited(0))]);
        assert!(!is_alive(pid));
        assert!(!signal(0, 0), "never signals a process group");
    }

    #[test]
    fn executables_are_found_on_the_path_and_missing_ones_are_not() {
        assert!(locate("sh").is_some());
        assert!(locate("/bin/sh").is_some());
        assert!(locate("no-such-executable-anywhere").is_none());
        assert!(locate("/nonexistent/dir/x").is_none());
    }
}
