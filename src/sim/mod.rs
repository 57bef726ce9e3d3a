//! A simulated vehicle that speaks the MAVLink mission protocol like PX4 or
//! ArduPilot, with seeded loss, duplication and reordering — for tests, demos and
//! trying the tool without SITL.
//!
//! [`SimVehicle`] is a sans-IO machine like the ground station's: [`run`] serves it
//! on a real connection, [`SimNet`] runs it against an [`crate::link::Endpoint`] in
//! simulated time.

pub mod faults;
pub mod net;
pub mod run;
pub mod vehicle;

pub use faults::{FaultConfig, Faults};
pub use net::{Direction, Fate, SimNet};
pub use run::{SimReport, serve};
pub use vehicle::{SimVehicle, VehicleConfig};
