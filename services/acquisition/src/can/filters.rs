//! Which CAN ids the CAN owner takes off the bus, as kernel receive filters.
//!
//! The list is derived, never typed: the drives' frames from [`DriveLink::consumed`] (the same
//! list the master decodes by) for the node ids of `robot.toml`, and the gyro board's COB-ID
//! from its frame format. On a socketcan interface they become `CAN_RAW_FILTER` entries, so a
//! flood of foreign frames is dropped in the kernel before it reaches the process's queue; the
//! simulator's bus applies the same list in software, so both backends deliver the same frames.
//! Pure.

use stair_protocols::can::kernel_error::{CAN_EFF_FLAG, CAN_RTR_FLAG, CAN_SFF_MASK};

use super::drive_link::DriveLink;
use super::master::MasterParams;

/// The ids the CAN owner consumes, sorted and without duplicates.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReceiveFilter {
    ids: Vec<u16>,
    /// Every frame passes (the operator's probe listens to the whole bus).
    all: bool,
}

impl ReceiveFilter {
    /// The drives' frames of `master` and the gyro board's `gyro_cob_id`.
    pub fn for_can_owner(master: &MasterParams, gyro_cob_id: u16) -> Self {
        let mut ids: Vec<u16> = master
            .nodes
            .iter()
            .flat_map(|&n| DriveLink::consumed(n))
            .filter_map(|f| f.id())
            .collect();
        ids.push(gyro_cob_id);
        ids.sort_unstable();
        ids.dedup();
        Self { ids, all: false }
    }

    /// Every standard and extended data frame: for a listener that reports the whole bus
    /// (`stairctl probe can`), not for the CAN owner.
    pub fn everything() -> Self {
        Self {
            ids: Vec::new(),
            all: true,
        }
    }

    pub fn ids(&self) -> &[u16] {
        &self.ids
    }

    /// Whether a classic data frame with this 11-bit id passes.
    pub fn accepts(&self, id: u16) -> bool {
        self.all || self.ids.binary_search(&id).is_ok()
    }

    /// `(can_id, can_mask)` pairs for `CAN_RAW_FILTER`: each id exactly, as a standard data frame
    /// (the EFF and RTR flags are in the mask and clear in the id, so neither a 29-bit frame with
    /// the same low bits nor a remote request matches).
    pub fn kernel_filters(&self) -> Vec<(u32, u32)> {
        if self.all {
            return vec![(0, 0)];
        }
        let mask = CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG;
        self.ids.iter().map(|&id| (u32::from(id), mask)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::can::drive_link::LinkParams;
    use stair_protocols::can::{CanFrame, CobFunction};

    fn master(nodes: [u8; 2]) -> MasterParams {
        MasterParams {
            link: LinkParams {
                master_node_id: 100,
                drive_heartbeat_ms: 20,
                drive_consumer_timeout_ms: 60,
                silent_ns: 100_000_000,
                sdo_timeout_ns: 50_000_000,
                sdo_retries: 3,
            },
            master_heartbeat_ns: 20_000_000,
            nodes,
            counts_per_m_s: 2546.0,
        }
    }

    #[test]
    fn the_ids_of_the_robot() {
        let f = ReceiveFilter::for_can_owner(&master([1, 2]), 0x190);
        assert_eq!(
            f.ids(),
            &[0x081, 0x082, 0x181, 0x182, 0x190, 0x581, 0x582, 0x701, 0x702]
        );
        assert!(f.accepts(0x190) && !f.accepts(0x201) && !f.accepts(0x764));
        let k = f.kernel_filters();
        assert_eq!(k.len(), 9);
        assert_eq!(k[0], (0x081, 0xC000_07FF));
        let all = ReceiveFilter::everything();
        assert!(all.accepts(0x123) && all.kernel_filters() == vec![(0, 0)]);
    }

    #[test]
    fn the_filter_passes_exactly_what_the_master_consumes() {
        let params = master([5, 9]);
        let f = ReceiveFilter::for_can_owner(&params, 0x190);
        let mut links = params.nodes.map(|n| DriveLink::new(n, params.link));
        for id in 0..=CanFrame::MAX_ID {
            let frame = CanFrame::new(id, &[0; 8]).unwrap();
            let consumed = links.iter_mut().any(|l| l.on_frame(&frame, 0)) || id == 0x190;
            assert_eq!(f.accepts(id), consumed, "0x{id:03X} {:?}", CobFunction::of(id));
        }
    }
}
