//! `stairctl completions bash|zsh|fish` (the completion script on stdout), or
//! `stairctl completions --out DIR`: every shell's completions and the man pages (`stairctl.1` and
//! one `stairctl-<command>.1` per subcommand), all generated from the CLI's own definition so they
//! never drift from it.

use std::path::{Path, PathBuf};

use clap_complete::Shell;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Print this shell's completion script on stdout.
    #[arg(value_enum, required_unless_present = "out", conflicts_with = "out")]
    shell: Option<CompletionShell>,
    /// Write completions for every shell and the man pages into DIR (created if missing):
    /// DIR/completions/{stairctl.bash,_stairctl,stairctl.fish}, DIR/man/man1/*.1.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum CompletionShell {
    Bash,
    Zsh,
    Fish,
}

impl From<CompletionShell> for Shell {
    fn from(s: CompletionShell) -> Self {
        match s {
            CompletionShell::Bash => Shell::Bash,
            CompletionShell::Zsh => Shell::Zsh,
            CompletionShell::Fish => Shell::Fish,
        }
    }
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let cmd = crate::cli_command();
    match (args.shell, args.out) {
        (Some(shell), None) => {
            let mut cmd = cmd;
            clap_complete::generate(Shell::from(shell), &mut cmd, "stairctl", &mut std::io::stdout());
            Ok(())
        }
        (None, Some(dir)) => {
            let written = write_all(cmd, &dir)?;
            for p in written {
                println!("{}", p.display());
            }
            Ok(())
        }
        // clap refuses both and neither before this runs.
        _ => unreachable!("clap requires exactly one of SHELL and --out"),
    }
}

/// Every shell's completion script and every man page of `cmd` under `dir`; the files written.
pub fn write_all(mut cmd: clap::Command, dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    let completions = dir.join("completions");
    std::fs::create_dir_all(&completions)?;
    for shell in [Shell::Bash, Shell::Zsh, Shell::Fish] {
        written.push(clap_complete::generate_to(
            shell,
            &mut cmd,
            "stairctl",
            &completions,
        )?);
    }
    let man = dir.join("man/man1");
    std::fs::create_dir_all(&man)?;
    cmd.build();
    let mut page = |c: clap::Command, name: String| -> anyhow::Result<()> {
        let path = man.join(format!("{name}.1"));
        let mut out = Vec::new();
        clap_mangen::Man::new(c.name(name)).render(&mut out)?;
        std::fs::write(&path, out)?;
        written.push(path);
        Ok(())
    };
    for sub in cmd.get_subcommands().filter(|s| s.get_name() != "help") {
        page(sub.clone(), format!("stairctl-{}", sub.get_name()))?;
    }
    page(cmd, "stairctl".into())?;
    Ok(written)
}

#[cfg(test)]
mod tests {
    use std::process::Command;

    use super::*;

    #[test]
    fn completions_and_man_pages_cover_every_subcommand() {
        let dir = tempfile::tempdir().unwrap();
        let written = write_all(crate::cli_command(), dir.path()).unwrap();
        let subs: Vec<String> = crate::cli_command()
            .get_subcommands()
            .map(|s| s.get_name().to_string())
            .collect();
        assert!(subs.iter().any(|s| s == "climb") && subs.iter().any(|s| s == "completions"));
        for s in &subs {
            let page = dir.path().join(format!("man/man1/stairctl-{s}.1"));
            let text = std::fs::read_to_string(&page).unwrap_or_else(|e| panic!("{page:?}: {e}"));
            assert!(
                text.starts_with(".ie") || text.contains(".TH"),
                "{page:?} is roff"
            );
        }
        let main = std::fs::read_to_string(dir.path().join("man/man1/stairctl.1")).unwrap();
        assert!(
            main.contains("check\\-config") || main.contains("check-config"),
            "{main}"
        );
        let bash = dir.path().join("completions/stairctl.bash");
        assert!(written.contains(&bash));
        // bash itself loads the script and registers the completion.
        let out = Command::new("bash")
            .arg("-c")
            .arg(format!("source {} && complete -p stairctl", bash.display()))
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        assert!(String::from_utf8_lossy(&out.stdout).contains("stairctl"));
        let bash_text = std::fs::read_to_string(&bash).unwrap();
        for s in &subs {
            assert!(bash_text.contains(s.as_str()), "{s} completes");
        }
        for f in ["completions/_stairctl", "completions/stairctl.fish"] {
            assert!(std::fs::metadata(dir.path().join(f)).unwrap().len() > 0, "{f}");
        }
    }
}
