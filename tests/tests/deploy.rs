//! The deployment files of deploy/ as systemd reads them: the unit through `systemd-analyze verify`
//! (with the build's binaries standing in for /usr/local/bin), the sysusers.d file applied to an
//! empty root by `systemd-sysusers` (the robot user must come out a *system* user), and the
//! tmpfiles.d file applied after it by `systemd-tmpfiles`. Where those tools are absent the test
//! says it is skipped (CI installs them: .ci/run).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

fn deploy() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy")
}

fn tool(name: &str) -> Option<PathBuf> {
    let found = std::env::var_os("PATH")
        .into_iter()
        .flat_map(|p| std::env::split_paths(&p).collect::<Vec<_>>())
        .map(|d| d.join(name))
        .find(|p| p.is_file());
    if found.is_none() {
        eprintln!("skipped: {name} is not installed (apt-get install systemd)");
    }
    found
}

fn with_stdin(mut c: Command, input: &[u8]) -> Output {
    let mut child = c
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child.stdin.take().unwrap().write_all(input).unwrap();
    child.wait_with_output().unwrap()
}

#[test]
fn the_unit_passes_systemd_analyze_verify() {
    let Some(analyze) = tool("systemd-analyze") else {
        return;
    };
    let text = std::fs::read_to_string(deploy().join("systemd/stair.service")).unwrap();
    // The unit names the installed binaries; verify checks that they exist and are executable, so
    // the build's stand in for them.
    let bin_dir = system_tests::binary("supervisor").parent().unwrap().to_path_buf();
    assert!(text.contains("/usr/local/bin/supervisor"), "{text}");
    let text = text.replace("/usr/local/bin/", &format!("{}/", bin_dir.display()));
    for key in [
        "Type=notify",
        "WatchdogSec=",
        "BindsTo=sys-subsystem-net-devices-can0.device",
        "After=sys-subsystem-net-devices-can0.device",
        "KillMode=process",
        "ExecStart=",
    ] {
        assert!(text.lines().any(|l| l.starts_with(key)), "{key} in the unit");
    }
    let dir = std::env::temp_dir().join(format!("stair-deploy-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let unit = dir.join("stair.service");
    std::fs::write(&unit, text).unwrap();
    let out = Command::new(analyze)
        .args(["verify", "--man=no"])
        .arg(&unit)
        .output()
        .unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "systemd-analyze verify: {err}");
    // verify reports some problems as warnings only: none is acceptable.
    let own: Vec<&str> = err.lines().filter(|l| l.contains("stair.service")).collect();
    assert!(own.is_empty(), "{own:?}");
}

#[test]
fn sysusers_makes_robot_a_system_user_and_tmpfiles_its_directories() {
    let (Some(sysusers), Some(tmpfiles)) = (tool("systemd-sysusers"), tool("systemd-tmpfiles")) else {
        return;
    };
    let root = std::env::temp_dir().join(format!("stair-sysroot-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    std::fs::create_dir_all(root.join("etc")).unwrap();
    let mut c = Command::new(sysusers);
    c.arg(format!("--root={}", root.display())).arg("-");
    let out = with_stdin(c, &std::fs::read(deploy().join("sysusers.d/stair.conf")).unwrap());
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let passwd = std::fs::read_to_string(root.join("etc/passwd")).unwrap();
    let robot: Vec<&str> = passwd
        .lines()
        .find(|l| l.starts_with("robot:"))
        .expect("robot created")
        .split(':')
        .collect();
    let uid: u32 = robot[2].parse().unwrap();
    // logind's RemoveIPC= spares users up to SYS_UID_MAX (999 on Debian and Fedora).
    assert!(uid < 1000, "robot is a system user: uid {uid}");
    let group = std::fs::read_to_string(root.join("etc/group")).unwrap();
    for g in ["dialout", "video"] {
        assert!(
            group
                .lines()
                .any(|l| l.starts_with(&format!("{g}:")) && l.ends_with("robot")),
            "robot in {g}: {group}"
        );
    }

    let mut c = Command::new(tmpfiles);
    c.arg(format!("--root={}", root.display()))
        .args(["--create", "-"]);
    let out = with_stdin(c, &std::fs::read(deploy().join("tmpfiles.d/stair.conf")).unwrap());
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    use std::os::unix::fs::MetadataExt;
    for (dir, owner) in [("tmp/iceoryx2", uid), ("var/lib/stair", uid), ("etc/stair", 0)] {
        let m = std::fs::metadata(root.join(dir)).unwrap_or_else(|e| panic!("{dir}: {e}"));
        assert!(m.is_dir(), "{dir}");
        assert_eq!(m.uid(), owner, "{dir} owner");
    }
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn the_readme_points_to_deploy_instead_of_holding_the_unit() {
    let readme = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../README.md")).unwrap();
    assert!(readme.contains("deploy/systemd/stair.service"));
    assert!(
        !readme.contains("[Service]"),
        "the unit lives in deploy/, not inline"
    );
}
