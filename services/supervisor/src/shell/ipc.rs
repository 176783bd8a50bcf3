//! The supervisor's iceoryx2 side: creating every service of the set up front, its own ports, and
//! reading the node list (adoption, dead nodes, another supervisor).

use std::time::Duration;

use anyhow::Context;
use iceoryx2::config::Config;
use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;
use shm_types::{
    AttitudeEstimate, DrivePermit, Heartbeat, LifecycleRequest, LifecycleResponse, Message, OperatorRequest,
    OperatorResponse, Topic, TopicVisitor, topics,
};
use stair_runtime::lifecycle::ServiceHold;
use stair_runtime::{Publisher, Runtime, RuntimeError, Subscriber};
use tracing::warn;

/// Create (or open, when a set is still running) every topic of `shm_types` with its QoS and the
/// estimator's checkpoint blackboard, and keep them open for the supervisor's lifetime.
pub fn create_services(rt: &Runtime) -> anyhow::Result<ServiceHold> {
    struct Creator<'a> {
        rt: &'a Runtime,
        hold: ServiceHold,
    }
    impl TopicVisitor for Creator<'_> {
        type Error = RuntimeError;
        fn visit<T: Message>(&mut self, topic: &Topic<T>) -> Result<(), RuntimeError> {
            self.hold.hold(self.rt, topic)
        }
    }
    let mut c = Creator {
        rt,
        hold: ServiceHold::new(),
    };
    topics::visit_all(&mut c)?;
    hold_checkpoint(rt.node(), &mut c.hold)?;
    Ok(c.hold)
}

/// The checkpoint blackboard, created through the same code the estimator opens it with (its
/// slots are described in `stair_runtime::checkpoint`), so the two can never disagree.
fn hold_checkpoint(node: &Node<ipc::Service>, hold: &mut ServiceHold) -> anyhow::Result<()> {
    let bb = stair_runtime::checkpoint::open_or_create(node)?;
    hold.hold_other(topics::ESTIMATOR_CHECKPOINT, bb);
    Ok(())
}

/// The supervisor's own ports.
#[derive(Debug)]
pub struct Ports {
    pub heartbeats: Subscriber<Heartbeat>,
    pub responses: Subscriber<LifecycleResponse>,
    pub attitude: Subscriber<AttitudeEstimate>,
    /// Operators' STOP and CLIMB (the ground-station link, local tools).
    pub operator: Subscriber<OperatorRequest>,
    pub requests: Publisher<LifecycleRequest>,
    pub permit: Publisher<DrivePermit>,
    pub operator_answers: Publisher<OperatorResponse>,
}

impl Ports {
    pub fn open(rt: &Runtime) -> anyhow::Result<Self> {
        Ok(Self {
            heartbeats: rt.subscriber(&topics::HEARTBEAT, None)?,
            responses: rt.subscriber(&topics::LIFECYCLE_RESPONSE, None)?,
            attitude: rt.subscriber(&topics::ATTITUDE, None)?,
            operator: rt.subscriber(&topics::OPERATOR_REQUEST, None)?,
            requests: rt.publisher(&topics::LIFECYCLE_REQUEST)?,
            permit: exclusive_publisher(rt, &topics::DRIVE_PERMIT)?,
            operator_answers: rt.publisher(&topics::OPERATOR_RESPONSE)?,
        })
    }
}

/// A publisher on a topic that allows one: a previous supervisor killed a moment ago may still
/// hold the slot until its dead node is cleaned up, so clean up and retry for a while.
fn exclusive_publisher<T: Message>(rt: &Runtime, topic: &Topic<T>) -> anyhow::Result<Publisher<T>> {
    let mut last = None;
    for _ in 0..50 {
        match rt.publisher(topic) {
            Ok(p) => return Ok(p),
            Err(e) => {
                last = Some(e);
                rt.node().blocking_cleanup_dead_nodes(Duration::from_millis(10));
                std::thread::sleep(Duration::from_millis(10));
            }
        }
    }
    Err(last.expect("at least one attempt")).with_context(|| format!("publishing {}", topic.name))
}

/// A node found in the namespace: its name and process id.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeSeen {
    pub name: String,
    pub pid: u32,
    pub alive: bool,
}

/// Every node of the namespace with its liveness; the stale resources of dead ones are removed.
pub fn scan_nodes(config: &Config) -> (Vec<NodeSeen>, u64) {
    let seen = list_nodes(config);
    let cleaned = remove_dead_nodes(config);
    (seen, cleaned)
}

/// Every node of the namespace with its liveness, touching nothing: cheap, unlike the cleanup.
pub fn list_nodes(config: &Config) -> Vec<NodeSeen> {
    let mut seen = Vec::new();
    each_node(config, |state| {
        let (details, alive) = match state {
            NodeState::Alive(v) => (v.details().clone(), true),
            NodeState::Dead(v) => (v.details().clone(), false),
            _ => return,
        };
        if let Some(d) = details {
            seen.push(NodeSeen {
                name: d.name().as_str().to_string(),
                pid: d.process_id().value() as u32,
                alive,
            });
        }
    });
    seen
}

/// Remove the stale resources of every dead node; how many were removed. Tens of milliseconds
/// for a process with many ports, so nothing urgent should wait behind it.
pub fn remove_dead_nodes(config: &Config) -> u64 {
    let mut cleaned = 0;
    each_node(config, |state| {
        if let NodeState::Dead(v) = state
            && v.try_remove_stale_resources().is_ok()
        {
            cleaned += 1;
        }
    });
    cleaned
}

fn each_node(config: &Config, mut each: impl FnMut(NodeState<ipc::Service>)) {
    let listed = Node::<ipc::Service>::list(config, |state| {
        each(state);
        CallbackProgression::Continue
    });
    if let Err(e) = listed {
        warn!("listing the iceoryx2 nodes failed: {e:?}");
    }
}
