//! The main job as one library call: a DEM and a [`MissionRequest`] in, a checked
//! [`PlannedMission`] out, with no command line, no printing and no exit codes.
//!
//! ```text
//! Terrain ──plan_route_on──> RouteLocal + Route (WGS84)
//!         ──mission_from_curve──> waypoints -> Mission -> .plan text -> read back -> check
//!         ──alternates::fly_an_alternate──> another of the planner's curves, where its
//!                                           mission passes or flies the shorter
//!         ──fence::plan_fence / rally_points──> the fence and rally points, checked too
//! plan_mission = both; an unsafe mission comes back inside MissionError::Unsafe
//! write_mission_files: the seven files, all or none
//! ```
//!
//! The CLI (`mavplan plan`, `mavplan route`), the tests and the benchmarks all plan
//! through here, so they plan the same way for the same request.

mod alternates;
mod climbout;
mod fence;
mod files;
mod request;
mod takeoff;

use std::time::Instant;

pub use files::{MissionFiles, WriteError, write_mission_files};
pub use request::{MissionRequest, PlannerSettings, RequestError};
pub use takeoff::{TakeoffHeading, refusal_advice, takeoff_advice, takeoff_headings};

use crate::coords::Wgs84;
use crate::formats;
use crate::mission::build::{
    BuildError, BuildSpec, EndAction, GeoWaypoint, build_mission, default_loiter_radius_m,
    loiter_radius_flown_m,
};
use crate::mission::check::CheckLimits;
use crate::mission::flight::{FlightError, FlightSettings, build_flight};
use crate::mission::flight_path::{AltMode, PathPoint};
use crate::mission::mission_check::{MissionCheck, MissionCheckError};
use crate::mission::waypoints::{
    CREST_SPLIT_MIN_LEG_M, WaypointError, WaypointSettings, cap_by_lowest_profile, cap_by_ramp,
    curve_to_waypoints, drop_unlowered, limits_of, lower_end, split_at_crests,
};
use crate::mission::{AltFrame, Home, Mission, VehicleKind};
use crate::plan::{PlanError, PlanRequest, Route, RouteLocal, StageTimes, Which};
use crate::terrain::{
    Dem, ElevationGrid, Ground, LocalFrame, NoHeight, SourceGround, TerrainError,
};

/// How far the waypoint step keeps inside the clearance and the ceiling, metres: more
/// than writing and reading back a mission file can move an altitude.
const FILE_ROUNDING_M: f64 = 0.01;

/// The shares of a fixed wing's climb and descent limits its route is capped by near
/// the start and the goal, one variant each (see `mission_from_curve`): half, which
/// leaves room for the turn arcs that climb steeper than their legs, and 0.8, which
/// reaches a crest that needs a steep climb from the start without a helix (the check
/// holds every leg and arc to the limit, and the ramp is raised until it passes).
const RAMP_SHARES: [f64; 2] = [0.5, 0.8];

/// How a fixed wing's route altitudes are brought down from the planner's curve.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Altitudes {
    /// Legs from the `split_from`-th on split at their crests, then capped by ramps from
    /// the start and to the goal ([`split_at_crests`], [`cap_by_ramp`]).
    Ramps { split_from: usize },
    /// Down to the lowest profile along the path ([`cap_by_lowest_profile`]).
    Lowest,
}

/// A DEM opened once: its heights in a local metric grid (what the planner works
/// on), the frame that maps that grid to WGS84, and the ground missions are checked
/// against.
#[derive(Debug)]
pub struct Terrain {
    pub grid: ElevationGrid,
    pub frame: LocalFrame,
    /// The DEM's own pixels when `grid` is a resampling of them (a geographic DEM).
    source: Option<SourceGround>,
}

// Mission variants are made on several threads over one terrain.
const _: () = {
    const fn shared_between_threads<T: Send + Sync>() {}
    shared_between_threads::<Terrain>();
};

impl Terrain {
    /// Open any GDAL raster DEM and bring it into its local metric frame.
    pub fn open(path: &std::path::Path) -> Result<Terrain, TerrainError> {
        Terrain::from_dem(&Dem::open(path)?)
    }

    /// The terrain of a DEM already opened.
    pub fn from_dem(dem: &Dem) -> Result<Terrain, TerrainError> {
        let clock = Instant::now();
        let (grid, frame) = dem.elevation_grid()?;
        let source = dem.source_ground(&grid, &frame)?;
        tracing::info!(
            "terrain: {} x {} cells of {:.1} m in the local frame{}, {:.3} s",
            grid.raster.width,
            grid.raster.height,
            grid.cell_m(),
            if source.is_some() {
                " (resampled; checks read the DEM's own pixels)"
            } else {
                ""
            },
            clock.elapsed().as_secs_f64()
        );
        Ok(Terrain {
            grid,
            frame,
            source,
        })
    }

    /// A terrain from a grid already in `frame` (synthetic terrain in tests): the
    /// grid is its own ground.
    pub fn from_parts(grid: ElevationGrid, frame: LocalFrame) -> Terrain {
        Terrain {
            grid,
            frame,
            source: None,
        }
    }

    /// What every check, the waypoint step and home altitudes read: the DEM's own
    /// pixels, never a resampling of them. The planner's grid may be a resampling,
    /// which on crests runs a few metres below the DEM; its routes are checked here.
    pub fn ground(&self) -> &dyn Ground {
        match &self.source {
            Some(s) => s,
            None => &self.grid,
        }
    }

    fn wgs84(&self, x_m: f64, y_m: f64) -> Option<Wgs84> {
        self.frame.to_wgs84(x_m, y_m).ok()
    }
}

/// Progress of the long step (the swarm): generations done and in all.
pub type Progress<'a> = &'a (dyn Fn(usize, usize) + Sync);

/// No progress reporting.
pub fn no_progress(_done: usize, _total: usize) {}

/// Wall-clock time per stage of the whole job (differs between runs, never in files).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct JobTimes {
    pub planner: StageTimes,
    pub waypoints_s: f64,
    pub check_s: f64,
}

/// A mission built from a route and checked as its `.plan` file holds it.
#[derive(Debug, Clone)]
pub struct CheckedMission {
    pub mission: Mission,
    pub check: MissionCheck,
    /// For `end = "rtl"`: the RTL altitude (metres above home) the return was checked
    /// at, the request's or the lowest that clears the way home.
    pub rtl_alt_above_home_m: Option<f64>,
    /// The whole flight as flown, `(lat_deg, lon_deg, alt_amsl_m)`: take-off, helices,
    /// legs and turns, approach or return (what the GeoJSON and KML draw).
    pub flown_path_amsl: Vec<(f64, f64, f64)>,
    pub waypoints_s: f64,
    pub check_s: f64,
}

/// The result of the main job.
#[derive(Debug, Clone)]
pub struct PlannedMission {
    pub mission: Mission,
    /// The planner's curve in WGS84 (what `.route.json` holds).
    pub route: Route,
    /// The same curve in local metres, with the planner's costs and candidates: the
    /// curve the mission flies, which is one of the planner's alternates where its
    /// mission flies the shorter (a note then says so); `alternates` are the others.
    pub route_local: RouteLocal,
    /// The terrain check of the mission as written, read back.
    pub check: MissionCheck,
    /// The RTL altitude (metres above home) the return home was checked at.
    pub rtl_alt_above_home_m: Option<f64>,
    /// The whole flight as flown, `(lat_deg, lon_deg, alt_amsl_m)`.
    pub flown_path_amsl: Vec<(f64, f64, f64)>,
    pub times: JobTimes,
}

/// What a failure is, for a caller that maps failures to its own codes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorKind {
    /// The request or the data is bad: fix the input.
    BadInput,
    /// The input is fine but no safe mission was found (or the one found fails its check).
    NoSafePlan,
    /// The result could not be written (disk full, no permission): not the input's fault.
    Output,
}

/// Why the main job gave no mission to fly.
#[derive(Debug, thiserror::Error)]
pub enum MissionError {
    #[error(transparent)]
    Request(#[from] RequestError),
    #[error(transparent)]
    Terrain(#[from] TerrainError),
    /// A defined point is outside the DEM, in the terrain, or cut off.
    #[error("{which} {point}: {source}")]
    Point {
        which: Which,
        point: Wgs84,
        #[source]
        source: PlanError,
    },
    /// The planner found no safe route; `at` is where the best curve fails.
    #[error("{source}{}", at.map(|w| format!(" (lat,lon {w})")).unwrap_or_default())]
    Plan {
        #[source]
        source: PlanError,
        at: Option<Wgs84>,
    },
    #[error("{source}{}", at.map(|w| format!(" (near {w})")).unwrap_or_default())]
    Waypoints {
        #[source]
        source: WaypointError,
        at: Option<Wgs84>,
    },
    #[error("the {what} at {at} is over {why}; the ground there is unknown")]
    UnknownGround {
        what: &'static str,
        at: Wgs84,
        why: NoHeight,
    },
    #[error(transparent)]
    Build(#[from] BuildError),
    #[error(transparent)]
    Check(#[from] MissionCheckError),
    #[error("the mission's own .plan text does not read back: {0}")]
    Format(#[from] formats::ContentError),
    /// A mission was built but fails its terrain check; it is here so that a caller
    /// that insists (`--force`) can still write it.
    #[error("the planned mission fails its terrain check: {}", first_problem(.0))]
    Unsafe(Box<PlannedMission>),
}

fn first_problem(p: &PlannedMission) -> &str {
    p.check
        .problems
        .first()
        .map_or("see the report", |p| p.message.as_str())
}

impl MissionError {
    pub fn kind(&self) -> ErrorKind {
        match self {
            MissionError::Request(_)
            | MissionError::Terrain(_)
            | MissionError::Build(_)
            | MissionError::Check(_)
            | MissionError::Format(_) => ErrorKind::BadInput,
            MissionError::Point { source, .. } | MissionError::Plan { source, .. } => {
                match source {
                    // A point off the DEM is a mistake in the request, not a verdict
                    // on the terrain.
                    PlanError::BadRequest(_) | PlanError::OutsideDem { .. } => ErrorKind::BadInput,
                    _ => ErrorKind::NoSafePlan,
                }
            }
            MissionError::Waypoints { .. }
            | MissionError::UnknownGround { .. }
            | MissionError::Unsafe(_) => ErrorKind::NoSafePlan,
        }
    }
}

/// How far from the start, in turn radii, a fixed wing's curve for a mission is not
/// held to the turn radius ([`PlanRequest::departure_turn_free_m`]; `plan_mission`
/// only: a route on its own, `plan_route_on`, has no climb-out and is held to it all
/// along). The turn onto the route after a direction point a few hundred metres out
/// lies within about one radius of it, and the climb-out's helix is a circle of a
/// radius tangent to the take-off line: three radii hold the one and leave the
/// climb-out room for the other.
pub const DEPARTURE_TURN_FREE_RADII: f64 = 3.0;

/// The planner's request for a mission: points in local metres, the aircraft's turn
/// radius, and a corridor one DEM cell wider than the check's, because the legs that
/// replace the curve run up to a cell off it and must still find the corridor clear.
pub fn planner_request(t: &Terrain, r: &MissionRequest) -> Result<PlanRequest, MissionError> {
    r.validate()?;
    let pts = t.frame.to_local_many(&[r.start, r.direction, r.goal])?;
    let floor = match r.floor_amsl_m {
        Some(f) => f,
        None => {
            let lo = t
                .grid
                .raster
                .min_max_m()
                .ok_or(RequestError::Missing("known height in the DEM"))?
                .0;
            let f = lo + r.clearance_m;
            r.skeleton_alt_amsl_m.map_or(f, |h| f.min(h))
        }
    };
    let mut req = PlanRequest::new(
        [pts[0].0, pts[0].1],
        [pts[1].0, pts[1].1],
        [pts[2].0, pts[2].1],
        r.skeleton_alt_amsl_m,
        r.clearance_m,
        // Below the waypoint step's own ceiling (see FILE_ROUNDING_M), so a curve at
        // the ceiling is one the waypoint step may fly.
        r.ceiling_amsl_m - 2.0 * FILE_ROUNDING_M,
        floor,
        // A multirotor may turn on the spot; the curve's curvature term needs a radius.
        r.aircraft.turn_radius_m.max(1.0),
    );
    req.lateral_margin_m = r.lateral_margin_m + t.grid.cell_m();
    // A multirotor flies a corner whose fillet does not fit on a tighter arc, down to
    // turning on the spot (`FlightPath::tightening`, as the waypoint step and the
    // check model it): its curve has no curvature limit. (Held to the turn radius,
    // every short way round tujunga-07 failed on a few sharp samples, and it flew
    // 1.13 of OMPL's length instead of 1.07.)
    if r.aircraft.kind == VehicleKind::Multirotor {
        req.turn_check_factor = 0.0;
    }
    // The curve keeps the aircraft's slope limits, as the waypoint step does; in the
    // terrain frame neither limits the AMSL slope (the aircraft climbs with the ground).
    if r.frame != AltFrame::Terrain {
        req.max_climb_deg = Some(r.aircraft.max_climb_deg);
        req.max_descent_deg = Some(r.aircraft.max_descent_deg);
        if r.aircraft.kind == VehicleKind::FixedWing {
            req.climb_from_ground = Some(ground_climb(r));
        }
    }
    r.planner.apply(&mut req);
    Ok(req)
}

/// A fixed wing's climb from the ground as the mission check holds it.
fn ground_climb(r: &MissionRequest) -> crate::plan::climb::GroundClimb {
    crate::plan::climb::GroundClimb {
        climb_deg: r.aircraft.max_climb_deg,
        clearance_share: crate::mission::check::CLIMB_OUT_CLEARANCE_SHARE,
    }
}

/// The planner alone: the route for a request, in local metres and in WGS84.
pub fn plan_route_on(
    t: &Terrain,
    r: &MissionRequest,
    progress: Progress,
) -> Result<(RouteLocal, Route), MissionError> {
    plan_route_for(t, r, planner_request(t, r)?, progress)
}

/// [`plan_route_on`] for a mission: a fixed wing's climb-out flies the curve's
/// departure (NAV_TAKEOFF along the heading, then a lead and a helix of its own onto
/// one of the route's first waypoints, checked whole with the mission), so the curve
/// is not held to the turn radius near the start.
fn plan_mission_route(
    t: &Terrain,
    r: &MissionRequest,
    progress: Progress,
) -> Result<(RouteLocal, Route), MissionError> {
    let mut req = planner_request(t, r)?;
    if r.aircraft.kind == VehicleKind::FixedWing {
        req.departure_turn_free_m = DEPARTURE_TURN_FREE_RADII * r.aircraft.turn_radius_m;
    }
    plan_route_for(t, r, req, progress)
}

/// The planner on `req` (made from `r`), its errors placed on the map.
fn plan_route_for(
    t: &Terrain,
    r: &MissionRequest,
    req: PlanRequest,
    progress: Progress,
) -> Result<(RouteLocal, Route), MissionError> {
    // No-fly zones are terrain to the planner: its own copy of the grid is raised
    // above the ceiling there (see the fence module).
    let raised = if r.no_fly.is_empty() {
        None
    } else {
        let zones = fence::no_fly_local(t, r)?;
        Some(fence::raise_no_fly(
            &t.grid,
            &zones,
            r.lateral_margin_m,
            r.ceiling_amsl_m,
        ))
    };
    let grid = raised.as_ref().unwrap_or(&t.grid);
    let local =
        crate::plan::plan_route_with_progress(grid, &req, progress).map_err(|e| match &e {
            PlanError::OutsideDem { which, .. }
            | PlanError::InsideTerrain { which, .. }
            | PlanError::NotConnected { which, .. } => MissionError::Point {
                which: *which,
                point: match which {
                    Which::Start => r.start,
                    Which::Direction => r.direction,
                    Which::Goal => r.goal,
                },
                source: e,
            },
            PlanError::NoFeasibleRoute { x_m, y_m, .. } => MissionError::Plan {
                at: t.wgs84(*x_m, *y_m),
                source: e,
            },
            _ => MissionError::Plan {
                source: e,
                at: None,
            },
        })?;
    let route = Route::from_local(&local, &t.frame)?;
    Ok((local, route))
}

/// The limits the mission is checked against: the request's clearance, margin, ceiling
/// and the aircraft's climb and descent limits, sampled at half a DEM cell.
pub fn check_limits(t: &Terrain, r: &MissionRequest) -> CheckLimits {
    CheckLimits {
        clearance_m: r.clearance_m,
        lateral_margin_m: r.lateral_margin_m,
        ceiling_amsl_m: Some(r.ceiling_amsl_m),
        max_climb_deg: Some(r.aircraft.max_climb_deg),
        max_descent_deg: Some(r.aircraft.max_descent_deg),
        step_m: CheckLimits::step_for(t.ground()),
    }
}

/// From a curve in local metres (`[x, y, alt AMSL]`, start first) to a mission:
/// home on the ground at the start, the take-off, the fewest waypoints that fly the
/// curve within the limits, the end action; then the mission's `.plan` text read back
/// and checked. The check's verdict is returned, not acted on.
pub fn mission_from_curve(
    t: &Terrain,
    r: &MissionRequest,
    curve_m: &[[f64; 3]],
) -> Result<CheckedMission, MissionError> {
    Ok(mission_shorter_than(t, r, curve_m, None)?
        .expect("with no length to beat, a mission or an error is made"))
}

/// [`mission_from_curve`], where with `shorter_than_m` only a passing mission that
/// flies less than that (in 3-D) is wanted: `None` when there is none. The climb-out
/// searches stop at the first variant as long, which is most of the work saved for a
/// curve that loses; and the variants at the steeper ramp share are held to the best
/// flight at the first.
fn mission_shorter_than(
    t: &Terrain,
    r: &MissionRequest,
    curve_m: &[[f64; 3]],
    shorter_than_m: Option<f64>,
) -> Result<Option<CheckedMission>, MissionError> {
    r.validate()?;
    // A fixed wing's route (AMSL altitudes) is made in variants: capped by ramps with
    // its legs split at their crests, and brought down to its lowest profile, at the
    // first of RAMP_SHARES; and where the best of those still climbs out in a helix,
    // both at the steeper share too. Where none passes, the ramps are tried with the
    // first leg whole (the climb-out sometimes finds no way onto the piece a split
    // leaves it). Each goes through the climb-out and the check, and the shortest
    // passing flight is kept (the first made on a tie).
    if r.aircraft.kind != VehicleKind::FixedWing || r.frame == AltFrame::Terrain {
        let Some(u) = mission_from_curve_with(
            t,
            r,
            curve_m,
            Altitudes::Ramps { split_from: 1 },
            RAMP_SHARES[0],
            &Default::default(),
            None,
        )?
        else {
            return Ok(None);
        };
        let c = fence_and_rally(t, r, u)?;
        return Ok(keep_if_shorter(c, shorter_than_m));
    }
    // A loiter-to-altitude that climbs (a climb-out's helix; one that only turns onto
    // the route is flown at the altitude already reached).
    let helix = |u: &Unfenced| {
        let pos: Vec<_> = u
            .mission
            .items
            .iter()
            .filter(|i| i.is_positional())
            .collect();
        pos.windows(2).any(|w| {
            w[1].command == crate::mission::cmd::NAV_LOITER_TO_ALT
                && w[1].frame == w[0].frame
                && w[1].alt_m > w[0].alt_m + 1.0
        })
    };
    // Passing first, then shorter in 3-D (a variant that dips between crests flies
    // its climbs again); the first made on a tie.
    let rank = |u: &Unfenced| (!u.check.ok(), u.check.flown_length_3d_m);
    let best_of = |made: &[Unfenced]| -> Option<usize> {
        (0..made.len()).reduce(|b, i| {
            if rank(&made[i]).partial_cmp(&rank(&made[b])) == Some(std::cmp::Ordering::Less) {
                i
            } else {
                b
            }
        })
    };
    let mut made: Vec<Unfenced> = Vec::new();
    let mut first_err = None;
    let walked = std::sync::Mutex::new(None);
    let keep = |made: &mut Vec<Unfenced>,
                first_err: &mut Option<MissionError>,
                made_one: Result<Option<Unfenced>, MissionError>,
                kind: Altitudes,
                share: f64| {
        match made_one {
            Ok(None) => {}
            Ok(Some(u)) => {
                tracing::debug!(
                    "mission variant ({kind:?} at {share} of the limits): {} items, {:.0} m \
                     flown ({:.0} m in 3-D), {}",
                    u.mission.items.len(),
                    u.check.flown_length_m,
                    u.check.flown_length_3d_m,
                    match u.check.problems.first() {
                        None => "passes".to_string(),
                        Some(p) => format!("fails: {}", p.message),
                    }
                );
                made.push(u)
            }
            Err(e) => {
                first_err.get_or_insert(e);
            }
        }
    };
    // Two variants of each share on two threads, kept in this order; each wanted only
    // shorter than `bound`.
    let both = |kinds: [(Altitudes, f64); 2], bound: Option<f64>| {
        rayon::join(
            || mission_from_curve_with(t, r, curve_m, kinds[0].0, kinds[0].1, &walked, bound),
            || mission_from_curve_with(t, r, curve_m, kinds[1].0, kinds[1].1, &walked, bound),
        )
    };
    // The flight a variant must beat: the one to beat, and the best passing one made.
    let bound = |made: &[Unfenced]| -> Option<f64> {
        made.iter()
            .filter(|u| u.check.ok())
            .map(|u| u.check.flown_length_3d_m)
            .chain(shorter_than_m)
            .reduce(f64::min)
    };
    for (k, &share) in RAMP_SHARES.iter().enumerate() {
        if k > 0 && best_of(&made).is_some_and(|b| made[b].check.ok() && !helix(&made[b])) {
            break;
        }
        let kinds = [
            (Altitudes::Ramps { split_from: 0 }, share),
            (Altitudes::Lowest, share),
        ];
        let (split, lowest) = both(kinds, bound(&made));
        keep(&mut made, &mut first_err, split, kinds[0].0, share);
        keep(&mut made, &mut first_err, lowest, kinds[1].0, share);
    }
    // The first leg left whole, where nothing else passes (not for a curve held to a
    // flight to beat: there nothing made means nothing shorter).
    if shorter_than_m.is_none() && !made.iter().any(|u| u.check.ok()) {
        let whole = Altitudes::Ramps { split_from: 1 };
        let kinds = [(whole, RAMP_SHARES[0]), (whole, RAMP_SHARES[1])];
        let (half, steeper) = both(kinds, None);
        keep(&mut made, &mut first_err, half, whole, kinds[0].1);
        keep(&mut made, &mut first_err, steeper, whole, kinds[1].1);
    }
    // The fence and rally points go with the best variant only. Should they fail the
    // check on it, the next passing one is tried, and with none the shortest flight is
    // the refusal, as if they had been made for every variant.
    let mut failed: Option<CheckedMission> = None;
    while let Some(b) = best_of(&made) {
        let u = made.remove(b);
        if !u.check.ok() {
            if shorter_than_m.is_some() {
                return Ok(None);
            }
            return match failed {
                Some(f) if f.check.flown_length_3d_m <= u.check.flown_length_3d_m => Ok(Some(f)),
                _ => fence_and_rally(t, r, u).map(Some),
            };
        }
        let c = fence_and_rally(t, r, u)?;
        if c.check.ok() {
            return Ok(keep_if_shorter(c, shorter_than_m));
        }
        if failed
            .as_ref()
            .is_none_or(|f| c.check.flown_length_3d_m < f.check.flown_length_3d_m)
        {
            failed = Some(c);
        }
    }
    match (failed, first_err) {
        (Some(f), _) => Ok(keep_if_shorter(f, shorter_than_m)),
        (None, Some(e)) => Err(e),
        // Every variant was longer than the flight to beat.
        (None, None) => Ok(None),
    }
}

/// `c`, unless a mission shorter than `shorter_than_m` is wanted and `c` is not one
/// (or fails its check).
fn keep_if_shorter(c: CheckedMission, shorter_than_m: Option<f64>) -> Option<CheckedMission> {
    match shorter_than_m {
        Some(bound) if !c.check.ok() || c.check.flown_length_3d_m >= bound => None,
        _ => Some(c),
    }
}

/// [`mission_from_curve`] with the legs from `split_from` on split at their crests
/// (fixed wing, AMSL: see [`split_at_crests`]) and the ramps at `ramp_share` of the
/// climb and descent limits; the waypoints through the curve are taken from `walked`,
/// or made and kept there.
fn mission_from_curve_with(
    t: &Terrain,
    r: &MissionRequest,
    curve_m: &[[f64; 3]],
    altitudes: Altitudes,
    ramp_share: f64,
    walked: &std::sync::Mutex<Option<Vec<PathPoint>>>,
    shorter_than_m: Option<f64>,
) -> Result<Option<Unfenced>, MissionError> {
    let clock = Instant::now();
    let (grid, a) = (t.ground(), &r.aircraft);
    let (sx, sy) = t.frame.to_local(r.start)?;
    let ground_start = grid
        .elevation_m(sx, sy)
        .map_err(|why| MissionError::UnknownGround {
            what: "start",
            at: r.start,
            why,
        })?;
    // Home altitude to the millimetre: the DEM says no more than that.
    let home = Home::new(
        r.start.lat_deg,
        r.start.lon_deg,
        (ground_start * 1000.0).round() / 1000.0,
    );
    // The take-off climbs straight up to at least the clearance (and to the route's own
    // altitude there, if higher).
    let takeoff_amsl = ground_start + a.takeoff_agl_m.max(r.clearance_m);
    let mut curve: Vec<PathPoint> = curve_m
        .iter()
        .map(|p| PathPoint {
            x_m: p[0],
            y_m: p[1],
            alt_m: p[2],
        })
        .collect();
    if let Some(first) = curve.first_mut() {
        first.alt_m = first.alt_m.max(takeoff_amsl);
    }
    // In the terrain frame the autopilot holds a height above the ground and
    // interpolates it between waypoints, so the waypoints are chosen in that mode.
    let mode = match r.frame {
        AltFrame::Terrain => AltMode::Agl,
        AltFrame::Relative | AltFrame::Amsl => AltMode::Amsl,
    };
    if mode == AltMode::Agl {
        for p in curve.iter_mut() {
            let ground =
                grid.elevation_m(p.x_m, p.y_m)
                    .map_err(|why| MissionError::UnknownGround {
                        what: "route (the terrain frame needs known ground)",
                        at: t.wgs84(p.x_m, p.y_m).unwrap_or(r.start),
                        why,
                    })?;
            p.alt_m -= ground;
        }
    }
    let limits = check_limits(t, r);
    let loiter_radius_m = r
        .loiter_radius_m
        .unwrap_or_else(|| default_loiter_radius_m(a));
    // The waypoints are chosen a centimetre inside the limits: the file holds the
    // home altitude to the millimetre and altitudes as float32, so what is read back
    // and checked can differ from what was chosen by a fraction of a millimetre, and a
    // waypoint placed exactly at the ceiling would fail the check by that much.
    let mut inner = limits;
    inner.clearance_m += FILE_ROUNDING_M;
    inner.ceiling_amsl_m = limits.ceiling_amsl_m.map(|c| c - FILE_ROUNDING_M);
    let settings = WaypointSettings {
        limits: inner,
        turn_radius_m: a.turn_radius_m,
        max_deviation_m: r.max_deviation_m,
        mode,
        goal_loiter_radius_m: match r.end {
            EndAction::Loiter => loiter_radius_flown_m(a, loiter_radius_m),
            EndAction::Land | EndAction::Rtl => None,
        },
        tighten_turns: a.kind == VehicleKind::Multirotor,
    };
    let zones = fence::no_fly_local(t, r)?;
    let walled = fence::NoFlyGround {
        inner: grid,
        zones: &zones,
        widen_m: r.lateral_margin_m,
        high_m: fence::no_fly_height_m(r),
    };
    let leg_ground: &dyn Ground = if zones.is_empty() { grid } else { &walled };
    // The waypoints through the curve are the same for every variant: made once, or
    // by both of two variants that start together (the walk is deterministic, and no
    // lock is held while it runs).
    let made_walk = walked
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
        .clone();
    let mut wps_local = match made_walk {
        Some(w) => w,
        None => {
            let w = curve_to_waypoints(&curve, leg_ground, &settings).map_err(|e| {
                let at = match &e {
                    WaypointError::NoSafeLeg { x_m, y_m, .. } => t.wgs84(*x_m, *y_m),
                    WaypointError::TooShort => None,
                };
                MissionError::Waypoints { source: e, at }
            })?;
            *walked
                .lock()
                .unwrap_or_else(|poisoned| poisoned.into_inner()) = Some(w.clone());
            w
        }
    };
    // Lowering the ends and capping by ramps move altitudes only, so each of their
    // bisections checks the same horizontal path over and over: the ground under it
    // is read once.
    let ends_ground = crate::terrain::MemoGround::new(leg_ground);
    // A multirotor's NAV_TAKEOFF climbs straight up to the first waypoint's altitude,
    // and NAV_LAND comes straight down from the last one: where the legs can climb or
    // descend instead (within the clearance and the climb limits), the flight is
    // shorter by about that height. The planner's route starts and ends at its slice,
    // which is often far above the start and the goal.
    if a.kind == VehicleKind::Multirotor {
        // NAV_LAND's descent is held to the clearance all round (the square of the
        // lateral margin) until it is below the highest ground there: the last
        // waypoint is never lowered below that.
        let land_floor = |x_m: f64, y_m: f64| -> Option<f64> {
            let m = r.lateral_margin_m;
            let high = leg_ground
                .highest_beside_m(x_m, y_m, [1.0, 0.0], (m, m), m)
                .ok()?;
            let above = high + r.clearance_m + FILE_ROUNDING_M;
            Some(match mode {
                AltMode::Amsl => above,
                AltMode::Agl => above - grid.elevation_m(x_m, y_m).ok()?,
            })
        };
        let first_floor = match mode {
            AltMode::Amsl => takeoff_amsl,
            AltMode::Agl => a.takeoff_agl_m.max(r.clearance_m),
        };
        lower_end(&mut wps_local, 0, first_floor, &ends_ground, &settings);
        let last = wps_local.len() - 1;
        if r.end == EndAction::Land
            && last > 0
            && let Some(f) = land_floor(wps_local[last].x_m, wps_local[last].y_m)
        {
            lower_end(&mut wps_local, last, f, &ends_ground, &settings);
        }
    } else if mode == AltMode::Amsl {
        // A fixed wing's climb-out (climbout.rs) climbs from the take-off's top to the
        // route's second waypoint, at its limit, in a helix where it must: the higher
        // that waypoint, the longer the helix. So the route is capped by a climb at
        // `ramp_share` of the limit from the clearance over the start (the first
        // waypoint stands for the take-off: it is not flown, and the leg from it is held
        // to the climb limit as the climb-out is), and by a descent at that share to the
        // clearance over the goal, each raised as little as the route's check allows
        // (plus RAMP_SLACK_M). A share, because a turn arc is shorter than the corner it
        // cuts and climbs steeper than its legs (an 82° turn by a fifth, a 120° one by
        // half): RAMP_SHARES has the variants. (In the terrain frame the altitudes
        // follow the ground, and no ramp applies.)
        let (climb_deg, descent_deg) = limits_of(&settings);
        let (climb_deg, descent_deg) = (ramp_share * climb_deg, ramp_share * descent_deg);
        // The descent only where the mission ends circling the goal, which the waypoint
        // step checks: a landing's approach and a return's turn at the goal are
        // planned after it (climbout.rs), from the goal's altitude.
        let last = wps_local[wps_local.len() - 1];
        let goal_floor = (r.end == EndAction::Loiter)
            .then(|| grid.elevation_m(last.x_m, last.y_m).ok())
            .flatten()
            .map(|g| g + r.clearance_m);
        let (capped, added) = match altitudes {
            Altitudes::Ramps { split_from } => {
                let (mut split, added) = split_at_crests(
                    wps_local,
                    &ends_ground,
                    r.lateral_margin_m,
                    CREST_SPLIT_MIN_LEG_M,
                    split_from,
                );
                cap_by_ramp(
                    &mut split,
                    true,
                    takeoff_amsl,
                    climb_deg,
                    &ends_ground,
                    &settings,
                );
                if let Some(goal_floor) = goal_floor {
                    cap_by_ramp(
                        &mut split,
                        false,
                        goal_floor,
                        descent_deg,
                        &ends_ground,
                        &settings,
                    );
                }
                (split, added)
            }
            Altitudes::Lowest => cap_by_lowest_profile(
                wps_local,
                &ends_ground,
                &settings,
                r.lateral_margin_m,
                climb_deg,
                descent_deg,
                takeoff_amsl,
                goal_floor,
            ),
        };
        wps_local = drop_unlowered(capped, &added);
    }
    let xy: Vec<(f64, f64)> = wps_local.iter().map(|p| (p.x_m, p.y_m)).collect();
    let mut geo_wps = Vec::with_capacity(wps_local.len());
    for (p, pos) in wps_local.iter().zip(t.frame.to_wgs84_many(&xy)?) {
        let ground = grid.elevation_m(p.x_m, p.y_m);
        let alt_amsl_m = match (mode, ground) {
            (AltMode::Amsl, _) => p.alt_m,
            (AltMode::Agl, Ok(g)) => p.alt_m + g,
            (AltMode::Agl, Err(why)) => {
                return Err(MissionError::UnknownGround {
                    what: "waypoint (the terrain frame needs known ground)",
                    at: pos,
                    why,
                });
            }
        };
        geo_wps.push(GeoWaypoint {
            pos,
            alt_amsl_m,
            ground_amsl_m: ground.unwrap_or(f64::NAN),
        });
    }
    let build = BuildSpec {
        firmware: r.firmware,
        aircraft: *a,
        frame: r.frame,
        end: r.end,
        loiter_radius_m,
    };
    let base = build_mission(home, &geo_wps, &build)?;
    let waypoints_s = clock.elapsed().as_secs_f64();
    // The check runs on the mission as the .plan file holds it, read back, and covers
    // the whole flight: the climb-out, the landing or the return home included.
    let clock = Instant::now();
    let mut ctx = climbout::Context {
        terrain: t,
        limits,
        aircraft: a,
        settings: FlightSettings {
            turn_radius_m: a.turn_radius_m,
            climb_deg: a.max_climb_deg,
            descent_deg: a.max_descent_deg,
            rtl_alt_above_home_m: r.rtl_alt_above_home_m,
            rtl_loiter_radius_m: default_loiter_radius_m(a),
        },
        frame: r.frame,
        home,
    };
    let goal_xy = xy.last().map(|p| [p.0, p.1]).unwrap_or([sx, sy]);
    // The straight line home from the goal flies when the RTL altitude it needs is
    // known, under the ceiling, and (when the operator set one) under the one set.
    let mut straight_home = true;
    if r.end == EndAction::Rtl {
        let circle = (a.kind == VehicleKind::FixedWing).then(|| default_loiter_radius_m(a));
        let need = climbout::rtl_alt_needed(&ctx, goal_xy, [sx, sy], circle);
        straight_home = need.is_some_and(|h| {
            home.alt_amsl_m + h <= r.ceiling_amsl_m
                && r.rtl_alt_above_home_m.is_none_or(|set| set >= h)
        });
        if r.rtl_alt_above_home_m.is_none() {
            ctx.settings.rtl_alt_above_home_m = need;
        }
    }
    let mut chosen = if a.kind == VehicleKind::FixedWing && wps_local.len() >= 2 {
        let (dx, dy) = t.frame.to_local(r.direction)?;
        let route: Vec<[f64; 3]> = wps_local
            .iter()
            .zip(&geo_wps)
            .skip(1)
            .map(|(p, g)| [p.x_m, p.y_m, g.alt_amsl_m])
            .collect();
        let climbed = climbout::best_climb_out(
            &ctx,
            climbout::climb_outs(&ctx, &base, [sx, sy], [dx, dy], &route)?,
            shorter_than_m,
        )?;
        let mut chosen = match climbed {
            Some(c) => c,
            None if shorter_than_m.is_some() => return Ok(None),
            None => ctx.check(base)?,
        };
        if r.end == EndAction::Land {
            let n = wps_local.len();
            let before = if n >= 2 {
                [xy[n - 2].0, xy[n - 2].1]
            } else {
                [sx, sy]
            };
            let landed = climbout::landings(&ctx, &chosen.mission, before, goal_xy)?;
            if let Some(l) = climbout::best_of(&ctx, landed)? {
                chosen = l;
            }
        }
        chosen
    } else {
        ctx.check(base)?
    };
    let mut back_along_route = false;
    let straight_rtl = ctx.settings.rtl_alt_above_home_m;
    if !straight_home
        && let Some((c, _)) = climbout::returns_along_route(
            &mut ctx,
            &chosen.mission,
            [sx, sy],
            r.ceiling_amsl_m,
            r.rtl_alt_above_home_m,
        )?
    {
        // Kept when it does no worse than the straight return (which fails).
        if c.check.problems.len() <= chosen.check.problems.len() {
            chosen = c;
            back_along_route = true;
        } else {
            ctx.settings.rtl_alt_above_home_m = straight_rtl;
        }
    }
    let mut check = chosen.check;
    if back_along_route {
        check.notes.push(
            "the straight line home from the goal does not clear the ground under the \
             ceiling: the mission flies the route back and returns to launch from nearer home"
                .into(),
        );
    }
    if r.end == EndAction::Rtl && ctx.settings.rtl_alt_above_home_m.is_none() {
        check
            .notes
            .push("the ground on the way home is unknown: no RTL altitude clears it".into());
    }
    Ok(Some(Unfenced {
        mission: chosen.mission,
        check,
        settings: ctx.settings,
        home,
        limits,
        waypoints_s,
        clock,
    }))
}

/// A variant of [`mission_from_curve`] chosen and checked, before its fence and rally
/// points: those go with the one variant kept.
struct Unfenced {
    mission: Mission,
    check: MissionCheck,
    settings: FlightSettings,
    home: Home,
    limits: CheckLimits,
    waypoints_s: f64,
    /// Since the check began (its time includes the fence's).
    clock: Instant,
}

/// The fence and rally points of a checked mission, and their check on the `.plan`
/// as written and read back.
fn fence_and_rally(
    t: &Terrain,
    r: &MissionRequest,
    u: Unfenced,
) -> Result<CheckedMission, MissionError> {
    let Unfenced {
        mut mission,
        mut check,
        settings,
        home,
        limits,
        waypoints_s,
        clock,
    } = u;
    let a = &r.aircraft;
    let (flown_path_amsl, flown_m) = flown_path(t, &mission, a, &settings)?;
    mission.fence = fence::plan_fence(t, r, &flown_m)?;
    let loiter_m = settings.rtl_loiter_radius_m.max(a.turn_radius_m);
    let route = fence::route_of(t, &mission)?;
    mission.rally = fence::rally_points(t, r, home.alt_amsl_m, &route, loiter_m, &mut check.notes)?;
    // A mission that ends in RTL keeps only the rally points its own return would not
    // go to: both firmwares' RTL may pick a rally point over home (ArduPilot within
    // RALLY_LIMIT_KM, PX4 the closest), and the return the check modelled is home.
    if r.end == EndAction::Rtl {
        let planned = mission.rally.len();
        fence::keep_rally_for_rtl(t, &mut mission, a)?;
        let dropped = planned - mission.rally.len();
        if dropped > 0 {
            check
                .notes
                .push(fence::rtl_rally_note(&mission, a, dropped));
        }
    }
    let reread = formats::plan::read_plan(&formats::plan::write_plan(&mission)?)?;
    let fence_problems = crate::mission::mission_check::fence_rally_problems(
        &reread,
        &flown_m,
        t.ground(),
        &t.frame,
        &limits,
        loiter_m,
        a,
    )?;
    check.problems.extend(fence_problems);
    Ok(CheckedMission {
        mission,
        check,
        rtl_alt_above_home_m: settings.rtl_alt_above_home_m,
        flown_path_amsl,
        waypoints_s,
        check_s: clock.elapsed().as_secs_f64(),
    })
}

/// The flight the check modelled, as a drawing: one point a DEM cell apart (at least
/// 10 m), so that every helix and turn shows its shape; in WGS84 with altitudes, and
/// in local metres.
#[allow(clippy::type_complexity)]
fn flown_path(
    t: &Terrain,
    m: &Mission,
    a: &crate::mission::Aircraft,
    settings: &FlightSettings,
) -> Result<(Vec<(f64, f64, f64)>, Vec<[f64; 2]>), MissionError> {
    let flight = build_flight(m, a, t.ground(), &t.frame, settings).map_err(|e| match e {
        FlightError::Mission(b) => MissionError::Build(b),
        FlightError::Terrain(e) => MissionError::Terrain(e),
    })?;
    let pts = flight.drawn_path(t.grid.cell_m().max(10.0), t.ground());
    let xy: Vec<(f64, f64)> = pts.iter().map(|p| (p[0], p[1])).collect();
    let geo = t
        .frame
        .to_wgs84_many(&xy)?
        .into_iter()
        .zip(&pts)
        .map(|(g, p)| (g.lat_deg, g.lon_deg, p[2]))
        .collect();
    Ok((geo, pts.iter().map(|p| [p[0], p[1]]).collect()))
}

/// The main job: route, waypoints, mission, check. A mission that fails its check
/// comes back as [`MissionError::Unsafe`], which carries it.
///
/// See the crate root for an example that plans the shipped Rainier mission.
pub fn plan_mission(
    t: &Terrain,
    r: &MissionRequest,
    progress: Progress,
) -> Result<PlannedMission, MissionError> {
    let (route_local, route) = plan_mission_route(t, r, progress)?;
    let s = &route_local.times;
    tracing::info!(
        "planner: slice {:.0} m AMSL, {} candidates, J_cost {:.4}; free {:.3} s, thinning \
         {:.3} s, graph {:.3} s, candidates {:.3} s, swarm {:.3} s",
        route_local.skeleton_alt_amsl_m,
        route_local.candidates.len(),
        route_local.cost.j_cost,
        s.free_s,
        s.thinning_s,
        s.graph_s,
        s.candidates_s,
        s.pso_s
    );
    for n in &route_local.notes {
        tracing::info!("planner: {n}");
    }
    let checked = mission_from_curve(t, r, &route_local.samples_m);
    let (route_local, route, checked) =
        alternates::fly_an_alternate(t, r, route_local, route, checked)?;
    tracing::info!(
        "mission: {} items, waypoints {:.3} s, climb-out, ends and check {:.3} s, {}",
        checked.mission.items.len(),
        checked.waypoints_s,
        checked.check_s,
        if checked.check.ok() {
            "passes".to_string()
        } else {
            format!("{} problem(s)", checked.check.problems.len())
        }
    );
    let planned = PlannedMission {
        mission: checked.mission,
        route,
        times: JobTimes {
            planner: route_local.times,
            waypoints_s: checked.waypoints_s,
            check_s: checked.check_s,
        },
        route_local,
        check: checked.check,
        rtl_alt_above_home_m: checked.rtl_alt_above_home_m,
        flown_path_amsl: checked.flown_path_amsl,
    };
    if planned.check.ok() {
        Ok(planned)
    } else {
        Err(MissionError::Unsafe(Box::new(planned)))
    }
}
