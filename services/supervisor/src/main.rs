//! `supervisor [--config DIR] [--sim]`: start and watch the process set.

fn main() -> std::process::ExitCode {
    supervisor::shell::main()
}
