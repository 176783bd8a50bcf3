//! How long one whole simulated climb takes in fast mode with the real libraries (the cost of a
//! `stairctl eval` seed), per algorithm: the physics at 1 kHz, the sensor models, and perception,
//! estimator and controller as wired for each algorithm (vision is most of it).

use criterion::{Criterion, criterion_group, criterion_main};
use stair_eval::{Algorithm, Setup};

fn climbs(c: &mut Criterion) {
    let dir = stair_config::ConfigDir::at(concat!(env!("CARGO_MANIFEST_DIR"), "/../../config"));
    let setup = Setup::load(&dir).expect("the shipped configuration loads");
    let mut group = c.benchmark_group("climb");
    group.sample_size(10);
    for algorithm in Algorithm::ALL {
        group.bench_function(algorithm.name(), |b| {
            b.iter(|| setup.climb(algorithm, 0).expect("climb"))
        });
    }
    group.finish();
}

criterion_group!(benches, climbs);
criterion_main!(benches);
