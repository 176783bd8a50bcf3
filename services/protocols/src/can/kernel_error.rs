//! The Linux kernel's CAN error frames (`linux/can/error.h`), classified.
//!
//! A socketcan socket that enables `CAN_RAW_ERR_FILTER` receives the controller's error reports as
//! frames whose id word has `CAN_ERR_FLAG` set: the low bits say which classes of error the
//! report carries, the eight data bytes the details. Both the CAN owner (which counts them in its
//! heartbeat) and the operator's probe and replay classify them here, so a report reads the same
//! everywhere. Pure: bits in, classes out.

/// `CAN_ERR_FLAG`: the id word of an error frame.
pub const CAN_ERR_FLAG: u32 = 0x2000_0000;
/// `CAN_ERR_MASK`: every error class (the value for `CAN_RAW_ERR_FILTER` to receive them all).
pub const CAN_ERR_MASK: u32 = 0x1FFF_FFFF;
/// `CAN_EFF_FLAG`: a 29-bit (extended) identifier.
pub const CAN_EFF_FLAG: u32 = 0x8000_0000;
/// `CAN_RTR_FLAG`: a remote transmission request.
pub const CAN_RTR_FLAG: u32 = 0x4000_0000;
/// `CAN_SFF_MASK`: the 11-bit identifier.
pub const CAN_SFF_MASK: u32 = 0x0000_07FF;

/// The counter of classes without one of their own, and of reports with no known class bit.
const OTHER_COUNTER: &str = "can_err_other";

/// One error class bit of the id word (`CAN_ERR_*` in `linux/can/error.h`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ErrorClass {
    /// `CAN_ERR_TX_TIMEOUT` (0x001): a transmission timed out (by netdevice driver).
    TxTimeout,
    /// `CAN_ERR_LOSTARB` (0x002): lost arbitration (bit in data 0).
    LostArbitration,
    /// `CAN_ERR_CRTL` (0x004): controller problems (data 1: overflow, warning, passive).
    Controller,
    /// `CAN_ERR_PROT` (0x008): protocol violations (data 2 type, data 3 location).
    Protocol,
    /// `CAN_ERR_TRX` (0x010): transceiver status (data 4).
    Transceiver,
    /// `CAN_ERR_ACK` (0x020): no acknowledge on transmission.
    NoAck,
    /// `CAN_ERR_BUSOFF` (0x040): the controller went bus-off.
    BusOff,
    /// `CAN_ERR_BUSERROR` (0x080): a bus error (may flood).
    BusError,
    /// `CAN_ERR_RESTARTED` (0x100): the controller restarted after bus-off.
    Restarted,
    /// `CAN_ERR_CNT` (0x200): TX/RX error counters in data 6 and 7.
    Counters,
}

impl ErrorClass {
    /// Every class, in bit order.
    pub const ALL: [ErrorClass; 10] = [
        ErrorClass::TxTimeout,
        ErrorClass::LostArbitration,
        ErrorClass::Controller,
        ErrorClass::Protocol,
        ErrorClass::Transceiver,
        ErrorClass::NoAck,
        ErrorClass::BusOff,
        ErrorClass::BusError,
        ErrorClass::Restarted,
        ErrorClass::Counters,
    ];

    /// The class's bit in the id word.
    pub fn bit(self) -> u32 {
        1 << (self as u32)
    }

    /// A short name, for counters and reports.
    pub fn name(self) -> &'static str {
        match self {
            ErrorClass::TxTimeout => "tx_timeout",
            ErrorClass::LostArbitration => "lost_arbitration",
            ErrorClass::Controller => "controller",
            ErrorClass::Protocol => "protocol",
            ErrorClass::Transceiver => "transceiver",
            ErrorClass::NoAck => "no_ack",
            ErrorClass::BusOff => "bus_off",
            ErrorClass::BusError => "bus_error",
            ErrorClass::Restarted => "restarted",
            ErrorClass::Counters => "counters",
        }
    }

    /// The heartbeat counter a class is counted under. A heartbeat has twelve counter slots for
    /// the whole process, so the classes an operator acts on differently get one each (bus-off:
    /// the drives are cut off; controller: overflow or error-passive, the controller is losing
    /// frames; protocol: wiring, termination or bit timing) and the rest share one.
    pub fn counter(self) -> &'static str {
        match self {
            ErrorClass::BusOff => "can_err_bus_off",
            ErrorClass::Controller => "can_err_controller",
            ErrorClass::Protocol | ErrorClass::BusError => "can_err_protocol",
            _ => OTHER_COUNTER,
        }
    }
}

/// `CAN_ERR_CRTL_*` details (data byte 1).
pub mod controller {
    pub const RX_OVERFLOW: u8 = 0x01;
    pub const TX_OVERFLOW: u8 = 0x02;
    pub const RX_WARNING: u8 = 0x04;
    pub const TX_WARNING: u8 = 0x08;
    pub const RX_PASSIVE: u8 = 0x10;
    pub const TX_PASSIVE: u8 = 0x20;
    pub const ACTIVE: u8 = 0x40;
}

/// A classified kernel error frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct KernelErrorFrame {
    /// The class bits of the id word (`id & CAN_ERR_MASK`).
    pub class_bits: u32,
    /// The eight detail bytes (missing ones read as 0).
    pub data: [u8; 8],
}

impl KernelErrorFrame {
    /// The error frame an id word and data carry, or `None` if the id word is not an error
    /// frame's. Never fails otherwise: unknown class bits are kept and listed by nothing.
    pub fn from_raw(id_word: u32, data: &[u8]) -> Option<Self> {
        if id_word & CAN_ERR_FLAG == 0 {
            return None;
        }
        let mut d = [0u8; 8];
        let n = data.len().min(8);
        d[..n].copy_from_slice(&data[..n]);
        Some(Self {
            class_bits: id_word & CAN_ERR_MASK,
            data: d,
        })
    }

    /// The classes this report carries, in bit order.
    pub fn classes(&self) -> impl Iterator<Item = ErrorClass> + '_ {
        ErrorClass::ALL
            .into_iter()
            .filter(|c| self.class_bits & c.bit() != 0)
    }

    /// The heartbeat counters this report adds one to: each at most once, even when several
    /// classes share it; `can_err_other` for a report with no known class bit.
    pub fn counters(&self) -> Vec<&'static str> {
        let mut out: Vec<&'static str> = Vec::new();
        for c in self.classes() {
            let name = c.counter();
            if !out.contains(&name) {
                out.push(name);
            }
        }
        if out.is_empty() {
            out.push(OTHER_COUNTER);
        }
        out
    }

    pub fn is_bus_off(&self) -> bool {
        self.class_bits & ErrorClass::BusOff.bit() != 0
    }

    /// The controller's detail byte (`CAN_ERR_CRTL_*`), when the report has that class.
    pub fn controller_status(&self) -> Option<u8> {
        (self.class_bits & ErrorClass::Controller.bit() != 0).then_some(self.data[1])
    }

    /// TX and RX error counters, when the report has them (`CAN_ERR_CNT`).
    pub fn error_counters(&self) -> Option<(u8, u8)> {
        (self.class_bits & ErrorClass::Counters.bit() != 0).then_some((self.data[6], self.data[7]))
    }

    /// "bus_off+controller" style summary, for logs and reports.
    pub fn describe(&self) -> String {
        let names: Vec<&str> = self.classes().map(ErrorClass::name).collect();
        if names.is_empty() {
            format!("unknown(0x{:08X})", self.class_bits)
        } else {
            names.join("+")
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn classes_and_counters() {
        // cansend vcan0 20000080#0000000000000000: a bus error.
        let e = KernelErrorFrame::from_raw(0x2000_0080, &[0; 8]).unwrap();
        assert_eq!(e.classes().collect::<Vec<_>>(), vec![ErrorClass::BusError]);
        assert_eq!(e.counters(), vec!["can_err_protocol"]);
        // bus-off with a controller report: two counters.
        let e = KernelErrorFrame::from_raw(CAN_ERR_FLAG | 0x044, &[0, controller::TX_PASSIVE]).unwrap();
        assert!(e.is_bus_off());
        assert_eq!(e.controller_status(), Some(controller::TX_PASSIVE));
        assert_eq!(e.counters(), vec!["can_err_controller", "can_err_bus_off"]);
        assert_eq!(e.describe(), "controller+bus_off");
        // protocol and bus error share one counter.
        let e = KernelErrorFrame::from_raw(CAN_ERR_FLAG | 0x088, &[]).unwrap();
        assert_eq!(e.counters(), vec!["can_err_protocol"]);
        // error counters.
        let e = KernelErrorFrame::from_raw(CAN_ERR_FLAG | 0x200, &[0, 0, 0, 0, 0, 0, 97, 128]).unwrap();
        assert_eq!(e.error_counters(), Some((97, 128)));
        // no known bit: still counted.
        let e = KernelErrorFrame::from_raw(CAN_ERR_FLAG | 0x0100_0000, &[]).unwrap();
        assert_eq!(e.counters(), vec!["can_err_other"]);
        assert!(e.describe().starts_with("unknown"));
        assert!(KernelErrorFrame::from_raw(0x123, &[]).is_none());
    }
}
