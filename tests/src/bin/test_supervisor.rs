//! The supervisor, built inside the system-test crate so the tests can start it beside
//! `fake_service` (cargo gives a test only its own package's binaries). Same code as the
//! `supervisor` binary: its `main` is the library's.

fn main() -> std::process::ExitCode {
    supervisor::shell::main()
}
