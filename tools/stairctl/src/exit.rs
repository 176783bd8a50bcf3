//! stairctl's exit codes: a script tells a climb that did not complete from a bad configuration
//! file or a set it cannot reach. The table is `stair_runtime::cli`'s, shared by every binary (and
//! in the README, "Exit codes"); stairctl adds the results only it knows: a climb that did not
//! complete, chaos events that failed (1), a configuration refused after reporting it (3).

use std::fmt;
use std::process::ExitCode;

use stair_runtime::cli::{CONFIG_EXIT, NOT_COMPLETED_EXIT};

/// An error that carries its exit code, for the failures no error type says enough about.
#[derive(Debug)]
pub struct Failure {
    code: u8,
    message: String,
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for Failure {}

/// The job ran to its end and its result is negative (exit 1).
pub fn not_completed(message: impl Into<String>) -> anyhow::Error {
    Failure {
        code: NOT_COMPLETED_EXIT,
        message: message.into(),
    }
    .into()
}

/// The configuration was refused (exit 3), where the details were already reported.
pub fn config_refused(message: impl Into<String>) -> anyhow::Error {
    Failure {
        code: CONFIG_EXIT,
        message: message.into(),
    }
    .into()
}

/// The exit code of `e`: its own if it carries one, else by the kind of error in its chain.
pub fn code_of(e: &anyhow::Error) -> u8 {
    match e.chain().find_map(|c| c.downcast_ref::<Failure>()) {
        Some(f) => f.code,
        None => stair_runtime::cli::exit_code(e),
    }
}

/// Report `result` on stderr as one line and turn it into the process's exit code.
pub fn report(result: anyhow::Result<()>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("stairctl: {e:#}");
            ExitCode::from(code_of(&e))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn own_results_keep_their_codes_through_context() {
        use anyhow::Context;
        assert_eq!(code_of(&not_completed("stuck")), NOT_COMPLETED_EXIT);
        let wrapped: anyhow::Result<()> = Err(config_refused("2 files")).context("check-config");
        assert_eq!(code_of(&wrapped.unwrap_err()), CONFIG_EXIT);
        assert_eq!(
            code_of(&anyhow::anyhow!("disk full")),
            stair_runtime::cli::OTHER_EXIT
        );
    }
}
