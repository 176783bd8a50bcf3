//! The per-cycle work of the CAN process's pure core: the gate decision with the acceleration
//! limiter, and the master's cyclic step (heartbeat, link polls, RPDOs).

use acquisition::can::{CanMaster, LinkParams, MasterParams};
use acquisition::gate::{AccelLimiter, CommandSeen, GateInputs, GateLimits, PermitSeen, decide};
use criterion::{Criterion, black_box, criterion_group, criterion_main};
use shm_types::ControlMode;

const MS: u64 = 1_000_000;

fn gate(c: &mut Criterion) {
    let limits = GateLimits {
        deadline_ns: 100 * MS,
        max_speed_m_s: 2.0,
        max_accel_m_s2: 4.0,
    };
    let mut limiter = AccelLimiter::new(4.0, 100 * MS, 0);
    let mut now = 1_000 * MS;
    c.bench_function("gate decide + accel limit", |b| {
        b.iter(|| {
            now += MS;
            let input = GateInputs {
                now_ns: now,
                command: Some(CommandSeen {
                    left_m_s: 0.5,
                    right_m_s: 0.45,
                    mode: ControlMode::ACTIVE,
                    published_ns: now - 5 * MS,
                }),
                permit: Some(PermitSeen {
                    granted: true,
                    valid_until_ns: now + 500 * MS,
                }),
                drives_ready: true,
            };
            let d = decide(&limits, black_box(&input));
            black_box(limiter.apply(d.speeds(), now))
        })
    });
    let params = MasterParams {
        link: LinkParams {
            master_node_id: 100,
            drive_heartbeat_ms: 20,
            drive_consumer_timeout_ms: 100,
            silent_ns: 100 * MS,
            sdo_timeout_ns: 50 * MS,
            sdo_retries: 3,
        },
        master_heartbeat_ns: 20 * MS,
        nodes: [1, 2],
        counts_per_m_s: 2546.5,
    };
    let mut master = CanMaster::new(params, 0);
    let mut out = Vec::with_capacity(16);
    let mut t = 0;
    c.bench_function("CAN master poll + RPDOs (one cycle)", |b| {
        b.iter(|| {
            t += 10 * MS;
            out.clear();
            master.poll(t, &mut out);
            master.rpdos(black_box([0.5, 0.45]), &mut out);
            black_box(out.len())
        })
    });
}

criterion_group!(benches, gate);
criterion_main!(benches);
