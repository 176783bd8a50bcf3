//! The `link` process: the thin shell between the set's iceoryx2 topics and Zenoh.
//!
//! It subscribes like any observer (heartbeats, attitude, latency snapshots, the drive permit,
//! the supervisor's operator answers), hands every sample to [`LinkTask`] and puts what comes out
//! on its Zenoh key, never waiting: a put that the network cannot take is dropped by Zenoh
//! (congestion control `Drop`), so a slow or absent ground station never slows this loop, and this
//! loop never touches the hot chain. Queries (`status`, `latency`, `command/<name>`) are polled
//! every [`POLL`] from bounded queues ([`stair_link::queue`]): a flood beyond [`QUERY_QUEUE`] is
//! refused, and counted in the heartbeat as `query_dropped`.

use std::collections::HashMap;
use std::time::Duration;

use anyhow::Context;
use shm_types::topics;
use stair_link::commands::{Commands, Reply};
use stair_link::queue::{self, Waiting};
use stair_link::task::{LinkTask, Outgoing};
use stair_link::{LinkConfig, session};
use stair_runtime::lifecycle::process_name;
use stair_runtime::{Flow, Runtime, Stamp, Wake, clock};
use tracing::{info, warn};
use zenoh::Wait;
use zenoh::qos::CongestionControl;
use zenoh::query::{Query, Queryable};

/// How often queries are served and due telemetry is sent.
const POLL: Duration = Duration::from_millis(20);
/// Queries of one kind waiting to be served; a flood's further queries are refused.
const QUERY_QUEUE: usize = 16;

/// Command line of the `link` binary (the supervisor passes `--config DIR`).
#[derive(Debug, clap::Parser)]
#[command(
    name = "link",
    version,
    about = "The ground-station link: telemetry out over Zenoh under stair/<robot>/, operator commands in"
)]
struct Cli {
    #[command(flatten)]
    process: stair_runtime::cli::ProcessArgs,
}

fn main() -> std::process::ExitCode {
    stair_runtime::init_logging_with(stair_link::refusals::layer());
    let cli: Cli = stair_runtime::cli::parse();
    stair_runtime::cli::report("link", run(&cli))
}

/// Wall clock minus CLOCK_MONOTONIC, ns.
fn clock_offset_ns() -> i128 {
    let unix = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap_or_default()
        .as_nanos() as i128;
    unix - clock::monotonic_ns() as i128
}

/// A declared queryable (undeclared when dropped) and the queries it accepted.
struct Queries {
    _declared: Queryable<()>,
    waiting: Waiting<Query>,
}

impl Queries {
    fn declare(session: &zenoh::Session, key: String) -> anyhow::Result<Self> {
        let (offer, waiting) = queue::bounded(QUERY_QUEUE);
        let declared = session
            .declare_queryable(&key)
            .callback(move |q| offer.offer(q))
            .wait()
            .map_err(|e| anyhow::anyhow!("declaring queryable {key}: {e}"))?;
        Ok(Self {
            _declared: declared,
            waiting,
        })
    }

    fn take(&self) -> Option<Query> {
        self.waiting.take()
    }

    fn refused(&self) -> u64 {
        self.waiting.refused()
    }
}

/// The growth of a running total (Zenoh's refusals, the queues', the budget's drops) since it was
/// last looked at: the heartbeat's counters only add, so each total is reported as its increments.
#[derive(Debug, Default)]
struct Growth {
    reported: u64,
}

impl Growth {
    fn since_last(&mut self, total: u64) -> Option<u64> {
        let grown = total.checked_sub(self.reported).filter(|&n| n > 0)?;
        self.reported = total;
        Some(grown)
    }
}

fn run(cli: &Cli) -> anyhow::Result<()> {
    let dir = cli.process.config_dir()?;
    let config: LinkConfig = dir.load("link.toml")?;
    let robot = config.robot_name();
    let rt = Runtime::from_config(&process_name("link"), &dir)?;
    let dictionary = dir.root().join(&config.credentials_file);
    let zconfig = session::link_config(&config.listen, &dictionary)?;

    let heartbeats = rt.subscriber(&topics::HEARTBEAT, None)?;
    let attitude = rt.subscriber(&topics::ATTITUDE, None)?;
    let latency = rt.subscriber(&topics::LATENCY, None)?;
    let permit = rt.subscriber(&topics::DRIVE_PERMIT, None)?;
    let answers = rt.subscriber(&topics::OPERATOR_RESPONSE, None)?;
    let requests = rt.publisher(&topics::OPERATOR_REQUEST)?;

    let session = zenoh::open(zconfig)
        .wait()
        .map_err(|e| anyhow::anyhow!("opening the Zenoh session on {:?}: {e}", config.listen))?;
    let mut task = LinkTask::new(&config, &robot, clock_offset_ns());
    let keys = task.keys().clone();
    let status_q = Queries::declare(&session, keys.status())?;
    let latency_q = Queries::declare(&session, keys.latency())?;
    let command_q = Queries::declare(&session, keys.commands())?;
    let mut commands = Commands::new(clock::monotonic_ns(), config.command_timeout_ms * 1_000_000);
    let mut waiting: HashMap<u64, Query> = HashMap::new();
    info!(robot, listen = ?config.listen, "link up: telemetry under stair/{robot}/");

    let put = |out: Vec<Outgoing>| {
        for o in out {
            let sent = session
                .put(&o.key, o.payload)
                .congestion_control(CongestionControl::Drop)
                .wait();
            if let Err(e) = sent {
                warn!(key = o.key, "put failed: {e}");
            }
        }
    };
    let reply = |q: &Query, r: &Reply| {
        let body = serde_json::to_vec(r).expect("a reply serialises");
        let sent = if r.ok() {
            q.reply(q.key_expr().clone(), body).wait()
        } else {
            q.reply_err(body).wait()
        };
        if let Err(e) = sent {
            warn!("reply failed: {e}");
        }
    };
    let mut auth_refused = Growth::default();
    let mut queries_refused = Growth::default();
    let mut budget_dropped = Growth::default();
    rt.set_state(shm_types::ProcessState::ACTIVE);

    rt.run(
        &[&heartbeats, &attitude, &latency, &permit, &answers],
        &[POLL],
        |wake| {
            let now = clock::monotonic_ns();
            match wake {
                Wake::Data(i) if i.is(&heartbeats) => {
                    while let Some(h) = heartbeats.receive()? {
                        put(task.on_heartbeat(&h, h.header().published_ns, now));
                    }
                }
                Wake::Data(i) if i.is(&attitude) => {
                    while let Some(a) = attitude.receive()? {
                        put(task.on_attitude(&a, a.header(), now));
                    }
                }
                Wake::Data(i) if i.is(&latency) => {
                    while let Some(s) = latency.receive()? {
                        task.on_latency(&s);
                    }
                }
                Wake::Data(i) if i.is(&permit) => {
                    while let Some(p) = permit.receive()? {
                        put(task.on_permit(&p, now));
                    }
                }
                Wake::Data(i) if i.is(&answers) => {
                    while let Some(a) = answers.receive()? {
                        if let Some((id, r)) = commands.on_response(&a)
                            && let Some(q) = waiting.remove(&id)
                        {
                            info!(
                                command = r.command,
                                outcome = r.outcome,
                                "operator command answered"
                            );
                            reply(&q, &r);
                        }
                    }
                }
                Wake::Timer(_) => {
                    put(task.tick(now));
                    while let Some(q) = status_q.take() {
                        let _ = q.reply(q.key_expr().clone(), task.status_json(now)).wait();
                    }
                    while let Some(q) = latency_q.take() {
                        let _ = q.reply(q.key_expr().clone(), task.latency_json()).wait();
                    }
                    while let Some(q) = command_q.take() {
                        let name = keys
                            .command_of(q.key_expr().as_str())
                            .unwrap_or_default()
                            .to_string();
                        let origin = q
                            .parameters()
                            .get("origin")
                            .map_or_else(|| "ground".to_string(), str::to_string);
                        match commands.submit(&name, &origin, now) {
                            Ok((id, request)) => {
                                info!(command = name, origin, "operator command to the supervisor");
                                requests.send(Stamp::sensor(now), &request)?;
                                waiting.insert(id, q);
                            }
                            Err(r) => {
                                rt.telemetry().reject(&format!("command_{}", r.outcome));
                                reply(&q, &r);
                            }
                        }
                    }
                    for (id, r) in commands.expire(now) {
                        if let Some(q) = waiting.remove(&id) {
                            warn!(
                                command = r.command,
                                "the supervisor did not answer an operator command"
                            );
                            reply(&q, &r);
                        }
                    }
                    if let Some(n) = auth_refused.since_last(stair_link::refusals::refused()) {
                        warn!(refused = n, "connections refused for their credentials");
                        rt.telemetry().reject_n("auth_refused", n);
                    }
                    let flooded = status_q.refused() + latency_q.refused() + command_q.refused();
                    if let Some(n) = queries_refused.since_last(flooded) {
                        warn!(
                            refused = n,
                            "queries refused: more than {QUERY_QUEUE} of a kind waiting"
                        );
                        rt.telemetry().reject_n("query_dropped", n);
                    }
                    if let Some(n) = budget_dropped.since_last(task.dropped()) {
                        rt.telemetry().count("budget_dropped", n);
                    }
                }
                Wake::Data(_) | Wake::Deadline(_) => return Err(wake.unrouted()),
            }
            Ok(Flow::Continue)
        },
    )
    .context("the link's loop")?;
    session
        .close()
        .wait()
        .map_err(|e| anyhow::anyhow!("closing the Zenoh session: {e}"))?;
    Ok(())
}
