//! `mavplan convert IN OUT`: turn a mission file into another format (chosen by the
//! extensions), e.g. a QGC `.plan` into Mission Planner `.waypoints` or into GeoJSON
//! or KML to look at in a GIS or Google Earth.

use std::path::PathBuf;

use clap::Args;

use crate::coords::Wgs84;
use crate::error::{CliResult, Exit, Failure, OrExit};
use crate::formats::{self, DEFAULT_FIRMWARE};
use crate::mission::{Firmware, Home, Mission};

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
    /// Home position to give a mission without one (or to replace the input's):
    /// LAT,LON,ALT with ALT in metres AMSL. A .waypoints file needs a home.
    #[arg(long, allow_hyphen_values = true, value_name = "LAT,LON,ALT")]
    pub home: Option<String>,
}

/// `--home LAT,LON,ALT`, checked as a file's home is.
fn parse_home(s: &str) -> Result<Home, Failure> {
    let bad = |why: String| Failure::msg(Exit::BadInput, format!("--home '{s}': {why}"));
    let (ll, alt) = s
        .rsplit_once(',')
        .ok_or_else(|| bad("write LAT,LON,ALT_AMSL".into()))?;
    let p: Wgs84 = ll.parse().map_err(|e| bad(format!("{e}")))?;
    let alt: f64 = alt
        .trim()
        .parse()
        .map_err(|_| bad(format!("altitude '{alt}' is not a number")))?;
    let home = Home::new(p.lat_deg, p.lon_deg, alt);
    let mut probe = Mission::new(Firmware::Px4, 0);
    probe.home = Some(home);
    formats::check_numbers(&probe).map_err(|e| bad(e.to_string()))?;
    Ok(home)
}

pub fn run(a: ConvertArgs) -> CliResult {
    let mut mission = formats::read_mission_with(&a.input, a.firmware.unwrap_or(DEFAULT_FIRMWARE))
        .or_exit(Exit::BadInput)?;
    if let Some(h) = &a.home {
        mission.home = Some(parse_home(h)?);
    }
    if let Some(f) = a.firmware {
        // Moves DO_JUMP targets too when the numbering changes.
        formats::set_firmware(&mut mission, f);
    }
    formats::write_mission(&a.output, &mission).map_err(super::write_failure)?;
    // Only a .plan has a place for the fence and rally points; say so rather than drop
    // them without a word.
    let to_plan = a
        .output
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("plan"));
    let carries = !(mission.fence.is_empty() && mission.rally.is_empty());
    if carries && !to_plan {
        errln!(
            "note: {} does not carry the fence ({} items) or the rally points ({}): keep the \
             .plan, or use the NAME.fence.waypoints and NAME.rally.waypoints `plan` writes",
            a.output.display(),
            mission.fence.to_items().len(),
            mission.rally.len()
        );
    }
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
