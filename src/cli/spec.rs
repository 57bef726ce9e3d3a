//! The mission spec: every key of a `mavplan plan` TOML spec, which is also a flag of
//! `plan` and `route` (`skeleton_alt` is `--skeleton-alt`), and the one conversion
//! from spec and flags (flags win) to the library's [`MissionRequest`].

use std::path::{Path, PathBuf};

use clap::{Args, ValueEnum};
use serde::Deserialize;

use crate::coords::Wgs84;
use crate::error::{Exit, Failure, OrExit};
use crate::mission::aircraft::turn_radius_from_bank_m;
use crate::mission::build::EndAction;
use crate::mission::{AltFrame, Firmware, VehicleKind};
use crate::pipeline::{MissionRequest, PlannerSettings};
use crate::plan::Init;

/// Altitude frame of the mission items.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FrameArg {
    /// Metres above the home position (MAV_FRAME_GLOBAL_RELATIVE_ALT).
    Relative,
    /// Metres above mean sea level (MAV_FRAME_GLOBAL).
    Amsl,
    /// Metres above the terrain (MAV_FRAME_GLOBAL_TERRAIN_ALT; ArduPilot only).
    Terrain,
}

impl From<FrameArg> for AltFrame {
    fn from(f: FrameArg) -> AltFrame {
        match f {
            FrameArg::Relative => AltFrame::Relative,
            FrameArg::Amsl => AltFrame::Amsl,
            FrameArg::Terrain => AltFrame::Terrain,
        }
    }
}

/// Every key of a mission spec; as flags and as TOML keys (units in the help).
#[derive(Debug, Clone, Default, Args, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanOptions {
    /// Mission name: the output files are NAME.plan, NAME.waypoints, ... [default: the spec's file name]
    #[arg(long)]
    pub name: Option<String>,
    /// The DEM (any GDAL raster); in a spec, relative to the spec file.
    #[arg(long, value_name = "FILE")]
    pub dem: Option<PathBuf>,
    /// Take-off point, LAT,LON in degrees.
    #[arg(long, allow_hyphen_values = true, value_name = "LAT,LON")]
    pub start: Option<String>,
    /// Direction point (sets the initial heading), LAT,LON.
    #[arg(long, allow_hyphen_values = true, value_name = "LAT,LON")]
    pub direction: Option<String>,
    /// Goal, LAT,LON.
    #[arg(long, allow_hyphen_values = true, value_name = "LAT,LON")]
    pub goal: Option<String>,
    /// Skeleton altitude, metres AMSL.
    #[arg(long, value_name = "M")]
    pub skeleton_alt: Option<f64>,
    /// Clearance above the terrain along every leg and turn, metres.
    #[arg(long, value_name = "M")]
    pub clearance: Option<f64>,
    /// Ceiling, metres AMSL.
    #[arg(long, value_name = "M")]
    pub ceiling: Option<f64>,
    /// Floor for the optimizer, metres AMSL.
    #[arg(long, value_name = "M")]
    pub floor: Option<f64>,
    /// Turn radius, metres [default: the vehicle's, or from --bank-angle].
    #[arg(long, value_name = "M")]
    pub turn_radius: Option<f64>,
    /// Bank angle in turns, degrees: R = v² / (g tan(bank)) at cruise speed.
    #[arg(long, value_name = "DEG")]
    pub bank_angle: Option<f64>,
    /// Skeleton cell size, metres.
    #[arg(long, value_name = "M")]
    pub cell: Option<f64>,
    /// B-spline order K, 2 to 20 [default: the number of control points].
    #[arg(long, value_name = "K")]
    pub order: Option<usize>,
    /// Candidate paths (Yen's k), shared among the slices, 1 to 1000 [default: 50].
    #[arg(long, value_name = "K")]
    pub candidates: Option<usize>,
    /// Candidates PSO optimizes, 1 to 1000 [default: 3].
    #[arg(long, value_name = "N")]
    pub optimize_best: Option<usize>,
    /// PSO particles, 1 to 1000 [default: 10]; particles x generations x optimize-best
    /// at most 1000000.
    #[arg(long, value_name = "N")]
    pub particles: Option<usize>,
    /// PSO generations, 1 to 10000 [default: 30].
    #[arg(long, value_name = "N")]
    pub generations: Option<usize>,
    /// PSO: stop a swarm after this many generations without a better global best; 0
    /// runs every generation, as the paper does [default: 6].
    #[arg(long, value_name = "N")]
    pub patience: Option<usize>,
    /// PSO disturbance probability, 0 to 1 [default: 0.1].
    #[arg(long, value_name = "Q")]
    pub q: Option<f64>,
    /// Random seed [default: 0].
    #[arg(long, value_name = "N")]
    pub seed: Option<u64>,
    /// Cost weights LEN,TURN [default: 0.8,0.2].
    #[arg(long, value_name = "LEN,TURN")]
    pub weights: Option<String>,
    /// Initial swarm: skeleton, random or line [default: skeleton].
    #[arg(long, value_name = "INIT")]
    pub init: Option<String>,
    /// Altitude frame of the mission items [default: relative].
    #[arg(long, value_enum)]
    pub frame: Option<FrameArg>,
    /// Autopilot [default: px4].
    #[arg(long, value_enum)]
    pub firmware: Option<Firmware>,
    /// Vehicle type [default: fixed-wing].
    #[arg(long, value_enum)]
    pub vehicle: Option<VehicleKind>,
    /// Cruise speed, m/s.
    #[arg(long, value_name = "M/S")]
    pub cruise_speed: Option<f64>,
    /// Steepest climb along a leg, degrees.
    #[arg(long, value_name = "DEG")]
    pub max_climb: Option<f64>,
    /// Steepest descent along a leg, degrees.
    #[arg(long, value_name = "DEG")]
    pub max_descent: Option<f64>,
    /// Takeoff altitude above the start, metres (at least the clearance).
    #[arg(long, value_name = "M")]
    pub takeoff_agl: Option<f64>,
    /// Waypoint acceptance radius, 0 to 500 metres.
    #[arg(long, value_name = "M")]
    pub acceptance_radius: Option<f64>,
    /// What to do at the goal [default: loiter].
    #[arg(long, value_enum)]
    pub end: Option<EndAction>,
    /// Loiter radius at the goal, metres: 0 or at least the turn radius on a fixed wing
    /// (0: circle at the turn radius), never negative (the firmware reads that as
    /// counter-clockwise).
    #[arg(long, value_name = "M")]
    pub loiter_radius: Option<f64>,
    /// RTL altitude for `end = "rtl"`, metres above home (set the autopilot's
    /// RTL_ALTITUDE, RTL_ALT or RTL_RETURN_ALT to it) [default: the lowest that keeps
    /// the clearance on the straight line home].
    #[arg(long, value_name = "M")]
    pub rtl_alt: Option<f64>,
    /// Ground within this distance either side of the track counts, metres [default: 30].
    #[arg(long, value_name = "M")]
    pub lateral_margin: Option<f64>,
    /// Largest distance of a leg from the planned curve, metres [default: 100].
    #[arg(long, value_name = "M")]
    pub max_deviation: Option<f64>,
    /// How far the inclusion fence keeps outside the corridor (the lateral margin either
    /// side of the flight), metres [default: 50].
    #[arg(long, value_name = "M")]
    pub fence_margin: Option<f64>,
    /// A rally point every this many kilometres along the route, and one at the goal
    /// (at most 8 in all: the spacing widens to fit) [default: 5].
    #[arg(long, value_name = "KM")]
    pub rally_spacing: Option<f64>,
    /// No-fly zones: a GeoJSON file of Polygons / MultiPolygons the route keeps the
    /// lateral margin clear of, written into the fence as exclusion polygons; in a
    /// spec, relative to the spec file.
    #[arg(long, value_name = "FILE")]
    pub no_fly: Option<PathBuf>,
    /// Output directory [default: out/].
    #[arg(long, value_name = "DIR")]
    pub out_dir: Option<PathBuf>,
}

macro_rules! merge {
    ($flags:ident, $spec:ident, $($f:ident),*) => {
        PlanOptions { $($f: $flags.$f.or($spec.$f),)* }
    };
}

/// Flags over spec.
fn merged(flags: PlanOptions, spec: PlanOptions) -> PlanOptions {
    merge!(
        flags,
        spec,
        name,
        dem,
        start,
        direction,
        goal,
        skeleton_alt,
        clearance,
        ceiling,
        floor,
        turn_radius,
        bank_angle,
        cell,
        order,
        candidates,
        optimize_best,
        particles,
        generations,
        patience,
        q,
        seed,
        weights,
        init,
        frame,
        firmware,
        vehicle,
        cruise_speed,
        max_climb,
        max_descent,
        takeoff_agl,
        acceptance_radius,
        end,
        loiter_radius,
        rtl_alt,
        lateral_margin,
        max_deviation,
        fence_margin,
        rally_spacing,
        no_fly,
        out_dir
    )
}

fn need<T>(v: Option<T>, key: &str) -> Result<T, Failure> {
    v.ok_or_else(|| {
        Failure::msg(
            Exit::Usage,
            format!(
                "missing {key}: give --{} or `{key}` in the spec",
                key.replace('_', "-")
            ),
        )
    })
}

fn point(s: Option<&String>, key: &str) -> Result<Wgs84, Failure> {
    need(s, key)?
        .parse::<Wgs84>()
        .map_err(|e| Failure::msg(Exit::BadInput, format!("{key}: {e}")))
}

/// Read a spec file: its keys with paths made relative to the spec's folder.
fn read_spec(path: &Path) -> Result<PlanOptions, Failure> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Failure::msg(Exit::BadInput, format!("{}: {e}", path.display())))?;
    parse_spec(&text, path)
}

/// A spec's text, as read from `path`: its keys with paths made relative to the
/// spec's folder.
pub fn parse_spec(text: &str, path: &Path) -> Result<PlanOptions, Failure> {
    let mut spec: PlanOptions = toml::from_str(text)
        .map_err(|e| Failure::msg(Exit::BadInput, format!("{}: {e}", path.display())))?;
    let base = path.parent().unwrap_or(Path::new("."));
    spec.dem = spec.dem.map(|d| base.join(d));
    spec.out_dir = spec.out_dir.map(|d| base.join(d));
    spec.no_fly = spec.no_fly.map(|d| base.join(d));
    if spec.name.is_none() {
        spec.name = path
            .file_stem()
            .and_then(|s| s.to_str())
            .map(|s| s.trim_end_matches(".mission").to_string());
    }
    Ok(spec)
}

/// What one `plan` (or `route`) invocation asks for, once spec and flags are merged.
pub struct Job {
    pub name: String,
    pub dem: PathBuf,
    pub out_dir: PathBuf,
    pub request: MissionRequest,
}

/// Spec and flags (flags win) -> a job: the one conversion from the command line to
/// the library's request. Everything else about defaults lives in the library.
pub fn job(spec: Option<&Path>, flags: PlanOptions) -> Result<Job, Failure> {
    let spec = match spec {
        Some(p) => read_spec(p)?,
        None => PlanOptions::default(),
    };
    job_from(spec, flags)
}

/// [`job`] from a spec already parsed ([`parse_spec`]).
pub fn job_from(spec: PlanOptions, flags: PlanOptions) -> Result<Job, Failure> {
    let o = merged(flags, spec);
    // Every required key that is missing, named at once.
    let missing: Vec<String> = [
        ("dem", o.dem.is_none()),
        ("start", o.start.is_none()),
        ("direction", o.direction.is_none()),
        ("goal", o.goal.is_none()),
        ("clearance", o.clearance.is_none()),
        ("ceiling", o.ceiling.is_none()),
    ]
    .iter()
    .filter(|(_, gone)| *gone)
    .map(|(k, _)| format!("--{k} (`{k}` in a spec)"))
    .collect();
    if !missing.is_empty() {
        return Err(Failure::msg(
            Exit::Usage,
            format!("missing {}", missing.join(", ")),
        ));
    }
    let mut r = MissionRequest::new(
        point(o.start.as_ref(), "start")?,
        point(o.direction.as_ref(), "direction")?,
        point(o.goal.as_ref(), "goal")?,
        need(o.clearance, "clearance")?,
        need(o.ceiling, "ceiling")?,
        o.vehicle.unwrap_or(VehicleKind::FixedWing),
    );
    let a = &mut r.aircraft;
    a.cruise_speed_m_s = o.cruise_speed.unwrap_or(a.cruise_speed_m_s);
    if let Some(b) = o.bank_angle {
        if !(b > 0.0 && b < 89.0) {
            return Err(Failure::msg(
                Exit::BadInput,
                format!("bank_angle must be between 0 and 89 degrees, not {b}"),
            ));
        }
        a.turn_radius_m = turn_radius_from_bank_m(a.cruise_speed_m_s, b);
    }
    a.turn_radius_m = o.turn_radius.unwrap_or(a.turn_radius_m);
    a.max_climb_deg = o.max_climb.unwrap_or(a.max_climb_deg);
    a.max_descent_deg = o.max_descent.unwrap_or(a.max_descent_deg);
    a.takeoff_agl_m = o.takeoff_agl.unwrap_or(a.takeoff_agl_m);
    a.acceptance_radius_m = o.acceptance_radius.unwrap_or(a.acceptance_radius_m);
    r.skeleton_alt_amsl_m = o.skeleton_alt;
    r.floor_amsl_m = o.floor;
    r.frame = o.frame.map_or(r.frame, AltFrame::from);
    r.firmware = o.firmware.unwrap_or(r.firmware);
    r.end = o.end.unwrap_or(r.end);
    r.loiter_radius_m = o.loiter_radius;
    r.rtl_alt_above_home_m = o.rtl_alt;
    r.lateral_margin_m = o.lateral_margin.unwrap_or(r.lateral_margin_m);
    r.max_deviation_m = o.max_deviation.unwrap_or(r.max_deviation_m);
    r.fence_margin_m = o.fence_margin.unwrap_or(r.fence_margin_m);
    r.rally_spacing_m = o.rally_spacing.map_or(r.rally_spacing_m, |km| km * 1000.0);
    if let Some(path) = &o.no_fly {
        let text = std::fs::read_to_string(path)
            .map_err(|e| Failure::msg(Exit::BadInput, format!("{}: {e}", path.display())))?;
        r.no_fly = crate::formats::geojson::read_no_fly(&text)
            .map_err(|e| Failure::msg(Exit::BadInput, format!("{}: {e}", path.display())))?;
    }
    r.planner = PlannerSettings {
        cell_m: o.cell,
        order: o.order,
        candidates: o.candidates,
        optimize_best: o.optimize_best,
        particles: o.particles,
        generations: o.generations,
        patience: o.patience,
        q: o.q,
        weights: o.weights.as_deref().map(parse_weights).transpose()?,
        init: o.init.as_deref().map(parse_init).transpose()?,
        seed: o.seed.unwrap_or(0),
    };
    r.validate().or_exit(Exit::BadInput)?;
    let name = o.name.unwrap_or_else(|| "mission".into());
    if name.is_empty() || name.contains(['/', '\\']) || name == "." || name == ".." {
        return Err(Failure::msg(
            Exit::BadInput,
            format!("name '{name}' cannot be a file name"),
        ));
    }
    Ok(Job {
        name,
        dem: need(o.dem, "dem")?,
        out_dir: o.out_dir.unwrap_or_else(|| PathBuf::from("out")),
        request: r,
    })
}

/// Weights `LEN,TURN` (w4, w5 of the paper).
fn parse_weights(s: &str) -> Result<(f64, f64), Failure> {
    let err = || {
        Failure::msg(
            Exit::BadInput,
            format!("'{s}' is not LEN,TURN weights, e.g. 0.8,0.2"),
        )
    };
    let (a, b) = s.split_once(',').ok_or_else(err)?;
    let a: f64 = a.trim().parse().map_err(|_| err())?;
    let b: f64 = b.trim().parse().map_err(|_| err())?;
    if !(a.is_finite() && b.is_finite() && a >= 0.0 && b >= 0.0 && a + b > 0.0) {
        return Err(Failure::msg(
            Exit::BadInput,
            format!("weights must be >= 0 and not both 0, got {s}"),
        ));
    }
    Ok((a, b))
}

/// The paper's Methods I, II and III.
fn parse_init(s: &str) -> Result<Init, Failure> {
    match s {
        "skeleton" => Ok(Init::Skeleton),
        "random" => Ok(Init::Random),
        "line" => Ok(Init::Line),
        _ => Err(Failure::msg(
            Exit::BadInput,
            format!("init '{s}': use skeleton, random or line"),
        )),
    }
}
