//! Parsing cost of one real LMS-200 scan telegram and one TCM2 output word.
//!
//! Targets: <= 5 us per 732-byte telegram, <= 1 us per TCM2 sentence (release). At 38400 baud a
//! telegram takes 190 ms to arrive and a sentence ~55 ms, so these bound the CPU share, not latency.

use std::hint::black_box;
use std::path::PathBuf;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use stair_protocols::lms200::{Lms200Event, Lms200Parser, LmsReply, RangeFormat, crc16};
use stair_protocols::tcm2::{Tcm2Event, Tcm2Parser, parse_line};

fn real_telegram() -> Vec<u8> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/sick/usick_sim361.bin");
    std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn lms200(c: &mut Criterion) {
    let bytes = real_telegram();
    let mut group = c.benchmark_group("lms200");
    group.throughput(Throughput::Bytes(bytes.len() as u64));
    group.bench_function("crc16_730_bytes", |b| b.iter(|| crc16(black_box(&bytes[..730]))));
    let mut parser = Lms200Parser::for_replies();
    group.bench_function("stream_parse_732_byte_telegram", |b| {
        b.iter(|| {
            let Some(Lms200Event::Telegram(t)) = parser.push(black_box(&bytes)).next() else {
                panic!()
            };
            t
        })
    });
    group.bench_function("stream_parse_and_decode_scan", |b| {
        b.iter(|| {
            let Some(Lms200Event::Telegram(t)) = parser.push(black_box(&bytes)).next() else {
                panic!()
            };
            let Ok(LmsReply::Scan(scan)) = LmsReply::decode(&t.payload, RangeFormat::Bits13) else {
                panic!()
            };
            scan
        })
    });
    group.finish();
}

fn tcm2(c: &mut Criterion) {
    let line = b"$C328.3P28.4R-12.4X55.11Y12.33Z-18.43T22.3E001*29";
    let wire = [&line[..], b"\r\n"].concat();
    let mut group = c.benchmark_group("tcm2");
    group.throughput(Throughput::Bytes(wire.len() as u64));
    group.bench_function("parse_line_full_word", |b| {
        b.iter(|| parse_line(black_box(line)).unwrap())
    });
    let mut parser = Tcm2Parser::new();
    group.bench_function("stream_parse_full_word", |b| {
        b.iter(|| {
            let Some(Tcm2Event::Output(w)) = parser.push(black_box(&wire)).next() else {
                panic!()
            };
            w
        })
    });
    group.finish();
}

criterion_group!(benches, lms200, tcm2);
criterion_main!(benches);
