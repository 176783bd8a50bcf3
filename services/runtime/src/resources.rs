//! What a process costs and whether its hot path stays clean: page faults and CPU time from
//! `getrusage`, and heap allocations counted by [`CountingAllocator`].
//!
//! A realtime loop must neither fault pages nor allocate once it runs: both can take locks or
//! enter the kernel for an unbounded time. `mlockall` (see [`crate::realtime`]) keeps pages in;
//! these counters, reported in every heartbeat, show whether it worked and whether the code
//! allocates where it must not.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicBool, Ordering};

/// The system allocator, counting the allocations of each thread.
///
/// A binary opts in with
/// `#[global_allocator] static ALLOC: stair_runtime::CountingAllocator = stair_runtime::CountingAllocator;`
/// and its heartbeat's allocation counts become real; without it they are reported as not
/// measured. Counting is one thread-local increment per allocation, so it stays on in production.
#[derive(Debug, Clone, Copy, Default)]
pub struct CountingAllocator;

thread_local! {
    // `const` and free of destructors, so the allocator may touch it at any point of a thread's
    // life, including while thread-local storage itself is being set up or torn down.
    static THREAD_ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
    /// The event loop is handling input data (set by the loop around its handler).
    static ON_HOT_PATH: Cell<bool> = const { Cell::new(false) };
    /// Inside the tracer itself (its backtrace allocates).
    static TRACING: Cell<bool> = const { Cell::new(false) };
    static TRACED: Cell<u32> = const { Cell::new(0) };
    static THREAD_LOANS: Cell<u64> = const { Cell::new(0) };
}

/// A publisher loaned a sample. iceoryx2 0.10 allocates once per loan (the sample's shared
/// state, an `Rc` of `arc_sync_policy::single_threaded`), so the hot path's own allocations are
/// its allocations less its loans.
pub fn loan_made() {
    let _ = THREAD_LOANS.try_with(|c| c.set(c.get() + 1));
}

/// Loans of the calling thread so far.
pub fn thread_loans() -> u64 {
    THREAD_LOANS.try_with(Cell::get).unwrap_or(0)
}

static INSTALLED: AtomicBool = AtomicBool::new(false);
static TRACE: AtomicBool = AtomicBool::new(false);

/// The environment variable that makes a process print where its hot path allocates: the
/// backtraces of its first few allocations while handling input data, on stderr.
pub const TRACE_ENV: &str = "STAIR_TRACE_HOT_ALLOCATIONS";

/// Read [`TRACE_ENV`] (once, at start-up).
pub fn init_tracing() {
    TRACE.store(std::env::var_os(TRACE_ENV).is_some(), Ordering::Relaxed);
}

/// Mark the calling thread as on (or off) the hot path.
pub fn set_hot_path(on: bool) {
    let _ = ON_HOT_PATH.try_with(|h| h.set(on));
}

fn counted(size: usize) {
    // `try_with`: during a thread's teardown the slot may already be gone; such allocations
    // happen after the loop and are not the hot path's.
    let _ = THREAD_ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
    if TRACE.load(Ordering::Relaxed) {
        trace(size);
    }
}

#[cold]
fn trace(size: usize) {
    let hot = ON_HOT_PATH.try_with(Cell::get).unwrap_or(false);
    let busy = TRACING.try_with(Cell::get).unwrap_or(true);
    let n = TRACED.try_with(Cell::get).unwrap_or(u32::MAX);
    if !hot || busy || n >= 5 {
        return;
    }
    let _ = TRACING.try_with(|t| t.set(true));
    let _ = TRACED.try_with(|t| t.set(n + 1));
    let bt = std::backtrace::Backtrace::force_capture();
    eprintln!(
        "hot-path allocation of {size} bytes ({} of 5 shown):\n{bt}",
        n + 1
    );
    let _ = TRACING.try_with(|t| t.set(false));
}

// SAFETY: every call is forwarded unchanged to the system allocator; counting touches only a
// thread-local integer and an atomic flag, neither of which allocates.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        counted(layout.size());
        INSTALLED.store(true, Ordering::Relaxed);
        // SAFETY: the caller upholds `GlobalAlloc::alloc`'s contract, passed on as is.
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        counted(layout.size());
        INSTALLED.store(true, Ordering::Relaxed);
        // SAFETY: as for `alloc`.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        counted(new_size);
        // SAFETY: as for `alloc`; `ptr` came from this allocator, which is the system's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from this allocator, which is the system's.
        unsafe { System.dealloc(ptr, layout) }
    }
}

/// Allocations (and reallocations) of the calling thread so far, if the binary counts them.
pub fn thread_allocations() -> Option<u64> {
    INSTALLED
        .load(Ordering::Relaxed)
        .then(|| THREAD_ALLOCATIONS.with(Cell::get))
}

/// The process's page faults and CPU time so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Usage {
    pub page_faults_minor: u64,
    pub page_faults_major: u64,
    pub cpu_ns: u64,
}

/// `getrusage(RUSAGE_SELF)`: every thread of the process (zero where the call fails, which it
/// does only for an invalid argument).
pub fn usage() -> Usage {
    // SAFETY: a zeroed rusage is a valid value; getrusage fills it and touches nothing else.
    let mut ru: libc::rusage = unsafe { core::mem::zeroed() };
    // SAFETY: `ru` is a valid, exclusively borrowed rusage.
    if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut ru) } != 0 {
        return Usage::default();
    }
    let ns = |t: libc::timeval| t.tv_sec.max(0) as u64 * 1_000_000_000 + t.tv_usec.max(0) as u64 * 1_000;
    Usage {
        page_faults_minor: ru.ru_minflt.max(0) as u64,
        page_faults_major: ru.ru_majflt.max(0) as u64,
        cpu_ns: ns(ru.ru_utime) + ns(ru.ru_stime),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn usage_grows_with_work_and_faults() {
        let before = usage();
        // Touch fresh pages: each one is a minor fault (this test binary does not lock memory).
        let mut v = vec![0u8; 64 << 20];
        for i in (0..v.len()).step_by(4096) {
            v[i] = 1;
        }
        let after = usage();
        assert!(
            after.page_faults_minor > before.page_faults_minor + 1000,
            "{before:?} {after:?}"
        );
        assert!(after.cpu_ns >= before.cpu_ns);
        assert_eq!(
            v.iter().step_by(4096).filter(|&&b| b == 1).count(),
            v.len() / 4096
        );
    }

    #[test]
    fn without_the_counting_allocator_nothing_is_claimed() {
        // The unit tests run on the system allocator: the counts must say "not measured".
        assert_eq!(thread_allocations(), None);
    }
}
