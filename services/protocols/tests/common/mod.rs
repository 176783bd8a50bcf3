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
