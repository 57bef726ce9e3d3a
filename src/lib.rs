//! mavplan: terrain-aware UAV mission planning from real DEMs (Sun et al. 2011) to
//! MAVLink missions.
//!
//! The crate is a pipeline, one module per step (`docs/architecture.md` in the
//! repository): [`terrain`] -> [`plan`] -> [`mission`] -> [`formats`] -> [`link`].
//! [`pipeline`] runs the main job as one call; [`cli`] only turns flags into a
//! [`MissionRequest`] and prints what comes back.
//!
//! Plan the shipped Rainier mission (`missions/rainier.toml`) and write its files:
//!
//! ```
//! use mavplan::mission::VehicleKind;
//! use mavplan::{MissionRequest, Terrain, Wgs84, plan_mission, write_mission_files};
//!
//! let terrain = Terrain::open("dem/mt_rainier_srtm3_epsg4326.tif".as_ref())?;
//! let mut req = MissionRequest::new(
//!     "46.99,-121.92".parse::<Wgs84>()?, // start: the Carbon River valley
//!     "47.000,-121.935".parse::<Wgs84>()?, // direction point: the take-off heading
//!     "46.62,-121.58".parse::<Wgs84>()?, // goal: the Cowlitz valley
//!     150.0,                             // clearance, m
//!     2900.0,                            // ceiling, m AMSL
//!     VehicleKind::FixedWing,
//! );
//! req.skeleton_alt_amsl_m = Some(2400.0);
//! req.aircraft.turn_radius_m = 400.0;
//! req.planner.seed = 1;
//! let planned = plan_mission(&terrain, &req, &mavplan::pipeline::no_progress)?;
//! assert!(planned.check.ok());
//! // Nothing on the flown path, turns and loiter included, comes closer than 150 m.
//! assert!(planned.check.min_clearance_m.unwrap() >= 150.0);
//!
//! let dir = tempfile::tempdir()?;
//! let files = write_mission_files(&planned, dir.path(), "rainier")?;
//! assert!(files.plan.ends_with("rainier.plan"));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod cli;
pub mod coords;
pub mod error;
pub mod formats;
pub mod gallop;
pub mod io_util;
pub mod link;
mod memo;
pub mod mission;
pub mod pipeline;
pub mod plan;
pub mod render;
mod scratch;
pub mod sim;
pub mod terrain;

pub use coords::Wgs84;
pub use error::{CliResult, Exit, Failure, OrExit};
pub use pipeline::{
    MissionError, MissionRequest, PlannedMission, Terrain, plan_mission, write_mission_files,
};
