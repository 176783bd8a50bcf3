//! The estimator's warm-restart state in shared memory: an iceoryx2 blackboard holding one
//! [`EstimatorCheckpoint`], written by the estimator every cycle and read back by a restarted
//! estimator so it resumes instead of converging again.
//!
//! The supervisor creates the blackboard up front (it outlives the estimator); the estimator opens
//! it, or creates it when it runs without a supervisor.
//!
//! The blackboard holds [`SLOTS`] entries, not one: iceoryx2 marks an entry as owned by its writer
//! in shared memory, and a writer killed with SIGKILL never releases that mark. A restarted
//! estimator therefore writes to the first slot no (dead) writer owns, and reads the freshest slot.
//! Each crash retires one slot until the blackboard is created anew (a supervisor restart).

use iceoryx2::port::reader::EntryHandle;
use iceoryx2::port::writer::EntryHandleMut;
use iceoryx2::prelude::*;
use shm_types::{EstimatorCheckpoint, Message, topics};

use crate::error::reason;
use crate::{Runtime, RuntimeError};

/// Entries of the blackboard: crashes of the estimator survived before the slots run out.
pub const SLOTS: u64 = 16;

pub type CheckpointService = iceoryx2::service::port_factory::blackboard::PortFactory<ipc::Service, u64>;

/// Open the checkpoint blackboard, creating it (holding a zeroed checkpoint) if nobody has.
pub fn open_or_create(node: &Node<ipc::Service>) -> Result<CheckpointService, RuntimeError> {
    let fail = |e: String| RuntimeError::OpenTopic {
        topic: topics::ESTIMATOR_CHECKPOINT,
        reason: e,
    };
    let name: ServiceName = topics::ESTIMATOR_CHECKPOINT
        .try_into()
        .map_err(|e| fail(reason(e)))?;
    // Another process may be creating it at this moment: open, else create, else wait and retry.
    let mut last_error = String::new();
    for _ in 0..50 {
        if let Ok(s) = node.service_builder(&name).blackboard_opener::<u64>().open() {
            return Ok(s);
        }
        let mut creator = node.service_builder(&name).blackboard_creator::<u64>();
        for key in 0..SLOTS {
            creator = creator.add::<EstimatorCheckpoint>(key, EstimatorCheckpoint::zeroed());
        }
        match creator.create() {
            Ok(s) => return Ok(s),
            Err(e) => last_error = reason(e),
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    Err(fail(last_error))
}

/// The estimator's handle: read the last checkpoint, write a new one.
pub struct CheckpointStore {
    writer_entry: EntryHandleMut<ipc::Service, u64, EstimatorCheckpoint>,
    reader_entries: Vec<EntryHandle<ipc::Service, u64, EstimatorCheckpoint>>,
    _writer: iceoryx2::port::writer::Writer<ipc::Service, u64>,
    _reader: iceoryx2::port::reader::Reader<ipc::Service, u64>,
    _service: CheckpointService,
}

impl core::fmt::Debug for CheckpointStore {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str("CheckpointStore")
    }
}

impl CheckpointStore {
    /// Open the store as its (only) writer.
    pub fn open(rt: &Runtime) -> Result<Self, RuntimeError> {
        let service = open_or_create(rt.node())?;
        let port = |p: &'static str, e: String| RuntimeError::CreatePort {
            topic: topics::ESTIMATOR_CHECKPOINT,
            port: p,
            reason: e,
        };
        let writer = service
            .writer_builder()
            .create()
            .map_err(|e| port("writer", reason(e)))?;
        let reader = service
            .reader_builder()
            .create()
            .map_err(|e| port("reader", reason(e)))?;
        let reader_entries = (0..SLOTS)
            .map(|key| reader.entry::<EstimatorCheckpoint>(&key))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| port("reader entry", reason(e)))?;
        let writer_entry = (0..SLOTS)
            .find_map(|key| writer.entry::<EstimatorCheckpoint>(&key).ok())
            .ok_or_else(|| {
                port(
                    "writer entry",
                    format!("all {SLOTS} slots are held by writers that crashed; restart the supervisor"),
                )
            })?;
        Ok(Self {
            writer_entry,
            reader_entries,
            _writer: writer,
            _reader: reader,
            _service: service,
        })
    }

    /// The freshest checkpoint of any slot (zeroed, `valid_at_ns == 0`, when none was written).
    pub fn load(&self) -> EstimatorCheckpoint {
        self.reader_entries
            .iter()
            .map(|e| *e.get())
            .max_by_key(|c| c.valid_at_ns)
            .unwrap_or_else(EstimatorCheckpoint::zeroed)
    }

    pub fn store(&mut self, checkpoint: &EstimatorCheckpoint) {
        self.writer_entry.update_with_copy(*checkpoint);
    }
}
