//! Shared helpers: the real data lives in `shared/data` beside the repository, never in it.

#![allow(dead_code)]

use std::path::PathBuf;

/// `shared/data/<rel>`, found relative to the repository root (`../shared/data`).
pub fn data_path(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data")
        .join(rel)
}

pub fn read_data(rel: &str) -> Vec<u8> {
    let p = data_path(rel);
    std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

pub fn parse_hex(s: &str) -> Vec<u8> {
    s.split_whitespace()
        .map(|h| u8::from_str_radix(h, 16).unwrap_or_else(|_| panic!("bad hex {h}")))
        .collect()
}

/// Proptest settings shared by the property suites: a fixed seed so a run is reproducible and CI
/// cannot turn red by chance, no failure files written into the source tree.
pub fn proptest_config(cases: u32) -> proptest::test_runner::Config {
    proptest::test_runner::Config {
        cases,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x5EED_57A1),
        failure_persistence: None,
        ..proptest::test_runner::Config::default()
    }
}

/// Splits `bytes` into chunks at the given cut points (taken modulo the length, any order).
pub fn chunks<'a>(bytes: &'a [u8], cuts: &[usize]) -> Vec<&'a [u8]> {
    let mut at: Vec<usize> = cuts.iter().map(|c| c % (bytes.len() + 1)).collect();
    at.push(0);
    at.push(bytes.len());
    at.sort_unstable();
    at.dedup();
    at.windows(2).map(|w| &bytes[w[0]..w[1]]).collect()
}
