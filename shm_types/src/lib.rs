//! The one definition of every message of the stair-climbing pipeline, of every topic name and of
//! every topic's quality of service.
//!
//! Each message is `#[repr(C)]`, fixed-size and [`ZeroCopySend`], so iceoryx2 can place it in shared
//! memory and a subscriber reads it in place. Every sample also carries a [`Header`] as its iceoryx2
//! user header (stamped by the runtime, never by hand), so any process can measure the hop it
//! received and the end-to-end age of the data it acts on. The type names are pinned with
//! `#[type_name]` and a version: a layout change must bump the version, and the layout tests in
//! `tests/layout.rs` make such a change deliberate.
//!
//! No other crate spells a topic name: they all use the constants of [`topics`].

pub mod align;
mod header;
pub mod messages;
mod name;
pub mod topics;

pub use align::{HeldInputs, NotHeld, Tally};
pub use header::{Header, SourceId};
pub use iceoryx2::prelude::ZeroCopySend;
pub use messages::*;
pub use name::FixedName;
pub use topics::{Qos, Topic, TopicVisitor};

/// A message type that may travel on a topic.
///
/// # Safety
/// The all-zero bit pattern must be a valid value of the type (true for the plain numeric structs of
/// this crate: integers, floats, byte arrays and nested such structs). The runtime relies on it to
/// hand out zero-initialised loans of large samples (camera frames) without building them on the stack.
pub unsafe trait Message: ZeroCopySend + core::fmt::Debug + Send + 'static {
    /// The all-zero value: the starting point for building a message field by field.
    fn zeroed() -> Self
    where
        Self: Sized,
    {
        // SAFETY: the trait's contract is that all-zero is a valid value.
        unsafe { core::mem::zeroed() }
    }
}
