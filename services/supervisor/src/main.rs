//! `supervisor [--config DIR] [--sim]`: start and watch the process set.

/// Counts allocations, so the heartbeat can show the hot path makes none.
#[global_allocator]
static ALLOC: stair_runtime::CountingAllocator = stair_runtime::CountingAllocator;

fn main() -> std::process::ExitCode {
    supervisor::shell::main()
}
