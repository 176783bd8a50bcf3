use iceoryx2::prelude::ZeroCopySend;

/// A short UTF-8 name in a fixed 32-byte field (process names, histogram channels, counters).
///
/// Longer names are cut at a character boundary; shared memory has no room for heap strings.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Default, ZeroCopySend)]
#[type_name("stair.FixedName.v1")]
#[repr(C)]
pub struct FixedName {
    bytes: [u8; Self::CAPACITY],
}

impl FixedName {
    pub const CAPACITY: usize = 32;

    pub fn new(name: &str) -> Self {
        let mut end = name.len().min(Self::CAPACITY);
        while !name.is_char_boundary(end) {
            end -= 1;
        }
        let mut bytes = [0; Self::CAPACITY];
        bytes[..end].copy_from_slice(&name.as_bytes()[..end]);
        Self { bytes }
    }

    /// The name up to its first NUL; invalid UTF-8 (never written by [`FixedName::new`]) reads as "".
    pub fn as_str(&self) -> &str {
        let len = self.bytes.iter().position(|&b| b == 0).unwrap_or(Self::CAPACITY);
        core::str::from_utf8(&self.bytes[..len]).unwrap_or("")
    }

    pub fn is_empty(&self) -> bool {
        self.bytes[0] == 0
    }
}

impl core::fmt::Debug for FixedName {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{:?}", self.as_str())
    }
}

impl core::fmt::Display for FixedName {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.as_str())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_and_truncates_at_char_boundary() {
        assert_eq!(FixedName::new("estimator").as_str(), "estimator");
        let long = "é".repeat(20); // 40 bytes
        let n = FixedName::new(&long);
        assert_eq!(n.as_str(), "é".repeat(16));
        assert!(FixedName::default().is_empty());
    }
}
