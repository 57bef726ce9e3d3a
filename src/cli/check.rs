//! `mavplan check`: any mission file against the terrain, leg by leg and turn by turn.

use std::path::PathBuf;

use clap::Args;

use crate::coords::Wgs84;
use crate::error::{CliResult, Exit, Failure, OrExit};
use crate::formats;
use crate::mission::build::BuildError;
use crate::mission::check::CheckLimits;
use crate::mission::mission_check::{MissionCheck, MissionCheckError, check_mission};
use crate::mission::{Aircraft, Firmware, Home, VehicleKind};
use crate::terrain::Dem;

#[derive(Debug, Args)]
pub struct CheckArgs {
    /// The mission: .plan, .waypoints, .geojson or .kml.
    pub mission: PathBuf,
    /// The DEM to check against (any GDAL raster).
    #[arg(long)]
    pub dem: PathBuf,
    /// Required height above the ground along every leg, turn and loiter, metres.
    #[arg(long)]
    pub clearance: f64,
    /// Turn radius the autopilot flies at each waypoint, metres (default: the
    /// vehicle's; 0 for a multirotor that stops at each waypoint).
    #[arg(long)]
    pub turn_radius: Option<f64>,
    /// Ground within this distance either side of the track counts, metres.
    #[arg(long, default_value_t = 30.0)]
    pub lateral_margin: f64,
    /// Highest allowed altitude, metres AMSL.
    #[arg(long)]
    pub ceiling: Option<f64>,
    /// Steepest allowed climb along a leg, degrees.
    #[arg(long)]
    pub max_climb: Option<f64>,
    /// Steepest allowed descent along a leg, degrees.
    #[arg(long)]
    pub max_descent: Option<f64>,
    /// Vehicle type (sets the default turn radius and loiter behaviour).
    #[arg(long, value_enum, default_value = "fixed-wing")]
    pub vehicle: VehicleKind,
    /// Firmware to assume for a .waypoints file (it does not say).
    #[arg(long, value_enum)]
    pub firmware: Option<Firmware>,
    /// Home position for a mission file without one (a PX4 download holds none):
    /// LAT,LON, or LAT,LON,ALT with ALT in metres AMSL [default ALT: the DEM there].
    #[arg(long, allow_hyphen_values = true, value_name = "LAT,LON[,ALT]")]
    pub home: Option<String>,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

/// `--home LAT,LON[,ALT]`, the altitude from the DEM when not given.
fn parse_home(s: &str, dem: &Dem) -> Result<Home, Failure> {
    let parts: Vec<&str> = s.split(',').collect();
    let bad = || {
        Failure::msg(
            Exit::Usage,
            format!("--home '{s}': write LAT,LON or LAT,LON,ALT_AMSL"),
        )
    };
    let (ll, alt) = match parts.len() {
        2 => (s.to_string(), None),
        3 => (
            format!("{},{}", parts[0], parts[1]),
            Some(parts[2].trim().parse::<f64>().map_err(|_| bad())?),
        ),
        _ => return Err(bad()),
    };
    let p: Wgs84 = ll
        .parse()
        .map_err(|e| Failure::msg(Exit::Usage, format!("--home: {e}")))?;
    let alt = match alt {
        Some(a) => a,
        None => dem.sample(p).or_exit(Exit::BadInput)?.map_err(|e| {
            Failure::msg(
                Exit::BadInput,
                format!("--home {p}: the DEM there is {e}; give ALT"),
            )
        })?,
    };
    Ok(Home::new(p.lat_deg, p.lon_deg, alt))
}

pub fn run(a: CheckArgs) -> CliResult {
    for (name, v) in [
        ("--clearance", a.clearance),
        ("--lateral-margin", a.lateral_margin),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(Failure::msg(
                Exit::Usage,
                format!("{name} must be a distance of 0 m or more, not {v}"),
            ));
        }
    }
    let mut mission = match a.firmware {
        Some(f) => formats::read_mission_with(&a.mission, f),
        None => formats::read_mission(&a.mission),
    }
    .or_exit(Exit::BadInput)?;
    let dem = Dem::open(&a.dem).or_exit(Exit::BadInput)?;
    if let Some(h) = &a.home {
        if mission.home.is_some() {
            errln!("note: --home replaces the home position the file holds");
        }
        mission.home = Some(parse_home(h, &dem)?);
    }
    let (grid, frame) = dem.elevation_grid().or_exit(Exit::BadInput)?;
    let mut aircraft = Aircraft::defaults(a.vehicle);
    if let Some(r) = a.turn_radius {
        aircraft.turn_radius_m = r;
    }
    let limits = CheckLimits {
        clearance_m: a.clearance,
        lateral_margin_m: a.lateral_margin,
        ceiling_amsl_m: a.ceiling,
        max_climb_deg: a.max_climb,
        max_descent_deg: a.max_descent,
        step_m: CheckLimits::step_for(&grid),
    };
    let report = check_mission(
        &mission,
        &grid,
        &frame,
        &limits,
        &aircraft,
        aircraft.turn_radius_m,
    )
    .map_err(|e| match e {
        MissionCheckError::Mission(BuildError::NoHome) => {
            Failure::msg(Exit::BadInput, format!("{e} (--home LAT,LON)"))
        }
        e => Failure::new(Exit::BadInput, e),
    })?;
    if a.json {
        outln!(
            "{}",
            serde_json::to_string_pretty(&report).expect("plain data serializes")
        )?;
    } else {
        print_report(&a.mission.display().to_string(), &report)?;
    }
    if report.ok() {
        Ok(())
    } else {
        Err(Failure::msg(
            Exit::NoSafePlan,
            format!(
                "{} fails the terrain check: {}",
                a.mission.display(),
                report
                    .problems
                    .first()
                    .map_or("see the report", |p| p.message.as_str())
            ),
        ))
    }
}

/// The human-readable report.
pub fn print_report(name: &str, r: &MissionCheck) -> CliResult {
    outln!(
        "{name}: {} (clearance {:.0} m, turn radius {:.0} m)",
        if r.ok() { "PASS" } else { "FAIL" },
        r.clearance_m,
        r.turn_radius_m
    )?;
    for p in &r.parts {
        let c = p
            .min_clearance_m
            .map_or("unknown".into(), |c| format!("{c:7.1} m"));
        let at = p.at.map_or(String::new(), |w| format!(" at {w}"));
        let what = if p.from_item == p.to_item {
            format!("{} at item {}", p.kind, p.from_item)
        } else {
            format!("{} item {} -> {}", p.kind, p.from_item, p.to_item)
        };
        outln!(
            "  {:<4} {what:<24} min clearance {c}{at}",
            if p.ok { "ok" } else { "FAIL" }
        )?;
    }
    if let (Some(c), Some(at)) = (r.min_clearance_m, r.min_clearance_at) {
        outln!("  lowest clearance {c:.1} m at {at}")?;
    }
    for p in &r.problems {
        outln!("  problem: {}", p.message)?;
    }
    for n in &r.notes {
        outln!("  note: {n}")?;
    }
    Ok(())
}
