//! The drive permit: granted only while the chain is healthy, renewed periodically, revoked at once.
//!
//! The actuator gate forwards track commands only while it holds a granted permit whose
//! `valid_until_ns` lies in the future. Renewal keeps a granted permit alive; if the supervisor
//! dies or hangs, the permit simply expires and the robot stops. A revocation is published the
//! moment the decision changes, without waiting for the next renewal.

use shm_types::{DrivePermit, Message};

/// Decides what to publish on `supervisor/permit`.
#[derive(Debug, Clone)]
pub struct PermitIssuer {
    validity_ns: u64,
    renew_ns: u64,
    granted: bool,
    epoch: u64,
    last_sent: Option<u64>,
}

impl PermitIssuer {
    /// `first_epoch` seeds the epoch (the supervisor uses its start time, so epochs keep increasing
    /// across supervisor restarts).
    pub fn new(validity_ns: u64, renew_ns: u64, first_epoch: u64) -> Self {
        Self {
            validity_ns,
            renew_ns,
            granted: false,
            epoch: first_epoch,
            last_sent: None,
        }
    }

    pub fn is_granted(&self) -> bool {
        self.granted
    }

    /// The permit to publish at `now_ns` given whether driving is allowed (`allow`): at once when
    /// the decision changes, else every renewal period (a revoked permit is repeated too, so a
    /// reader that joins late learns it without waiting for a change).
    pub fn update(&mut self, now_ns: u64, allow: bool) -> Option<DrivePermit> {
        let changed = allow != self.granted;
        let due = self
            .last_sent
            .is_none_or(|t| now_ns.saturating_sub(t) >= self.renew_ns);
        if !(changed || due) {
            return None;
        }
        if changed {
            self.granted = allow;
            self.epoch += 1;
        }
        self.last_sent = Some(now_ns);
        let mut p = DrivePermit::zeroed();
        p.granted = u8::from(allow);
        p.epoch = self.epoch;
        p.valid_until_ns = if allow { now_ns + self.validity_ns } else { now_ns };
        Some(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn grants_renews_and_revokes_at_once() {
        let mut p = PermitIssuer::new(200 * MS, 50 * MS, 7);
        let first = p.update(0, false).unwrap();
        assert_eq!(
            (first.granted, first.epoch),
            (0, 7),
            "an explicit revocation at start"
        );
        assert_eq!(p.update(10 * MS, false), None);
        let g = p.update(20 * MS, true).unwrap();
        assert_eq!((g.granted, g.epoch, g.valid_until_ns), (1, 8, 220 * MS));
        assert_eq!(p.update(69 * MS, true), None);
        let r = p.update(70 * MS, true).unwrap();
        assert_eq!(
            (r.epoch, r.valid_until_ns),
            (8, 270 * MS),
            "a renewal keeps the epoch"
        );
        let revoked = p.update(71 * MS, false).unwrap();
        assert_eq!(
            (revoked.granted, revoked.epoch),
            (0, 9),
            "revoked without waiting"
        );
        assert!(revoked.valid_until_ns <= 71 * MS);
        assert!(!p.is_granted());
        assert!(p.update(121 * MS, false).is_some(), "the revocation is repeated");
    }

    #[test]
    fn a_granted_permit_never_lapses_between_renewals() {
        let mut p = PermitIssuer::new(200 * MS, 50 * MS, 0);
        let mut valid_until = 0;
        for t in (0..2_000).map(|i| i * MS) {
            if let Some(permit) = p.update(t, true) {
                valid_until = permit.valid_until_ns;
            }
            assert!(valid_until > t, "at {t} the last permit expired at {valid_until}");
        }
    }
}
