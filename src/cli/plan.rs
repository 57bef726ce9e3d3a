//! `mavplan plan`: the main job. Terrain -> route -> waypoints -> check -> files.
//!
//! Takes a mission spec (TOML) and/or flags; every spec key is also a flag of the
//! same name (with dashes) and a flag overrides the spec. Paths in a spec are
//! relative to the spec file. Writes NAME.plan, NAME.waypoints, NAME.geojson,
//! NAME.kml and NAME.route.json only when the mission passes the terrain check
//! (or with --force, loudly).

use std::path::{Path, PathBuf};

use clap::{Args, ValueEnum};
use serde::Deserialize;

use super::route::{InitArg, PlanArgs, Weights, plan_on_dem};
use crate::coords::Wgs84;
use crate::error::{CliResult, Exit, Failure, OrExit};
use crate::formats;
use crate::mission::aircraft::turn_radius_from_bank_m;
use crate::mission::build::{
    BuildSpec, EndAction, GeoWaypoint, build_mission, default_loiter_radius_m,
    loiter_radius_flown_m,
};
use crate::mission::check::CheckLimits;
use crate::mission::flight_path::{AltMode, PathPoint};
use crate::mission::mission_check::{MissionCheck, check_mission};
use crate::mission::waypoints::{WaypointSettings, curve_to_waypoints};
use crate::mission::{Aircraft, AltFrame, Firmware, Home, VehicleKind};
use crate::terrain::Dem;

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
    /// B-spline order K.
    #[arg(long, value_name = "K")]
    pub order: Option<usize>,
    /// Candidate paths (Yen's k) [default: 25].
    #[arg(long, value_name = "K")]
    pub candidates: Option<usize>,
    /// Candidates PSO optimizes [default: 3].
    #[arg(long, value_name = "N")]
    pub optimize_best: Option<usize>,
    /// PSO particles [default: 10].
    #[arg(long, value_name = "N")]
    pub particles: Option<usize>,
    /// PSO generations [default: 30].
    #[arg(long, value_name = "N")]
    pub generations: Option<usize>,
    /// PSO disturbance probability [default: 0.1].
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
    /// Waypoint acceptance radius, metres.
    #[arg(long, value_name = "M")]
    pub acceptance_radius: Option<f64>,
    /// What to do at the goal [default: loiter].
    #[arg(long, value_enum)]
    pub end: Option<EndAction>,
    /// Loiter radius at the goal, metres.
    #[arg(long, value_name = "M")]
    pub loiter_radius: Option<f64>,
    /// Ground within this distance either side of the track counts, metres [default: 30].
    #[arg(long, value_name = "M")]
    pub lateral_margin: Option<f64>,
    /// Largest distance of a leg from the planned curve, metres [default: 100].
    #[arg(long, value_name = "M")]
    pub max_deviation: Option<f64>,
    /// Output directory [default: out/].
    #[arg(long, value_name = "DIR")]
    pub out_dir: Option<PathBuf>,
}

#[derive(Debug, Args)]
pub struct PlanCmdArgs {
    /// Mission spec (TOML); every key is optional when given as a flag.
    pub spec: Option<PathBuf>,
    #[command(flatten)]
    pub opts: PlanOptions,
    /// Write the files even when the mission fails the terrain check (DANGEROUS).
    #[arg(long)]
    pub force: bool,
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
        lateral_margin,
        max_deviation,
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

fn point(s: Option<String>, key: &str) -> Result<Wgs84, Failure> {
    let s = need(s, key)?;
    s.parse::<Wgs84>()
        .map_err(|e| Failure::msg(Exit::BadInput, format!("{key}: {e}")))
}

fn positive(v: f64, key: &str) -> Result<f64, Failure> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(Failure::msg(
            Exit::BadInput,
            format!("{key} must be 0 or more, not {v}"),
        ))
    }
}

/// Read a spec file: its keys with paths made relative to the spec's folder.
fn read_spec(path: &Path) -> Result<PlanOptions, Failure> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Failure::msg(Exit::BadInput, format!("{}: {e}", path.display())))?;
    let mut spec: PlanOptions = toml::from_str(&text)
        .map_err(|e| Failure::msg(Exit::BadInput, format!("{}: {e}", path.display())))?;
    let base = path.parent().unwrap_or(Path::new("."));
    spec.dem = spec.dem.map(|d| base.join(d));
    spec.out_dir = spec.out_dir.map(|d| base.join(d));
    if spec.name.is_none() {
        spec.name = path
            .file_stem()
            .and_then(|s| s.to_str())
            .map(|s| s.trim_end_matches(".mission").to_string());
    }
    Ok(spec)
}

pub fn run(a: PlanCmdArgs) -> CliResult {
    let spec = match &a.spec {
        Some(p) => read_spec(p)?,
        None => PlanOptions::default(),
    };
    let o = merged(a.opts, spec);
    let name = o.name.clone().unwrap_or_else(|| "mission".into());
    if name.is_empty() || name.contains(['/', '\\']) {
        return Err(Failure::msg(
            Exit::BadInput,
            format!("name '{name}' cannot be a file name"),
        ));
    }
    let vehicle = o.vehicle.unwrap_or(VehicleKind::FixedWing);
    let mut aircraft = Aircraft::defaults(vehicle);
    if let Some(v) = o.cruise_speed {
        if !(v.is_finite() && v > 0.0) {
            return Err(Failure::msg(
                Exit::BadInput,
                format!("cruise_speed must be above 0, not {v}"),
            ));
        }
        aircraft.cruise_speed_m_s = v;
    }
    if let Some(b) = o.bank_angle {
        if !(b > 0.0 && b < 89.0) {
            return Err(Failure::msg(
                Exit::BadInput,
                format!("bank_angle must be between 0 and 89 degrees, not {b}"),
            ));
        }
        aircraft.turn_radius_m = turn_radius_from_bank_m(aircraft.cruise_speed_m_s, b);
    }
    if let Some(r) = o.turn_radius {
        aircraft.turn_radius_m = positive(r, "turn_radius")?;
    }
    for (v, key, slot) in [
        (o.max_climb, "max_climb", &mut aircraft.max_climb_deg),
        (o.max_descent, "max_descent", &mut aircraft.max_descent_deg),
    ] {
        if let Some(v) = v {
            if !(v > 0.0 && v <= 89.0) {
                return Err(Failure::msg(
                    Exit::BadInput,
                    format!("{key} must be an angle above 0 and at most 89 degrees, not {v}"),
                ));
            }
            *slot = v;
        }
    }
    if let Some(v) = o.takeoff_agl {
        aircraft.takeoff_agl_m = positive(v, "takeoff_agl")?;
    }
    if let Some(v) = o.acceptance_radius {
        aircraft.acceptance_radius_m = positive(v, "acceptance_radius")?;
    }
    let firmware = o.firmware.unwrap_or(Firmware::Px4);
    let frame_arg = o.frame.unwrap_or(FrameArg::Relative);
    if frame_arg == FrameArg::Terrain && firmware == Firmware::Px4 {
        return Err(Failure::new(
            Exit::BadInput,
            crate::mission::build::BuildError::TerrainFrameOnPx4,
        ));
    }
    let clearance = positive(need(o.clearance, "clearance")?, "clearance")?;
    let weights: Weights = match &o.weights {
        Some(w) => w
            .parse()
            .map_err(|e: String| Failure::msg(Exit::BadInput, e))?,
        None => Weights(0.8, 0.2),
    };
    let init = match &o.init {
        Some(s) => InitArg::from_str(s, true).map_err(|_| {
            Failure::msg(
                Exit::BadInput,
                format!("init '{s}': use skeleton, random or line"),
            )
        })?,
        None => InitArg::Skeleton,
    };
    let plan_args = PlanArgs {
        start: point(o.start.clone(), "start")?,
        direction: point(o.direction.clone(), "direction")?,
        goal: point(o.goal.clone(), "goal")?,
        skeleton_alt: o.skeleton_alt,
        clearance,
        ceiling: need(o.ceiling, "ceiling")?,
        floor: o.floor,
        turn_radius: aircraft.turn_radius_m.max(1.0),
        lateral_margin: positive(o.lateral_margin.unwrap_or(30.0), "lateral_margin")?,
        cell: o.cell,
        order: o.order,
        candidates: o.candidates.unwrap_or(25),
        optimize_best: o.optimize_best.unwrap_or(3),
        particles: o.particles.unwrap_or(10),
        generations: o.generations.unwrap_or(30),
        q: o.q.unwrap_or(0.1),
        seed: o.seed.unwrap_or(0),
        weights,
        init,
        // In the terrain frame the waypoint step sets no slope limit (the aircraft
        // climbs with the ground), so neither does the planner.
        max_climb_deg: (frame_arg != FrameArg::Terrain).then_some(aircraft.max_climb_deg),
        max_descent_deg: (frame_arg != FrameArg::Terrain).then_some(aircraft.max_descent_deg),
    };
    let dem_path = need(o.dem.clone(), "dem")?;
    let out_dir = o.out_dir.clone().unwrap_or_else(|| PathBuf::from("out"));
    let lateral_margin = plan_args.lateral_margin;
    let max_deviation = positive(o.max_deviation.unwrap_or(100.0), "max_deviation")?;

    // Terrain.
    let dem = Dem::open(&dem_path).or_exit(Exit::BadInput)?;
    let (grid, frame) = dem.elevation_grid().or_exit(Exit::BadInput)?;
    // Route. The planner looks one DEM cell wider than the check: the legs that replace
    // the curve run a little off it and must still find the corridor clear.
    let mut planner_args = plan_args.clone();
    planner_args.lateral_margin = lateral_margin + grid.cell_m();
    let (local, route) = plan_on_dem(&grid, &frame, &planner_args)?;
    // Home at the start, on the ground; the takeoff climbs straight up to at least the
    // clearance (and to the route's own altitude there, if higher).
    let (sx, sy) = frame.to_local(plan_args.start).or_exit(Exit::BadInput)?;
    let ground_start = grid
        .elevation_m(sx, sy)
        .map_err(|e| Failure::msg(Exit::NoSafePlan, format!("start {}: {e}", plan_args.start)))?;
    // Home altitude to the millimetre: the DEM says no more than that.
    let home_alt_m = (ground_start * 1000.0).round() / 1000.0;
    let home = Home::new(plan_args.start.lat_deg, plan_args.start.lon_deg, home_alt_m);
    let takeoff_amsl = ground_start + aircraft.takeoff_agl_m.max(clearance);
    let mut curve: Vec<PathPoint> = local
        .samples_m
        .iter()
        .map(|p| PathPoint {
            x_m: p[0],
            y_m: p[1],
            alt_m: p[2],
        })
        .collect();
    curve[0].alt_m = curve[0].alt_m.max(takeoff_amsl);
    // The terrain frame: the autopilot holds a height above the ground and
    // interpolates it between waypoints, so the waypoints are chosen in that mode.
    let mode = if frame_arg == FrameArg::Terrain {
        AltMode::Agl
    } else {
        AltMode::Amsl
    };
    if mode == AltMode::Agl {
        for p in curve.iter_mut() {
            let ground = grid.elevation_m(p.x_m, p.y_m).map_err(|e| {
                let at = frame
                    .to_wgs84(p.x_m, p.y_m)
                    .map(|w| w.to_string())
                    .unwrap_or_default();
                Failure::msg(
                    Exit::NoSafePlan,
                    format!(
                        "the route passes over {e} at {at}; the terrain frame needs known ground"
                    ),
                )
            })?;
            p.alt_m -= ground;
        }
    }
    // Waypoints.
    let limits = CheckLimits {
        clearance_m: clearance,
        lateral_margin_m: lateral_margin,
        ceiling_amsl_m: Some(plan_args.ceiling),
        max_climb_deg: Some(aircraft.max_climb_deg),
        max_descent_deg: Some(aircraft.max_descent_deg),
        step_m: CheckLimits::step_for(&grid),
    };
    let end = o.end.unwrap_or(EndAction::Loiter);
    let loiter_radius_m = o
        .loiter_radius
        .unwrap_or_else(|| default_loiter_radius_m(&aircraft));
    let settings = WaypointSettings {
        limits,
        turn_radius_m: aircraft.turn_radius_m,
        max_deviation_m: max_deviation,
        mode,
        goal_loiter_radius_m: match end {
            EndAction::Loiter => loiter_radius_flown_m(&aircraft, loiter_radius_m),
            EndAction::Land | EndAction::Rtl => None,
        },
    };
    let wps_local = curve_to_waypoints(&curve, &grid, &settings).map_err(|e| {
        let (x, y) = match &e {
            crate::mission::waypoints::WaypointError::NoSafeLeg { x_m, y_m, .. } => (*x_m, *y_m),
            _ => (sx, sy),
        };
        let at = frame
            .to_wgs84(x, y)
            .map(|w| format!(" (near {w})"))
            .unwrap_or_default();
        Failure::msg(Exit::NoSafePlan, format!("{e}{at}"))
    })?;
    let geo = frame
        .to_wgs84_many(&wps_local.iter().map(|p| (p.x_m, p.y_m)).collect::<Vec<_>>())
        .or_exit(Exit::BadInput)?;
    let geo_wps: Vec<GeoWaypoint> = wps_local
        .iter()
        .zip(geo)
        .map(|(p, pos)| {
            let ground = grid.elevation_m(p.x_m, p.y_m).unwrap_or(f64::NAN);
            GeoWaypoint {
                pos,
                alt_amsl_m: match mode {
                    AltMode::Amsl => p.alt_m,
                    AltMode::Agl => p.alt_m + ground,
                },
                ground_amsl_m: ground,
            }
        })
        .collect();
    if geo_wps.iter().any(|w| w.ground_amsl_m.is_nan()) && mode == AltMode::Agl {
        return Err(Failure::msg(
            Exit::NoSafePlan,
            "a waypoint lies over unknown terrain; the terrain frame needs known ground",
        ));
    }
    let build = BuildSpec {
        firmware,
        aircraft,
        frame: frame_arg.into(),
        end,
        loiter_radius_m,
    };
    let mission = build_mission(home, &geo_wps, &build).or_exit(Exit::BadInput)?;
    // The check runs on the mission as the .plan file holds it, read back.
    let plan_text = formats::plan::write_plan(&mission).or_exit(Exit::BadInput)?;
    let reread = formats::plan::read_plan(&plan_text).or_exit(Exit::BadInput)?;
    let report = check_mission(
        &reread,
        &grid,
        &frame,
        &limits,
        &aircraft,
        aircraft.turn_radius_m,
    )
    .or_exit(Exit::BadInput)?;
    if !report.ok && !a.force {
        super::check::print_report(&name, &report);
        return Err(Failure::msg(
            Exit::NoSafePlan,
            format!(
                "the planned mission fails its terrain check, so no file was written: {} \
                 (raise the ceiling, lower the clearance, or use --force to write it anyway)",
                report
                    .problems
                    .first()
                    .map_or("see above", |p| p.message.as_str())
            ),
        ));
    }
    // Files.
    std::fs::create_dir_all(&out_dir)
        .map_err(|e| Failure::msg(Exit::BadInput, format!("{}: {e}", out_dir.display())))?;
    let route_amsl: Vec<(f64, f64, f64)> = route
        .samples
        .iter()
        .map(|p| (p.lat, p.lon, p.alt_amsl_m))
        .collect();
    let file = |ext: &str| out_dir.join(format!("{name}.{ext}"));
    formats::write_mission(&file("plan"), &mission).or_exit(Exit::BadInput)?;
    formats::write_mission(&file("waypoints"), &mission).or_exit(Exit::BadInput)?;
    formats::write_geojson_file(&file("geojson"), &mission, Some(&route_amsl))
        .or_exit(Exit::BadInput)?;
    formats::write_kml_file(&file("kml"), &mission, Some(&route_amsl)).or_exit(Exit::BadInput)?;
    crate::io_util::write_atomic(&file("route.json"), route.to_json().as_bytes()).map_err(|e| {
        Failure::msg(
            Exit::BadInput,
            format!("{}: {e}", file("route.json").display()),
        )
    })?;
    summary(&name, &out_dir, &mission, &report, &aircraft, &local.cost);
    println!("  skeleton slice   {:.0} m AMSL", local.skeleton_alt_amsl_m);
    for n in &local.notes {
        println!("  note: {n}");
    }
    if !report.ok {
        eprintln!(
            "WARNING: {name} FAILS the terrain check and was written only because of --force. \
             Do not fly it: {}",
            report.problems.first().map_or("", |p| p.message.as_str())
        );
    }
    Ok(())
}

fn summary(
    name: &str,
    out_dir: &Path,
    m: &crate::mission::Mission,
    r: &MissionCheck,
    a: &Aircraft,
    cost: &crate::plan::cost::CostTerms,
) {
    let nav = m.items.iter().filter(|i| i.is_positional()).count();
    println!(
        "{name}: {} mission for {} written to {}/",
        if r.ok { "checked" } else { "UNSAFE" },
        match m.firmware {
            Firmware::Px4 => "PX4",
            Firmware::ArduPilot => "ArduPilot",
        },
        out_dir.display()
    );
    println!(
        "  route length     {:.2} km flown ({:.2} km curve)",
        r.flown_length_m / 1000.0,
        cost.length_m / 1000.0
    );
    println!(
        "  flight time      {:.1} min at {:.1} m/s",
        r.flown_length_m / a.cruise_speed_m_s / 60.0,
        a.cruise_speed_m_s
    );
    println!("  items            {} ({nav} positional)", m.items.len());
    if let (Some(c), Some(at)) = (r.min_clearance_m, r.min_clearance_at) {
        println!(
            "  min clearance    {c:.1} m (required {:.0} m) at {at}",
            r.clearance_m
        );
    }
    if let Some(h) = r.max_alt_amsl_m {
        println!("  highest altitude {h:.1} m AMSL");
    }
    println!(
        "  cost             J1 {:.4}  J2 {:.4}  J3 {:.4}  J_res {:.4}  J4 {:.4}  J5 {:.4}  J_cost {:.4}",
        cost.j1, cost.j2, cost.j3, cost.j_res, cost.j4, cost.j5, cost.j_cost
    );
    for n in &r.notes {
        println!("  note: {n}");
    }
}
