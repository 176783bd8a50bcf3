//! `--remote ROBOT`: the same answers from a robot's ground-station link over Zenoh, from
//! another machine (or, here, another process and namespace), and `stairctl operator`.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, bail};
use stair_link::RobotKeys;
use stair_link::session::{Credentials, client_config};
use zenoh::Wait;

/// Where a robot's link is and how to prove who we are.
#[derive(Debug, Clone, clap::Args)]
pub struct RemoteArgs {
    /// Ask the robot of this name, through its link (`stair/ROBOT/...`), instead of this machine's
    /// set.
    #[arg(long, value_name = "ROBOT")]
    pub remote: Option<String>,
    /// The link's Zenoh endpoint(s).
    #[arg(long, value_name = "ENDPOINT", default_value = "tcp/127.0.0.1:7447")]
    pub connect: Vec<String>,
    /// A file whose first line is `user:password`, one of the link's users.
    #[arg(long, value_name = "FILE", env = "STAIR_LINK_CREDENTIALS")]
    pub credentials: Option<PathBuf>,
    /// How long to wait for the robot's answer, ms.
    #[arg(long, default_value_t = 3000)]
    pub remote_timeout_ms: u64,
}

/// The robot's answer to a query of `key(keys)`: the reply's payload, or why there is none.
pub fn query(
    args: &RemoteArgs,
    robot: &str,
    key: impl Fn(&RobotKeys) -> String,
) -> anyhow::Result<Result<Vec<u8>, Vec<u8>>> {
    if !stair_link::keys::valid_robot_name(robot) {
        bail!("{robot:?} is not a robot name (1 to 64 of [A-Za-z0-9_.-])");
    }
    let credentials = args
        .credentials
        .as_deref()
        .map(Credentials::from_file)
        .transpose()?;
    let config = client_config(&args.connect, credentials.as_ref())?;
    let session = zenoh::open(config).wait().map_err(|e| {
        anyhow::anyhow!(
            "no session with the link at {:?}: {e} (is the link up, and are the credentials one of its users?)",
            args.connect
        )
    })?;
    let key = key(&RobotKeys::new(robot));
    let replies = session
        .get(&key)
        .timeout(Duration::from_millis(args.remote_timeout_ms))
        .wait()
        .map_err(|e| anyhow::anyhow!("querying {key}: {e}"))?;
    let first = replies.recv().ok();
    let _ = session.close().wait();
    let reply = first.with_context(|| {
        format!(
            "no answer on {key} within {} ms (is {robot} the robot's name?)",
            args.remote_timeout_ms
        )
    })?;
    Ok(match reply.result() {
        Ok(sample) => Ok(sample.payload().to_bytes().into_owned()),
        Err(e) => Err(e.payload().to_bytes().into_owned()),
    })
}

/// [`query`] when only a successful reply is an answer.
pub fn fetch(args: &RemoteArgs, robot: &str, key: impl Fn(&RobotKeys) -> String) -> anyhow::Result<Vec<u8>> {
    query(args, robot, key)?.map_err(|e| anyhow::anyhow!("the link refused: {}", String::from_utf8_lossy(&e)))
}

/// `stairctl operator stop|climb --remote ROBOT`.
#[derive(Debug, clap::Args)]
pub struct CommandArgs {
    /// `stop`: revoke the drive permit and hold it; `climb`: lift a stop and begin a climb.
    #[arg(value_parser = ["stop", "climb"])]
    command: String,
    #[command(flatten)]
    remote: RemoteArgs,
}

pub fn run_command(args: CommandArgs) -> anyhow::Result<()> {
    let Some(robot) = args.remote.remote.clone() else {
        bail!(
            "stairctl operator needs --remote ROBOT: commands go through the robot's link and its supervisor"
        );
    };
    let reply = query(&args.remote, &robot, |k| k.command(&args.command))?;
    let (ok, body) = match reply {
        Ok(b) => (true, b),
        Err(b) => (false, b),
    };
    println!("{}", String::from_utf8_lossy(&body));
    if !ok {
        bail!("{robot} did not take {}", args.command);
    }
    Ok(())
}
