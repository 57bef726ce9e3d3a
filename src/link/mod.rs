//! The MAVLink link: connection addresses, the ground station as sans-IO state
//! machines, the tokio driver that runs them, verification of an upload against its
//! read-back, and MAVLink 2 signing keys.
//!
//! ```text
//! socket -> driver (tokio) -> endpoint::Endpoint (pure) -> protocol::Transfer (pure)
//!                          <-          poll_transmit / poll_timeout / events      <-
//! ```
//!
//! Which decision lives where:
//! - [`endpoint`]: our heartbeat and its timer, vehicle discovery (how long to wait,
//!   several vehicles are an error, the autopilot component wins), firmware from
//!   HEARTBEAT.autopilot, one transfer at a time, cancel, and numbering a mission for
//!   the vehicle (DO_JUMP targets via [`crate::mission::Mission::for_firmware`]).
//! - [`protocol`]: one upload, download or clear of one list (mission, fence or rally,
//!   [`MissionList`]): what to send next, when to resend (the step timeout follows the
//!   measured round trip, [`rto`]), when to give up, what a refusal means.
//! - [`driver`]: nothing but I/O: opens the connection, feeds the endpoint messages
//!   and the clock, sends what it emits, and turns its events into [`Link`]'s async
//!   calls. Error messages gain the address there.
//! - [`verify`]: whether a read-back matches what was sent.
//!
//! Both machines, and the simulated vehicle ([`crate::sim::SimVehicle`]), have the
//! shape of [`Machine`], so [`crate::sim::SimNet`] runs them against each other in
//! simulated time: discovery, loss and cancel are tested without sockets or sleeping.
//!
//! Typical use (what `mavplan upload` does):
//!
//! ```text
//! let mut link = Link::connect(&LinkOptions::new("tcpout:127.0.0.1:5760".parse()?)).await?;
//! let report = link.upload_lists(&mission, &MissionList::ALL, &mut |p| ..).await?; // upload + read back
//! if !report.verified() { /* report.lists[i].verify.describe() */ }
//! ```

use std::time::Instant;

use mavlink::dialects::ardupilotmega::MavMessage;

pub mod address;
pub mod driver;
pub mod endpoint;
pub mod protocol;
pub mod rto;
pub mod signing;
pub mod verify;
pub mod wire;

#[cfg(test)]
mod endpoint_tests;
#[cfg(test)]
mod tests;

pub use address::{AddressError, LinkAddress};
pub use driver::{Link, LinkError, LinkOptions, ListReport, Progress, UploadReport};
pub use endpoint::{
    DiscoveryError, Endpoint, EndpointConfig, EndpointError, EndpointEvent, GCS, Vehicle,
};
pub use protocol::{
    Event, MissionList, Operation, Outcome, ProtocolError, Timing, Transfer, TransferStats,
};
pub use signing::SigningKey;
pub use verify::VerifyReport;
pub use wire::Peer;

/// The shape of every sans-IO machine on the link (quinn-proto's): it is given
/// messages and time and asked what to send and when to be woken. It never reads a
/// clock or touches a socket. Events are each machine's own (`poll_event`).
pub trait Machine {
    /// A message arrived from `from` at `now`.
    fn handle(&mut self, now: Instant, from: Peer, msg: &MavMessage);
    /// Time passed; call at or after [`Machine::poll_timeout`].
    fn handle_timeout(&mut self, now: Instant);
    /// The next message to send, if any.
    fn poll_transmit(&mut self) -> Option<MavMessage>;
    /// When to call [`Machine::handle_timeout`] next; None when nothing is pending.
    fn poll_timeout(&self) -> Option<Instant>;
}
