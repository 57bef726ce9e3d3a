//! Missions: the model the formats read and write and the link uploads; the
//! aircraft's limits; the flown path through waypoints and its terrain check; and
//! the step from a planned curve to the fewest waypoints that fly it safely.

pub mod aircraft;
pub mod build;
pub mod check;
pub mod fence;
pub mod fence_plan;
pub mod flight;
pub mod flight_path;
pub mod mission_check;
pub mod model;
pub mod waypoints;

pub use aircraft::{Aircraft, VehicleKind};
pub use model::{AltFrame, Firmware, Home, Mission, MissionItem, cmd, frame, mav_type};
