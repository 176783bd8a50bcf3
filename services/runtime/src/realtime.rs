//! Core pinning, SCHED_FIFO priority and memory locking: each applied where the OS permits, with a
//! clear warning where it does not (a laptop or CI runner without CAP_SYS_NICE must still run).

use tracing::{info, warn};

/// What the process actually got, for its heartbeat and the operator's status table.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RealtimeReport {
    /// Cores the calling thread is pinned to (empty: not pinned).
    pub pinned_cores: Vec<usize>,
    /// The SCHED_FIFO priority in force (0: the normal scheduler).
    pub fifo_priority: u8,
    pub memory_locked: bool,
    /// One line per request that was refused.
    pub warnings: Vec<String>,
}

impl RealtimeReport {
    pub fn core_mask(&self) -> u64 {
        self.pinned_cores
            .iter()
            .filter(|&&c| c < 64)
            .fold(0, |m, &c| m | (1 << c))
    }
}

/// Pin the calling thread to `cores`, raise it to SCHED_FIFO `priority` (0: leave it) and lock memory.
pub fn apply(process: &str, cores: &[usize], priority: u8, lock_memory: bool) -> RealtimeReport {
    let mut report = RealtimeReport::default();
    if !cores.is_empty() {
        pin(cores, &mut report);
    }
    if priority > 0 {
        set_fifo(priority, &mut report);
    }
    if lock_memory {
        lock_all(&mut report);
    }
    for w in &report.warnings {
        warn!(process, "{w}");
    }
    info!(
        process,
        cores = ?report.pinned_cores,
        priority = report.fifo_priority,
        memory_locked = report.memory_locked,
        "realtime settings"
    );
    report
}

/// The machine's online cores. Not `core_affinity::get_core_ids`, which lists the cores of the
/// calling thread's current mask: a process started by a pinned parent inherits the parent's mask
/// and could then never pin itself anywhere else.
fn online_cores() -> usize {
    // SAFETY: sysconf takes a constant and returns a count or -1.
    let n = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) };
    if n > 0 {
        n as usize
    } else {
        core_affinity::get_core_ids().map_or(0, |c| c.len())
    }
}

fn pin(cores: &[usize], report: &mut RealtimeReport) {
    let online = online_cores();
    let usable: Vec<usize> = cores.iter().copied().filter(|c| *c < online).collect();
    if usable.len() < cores.len() {
        report.warnings.push(format!(
            "cores {cores:?} requested but this machine has {online}; pinning to {usable:?}"
        ));
    }
    if usable.is_empty() {
        return;
    }
    // SAFETY: a zeroed cpu_set_t is the empty set; CPU_SET and sched_setaffinity only touch that
    // local set, and pid 0 means the calling thread.
    let ok = unsafe {
        let mut set: libc::cpu_set_t = core::mem::zeroed();
        for &c in &usable {
            libc::CPU_SET(c, &mut set);
        }
        libc::sched_setaffinity(0, core::mem::size_of::<libc::cpu_set_t>(), &set) == 0
    };
    if ok {
        report.pinned_cores = usable;
    } else {
        report.warnings.push(format!(
            "sched_setaffinity({usable:?}) refused: {}",
            std::io::Error::last_os_error()
        ));
    }
}

fn set_fifo(priority: u8, report: &mut RealtimeReport) {
    let param = libc::sched_param {
        sched_priority: i32::from(priority.min(99)),
    };
    // SAFETY: sched_setscheduler reads a valid sched_param; pid 0 is the calling thread.
    let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    if rc == 0 {
        report.fifo_priority = priority.min(99);
    } else {
        report.warnings.push(format!(
            "SCHED_FIFO priority {priority} refused ({}); running on the normal scheduler: \
             grant CAP_SYS_NICE or an rtprio limit to get realtime scheduling",
            std::io::Error::last_os_error()
        ));
    }
}

/// Lock every page, present and future, and keep the heap from giving memory back or taking it
/// in fresh mappings: with glibc's defaults a large allocation (a compression buffer of a latency
/// snapshot, say) is a new `mmap` each time, faulted in page by page and unmapped again, so a
/// locked process still took thousands of page faults a second. With `M_MMAP_MAX` 0 and no trim,
/// freed memory stays in the locked heap and is reused.
fn lock_all(report: &mut RealtimeReport) {
    // SAFETY: mallopt takes two integers; failure only leaves glibc's defaults in force.
    unsafe {
        libc::mallopt(libc::M_MMAP_MAX, 0);
        libc::mallopt(libc::M_TRIM_THRESHOLD, -1);
    }
    // SAFETY: mlockall takes only flags.
    let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
    if rc == 0 {
        report.memory_locked = true;
    } else {
        report.warnings.push(format!(
            "mlockall refused ({}); page faults may stall the hot path: raise RLIMIT_MEMLOCK",
            std::io::Error::last_os_error()
        ));
    }
}
