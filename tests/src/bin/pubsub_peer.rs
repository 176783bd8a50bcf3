//! A process for the system tests: publishes or subscribes one topic through the runtime.
//!
//! `pubsub_peer publish --topic gyro --count N --interval-ms T` sends N samples (0: forever);
//! `pubsub_peer subscribe --topic gyro --count N` prints one line per received sample
//! (`seq acquired_ns hop_ns`) and exits after N.

use std::time::Duration;

use clap::{Parser, ValueEnum};
use shm_types::{Message, Topic, topics};
use stair_config::ConfigDir;
use stair_config::ipc::IpcConfig;
use stair_runtime::{Flow, Runtime, RuntimeOptions, Stamp, Wake, clock};

#[derive(Debug, Clone, Copy, ValueEnum)]
enum TopicArg {
    Gyro,
    Attitude,
    Tracks,
    /// `can/bus`: the topic every node of the simulated bus publishes.
    Can,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum Role {
    Publish,
    Subscribe,
}

#[derive(Debug, Parser)]
struct Args {
    #[arg(value_enum)]
    role: Role,
    #[arg(long, value_enum)]
    topic: TopicArg,
    #[arg(long, default_value_t = 0)]
    count: u64,
    #[arg(long, default_value_t = 2)]
    interval_ms: u64,
    #[arg(long, default_value = "pubsub-peer")]
    name: String,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let ipc = IpcConfig::load(&ConfigDir::discover(None)?)?;
    let rt = Runtime::start(&args.name, &ipc, RuntimeOptions::default())?;
    match args.topic {
        TopicArg::Gyro => role(&rt, &args, &topics::GYRO),
        TopicArg::Attitude => role(&rt, &args, &topics::ATTITUDE),
        TopicArg::Tracks => role(&rt, &args, &topics::TRACK_COMMAND),
        TopicArg::Can => role(&rt, &args, &topics::CAN_BUS),
    }
}

fn role<T: Message + Copy>(rt: &Runtime, args: &Args, topic: &Topic<T>) -> anyhow::Result<()> {
    match args.role {
        Role::Publish => {
            let p = rt.publisher(topic)?;
            println!("ready");
            let mut sent = 0;
            let value = T::zeroed();
            rt.run(&[], &[Duration::from_millis(args.interval_ms)], |_| {
                p.send(Stamp::sensor(clock::monotonic_ns()), &value)?;
                sent += 1;
                Ok(if args.count != 0 && sent >= args.count {
                    Flow::Stop
                } else {
                    Flow::Continue
                })
            })?;
        }
        Role::Subscribe => {
            let s = rt.subscriber(topic, None)?;
            let mut got = 0;
            rt.run(&[&s], &[], |wake| {
                if let Wake::Data(_) = wake {
                    while let Some(r) = s.receive()? {
                        println!("{} {} {}", r.header().seq, r.header().acquired_ns, r.hop_ns());
                        got += 1;
                    }
                }
                Ok(if args.count != 0 && got >= args.count {
                    Flow::Stop
                } else {
                    Flow::Continue
                })
            })?;
        }
    }
    Ok(())
}
