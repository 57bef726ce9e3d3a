//! `mavplan convert IN OUT`: turn a mission file into another format (chosen by the
//! extensions), e.g. a QGC `.plan` into Mission Planner `.waypoints` or into GeoJSON
//! or KML to look at in a GIS or Google Earth.

use std::path::PathBuf;

use clap::Args;

use crate::error::{CliResult, Exit, OrExit};
use crate::formats::{self, DEFAULT_FIRMWARE};
use crate::mission::Firmware;

#[derive(Debug, Args)]
pub struct ConvertArgs {
    /// Mission file to read (.plan, .waypoints, .geojson, .kml).
    pub input: PathBuf,
    /// Mission file to write; its extension chooses the format. Written whole or not
    /// at all.
    pub output: PathBuf,
    /// Autopilot the mission is for. Overrides the input's own firmware, and is the
    /// firmware assumed for inputs that do not record one (.waypoints; default
    /// ardupilot).
    #[arg(long, value_enum)]
    pub firmware: Option<Firmware>,
}

pub fn run(a: ConvertArgs) -> CliResult {
    let mut mission = formats::read_mission_with(&a.input, a.firmware.unwrap_or(DEFAULT_FIRMWARE))
        .or_exit(Exit::BadInput)?;
    if let Some(f) = a.firmware {
        // Moves DO_JUMP targets too when the numbering changes.
        formats::set_firmware(&mut mission, f);
    }
    formats::write_mission(&a.output, &mission).map_err(super::write_failure)?;
    errln!(
        "{}: {} items, home {}",
        a.output.display(),
        mission.items.len(),
        if mission.home.is_some() {
            "set"
        } else {
            "none"
        }
    );
    Ok(())
}
