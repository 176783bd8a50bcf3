//! `stairctl bench ...`: measurements that compare the project's code with a peer implementation in
//! the same run, so the machine's noise hits both alike.

mod chain;
mod imu;
mod ipc;
mod peer;
mod report;

use clap::Subcommand;

#[derive(Debug, Subcommand)]
pub enum BenchTarget {
    /// One-way latency between two processes: bare iceoryx2 against the project's runtime.
    Ipc(ipc::Args),
    /// The attitude filter against VQF 6D (Python `vqf`) on the same BROAD IMU logs, by trial.
    Imu(imu::Args),
    /// The receiving side of `bench ipc` (started by it; not for people).
    #[command(hide = true)]
    IpcPeer(peer::Args),
    /// The hot chain (gyro -> CAN owner -> estimator -> controller -> gate) as four processes, per
    /// wait strategy, beside bare iceoryx2 and Cyclone DDS.
    Chain(chain::Args),
    /// One stage of `bench chain` (started by it; not for people).
    #[command(hide = true)]
    ChainStage(chain::stage::Args),
}

pub fn run(target: BenchTarget) -> anyhow::Result<()> {
    match target {
        BenchTarget::Ipc(a) => ipc::run(a),
        BenchTarget::Imu(a) => imu::run(a),
        BenchTarget::IpcPeer(a) => peer::run(a),
        BenchTarget::Chain(a) => chain::run(a),
        BenchTarget::ChainStage(a) => chain::stage::run(a),
    }
}
