//! Fault hooks for a serial line: bytes lost or garbled on the way, or the device gone.
//!
//! Pure and seeded: the same seed garbles the same bytes, so a test that found a driver bug with a
//! fault pattern can repeat it exactly.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// What goes wrong on one direction of a serial line.
#[derive(Debug, Clone)]
pub struct LineFaults {
    /// Probability that a byte has one bit flipped (noise, a loose connector).
    pub garble_probability: f64,
    /// Probability that a byte is lost (a UART overrun).
    pub loss_probability: f64,
    rng: ChaCha8Rng,
    garbled: u64,
    lost: u64,
}

impl LineFaults {
    /// A clean line whose later faults draw from `seed`.
    pub fn new(seed: u64) -> Self {
        Self {
            garble_probability: 0.0,
            loss_probability: 0.0,
            rng: ChaCha8Rng::seed_from_u64(seed),
            garbled: 0,
            lost: 0,
        }
    }

    /// No fault is active: bytes pass untouched (and no random numbers are drawn).
    pub fn is_clean(&self) -> bool {
        self.garble_probability <= 0.0 && self.loss_probability <= 0.0
    }

    /// Back to a clean line (the rng keeps its position).
    pub fn clear(&mut self) {
        self.garble_probability = 0.0;
        self.loss_probability = 0.0;
    }

    /// The bytes as they arrive at the other end.
    pub fn apply(&mut self, bytes: &[u8]) -> Vec<u8> {
        if self.is_clean() {
            return bytes.to_vec();
        }
        let mut out = Vec::with_capacity(bytes.len());
        for &b in bytes {
            if self.rng.random_bool(self.loss_probability.clamp(0.0, 1.0)) {
                self.lost += 1;
                continue;
            }
            if self.rng.random_bool(self.garble_probability.clamp(0.0, 1.0)) {
                self.garbled += 1;
                out.push(b ^ (1 << self.rng.random_range(0..8)));
            } else {
                out.push(b);
            }
        }
        out
    }

    /// Bytes garbled so far.
    pub fn garbled(&self) -> u64 {
        self.garbled
    }

    /// Bytes lost so far.
    pub fn lost(&self) -> u64 {
        self.lost
    }
}

/// Bytes sent at the wrong rate: a UART at another baud rate reads framing errors, which this
/// stands in for by scrambling every byte (deterministically, so no rng is needed).
pub fn rate_mismatch(bytes: &[u8]) -> Vec<u8> {
    bytes
        .iter()
        .enumerate()
        .map(|(i, &b)| b.rotate_left(3) ^ 0xA5 ^ (i as u8).wrapping_mul(17))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clean_line_passes_everything() {
        let mut l = LineFaults::new(1);
        let data: Vec<u8> = (0..=255).collect();
        assert_eq!(l.apply(&data), data);
    }

    #[test]
    fn faults_are_seeded_and_counted() {
        let data = vec![0x55u8; 10_000];
        let run = |seed| {
            let mut l = LineFaults::new(seed);
            l.garble_probability = 0.01;
            l.loss_probability = 0.01;
            let out = l.apply(&data);
            (out, l.garbled(), l.lost())
        };
        let (a, garbled, lost) = run(7);
        assert_eq!(run(7).0, a, "same seed, same damage");
        assert_eq!(a.len() as u64, 10_000 - lost);
        assert_eq!(a.iter().filter(|&&b| b != 0x55).count() as u64, garbled);
        assert!(
            (50..200).contains(&garbled) && (50..200).contains(&lost),
            "{garbled} {lost}"
        );
    }

    #[test]
    fn a_rate_mismatch_destroys_the_framing() {
        let telegram = [0x02, 0x80, 0x03, 0x00, 0xA0, 0x00, 0x10, 0x16, 0x0A];
        let scrambled = rate_mismatch(&telegram);
        assert_ne!(scrambled[0], 0x02);
        assert_eq!(scrambled.len(), telegram.len());
    }
}
