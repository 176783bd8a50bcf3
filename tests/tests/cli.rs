//! Every binary of the set reads its command line alike (stair_runtime::cli): `--help` and
//! `--version` answer and exit 0; an unknown flag, a configuration directory that does not exist,
//! a file it may not read and a `STAIR_IPC_PREFIX` iceoryx2 rejects each give one line on stderr
//! naming the problem and a non-zero exit (2 usage, 3 configuration), never a panic, and start
//! nothing.

use std::os::unix::fs::PermissionsExt;
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

use stair_config::ipc::PREFIX_ENV;
use stair_config::locate::CONFIG_DIR_ENV;
use system_tests::{Namespace, binary, config_dir, copy_tree};

/// Each binary with the arguments it needs besides the ones under test.
const BINARIES: &[(&str, &[&str])] = &[
    ("estimator", &[]),
    ("perception", &[]),
    ("controller", &[]),
    ("supervisor", &[]),
    ("acquisition", &["--bus", "can"]),
    ("stairsim", &[]),
    ("link", &[]),
];

/// Run `name` with `args` in a namespace of its own; its stdout, stderr and exit code.
fn run(name: &str, args: &[&str], setup: impl FnOnce(&mut Command)) -> (String, String, Option<i32>) {
    let mut ns = Namespace::new("cli");
    let mut cmd = ns.command(binary(name));
    cmd.args(args);
    setup(&mut cmd);
    let i = ns.spawn(cmd);
    ns.wait(i, Duration::from_secs(20))
        .unwrap_or_else(|| panic!("{name} {args:?} exits by itself"))
}

/// One line on stderr naming `what`, exit `code`, no panic.
fn refused(name: &str, (_, err, code): (String, String, Option<i32>), want: i32, what: &str) {
    assert_eq!(code, Some(want), "{name}: {err}");
    assert!(!err.contains("panicked"), "{name}: {err}");
    assert_eq!(err.lines().count(), 1, "{name}: one line: {err}");
    assert!(err.contains(what), "{name}: names {what:?}: {err}");
}

#[test]
fn help_and_version_answer_and_exit_0() {
    for (name, _) in BINARIES {
        let (out, err, code) = run(name, &["--help"], |_| {});
        assert_eq!(code, Some(0), "{name} --help: {err}");
        assert!(
            out.contains("--config") && out.contains("--version"),
            "{name} --help: {out}"
        );
        let (out, err, code) = run(name, &["--version"], |_| {});
        assert_eq!(code, Some(0), "{name} --version: {err}");
        assert_eq!(
            out.trim(),
            format!("{name} {}", env!("CARGO_PKG_VERSION")),
            "{name} --version"
        );
    }
}

#[test]
fn an_unknown_flag_is_one_line_and_exit_2() {
    for (name, extra) in BINARIES {
        let args: Vec<&str> = extra.iter().copied().chain(["--no-such-flag"]).collect();
        refused(name, run(name, &args, |_| {}), 2, "'--no-such-flag'");
    }
}

#[test]
fn a_missing_configuration_directory_is_one_line_and_exit_3() {
    for (name, extra) in BINARIES {
        let args: Vec<&str> = extra
            .iter()
            .copied()
            .chain(["--config", "/nonexistent/stair"])
            .collect();
        refused(name, run(name, &args, |_| {}), 3, "/nonexistent/stair");
        // From the environment too.
        let out = run(name, extra, |c| {
            c.env(CONFIG_DIR_ENV, "/nonexistent/env");
        });
        refused(name, out, 3, "/nonexistent/env");
    }
}

#[test]
fn an_unreadable_file_is_one_line_and_exit_3() {
    let dir = tempfile_dir();
    copy_tree(config_dir().root(), &dir);
    // Every binary reads ipc.toml (its runtime does), whatever else it reads first.
    std::fs::set_permissions(dir.join("ipc.toml"), std::fs::Permissions::from_mode(0o000)).unwrap();
    for (name, extra) in BINARIES {
        let args: Vec<&str> = extra
            .iter()
            .copied()
            .chain(["--config", dir.to_str().unwrap()])
            .collect();
        let out = run(name, &args, |c| {
            // SAFETY: getuid has no preconditions.
            if unsafe { libc::getuid() } == 0 {
                // root reads any file: run as `nobody`, as the robot's user would meet the file.
                c.uid(65534).gid(65534);
            }
        });
        refused(name, out, 3, "ipc.toml: .: Permission denied");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_prefix_iceoryx2_rejects_is_one_line_and_exit_3() {
    for (name, extra) in BINARIES {
        let out = run(name, extra, |c| {
            c.env(PREFIX_ENV, "no/slashes here");
        });
        refused(name, out, 3, "STAIR_IPC_PREFIX");
    }
}

/// The link never serves without its user-password dictionary: it does not start, and says which
/// file it needs in one line, exit 3 (systemd does not restart a configuration error).
#[test]
fn the_link_without_its_credentials_is_one_line_and_exit_3() {
    let dir = tempfile_dir().join("link");
    copy_tree(config_dir().root(), &dir);
    let _ = std::fs::remove_file(dir.join("link.credentials"));
    let out = run("link", &["--config", dir.to_str().unwrap()], |_| {});
    refused("link", out, 3, "link.credentials");
    std::fs::write(dir.join("link.credentials"), "\n").unwrap();
    let out = run("link", &["--config", dir.to_str().unwrap()], |_| {});
    refused("link", out, 3, "nobody could connect");
    let _ = std::fs::remove_dir_all(dir.parent().unwrap());
}

/// A fresh directory readable by every user (the unreadable-file test runs its binaries as
/// `nobody`).
fn tempfile_dir() -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("stair-cli-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o755)).unwrap();
    assert!(Path::new(&dir).is_dir());
    dir
}
