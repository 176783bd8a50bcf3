//! The supervisor's shell (in progress): spawning, reaping, signals and iceoryx2.

/// Entry point of the `supervisor` binary.
pub fn main() -> std::process::ExitCode {
    eprintln!("supervisor: the shell is not implemented yet");
    std::process::ExitCode::FAILURE
}
