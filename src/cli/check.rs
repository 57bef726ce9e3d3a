//! `mavplan check`: any mission file against the terrain, leg by leg and turn by turn.

use std::path::PathBuf;

use clap::Args;

use crate::coords::Wgs84;
use crate::error::{CliResult, Exit, Failure, OrExit};
use crate::formats;
use crate::mission::build::{BuildError, default_loiter_radius_m};
use crate::mission::check::{CheckLimits, ProblemKind};
use crate::mission::flight::FlightSettings;
use crate::mission::mission_check::{
    MissionCheck, MissionCheckError, ProblemSummary, check_mission_with,
};
use crate::mission::{Aircraft, Firmware, Home, Mission, VehicleKind};
use crate::pipeline::{MissionRequest, Terrain};
use crate::terrain::Dem;

#[derive(Debug, Args)]
pub struct CheckArgs {
    #[command(flatten)]
    pub input: CheckInput,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
    /// Fail the check (exit 4) when the home altitude is more than 100 m from the DEM's
    /// height there, instead of warning.
    #[arg(long)]
    pub strict: bool,
}

/// The mission, the DEM and the vehicle settings a check runs with (`mavplan render`
/// takes the same, so its lowest-clearance ring is the check's).
#[derive(Debug, Args)]
pub struct CheckInput {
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
    /// The autopilot's RTL altitude, metres above home, for a mission that returns to
    /// launch (RTL_ALTITUDE on ArduPlane, RTL_ALT/100 on ArduCopter, RTL_RETURN_ALT on
    /// PX4); without it such a mission fails, its way home unknown.
    #[arg(long, value_name = "M")]
    pub rtl_alt: Option<f64>,
}

/// How far the home altitude may be from the DEM's height under it before the check
/// warns (or, with `--strict`, fails): a home that far off puts every relative
/// altitude, and so every clearance, off by as much. 100 m is well beyond the few
/// metres between a DEM and a GNSS/barometric home, and below any real error.
pub const HOME_DEM_TOLERANCE_M: f64 = 100.0;

/// The check's numbers, held to the same ranges as `plan`'s (exit 3 otherwise).
fn validate_limits(a: &CheckInput) -> CliResult {
    let max_d = MissionRequest::MAX_DISTANCE_M;
    let (alt_lo, alt_hi) = MissionRequest::ALT_RANGE_AMSL_M;
    let fixed_wing = a.vehicle == VehicleKind::FixedWing;
    let mut rules: Vec<(&str, f64, &str, bool)> = vec![
        (
            "--clearance",
            a.clearance,
            "a distance of 0 to 10000 m",
            (0.0..=max_d).contains(&a.clearance),
        ),
        (
            "--lateral-margin",
            a.lateral_margin,
            "a distance of 0 to 10000 m",
            (0.0..=max_d).contains(&a.lateral_margin),
        ),
    ];
    if let Some(r) = a.turn_radius {
        rules.push(if fixed_wing {
            (
                "--turn-radius",
                r,
                "a distance above 0 and at most 10000 m (a fixed wing cannot turn on the spot)",
                r > 0.0 && r <= max_d,
            )
        } else {
            (
                "--turn-radius",
                r,
                "a distance of 0 to 10000 m",
                (0.0..=max_d).contains(&r),
            )
        });
    }
    if let Some(c) = a.ceiling {
        rules.push((
            "--ceiling",
            c,
            "an altitude of -500 to 20000 m AMSL",
            (alt_lo..=alt_hi).contains(&c),
        ));
    }
    for (name, v) in [
        ("--max-climb", a.max_climb),
        ("--max-descent", a.max_descent),
    ] {
        if let Some(v) = v {
            rules.push((
                name,
                v,
                "an angle above 0 and at most 89 degrees",
                v > 0.0 && v <= 89.0,
            ));
        }
    }
    if let Some(h) = a.rtl_alt {
        rules.push((
            "--rtl-alt",
            h,
            "a height of 0 to 10000 m above home",
            (0.0..=max_d).contains(&h),
        ));
    }
    for (name, v, need, ok) in rules {
        if !(v.is_finite() && ok) {
            return Err(Failure::msg(
                Exit::BadInput,
                format!("{name} must be {need}, not {}", crate::formats::show_num(v)),
            ));
        }
    }
    Ok(())
}

/// The home altitude against the DEM's height there: `None` when within
/// [`HOME_DEM_TOLERANCE_M`] (or the DEM has no height there), else what is wrong.
fn home_off_terrain(home: &Home, dem: &Dem) -> CliResult<Option<(String, Wgs84)>> {
    let at = Wgs84 {
        lat_deg: home.lat_deg(),
        lon_deg: home.lon_deg(),
    };
    let Ok(ground) = dem.sample(at).or_exit(Exit::BadInput)? else {
        return Ok(None);
    };
    let off = home.alt_amsl_m - ground;
    Ok((off.abs() > HOME_DEM_TOLERANCE_M).then(|| {
        (
            format!(
                "the home altitude {:.1} m AMSL is {:.0} m {} the DEM's {ground:.1} m there \
                 (more than {HOME_DEM_TOLERANCE_M:.0} m): every relative altitude is off by as much",
                home.alt_amsl_m,
                off.abs(),
                if off > 0.0 { "above" } else { "below" },
            ),
            at,
        )
    }))
}

/// `--home LAT,LON[,ALT]`, the altitude from the DEM when not given.
fn parse_home(s: &str, dem: &Dem) -> Result<Home, Failure> {
    let parts: Vec<&str> = s.split(',').collect();
    let bad = || {
        Failure::msg(
            Exit::BadInput,
            format!("--home '{s}': write LAT,LON or LAT,LON,ALT_AMSL"),
        )
    };
    let (ll, alt) = match parts.len() {
        2 => (s.to_string(), None),
        3 => (
            format!("{},{}", parts[0], parts[1]),
            Some(
                parts[2]
                    .trim()
                    .parse::<f64>()
                    .ok()
                    .filter(|a| a.is_finite())
                    .ok_or_else(bad)?,
            ),
        ),
        _ => return Err(bad()),
    };
    let p: Wgs84 = ll
        .parse()
        .map_err(|e| Failure::msg(Exit::BadInput, format!("--home: {e}")))?;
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

/// A mission checked against its DEM: what `check` reports and `render` draws.
pub struct Checked {
    pub mission: Mission,
    pub terrain: Terrain,
    pub aircraft: Aircraft,
    pub settings: FlightSettings,
    pub report: MissionCheck,
}

/// Read the mission and the DEM (a spinner on a terminal while the DEM loads, unless
/// `quiet`), apply `--home`, and check the whole flight. A home far off the DEM's
/// height is a problem with `strict`, else a warning on stderr and a note.
pub fn load_and_check(a: &CheckInput, strict: bool, quiet: bool) -> CliResult<Checked> {
    validate_limits(a)?;
    let mut mission = match a.firmware {
        Some(f) => formats::read_mission_with(&a.mission, f),
        None => formats::read_mission(&a.mission),
    }
    .or_exit(Exit::BadInput)?;
    let (dem, terrain) = {
        let _spin = super::plan::spinner(format!("loading {}", a.dem.display()), quiet);
        let dem = Dem::open(&a.dem).or_exit(Exit::BadInput)?;
        let terrain = Terrain::from_dem(&dem).or_exit(Exit::BadInput)?;
        (dem, terrain)
    };
    if let Some(h) = &a.home {
        if mission.home.is_some() {
            errln!("note: --home replaces the home position the file holds");
        }
        mission.home = Some(parse_home(h, &dem)?);
    }
    let (grid, frame) = (terrain.ground(), &terrain.frame);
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
        step_m: CheckLimits::step_for(grid),
    };
    // The take-off, helices and return are flown at the limits when given, else at the
    // vehicle's defaults.
    aircraft.max_climb_deg = a.max_climb.unwrap_or(aircraft.max_climb_deg);
    aircraft.max_descent_deg = a.max_descent.unwrap_or(aircraft.max_descent_deg);
    let settings = FlightSettings {
        turn_radius_m: aircraft.turn_radius_m,
        climb_deg: aircraft.max_climb_deg,
        descent_deg: aircraft.max_descent_deg,
        rtl_alt_above_home_m: a.rtl_alt,
        rtl_loiter_radius_m: default_loiter_radius_m(&aircraft),
    };
    let mut report = check_mission_with(&mission, grid, frame, &limits, &aircraft, &settings)
        .map_err(|e| match e {
            MissionCheckError::Mission(BuildError::NoHome) => {
                Failure::msg(Exit::BadInput, format!("{e} (--home LAT,LON)"))
            }
            e => Failure::new(Exit::BadInput, e),
        })?;
    if let Some(home) = &mission.home
        && let Some((message, at)) = home_off_terrain(home, &dem)?
    {
        if strict {
            report.problems.push(ProblemSummary {
                kind: ProblemKind::HomeOffTerrain,
                message,
                at: Some(at),
            });
        } else {
            errln!("warning: {message} (--strict makes this a failure)");
            report.notes.push(format!("warning: {message}"));
        }
    }
    Ok(Checked {
        mission,
        terrain,
        aircraft,
        settings,
        report,
    })
}

pub fn run(a: CheckArgs) -> CliResult {
    let Checked { report, .. } = load_and_check(&a.input, a.strict, false)?;
    if a.json {
        outln!(
            "{}",
            serde_json::to_string_pretty(&report).expect("plain data serializes")
        )?;
    } else {
        print_report(&a.input.mission.display().to_string(), &report)?;
    }
    if report.ok() {
        Ok(())
    } else {
        Err(Failure::msg(
            Exit::NoSafePlan,
            format!(
                "{} fails the terrain check: {}",
                a.input.mission.display(),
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
