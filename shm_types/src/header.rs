use iceoryx2::prelude::ZeroCopySend;

/// Identifies the process (and port) that published a sample: a stable hash of its node name, so
/// recordings made on different days can be compared.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, ZeroCopySend)]
#[type_name("stair.SourceId.v1")]
#[repr(C)]
pub struct SourceId(pub u32);

impl SourceId {
    /// FNV-1a of the name: deterministic across runs and machines.
    pub const fn of(name: &str) -> Self {
        let bytes = name.as_bytes();
        let mut hash: u32 = 0x811c_9dc5;
        let mut i = 0;
        while i < bytes.len() {
            hash ^= bytes[i] as u32;
            hash = hash.wrapping_mul(0x0100_0193);
            i += 1;
        }
        Self(hash)
    }
}

/// The header of every sample, carried as the iceoryx2 user header.
///
/// All times are CLOCK_MONOTONIC nanoseconds of the machine, comparable across processes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[type_name("stair.Header.v1")]
#[repr(C)]
pub struct Header {
    /// Per-publisher sequence number, from 1; a gap means samples were lost or overwritten.
    pub seq: u64,
    /// When the data this sample describes was acquired (a sensor sample) or computed for (derived).
    pub acquired_ns: u64,
    /// When the publisher handed the sample to iceoryx2.
    pub published_ns: u64,
    /// Acquisition time of the oldest sensor sample this one depends on: the start of its data chain.
    pub origin_ns: u64,
    pub source: SourceId,
    /// Reserved for flags; zero today.
    pub flags: u32,
}

impl Header {
    /// Age of the data chain at `now_ns`: what a controller acting on this sample is late by.
    pub fn age_ns(&self, now_ns: u64) -> u64 {
        now_ns.saturating_sub(self.origin_ns)
    }

    /// Transport time of this hop as seen by a receiver at `now_ns`.
    pub fn hop_ns(&self, now_ns: u64) -> u64 {
        now_ns.saturating_sub(self.published_ns)
    }
}
