//! Command lines and exits read alike by every binary of the set: clap, with `--help` and
//! `--version` as usual, a usage error reported as one line on stderr, and one table of exit codes.
//!
//! clap's own report of a usage error is a paragraph (the error, a tip, the usage, a pointer to
//! `--help`); a process started by the supervisor or systemd with a wrong flag should leave one
//! line in the journal that names the flag, and not start.
//!
//! Exit codes (the README's table; the units in deploy/ do not restart on 2 or 3, which a restart
//! cannot mend):
//!
//! | code | meaning |
//! |---|---|
//! | 0 | done |
//! | 1 | the job ran and its result is negative (stairctl: a climb did not complete) |
//! | 2 | usage: an unknown flag, a missing or malformed argument |
//! | 3 | configuration: no configuration directory, a file unreadable or refused, a bad setting in the environment (`STAIR_IPC_PREFIX`, ...) |
//! | 4 | runtime or IPC: an iceoryx2 node, topic or port could not be set up or used |
//! | 5 | any other failure (I/O, a device, a child process) |

use std::ffi::OsString;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::error::ErrorKind;

use crate::RuntimeError;

/// Exit code of a usage error (clap's own).
pub const USAGE_EXIT: i32 = 2;
/// The job ran and its result is negative.
pub const NOT_COMPLETED_EXIT: u8 = 1;
pub const CONFIG_EXIT: u8 = 3;
pub const RUNTIME_EXIT: u8 = 4;
pub const OTHER_EXIT: u8 = 5;

/// The arguments every process of the set takes besides its own.
#[derive(Debug, Clone, clap::Args)]
pub struct ProcessArgs {
    /// Configuration directory [default: $STAIR_CONFIG_DIR, else the nearest config/ above the
    /// current directory, else /etc/stair].
    #[arg(long, value_name = "DIR")]
    pub config: Option<PathBuf>,
}

impl ProcessArgs {
    /// The configuration directory these arguments select.
    pub fn config_dir(&self) -> Result<stair_config::ConfigDir, stair_config::ConfigError> {
        stair_config::ConfigDir::discover(self.config.as_deref())
    }
}

/// The exit code of `e` by the kind of error anywhere in its chain: a configuration error under a
/// runtime error is a configuration error, and so is a bad setting from the environment.
pub fn exit_code(e: &anyhow::Error) -> u8 {
    if e.chain().any(|c| c.is::<stair_config::ConfigError>()) {
        return CONFIG_EXIT;
    }
    match e.chain().find_map(|c| c.downcast_ref::<RuntimeError>()) {
        Some(RuntimeError::IpcSetting { .. } | RuntimeError::Clock(_) | RuntimeError::Config(_)) => {
            CONFIG_EXIT
        }
        Some(_) => RUNTIME_EXIT,
        None => OTHER_EXIT,
    }
}

/// End a binary's `main`: nothing on success; otherwise the error as one line on stderr
/// (`BIN: what: why`; a refused configuration file: one line per problem) and its exit code.
pub fn report(bin: &str, result: anyhow::Result<()>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{bin}: {e:#}");
            ExitCode::from(exit_code(&e))
        }
    }
}

/// Parse the process's arguments as `P`; print help or the version and exit 0 when asked, or one
/// line naming the problem and exit [`USAGE_EXIT`].
pub fn parse<P: clap::Parser>() -> P {
    match try_parse_from(std::env::args_os()) {
        Ok(p) => p,
        Err(Usage::Exit(e)) => e.exit(),
        Err(Usage::Error(line)) => {
            eprintln!("{line}");
            std::process::exit(USAGE_EXIT)
        }
    }
}

/// Why parsing did not give arguments.
#[derive(Debug)]
pub enum Usage {
    /// Help or the version was asked for (or a bare command needs its help): clap prints and exits.
    Exit(clap::Error),
    /// A usage error, as one line.
    Error(String),
}

/// [`parse`] without exiting: the pure part, for tests.
pub fn try_parse_from<P, I, T>(args: I) -> Result<P, Usage>
where
    P: clap::Parser,
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    P::try_parse_from(args).map_err(|e| match e.kind() {
        ErrorKind::DisplayHelp
        | ErrorKind::DisplayVersion
        | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => Usage::Exit(e),
        _ => Usage::Error(one_line(&e)),
    })
}

/// The first line of clap's report (`error: unexpected argument '--x' found`), with the binary's
/// name and a pointer to `--help`.
fn one_line(e: &clap::Error) -> String {
    let text = e.render().to_string();
    let first = text
        .lines()
        .find(|l| !l.trim().is_empty())
        .unwrap_or("error: bad arguments");
    let bin = std::env::args()
        .next()
        .and_then(|a| {
            std::path::Path::new(&a)
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
        })
        .unwrap_or_default();
    format!("{bin}: {} (see --help)", first.trim())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, clap::Parser)]
    #[command(version)]
    struct Args {
        #[arg(long)]
        config: Option<std::path::PathBuf>,
    }

    #[test]
    fn an_unknown_flag_is_one_line_naming_it() {
        let Err(Usage::Error(line)) = try_parse_from::<Args, _, _>(["p", "--bogus"]) else {
            panic!("a usage error");
        };
        assert!(!line.contains('\n'), "{line}");
        assert!(
            line.contains("'--bogus'") && line.ends_with("(see --help)"),
            "{line}"
        );
    }

    #[test]
    fn errors_map_to_their_exit_codes() {
        let missing =
            stair_config::ConfigDir::discover(Some(std::path::Path::new("/nonexistent/stair"))).unwrap_err();
        assert_eq!(exit_code(&anyhow::Error::from(missing)), CONFIG_EXIT);
        let node = RuntimeError::Node {
            name: "x".into(),
            reason: "denied".into(),
        };
        assert_eq!(
            exit_code(&anyhow::Error::from(node).context("starting")),
            RUNTIME_EXIT
        );
        let prefix = RuntimeError::IpcSetting {
            setting: "prefix",
            reason: "bad".into(),
        };
        assert_eq!(exit_code(&anyhow::Error::from(prefix)), CONFIG_EXIT);
        assert_eq!(exit_code(&anyhow::anyhow!("disk full")), OTHER_EXIT);
        let mut all = [
            NOT_COMPLETED_EXIT,
            USAGE_EXIT as u8,
            CONFIG_EXIT,
            RUNTIME_EXIT,
            OTHER_EXIT,
        ];
        all.sort_unstable();
        assert!(all.windows(2).all(|w| w[0] < w[1]), "distinct");
    }

    #[test]
    fn help_and_version_are_not_errors() {
        assert!(matches!(
            try_parse_from::<Args, _, _>(["p", "--help"]),
            Err(Usage::Exit(_))
        ));
        assert!(matches!(
            try_parse_from::<Args, _, _>(["p", "--version"]),
            Err(Usage::Exit(_))
        ));
        let a: Args = try_parse_from(["p", "--config", "/etc/stair"]).unwrap();
        assert_eq!(a.config.as_deref(), Some(std::path::Path::new("/etc/stair")));
    }
}
