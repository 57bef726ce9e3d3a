//! The planner: every step of the method in order, on an [`ElevationGrid`] in local
//! metres. Pure: it never opens a file (the CLI converts coordinates and writes output).
//!
//! Order of work (docs/method.md has the reasons and the measurements):
//! 1. the lowest altitude at which S, D and G are connected through free air (a priority
//!    flood at the DEM's own cells) and a few slices above it up to the ceiling, or the
//!    user's preferred slice when it connects;
//! 2. per slice: free mask at the DEM's cells dilated by the lateral margin, Zhang–Suen,
//!    graph without spurs, Yen's candidates;
//! 3. per candidate: its skeleton pixels string-pulled into a safe polyline, the
//!    departure after D made flyable, fillets fitted, a cubic B-spline on the rounded
//!    polyline; candidates of all slices compete on cost;
//! 4. PSO fine-tunes the polyline's corners in 3-D from the cheapest candidates; the
//!    best feasible candidate is the fallback.
//!
//! Altitudes: S, D and G are at the winning slice's altitude h_s, which is free at all
//! three; the mission step adds the vertical climb from the ground to the route's first
//! altitude and the descent at the goal.

use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::cost::{CostParams, CostTerms, evaluate};
use super::ease::ease_sharp_corners;
use super::free::{FreeMask, resample_factor};
use super::graph::{ProjectError, SkeletonGraph, free_components, project_points};
use super::pso::{self, CurveProblem, PsoParams};
use super::shortcut::{DepartureRoom, Sight, SightLimits, fit_fillets, fix_departure, pull};
use super::slice::{bottleneck_paths, slice_altitudes_m};
use super::thinning::zhang_suen;
use crate::terrain::ElevationGrid;

/// How the initial swarm is made: the paper's Methods I, II and III.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Init {
    /// Method I: around the skeleton candidates (eq. 18).
    #[default]
    Skeleton,
    /// Method II: control points uniform in the search box.
    Random,
    /// Method III: control points on the straight line S -> G.
    Line,
}

/// Movable control points for Methods II and III: the paper's comparison uses 4
/// control points in all (S, D, one free point, G).
pub const BASELINE_MOVABLE_POINTS: usize = 1;

/// The planner rounds corners and checks curvature against the turn radius times
/// these factors. The waypoint step replaces the curve by straight legs whose fillets
/// at the true radius must fit between their neighbours; with a curve that turns no
/// tighter than 1.1 R the fillets of the legs that approximate it fit with room to
/// spare, so a curve the planner accepts is one the waypoint step can fly.
pub const TURN_RADIUS_CHECK_FACTOR: f64 = 1.1;
pub const TURN_RADIUS_FILLET_FACTOR: f64 = 1.5;

/// The planner checks climbs and descents this much inside the aircraft's limits (the
/// waypoint step enforces them 0.1° inside).
pub const SLOPE_MARGIN_DEG: f64 = 0.3;

/// Default B-spline order: cubic, so that each piece of the curve stays inside the
/// convex hull of four neighbouring control points (see [`super::shortcut`]).
pub const DEFAULT_ORDER: usize = 4;

/// One planning task in local metres.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanRequest {
    pub start_m: [f64; 2],
    pub direction_m: [f64; 2],
    pub goal_m: [f64; 2],
    /// A preferred skeleton altitude. `None`: the planner chooses the slices itself
    /// (the lowest altitude that connects the points, and a few above it up to the
    /// ceiling). A preference that does not connect the points, or gives no feasible
    /// route, is replaced by the chosen slices, with a note.
    pub skeleton_alt_amsl_m: Option<f64>,
    pub clearance_m: f64,
    pub ceiling_amsl_m: f64,
    pub floor_amsl_m: f64,
    pub turn_radius_m: f64,
    /// Ground within this distance either side of the track counts for the clearance.
    pub lateral_margin_m: f64,
    /// Curvature is checked against the turn radius times this
    /// ([`TURN_RADIUS_CHECK_FACTOR`] by default); 0 (no curvature limit) for a vehicle
    /// that slows down for a corner tighter than its turn radius (a multirotor): the
    /// radius still shapes its candidates' fillets.
    pub turn_check_factor: f64,
    /// Steepest climb and descent the curve may have, degrees (`None`: no limit; in the
    /// terrain frame the waypoint step has none either).
    pub max_climb_deg: Option<f64>,
    pub max_descent_deg: Option<f64>,
    /// A fixed wing's climb from the ground at the start: one swarm more starts from
    /// the feasible candidate that climb would fly the least along
    /// ([`super::climb::least_flight_m`]), where that is another way than the cheapest
    /// candidates' (`climb_pick`). `None` (a multirotor, which climbs vertically, or
    /// the terrain frame): no such swarm.
    pub climb_from_ground: Option<super::climb::GroundClimb>,
    /// Within this horizontal distance of the start the curve is not held to the turn
    /// radius (0: it is everywhere). A fixed wing never flies its curve's departure:
    /// the mission step's climb-out takes off along the initial heading and reaches one
    /// of the route's first waypoints in a straight lead or a helix of its own, and the
    /// mission check judges that. Held to the radius there, a start in a valley too
    /// narrow to turn round in at the slice refuses every curve (held-out 2028
    /// rainier-03: each candidate turned at 313-377 m beside the start, against 440 m).
    pub departure_turn_free_m: f64,
    /// Skeleton cell size; `None` = the DEM's own cells (see [`super::free`]).
    pub cell_m: Option<f64>,
    /// B-spline order K; `None` = [`DEFAULT_ORDER`] (cubic).
    pub order: Option<usize>,
    /// Candidate paths to enumerate (Yen's k), shared among the slices.
    pub candidates: usize,
    /// How many of the cheapest candidates PSO optimizes (in parallel).
    pub optimize_best: usize,
    pub particles: usize,
    pub generations: usize,
    pub q: f64,
    pub c1: f64,
    pub c2: f64,
    /// Stop a swarm after this many generations without a better global best; None
    /// runs every generation (the paper's fixed count, as the paper benchmark does).
    pub patience: Option<usize>,
    pub seed: u64,
    /// (w4 length, w5 turning).
    pub weights: (f64, f64),
    pub init: Init,
}

impl PlanRequest {
    /// A request with the paper's defaults for everything but the mission itself.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        start_m: [f64; 2],
        direction_m: [f64; 2],
        goal_m: [f64; 2],
        skeleton_alt_amsl_m: Option<f64>,
        clearance_m: f64,
        ceiling_amsl_m: f64,
        floor_amsl_m: f64,
        turn_radius_m: f64,
    ) -> Self {
        let p = PsoParams::default();
        PlanRequest {
            start_m,
            direction_m,
            goal_m,
            skeleton_alt_amsl_m,
            clearance_m,
            ceiling_amsl_m,
            floor_amsl_m,
            turn_radius_m,
            lateral_margin_m: 0.0,
            turn_check_factor: TURN_RADIUS_CHECK_FACTOR,
            climb_from_ground: None,
            departure_turn_free_m: 0.0,
            max_climb_deg: None,
            max_descent_deg: None,
            cell_m: None,
            order: None,
            // 13 per slice of the four (see `plan_slices`).
            candidates: 50,
            optimize_best: 3,
            particles: p.particles,
            generations: p.generations,
            q: p.q,
            c1: p.c1,
            c2: p.c2,
            patience: Some(DEFAULT_PATIENCE),
            seed: 0,
            weights: (0.8, 0.2),
            init: Init::Skeleton,
        }
    }
}

/// Which defined point an error is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Which {
    Start,
    Direction,
    Goal,
}

impl std::fmt::Display for Which {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Which::Start => "start",
            Which::Direction => "direction point",
            Which::Goal => "goal",
        })
    }
}

/// The requirement that no candidate could meet, where a route is refused.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Binding {
    /// The curve passes `by_m` below the clearance over the highest ground across the
    /// lateral corridor (more than the clearance: inside the terrain).
    Clearance { by_m: f64 },
    /// The curve passes over unknown terrain (a DEM void) or leaves the DEM.
    UnknownTerrain,
    /// The curve turns at `radius_m`, tighter than the turn radius allows.
    TurnRadius { radius_m: f64 },
    /// The curve climbs or descends at `angle_deg` (negative: descent), beyond the limit.
    Slope { angle_deg: f64 },
    /// The curve reaches `alt_m`, outside [floor, ceiling].
    AltitudeBand { alt_m: f64 },
}

impl std::fmt::Display for Binding {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            Binding::Clearance { by_m } => write!(
                f,
                "the clearance: the best curve passes {by_m:.0} m below it (over the highest \
                 ground across the lateral margin); raise the ceiling so it can climb, or \
                 lower the clearance or the lateral margin"
            ),
            Binding::UnknownTerrain => f.write_str(
                "unknown terrain: the best curve crosses a DEM void or the DEM's edge; move \
                 the points away from it or use a DEM without voids there",
            ),
            Binding::TurnRadius { radius_m } => write!(
                f,
                "the turn radius: the best curve turns at {radius_m:.0} m; lower the turn \
                 radius or move the direction point so the first turn is gentler"
            ),
            Binding::Slope { angle_deg } => write!(
                f,
                "the {} limit: the best curve needs {:.1}°; raise max_climb / max_descent \
                 or the ceiling",
                if angle_deg > 0.0 { "climb" } else { "descent" },
                angle_deg.abs()
            ),
            Binding::AltitudeBand { alt_m } => write!(
                f,
                "the altitude band: the best curve needs {alt_m:.0} m AMSL; raise the ceiling \
                 or lower the floor"
            ),
        }
    }
}

impl Binding {
    /// A few words for a requirement the best curve fails besides the one that binds
    /// (whose [`Display`](std::fmt::Display) says what to change).
    fn brief(&self) -> String {
        match *self {
            Binding::Clearance { by_m } => format!("passes {by_m:.0} m below the clearance"),
            Binding::UnknownTerrain => "crosses unknown terrain".into(),
            Binding::TurnRadius { radius_m } => format!("turns at {radius_m:.0} m"),
            Binding::Slope { angle_deg } => format!(
                "{} at {:.1}°",
                if angle_deg > 0.0 {
                    "climbs"
                } else {
                    "descends"
                },
                angle_deg.abs()
            ),
            Binding::AltitudeBand { alt_m } => format!("reaches {alt_m:.0} m AMSL"),
        }
    }
}

/// "; besides what binds, the best curve turns at 325 m and ..." for the requirements a
/// refused curve fails besides the one that binds; empty when there are none.
fn also_text(also: &[Binding]) -> String {
    if also.is_empty() {
        return String::new();
    }
    let parts: Vec<String> = also.iter().map(Binding::brief).collect();
    format!(
        "; besides what binds, the best curve {}",
        parts.join(" and ")
    )
}

/// Why no route was planned. Each says what to change, in the words of the mission
/// spec (ceiling, clearance, turn radius, ...), never a command-line flag.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    #[error("bad planning request: {0}")]
    BadRequest(String),
    #[error(
        "the {which} (local {x_m:.1}, {y_m:.1} m) is outside the DEM: choose a point inside it"
    )]
    OutsideDem { which: Which, x_m: f64, y_m: f64 },
    /// The point itself cannot be flown over below the ceiling: `needed_alt_amsl_m` is
    /// its terrain + clearance (`None`: the DEM has no height there).
    #[error(
        "the {which} (local {x_m:.1}, {y_m:.1} m) {}",
        match needed_alt_amsl_m {
            Some(h) => format!(
                "needs more than {h:.0} m AMSL to keep the clearance, above the ceiling \
                 ({ceiling_amsl_m:.0} m): raise the ceiling, lower the clearance, or move the point"
            ),
            None => "is over unknown terrain (a DEM void): move the point".into(),
        }
    )]
    InsideTerrain {
        which: Which,
        x_m: f64,
        y_m: f64,
        needed_alt_amsl_m: Option<f64>,
        ceiling_amsl_m: f64,
    },
    /// No way through free air below the ceiling: `needed_alt_amsl_m` is the lowest
    /// altitude at which one exists (`None`: unknown terrain or the DEM's edge cut the
    /// point off at any altitude).
    #[error(
        "the {which} (local {x_m:.1}, {y_m:.1} m) is not connected to the start through free \
         air below the ceiling: {}",
        match needed_alt_amsl_m {
            Some(h) => format!(
                "the lowest way between them needs more than {h:.0} m AMSL; raise the ceiling \
                 above that or lower the clearance"
            ),
            None => "unknown terrain (DEM voids) or the DEM's edge cut it off; move the point".into(),
        }
    )]
    NotConnected {
        which: Which,
        x_m: f64,
        y_m: f64,
        needed_alt_amsl_m: Option<f64>,
    },
    #[error(
        "no candidate path joins start, direction point and goal on the skeleton at any \
         slice: raise the ceiling or lower the clearance"
    )]
    NoCandidate,
    /// Nothing at any slice could be made feasible; `binding` is what the best curve
    /// fails worst, at local (`x_m`, `y_m`), and `also` what else it fails (a curve that
    /// touches a void and turns too tight should not read as the void alone).
    #[error(
        "no feasible route (best J_res {j_res:.4}{}); what binds is {binding}, at local \
         {x_m:.0}, {y_m:.0} m",
        also_text(also)
    )]
    NoFeasibleRoute {
        j_res: f64,
        binding: Binding,
        x_m: f64,
        y_m: f64,
        also: Vec<Binding>,
        /// The best (infeasible) route, for diagnostics.
        best: Box<RouteLocal>,
    },
}

/// Every requirement an infeasible curve fails, and where, worst first: inside terrain
/// or unknown ground, then clearance, altitude band, turn radius, slope.
fn violations_of(c: &CostTerms, p: &CostParams) -> Vec<(Binding, [f64; 2])> {
    let mut out = Vec::new();
    if c.min_clearance_m == f64::NEG_INFINITY || c.min_agl_m == f64::NEG_INFINITY {
        out.push((Binding::UnknownTerrain, c.min_clearance_xy_m));
    } else if c.min_clearance_m < p.clearance_m {
        let by_m = p.clearance_m - c.min_clearance_m;
        out.push((Binding::Clearance { by_m }, c.min_clearance_xy_m));
    }
    if c.max_alt_m > p.ceiling_amsl_m {
        out.push((Binding::AltitudeBand { alt_m: c.max_alt_m }, c.worst_xy_m));
    } else if c.min_alt_m < p.floor_amsl_m {
        out.push((Binding::AltitudeBand { alt_m: c.min_alt_m }, c.worst_xy_m));
    }
    if c.min_radius_m < p.turn_radius_m {
        let radius_m = c.min_radius_m;
        out.push((Binding::TurnRadius { radius_m }, c.min_radius_xy_m));
    }
    let too_steep = match (p.max_climb_deg, p.max_descent_deg) {
        (Some(up), _) if c.steepest_deg > up => true,
        (_, Some(down)) if -c.steepest_deg > down => true,
        _ => false,
    };
    if too_steep {
        let angle_deg = c.steepest_deg;
        out.push((Binding::Slope { angle_deg }, c.steepest_xy_m));
    }
    out
}

/// What binds for an infeasible curve, and where ([`violations_of`]'s first; the slope
/// when it finds none), and the rest the curve fails.
fn binding_of(c: &CostTerms, p: &CostParams) -> ((Binding, [f64; 2]), Vec<Binding>) {
    let mut all = violations_of(c, p).into_iter();
    let first = all.next().unwrap_or((
        Binding::Slope {
            angle_deg: c.steepest_deg,
        },
        c.steepest_xy_m,
    ));
    (first, all.map(|(b, _)| b).collect())
}

/// The free area, its skeleton and their grid (what `mavplan skeleton` writes).
#[derive(Debug, Clone)]
pub struct Skeletonized {
    pub mask: FreeMask,
    /// Zhang–Suen skeleton on `mask`'s grid, 1 = skeleton.
    pub skeleton: Vec<u8>,
}

/// Steps 1 and 2: free mask and skeleton.
pub fn skeletonize(
    grid: &ElevationGrid,
    skeleton_alt_amsl_m: f64,
    clearance_m: f64,
    cell_m: Option<f64>,
) -> Skeletonized {
    let factor = resample_factor(grid, cell_m);
    let mask = FreeMask::from_grid(grid, skeleton_alt_amsl_m, clearance_m, factor);
    let skeleton = zhang_suen(&mask.cells, mask.width, mask.height);
    Skeletonized { mask, skeleton }
}

/// A skeleton candidate path, before optimization.
#[derive(Debug, Clone, PartialEq)]
pub struct Candidate {
    /// 0 = cheapest by graph length within its slice.
    pub rank: usize,
    /// The slice it was found at (its S, D, G altitude).
    pub skeleton_alt_amsl_m: f64,
    pub graph_length_m: f64,
    pub cost: CostTerms,
    pub control_points_m: Vec<[f64; 3]>,
}

/// Wall-clock time per stage (not part of the route: it differs between runs). Stages
/// that run once per slice add up their time over the slices.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StageTimes {
    /// Choosing the slices (the flood for the lowest connecting altitude).
    pub slices_s: f64,
    pub free_s: f64,
    pub thinning_s: f64,
    pub graph_s: f64,
    /// Candidate paths, their shortcut polylines and their curves.
    pub candidates_s: f64,
    pub pso_s: f64,
}

/// The planned route in local metres.
#[derive(Debug, Clone, PartialEq)]
pub struct RouteLocal {
    pub control_points_m: Vec<[f64; 3]>,
    pub order: usize,
    pub knots: Vec<f64>,
    /// Dense samples of the curve, at most half a DEM cell apart.
    pub samples_m: Vec<[f64; 3]>,
    pub cost: CostTerms,
    pub feasible: bool,
    pub candidates: Vec<Candidate>,
    /// Index into `candidates` of the one the route was optimized from (Skeleton init).
    pub from_candidate: Option<usize>,
    /// Best fitness after initialization and after each generation, for the winning swarm.
    pub convergence: Vec<f64>,
    pub seed: u64,
    /// The slice the route was planned at: S, D and G are at this altitude.
    pub skeleton_alt_amsl_m: f64,
    /// What the planner decided on the user's behalf (slice chosen instead of the
    /// preferred one, ...), in plain words.
    pub notes: Vec<String>,
    pub times: StageTimes,
    /// The other feasible curves the swarms ended on, each from another candidate (most
    /// often another horizontal way), cheapest first, at most [`ALTERNATES`]. The cost
    /// sees the curve at its slice, not the climb from the take-off to it, which a fixed
    /// wing flies in a helix where the way climbs faster than it can: the mission step
    /// flies an alternate where its whole flight is the shorter (see
    /// `pipeline::plan_mission`). Their own `candidates` and `alternates` are empty.
    pub alternates: Vec<RouteLocal>,
}

/// How many of the other feasible curves a route carries as alternates.
pub const ALTERNATES: usize = 2;

fn check_request(grid: &ElevationGrid, r: &PlanRequest) -> Result<(), PlanError> {
    let bad = |m: String| Err(PlanError::BadRequest(m));
    let nums = [
        ("clearance", r.clearance_m),
        ("ceiling", r.ceiling_amsl_m),
        ("floor", r.floor_amsl_m),
        ("turn radius", r.turn_radius_m),
        ("q", r.q),
        ("c1", r.c1),
        ("c2", r.c2),
        ("length weight", r.weights.0),
        ("turn weight", r.weights.1),
    ];
    for (name, v) in nums {
        if !v.is_finite() {
            return bad(format!("{name} must be a finite number, got {v}"));
        }
    }
    for p in [r.start_m, r.direction_m, r.goal_m] {
        if !p[0].is_finite() || !p[1].is_finite() {
            return bad("point coordinates must be finite".into());
        }
    }
    if r.clearance_m < 0.0 {
        return bad(format!("clearance must be >= 0 m, got {}", r.clearance_m));
    }
    if r.turn_radius_m <= 0.0 {
        return bad(format!(
            "turn radius must be > 0 m, got {}",
            r.turn_radius_m
        ));
    }
    if r.floor_amsl_m > r.ceiling_amsl_m {
        return bad(format!(
            "need floor <= ceiling, got {} > {} m AMSL",
            r.floor_amsl_m, r.ceiling_amsl_m
        ));
    }
    if let Some(h) = r.skeleton_alt_amsl_m
        && !(h.is_finite() && r.floor_amsl_m <= h && h <= r.ceiling_amsl_m)
    {
        return bad(format!(
            "need floor <= skeleton altitude <= ceiling, got {} <= {h} <= {} m AMSL",
            r.floor_amsl_m, r.ceiling_amsl_m
        ));
    }
    for (name, v) in [
        ("max climb", r.max_climb_deg),
        ("max descent", r.max_descent_deg),
    ] {
        if let Some(d) = v
            && !(d > 0.0 && d <= 90.0)
        {
            return bad(format!("{name} must be in (0, 90] degrees, got {d}"));
        }
    }
    if let Some(c) = r.cell_m
        && !(c.is_finite() && c > 0.0)
    {
        return bad(format!("cell size must be > 0 m, got {c}"));
    }
    if let Some(k) = r.order
        && k < 2
    {
        return bad(format!("B-spline order must be >= 2, got {k}"));
    }
    if r.particles == 0 || r.candidates == 0 || r.optimize_best == 0 {
        return bad("particles, candidates and optimize-best must be >= 1".into());
    }
    if !(0.0..=1.0).contains(&r.q) {
        return bad(format!("q must be in [0, 1], got {}", r.q));
    }
    if r.weights.0 < 0.0 || r.weights.1 < 0.0 || r.weights.0 + r.weights.1 <= 0.0 {
        return bad("weights must be >= 0 and not both 0".into());
    }
    if grid.width() < 2 || grid.height() < 2 {
        return bad("the DEM grid is too small".into());
    }
    Ok(())
}

/// Plan a route (method.md §1–7). Deterministic for a given request (seed included).
pub fn plan_route(grid: &ElevationGrid, req: &PlanRequest) -> Result<RouteLocal, PlanError> {
    plan_route_with_progress(grid, req, &|_, _| {})
}

/// Generations without improvement after which a swarm stops. Fine-tuning starts
/// from a safe, string-pulled candidate that its disturbed copies seldom beat: on the
/// shipped and corpus missions the global best, when it improves at all, improves
/// within the first few generations, and the remaining ones cost half the plan.
pub const DEFAULT_PATIENCE: usize = 6;

const WHICH: [Which; 3] = [Which::Start, Which::Direction, Which::Goal];

#[cfg(test)]
fn lowest_connecting_alt(grid: &ElevationGrid, req: &PlanRequest) -> Result<f64, PlanError> {
    lowest_and_window(grid, req).map(|x| x.0)
}

/// The lowest altitude at which the points are connected (and each is free), or why
/// there is none below the ceiling; and the cell window (col0, row0, col1, row1) around the
/// points and the lowest ways between them.
fn lowest_and_window(
    grid: &ElevationGrid,
    req: &PlanRequest,
) -> Result<(f64, [usize; 4]), PlanError> {
    let pts = [req.start_m, req.direction_m, req.goal_m];
    let mut cells = [(0usize, 0usize); 3];
    for (k, p) in pts.iter().enumerate() {
        cells[k] = grid
            .raster
            .containing_pixel(p[0], p[1])
            .ok_or(PlanError::OutsideDem {
                which: WHICH[k],
                x_m: p[0],
                y_m: p[1],
            })?;
    }
    for (k, &(c, r)) in cells.iter().enumerate() {
        let h = grid.raster.at(c, r) as f64;
        let needed = (!h.is_nan()).then_some(h + req.clearance_m);
        if needed.is_none_or(|n| n >= req.ceiling_amsl_m) {
            return Err(PlanError::InsideTerrain {
                which: WHICH[k],
                x_m: pts[k][0],
                y_m: pts[k][1],
                needed_alt_amsl_m: needed,
                ceiling_amsl_m: req.ceiling_amsl_m,
            });
        }
    }
    let (b, bbox) = bottleneck_paths(grid, cells[0], &cells[1..]);
    let mut lowest = grid.raster.at(cells[0].0, cells[0].1) as f64 + req.clearance_m;
    for (k, bk) in b.iter().enumerate() {
        let which = WHICH[k + 1];
        let (x_m, y_m) = (pts[k + 1][0], pts[k + 1][1]);
        match bk {
            None => {
                return Err(PlanError::NotConnected {
                    which,
                    x_m,
                    y_m,
                    needed_alt_amsl_m: None,
                });
            }
            Some(h) if h + req.clearance_m >= req.ceiling_amsl_m => {
                return Err(PlanError::NotConnected {
                    which,
                    x_m,
                    y_m,
                    needed_alt_amsl_m: Some(h + req.clearance_m),
                });
            }
            Some(h) => lowest = lowest.max(h + req.clearance_m),
        }
    }
    Ok((lowest, bbox))
}

/// The part of the grid the mission is planned on: the window around the points and
/// the lowest ways between them, widened by a quarter of its diagonal (and at least a
/// few turn radii) so that the higher slices' shorter ways fit too. Planning on it
/// costs a fraction of the whole DEM; the planner falls back to the whole DEM when the
/// window gives no feasible route.
fn crop_window(
    grid: &ElevationGrid,
    bbox: [usize; 4],
    turn_radius_m: f64,
) -> Option<ElevationGrid> {
    let r = &grid.raster;
    let (w, h) = (bbox[2] - bbox[0] + 1, bbox[3] - bbox[1] + 1);
    let diag = ((w * w + h * h) as f64).sqrt();
    let pad = (0.25 * diag)
        .max(4.0 * turn_radius_m / grid.cell_m())
        .max(20.0)
        .ceil() as usize;
    let c0 = bbox[0].saturating_sub(pad);
    let r0 = bbox[1].saturating_sub(pad);
    let c1 = (bbox[2] + pad).min(r.width - 1);
    let r1 = (bbox[3] + pad).min(r.height - 1);
    let (cw, ch) = (c1 - c0 + 1, r1 - r0 + 1);
    if cw * ch * 10 > r.width * r.height * 8 {
        return None; // hardly smaller: plan on the whole grid
    }
    let mut z = Vec::with_capacity(cw * ch);
    for row in r0..=r1 {
        z.extend_from_slice(&r.heights_m[row * r.width + c0..=row * r.width + c1]);
    }
    Some(ElevationGrid {
        raster: crate::terrain::grid::Raster {
            x0: r.x0 + c0 as f64 * r.dx,
            y0: r.y0 - r0 as f64 * r.dy,
            dx: r.dx,
            dy: r.dy,
            width: cw,
            height: ch,
            heights_m: z,
        },
    })
}

/// Whether two polylines' movable vertices (x y z each) take the same horizontal way.
fn same_way(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len()
        && a.chunks_exact(3)
            .zip(b.chunks_exact(3))
            .all(|(p, q)| p[0] == q[0] && p[1] == q[1])
}

/// How many candidates that fail only on their turns or slopes, and would be cheaper
/// than the best feasible one, are eased ([`ease_sharp_corners`]) before the swarms
/// are given out: the cheapest first.
pub const EASE_CANDIDATES: usize = 3;

/// The candidates of `scored` that [`EASE_CANDIDATES`] picks, eased in place where
/// easing makes them feasible (their control points, cost and movable vertices).
fn ease_candidates<'g>(
    scored: &mut [(Candidate, Vec<f64>)],
    problem_at: &(dyn Fn(f64, f64) -> CurveProblem<'g> + Sync),
    fine_step: f64,
) {
    let best_feasible = best_feasible_j_cost(scored).unwrap_or(f64::INFINITY);
    let mut sharp: Vec<usize> = (0..scored.len())
        .filter(|&i| {
            let c = &scored[i].0.cost;
            !c.feasible && c.j1 == 0.0 && c.j2 == 0.0 && c.j_cost < best_feasible
        })
        .collect();
    sharp.sort_by(|&a, &b| scored[a].0.cost.j_cost.total_cmp(&scored[b].0.cost.j_cost));
    // One easing per way: the same polyline at several slices eases alike.
    let pool = one_per_way(&sharp, scored, EASE_CANDIDATES);
    // (index, cost, movable vertices, control points) of those easing made feasible.
    type Eased = (usize, CostTerms, Vec<f64>, Vec<[f64; 3]>);
    let eased: Vec<Eased> = pool
        .par_iter()
        .filter_map(|&i| {
            let (c, movable) = &scored[i];
            let problem = problem_at(c.skeleton_alt_amsl_m, fine_step);
            let (cost, x) = ease_sharp_corners(&problem, movable, c.cost)?;
            let control = problem.control_points(&x);
            Some((i, cost, x, control))
        })
        .collect();
    for (i, cost, movable, control) in eased {
        tracing::debug!(
            "candidate {} at {:.0} m eased: {:.0} m, J_cost {:.4}",
            scored[i].0.rank,
            scored[i].0.skeleton_alt_amsl_m,
            cost.length_m,
            cost.j_cost
        );
        scored[i].0.control_points_m = control;
        scored[i].0.cost = cost;
        scored[i].1 = movable;
    }
}

/// The first `n` of `order` (indices into `scored`) that take different horizontal
/// ways ([`same_way`]): the same polyline at several slices counts once, at the first
/// place it comes in `order`.
fn one_per_way(order: &[usize], scored: &[(Candidate, Vec<f64>)], n: usize) -> Vec<usize> {
    let mut picked: Vec<usize> = Vec::with_capacity(n);
    for &i in order {
        if picked.len() == n {
            break;
        }
        if !picked.iter().any(|&j| same_way(&scored[j].1, &scored[i].1)) {
            picked.push(i);
        }
    }
    picked
}

/// Swarms beyond the cheapest candidates, to repair a cheaper curve that fails by a
/// little: Deb's rule ranks every infeasible candidate behind every feasible one, so a
/// shorter way that turns a few metres too tight somewhere never gets a swarm while
/// longer feasible ways take them all. (exploradores-08 flies the repair swarm's
/// curve: 1.23 to 1.17 of OMPL's length on seed 1.)
pub const REPAIR_SWARMS: usize = 1;

fn repair_picks(scored: &[(Candidate, Vec<f64>)], picked: &[usize]) -> Vec<usize> {
    let Some(best_feasible) = best_feasible_j_cost(scored) else {
        return Vec::new();
    };
    let mut pool: Vec<usize> = (0..scored.len())
        .filter(|&i| {
            let c = &scored[i].0.cost;
            !c.feasible && c.j_cost < best_feasible && !picked.contains(&i)
        })
        .collect();
    pool.sort_by(|&a, &b| {
        let (ca, cb) = (&scored[a].0.cost, &scored[b].0.cost);
        ca.j_res
            .total_cmp(&cb.j_res)
            .then(ca.j_cost.total_cmp(&cb.j_cost))
    });
    pool.truncate(REPAIR_SWARMS);
    pool
}

/// The least J_cost of the feasible candidates, `None` when none is feasible.
fn best_feasible_j_cost(scored: &[(Candidate, Vec<f64>)]) -> Option<f64> {
    scored
        .iter()
        .filter(|c| c.0.cost.feasible)
        .map(|c| c.0.cost.j_cost)
        .min_by(f64::total_cmp)
}

/// A swarm for the cheapest infeasible way, where it is cheaper than the best feasible
/// candidate and another way than those `picked`. [`repair_picks`] takes the one that
/// fails by the least, which is often a way nearly as long as the feasible ones; the
/// shortest way can fail by more and still be repaired by its swarm (exploradores-02
/// with 25 candidates: 1.084-1.089 of OMPL's length on the three seeds, against
/// 1.084-1.101 without it; with 50 the cheapest infeasible way there is also the least
/// infeasible, which the repair swarm already has, and seeds 1 and 3 fly 1.101 again).
fn short_repair_pick(scored: &[(Candidate, Vec<f64>)], picked: &[usize]) -> Option<usize> {
    let best_feasible = best_feasible_j_cost(scored)?;
    (0..scored.len())
        .filter(|&i| {
            let c = &scored[i].0.cost;
            !c.feasible
                && c.j_cost < best_feasible
                && !picked.iter().any(|&j| same_way(&scored[j].1, &scored[i].1))
        })
        .min_by(|&a, &b| scored[a].0.cost.j_cost.total_cmp(&scored[b].0.cost.j_cost))
}

/// A swarm for the way a fixed wing climbing from the ground flies the least: the
/// feasible candidate whose [`super::climb::least_flight_m`] (along its control
/// polygon, read a cell apart) is the smallest, where that is another way than those
/// `picked`. The cost sees a curve at its slice; the shortest at its slice often
/// climbs over a crest the aircraft reaches only after a helix, while a way round
/// climbs as it goes. The mission step weighs the curves' whole flights
/// (`pipeline::alternates`), so this curve is handed over as an alternate.
fn climb_pick(
    grid: &ElevationGrid,
    req: &PlanRequest,
    scored: &[(Candidate, Vec<f64>)],
    picked: &[usize],
    climb: &super::climb::GroundClimb,
) -> Option<usize> {
    let step_m = grid.cell_m();
    let best = (0..scored.len())
        .filter(|&i| scored[i].0.cost.feasible)
        .map(|i| {
            let path = super::climb::densified(&scored[i].0.control_points_m, step_m);
            let least = super::climb::least_flight_m(grid, &path, climb, req.clearance_m);
            (least, i)
        })
        .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))?
        .1;
    // A candidate takes its own way, so this also leaves out one already picked.
    (!picked
        .iter()
        .any(|&j| same_way(&scored[j].1, &scored[best].1)))
    .then_some(best)
}

/// The candidates of one slice: (graph length, skeleton polyline S, D, pixels..., G).
struct SliceCandidates {
    alt_m: f64,
    lines: Vec<(f64, Vec<[f64; 3]>)>,
    times: StageTimes,
}

/// Steps 1–4 at one slice: the free mask (dilated by the lateral margin), its skeleton,
/// the graph and the candidates' skeleton polylines.
fn slice_candidates(
    grid: &ElevationGrid,
    req: &PlanRequest,
    h_s: f64,
    k: usize,
) -> Result<SliceCandidates, PlanError> {
    let mut times = StageTimes::default();
    let t = Instant::now();
    let pts = [req.start_m, req.direction_m, req.goal_m];
    let factor = resample_factor(grid, req.cell_m);
    let mut mask = FreeMask::from_grid(grid, h_s, req.clearance_m, factor);
    // Half a cell more than the margin: the bilinear ground within half a cell of a
    // blocked cell can already reach its height.
    let r = (req.lateral_margin_m / mask.cell_m() + 0.5).ceil() as usize;
    let keep: Vec<(usize, usize)> = pts
        .iter()
        .filter_map(|p| mask.cell_of(p[0], p[1]))
        .collect();
    mask.dilate_blocked(r, &keep);
    times.free_s = t.elapsed().as_secs_f64();

    let t = Instant::now();
    let skel = zhang_suen(&mask.cells, mask.width, mask.height);
    times.thinning_s = t.elapsed().as_secs_f64();

    let t = Instant::now();
    let labels = free_components(&mask);
    let px = project_points(&mask, &skel, &labels, &pts).map_err(|(k, e)| {
        let which = WHICH[k];
        let (x_m, y_m) = (pts[k][0], pts[k][1]);
        match e {
            ProjectError::Outside => PlanError::OutsideDem { which, x_m, y_m },
            _ => PlanError::NoCandidate,
        }
    })?;
    let graph = SkeletonGraph::build(&mask, &skel, &px).reduced();
    times.graph_s = t.elapsed().as_secs_f64();

    let t = Instant::now();
    let nd = graph.defined[1];
    let lines: Vec<(f64, Vec<[f64; 3]>)> = graph
        .candidate_paths(k)
        .iter()
        .map(|(len, nodes)| {
            // S, D, then the skeleton from D' on (the way S' -> D' only chose the
            // topology: the curve leaves S towards D), then G.
            let from = nodes.iter().position(|&n| n == nd).unwrap_or(0);
            let mut line = vec![
                [req.start_m[0], req.start_m[1], h_s],
                [req.direction_m[0], req.direction_m[1], h_s],
            ];
            line.extend(graph.path_pixels(&nodes[from..]).iter().map(|&(c, r)| {
                let (x, y) = mask.centre_m(c, r);
                [x, y, h_s]
            }));
            line.push([req.goal_m[0], req.goal_m[1], h_s]);
            (*len, line)
        })
        .collect();
    times.candidates_s = t.elapsed().as_secs_f64();
    Ok(SliceCandidates {
        alt_m: h_s,
        lines,
        times,
    })
}

/// [`plan_route`] reporting PSO progress as (generations done, generations in all
/// swarms); the callback runs on worker threads and cannot change the result.
pub fn plan_route_with_progress(
    grid: &ElevationGrid,
    req: &PlanRequest,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<RouteLocal, PlanError> {
    check_request(grid, req)?;
    let t = Instant::now();
    let (lowest, bbox) = lowest_and_window(grid, req)?;
    let window = crop_window(grid, bbox, req.turn_radius_m);
    let slices_s = t.elapsed().as_secs_f64();
    let plan_slices = |slices: &[f64]| -> Result<RouteLocal, PlanError> {
        if let Some(w) = &window {
            let r = plan_slices(w, req, slices, progress);
            if matches!(&r, Ok(r) if r.feasible) {
                return r;
            }
        }
        plan_slices(grid, req, slices, progress)
    };
    let floor = req.floor_amsl_m;
    let auto: Vec<f64> = slice_altitudes_m(lowest, req.ceiling_amsl_m)
        .into_iter()
        .map(|h| h.max(floor))
        .fold(Vec::new(), |mut v, h| {
            if v.last() != Some(&h) {
                v.push(h);
            }
            v
        });
    let mut notes = Vec::new();
    let first = match req.skeleton_alt_amsl_m {
        Some(h) if h > lowest => Some(vec![h]),
        Some(h) => {
            notes.push(format!(
                "the skeleton altitude {h:.0} m AMSL does not connect the points (that needs \
                 more than {lowest:.0} m); planned at the chosen slices instead"
            ));
            None
        }
        None => None,
    };
    let attempt = match first {
        Some(pref) => match plan_slices(&pref) {
            Ok(r) if r.feasible => Ok(r),
            _ => {
                notes.push(format!(
                    "no feasible route at the preferred skeleton altitude {:.0} m AMSL; \
                     planned at the chosen slices instead",
                    pref[0]
                ));
                plan_slices(&auto)
            }
        },
        None => plan_slices(&auto),
    };
    let mut route = attempt?;
    route.times.slices_s = slices_s;
    route.notes = notes;
    if !route.feasible {
        let ((binding, at), also) = binding_of(&route.cost, &checked_cost_params(req));
        return Err(PlanError::NoFeasibleRoute {
            j_res: route.cost.j_res,
            binding,
            x_m: at[0],
            y_m: at[1],
            also,
            best: Box::new(route),
        });
    }
    Ok(route)
}

/// The limits the planner holds its curves to: curvature a little tighter than the
/// turn radius (none for a multirotor, `turn_check_factor`), slopes a little inside the
/// limits, so the waypoint step never meets a turn or a slope it cannot fly (see the
/// constants). A refusal names what binds against these, the limits the curve failed.
fn checked_cost_params(req: &PlanRequest) -> CostParams {
    let mut cost = cost_params(req);
    cost.turn_radius_m = req.turn_check_factor * req.turn_radius_m;
    cost.max_climb_deg = req.max_climb_deg.map(|d| (d - SLOPE_MARGIN_DEG).max(0.1));
    cost.max_descent_deg = req.max_descent_deg.map(|d| (d - SLOPE_MARGIN_DEG).max(0.1));
    cost
}

fn cost_params(req: &PlanRequest) -> CostParams {
    CostParams {
        clearance_m: req.clearance_m,
        ceiling_amsl_m: req.ceiling_amsl_m,
        floor_amsl_m: req.floor_amsl_m,
        turn_radius_m: req.turn_radius_m,
        lateral_margin_m: req.lateral_margin_m,
        w_length: req.weights.0,
        w_turn: req.weights.1,
        max_climb_deg: req.max_climb_deg,
        max_descent_deg: req.max_descent_deg,
        turn_free_within_m: req.departure_turn_free_m,
    }
}

/// Candidates from every slice compete; the cheapest go to the swarm. Returns the best
/// route found, feasible or not (the caller refuses an infeasible one).
fn plan_slices(
    grid: &ElevationGrid,
    req: &PlanRequest,
    slices: &[f64],
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<RouteLocal, PlanError> {
    let mut times = StageTimes::default();
    let rho = TURN_RADIUS_FILLET_FACTOR * req.turn_radius_m;
    let cost = checked_cost_params(req);
    let (x0, y0, x1, y1) = grid.extent_m();
    let cell = grid.cell_m() * resample_factor(grid, req.cell_m) as f64;
    let disturb_xy = 3.0 * cell;
    let disturb_z = (3.0 * cell).min(0.25 * (req.ceiling_amsl_m - req.floor_amsl_m));
    let order = Some(req.order.unwrap_or(DEFAULT_ORDER));
    let fine_step = 0.5 * grid.raster.dx.min(grid.raster.dy);
    let problem_at = |h_s: f64, sample_step_m: f64| CurveProblem {
        grid,
        head: [
            [req.start_m[0], req.start_m[1], h_s],
            [req.direction_m[0], req.direction_m[1], h_s],
        ],
        tail: [req.goal_m[0], req.goal_m[1], h_s],
        order,
        fillet_m: Some(rho),
        cost,
        sample_step_m,
        lo: [x0, y0, req.floor_amsl_m],
        hi: [x1, y1, req.ceiling_amsl_m],
        disturb_m: [disturb_xy, disturb_xy, disturb_z],
    };
    let per_slice = req.candidates.div_ceil(slices.len()).max(1);
    let results: Vec<Result<SliceCandidates, PlanError>> = slices
        .par_iter()
        .map(|&h| slice_candidates(grid, req, h, per_slice))
        .collect();
    let mut found: Vec<SliceCandidates> = Vec::new();
    let mut first_err = None;
    for r in results {
        match r {
            Ok(s) => found.push(s),
            Err(e) => {
                first_err.get_or_insert(e);
            }
        }
    }
    for s in &found {
        times.free_s += s.times.free_s;
        times.thinning_s += s.times.thinning_s;
        times.graph_s += s.times.graph_s;
        times.candidates_s += s.times.candidates_s;
    }
    let t = Instant::now();
    // Shortcut with a lateral buffer first, so that rounding the corners does not cut
    // into the ground the legs just clear; without it at each slice where that leaves
    // no feasible curve (valleys narrower than the buffer). Per slice, not only when
    // every slice fails: a low slice's long way that passes with the buffer must not
    // hide a high slice's short one that passes only without it (held-out everest-03
    // of seed 2028 flew 78.4 km where 68.7 km passes). Per candidate instead (every
    // candidate the buffer leaves infeasible) was tried and not kept: no better on the
    // held-out missions, and slower.
    let jobs: Vec<(usize, usize)> = found
        .iter()
        .enumerate()
        .flat_map(|(si, s)| (0..s.lines.len()).map(move |ci| (si, ci)))
        .collect();
    let shortcut = |jobs: &[(usize, usize)], buffer_m: f64| -> Vec<(Candidate, Vec<f64>)> {
        let limits = SightLimits {
            clearance_m: req.clearance_m,
            margin_m: req.lateral_margin_m + buffer_m,
            ceiling_amsl_m: req.ceiling_amsl_m,
            floor_amsl_m: req.floor_amsl_m,
            step_m: 0.5 * grid.raster.dx.min(grid.raster.dy),
        };
        let sight = Sight::new(grid, limits);
        let mut out: Vec<(Candidate, Vec<f64>)> = jobs
            .par_iter()
            .map(|&(si, ci)| {
                let s = &found[si];
                let (len, line) = &s.lines[ci];
                let pulled = pull(&sight, line, 1);
                let problem = problem_at(s.alt_m, fine_step);
                // Both ways of making room for the departure turn, the better kept
                // (passing first, then cheaper): see `DepartureRoom`. Where the
                // departure needs no corner past D the two are one, fitted and scored
                // once.
                let mut departures: Vec<Vec<[f64; 3]>> = Vec::with_capacity(2);
                for room in [DepartureRoom::FromStart, DepartureRoom::PastD] {
                    let mut verts = pulled.clone();
                    fix_departure(&sight, &mut verts, rho, room);
                    if !departures.contains(&verts) {
                        departures.push(verts);
                    }
                }
                let (c, movable) = departures
                    .into_iter()
                    .map(|mut verts| {
                        fit_fillets(&sight, &mut verts, 1, rho);
                        let movable: Vec<f64> = verts[2..verts.len() - 1]
                            .iter()
                            .flat_map(|p| p.iter().copied())
                            .collect();
                        (problem.score(&movable), movable)
                    })
                    .min_by(|a, b| a.0.fitness.total_cmp(&b.0.fitness))
                    .expect("at least one way");
                (
                    Candidate {
                        rank: ci,
                        skeleton_alt_amsl_m: s.alt_m,
                        graph_length_m: *len,
                        cost: c,
                        control_points_m: problem.control_points(&movable),
                    },
                    movable,
                )
            })
            .collect();
        // Different skeleton paths often shortcut to the same polyline.
        let mut i = 0;
        while i < out.len() {
            if out[..i]
                .iter()
                .any(|o| o.1 == out[i].1 && o.0.skeleton_alt_amsl_m == out[i].0.skeleton_alt_amsl_m)
            {
                out.remove(i);
            } else {
                i += 1;
            }
        }
        out
    };
    let mut scored = shortcut(&jobs, 0.25 * rho);
    let passes: Vec<bool> = found
        .iter()
        .map(|f| {
            scored
                .iter()
                .any(|c| c.0.cost.feasible && c.0.skeleton_alt_amsl_m == f.alt_m)
        })
        .collect();
    let unbuffered: Vec<(usize, usize)> = jobs
        .iter()
        .copied()
        .filter(|&(si, _)| !passes[si])
        .collect();
    scored.extend(shortcut(&unbuffered, 0.0));
    ease_candidates(&mut scored, &problem_at, fine_step);
    times.candidates_s += t.elapsed().as_secs_f64();
    for (c, _) in &scored {
        tracing::trace!(
            "candidate {} at {:.0} m: {:.0} m, J_cost {:.4}, {}",
            c.rank,
            c.skeleton_alt_amsl_m,
            c.cost.length_m,
            c.cost.j_cost,
            if c.cost.feasible {
                "feasible".to_string()
            } else {
                format!(
                    "infeasible (j1 {:.3}, j2 {:.3}, j3 {:.3}; tightest turn {:.0} m at local \
                     {:.0}, {:.0}; steepest {:.1}° at {:.0}, {:.0})",
                    c.cost.j1,
                    c.cost.j2,
                    c.cost.j3,
                    c.cost.min_radius_m,
                    c.cost.min_radius_xy_m[0],
                    c.cost.min_radius_xy_m[1],
                    c.cost.steepest_deg,
                    c.cost.steepest_xy_m[0],
                    c.cost.steepest_xy_m[1]
                )
            }
        );
    }
    if scored.is_empty() && req.init == Init::Skeleton {
        return Err(first_err.unwrap_or(PlanError::NoCandidate));
    }

    // The cheapest candidates by fitness (ties: slice, then rank) go to PSO.
    let t = Instant::now();
    let mut order_idx: Vec<usize> = (0..scored.len()).collect();
    order_idx.sort_by(|&a, &b| {
        scored[a]
            .0
            .cost
            .fitness
            .total_cmp(&scored[b].0.cost.fitness)
            .then(a.cmp(&b))
    });
    let params = PsoParams {
        particles: req.particles,
        generations: req.generations,
        q: req.q,
        c1: req.c1,
        c2: req.c2,
        patience: req.patience,
    };
    let base_alt = slices[0];
    let mut climb_c: Option<usize> = None;
    let swarms: Vec<Option<usize>> = match req.init {
        Init::Skeleton => {
            // One swarm per way: a polyline that several slices shortcut to the same
            // horizontal way (the upper slices of a mission over a ridge often leave
            // the same straight way open) would get a swarm at each, all alike; the
            // cheapest (on a tie the lowest slice's) is kept, and the next way gets
            // the swarm.
            let mut picked = one_per_way(&order_idx, &scored, req.optimize_best);
            picked.extend(repair_picks(&scored, &picked));
            if let Some(c) = &req.climb_from_ground {
                climb_c = climb_pick(grid, req, &scored, &picked, c);
                picked.extend(climb_c);
            }
            // Last, so that the swarms above keep their generators.
            picked.extend(short_repair_pick(&scored, &picked));
            picked.into_iter().map(Some).collect()
        }
        _ => (0..req.optimize_best).map(|_| None).collect(),
    };
    let done = std::sync::atomic::AtomicUsize::new(0);
    let total = swarms.len() * req.generations;
    let results: Vec<(Option<usize>, f64, pso::PsoResult)> = swarms
        .par_iter()
        .enumerate()
        .map(|(i, &c)| {
            // Each swarm's own generator, derived from the seed and the swarm's index
            // (SplitMix64-style constant so neighbouring seeds do not overlap).
            let mut rng = ChaCha8Rng::seed_from_u64(
                req.seed ^ (i as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15),
            );
            let alt = c.map_or(base_alt, |c| scored[c].0.skeleton_alt_amsl_m);
            // The swarm scores its particles on samples a cell apart (half the work);
            // the winner is scored again at half a cell below, and the safe candidate
            // stands if the winner fails there. (Two cells apart is faster, but chords
            // that long smooth the slopes: on the 5 m Christmas Island DEM the swarm
            // then settles on curves too steep at half a cell, and three corpus
            // missions with no feasible candidate were refused.)
            let problem = problem_at(alt, 2.0 * fine_step);
            let init = match (req.init, c) {
                (Init::Skeleton, Some(c)) => {
                    pso::swarm_near(&scored[c].1, req.particles, problem.disturb_m, &mut rng)
                }
                (Init::Line, _) => {
                    pso::swarm_line(&problem, req.particles, BASELINE_MOVABLE_POINTS, &mut rng)
                }
                _ => pso::swarm_random(&problem, req.particles, BASELINE_MOVABLE_POINTS, &mut rng),
            };
            let tick = || {
                let d = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                progress(d, total);
            };
            (
                c,
                alt,
                pso::optimize_with_progress(&problem, init, &params, &mut rng, &tick),
            )
        })
        .collect();
    times.pso_s = t.elapsed().as_secs_f64();
    for (c, alt, r) in &results {
        tracing::debug!(
            "swarm from candidate {c:?} at {alt:.0} m: fitness {:.4}, {}",
            r.best_cost.fitness,
            if r.best_cost.feasible {
                format!("feasible, {:.0} m", r.best_cost.length_m)
            } else {
                format!(
                    "infeasible (j1 {:.3}, j2 {:.3}, j3 {:.3})",
                    r.best_cost.j1, r.best_cost.j2, r.best_cost.j3
                )
            }
        );
    }
    // Every swarm's best is scored again on samples half a cell apart, where a curve
    // that passed a cell apart can still turn or climb too sharply between two
    // samples; the cheapest that passes there wins, and the safe initial curves (the
    // candidates, scored the same way) compete too. Only the winner of the coarse
    // scoring was kept once: on christmas-02 it failed the finer one by a single
    // sample (a turn of 54.1 m radius against 55), and an unoptimized candidate was
    // flown instead of the next swarm's best, which passed (3.53 against 3.45 km).
    struct Scored {
        from_candidate: Option<usize>,
        alt: f64,
        curve: super::bspline::BSpline,
        samples_m: Vec<[f64; 3]>,
        cost: CostTerms,
        convergence: Vec<f64>,
    }
    let rescored =
        |from_candidate: Option<usize>, alt: f64, movable: &[f64], convergence: Vec<f64>| {
            let problem = problem_at(alt, fine_step);
            let curve = problem.curve(movable);
            let samples_m = curve.sample(problem.sample_step_m);
            let cost = evaluate(grid, &samples_m, &problem.cost);
            Scored {
                from_candidate,
                alt,
                curve,
                samples_m,
                cost,
                convergence,
            }
        };
    // The swarms' results in the order of their coarse fitness (the first on a tie), so
    // that with none feasible the refusal reports the best the swarms found.
    let mut results = results;
    results.sort_by(|a, b| a.2.best_cost.fitness.total_cmp(&b.2.best_cost.fitness));
    let mut finals: Vec<Scored> = results
        .into_iter()
        .map(|(c, alt, win)| rescored(c, alt, &win.best, win.convergence))
        .collect();
    let mut winner = finals
        .iter()
        .enumerate()
        .filter(|(_, f)| f.cost.feasible)
        .min_by(|a, b| {
            a.1.cost
                .fitness
                .total_cmp(&b.1.cost.fitness)
                .then(a.0.cmp(&b.0))
        })
        .map(|(i, _)| i);
    if let Some(&c) = order_idx.iter().find(|&&c| scored[c].0.cost.feasible)
        && winner.is_none_or(|w| scored[c].0.cost.fitness < finals[w].cost.fitness)
    {
        let alt = scored[c].0.skeleton_alt_amsl_m;
        let f = rescored(Some(c), alt, &scored[c].1, Vec::new());
        let f = Scored {
            convergence: vec![f.cost.fitness],
            ..f
        };
        finals.push(f);
        winner = Some(finals.len() - 1);
    }
    let to_route = |f: Scored| RouteLocal {
        control_points_m: f.curve.control_points,
        order: f.curve.order,
        knots: f.curve.knots,
        samples_m: f.samples_m,
        cost: f.cost,
        feasible: f.cost.feasible,
        candidates: Vec::new(),
        from_candidate: f.from_candidate,
        convergence: f.convergence,
        seed: req.seed,
        skeleton_alt_amsl_m: f.alt,
        notes: Vec::new(),
        times,
        alternates: Vec::new(),
    };
    let won = finals.remove(winner.unwrap_or(0));
    // The rest are in the order of their coarse fitness; the alternates are the feasible
    // ones in the order of their fine fitness.
    let mut others: Vec<Scored> = finals.into_iter().filter(|f| f.cost.feasible).collect();
    others.sort_by(|a, b| a.cost.fitness.total_cmp(&b.cost.fitness));
    let mut route = to_route(won);
    route.candidates = scored.into_iter().map(|c| c.0).collect();
    // The climb swarm's curve (see `climb_pick`) is handed over too, beyond the
    // cheapest others: its cost is not what it was chosen for.
    let climb_at = climb_c.and_then(|c| others.iter().position(|f| f.from_candidate == Some(c)));
    let climb_extra = match climb_at {
        Some(i) if i >= ALTERNATES => Some(others.remove(i)),
        _ => None,
    };
    route.alternates = others
        .into_iter()
        .take(ALTERNATES)
        .chain(climb_extra)
        .map(to_route)
        .collect();
    Ok(route)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 20 km x 12 km at 50 m cells: a plain at 100 m with a north-south wall of 2000 m
    /// at x in [9, 11] km, open (100 m) only for y in [5, 7] km: the one pass.
    fn wall_with_pass() -> ElevationGrid {
        let (w, h, cell) = (400usize, 240usize, 50.0);
        let mut z = vec![100.0f32; w * h];
        for r in 0..h {
            let y = 12_000.0 - (r as f64 + 0.5) * cell;
            for c in 0..w {
                let x = (c as f64 + 0.5) * cell;
                if (9_000.0..=11_000.0).contains(&x) && !(5_000.0..=7_000.0).contains(&y) {
                    z[r * w + c] = 2000.0;
                }
            }
        }
        ElevationGrid::new(0.0, 12_000.0, cell, w, h, z)
    }

    fn request() -> PlanRequest {
        let mut r = PlanRequest::new(
            [3_000.0, 2_000.0],
            [3_500.0, 2_300.0],
            [17_000.0, 10_000.0],
            Some(600.0),
            100.0,
            900.0,
            300.0,
            300.0,
        );
        r.seed = 3;
        r
    }

    #[test]
    fn the_route_goes_through_the_pass_and_is_reproducible() {
        let g = wall_with_pass();
        for pref in [Some(600.0), None] {
            let mut req = request();
            req.skeleton_alt_amsl_m = pref;
            let a = plan_route(&g, &req).unwrap();
            assert!(a.feasible);
            // Where the route crosses the wall's axis (x = 10 km) it is inside the pass.
            for w in a.samples_m.windows(2) {
                if (w[0][0] - 10_000.0) * (w[1][0] - 10_000.0) <= 0.0 {
                    assert!(
                        (5_000.0..=7_000.0).contains(&w[0][1]),
                        "crosses at {:?}",
                        w[0]
                    );
                }
            }
            let b = plan_route(&g, &req).unwrap();
            assert_eq!(a.samples_m, b.samples_m);
            assert_eq!(a.convergence, b.convergence);
            let h = a.skeleton_alt_amsl_m;
            if let Some(p) = pref {
                assert_eq!(h, p);
            }
            assert_eq!(a.samples_m[0], [3_000.0, 2_000.0, h]);
            assert_eq!(*a.samples_m.last().unwrap(), [17_000.0, 10_000.0, h]);
            assert_eq!(a.knots.len(), a.control_points_m.len() + a.order);
        }
    }

    #[test]
    fn bad_points_say_which_and_what() {
        let g = wall_with_pass();
        let mut r = request();
        r.start_m = [10_000.0, 2_000.0];
        let e = plan_route(&g, &r).unwrap_err();
        assert!(
            matches!(
                e,
                PlanError::InsideTerrain {
                    which: Which::Start,
                    needed_alt_amsl_m: Some(2100.0),
                    ..
                }
            ),
            "{e:?}"
        );
        assert!(e.to_string().contains("raise the ceiling"), "{e}");
        assert!(!e.to_string().contains("--"), "{e}");
        let mut r = request();
        r.goal_m = [25_000.0, 2_000.0];
        assert!(matches!(
            plan_route(&g, &r),
            Err(PlanError::OutsideDem {
                which: Which::Goal,
                ..
            })
        ));
        let mut r = request();
        r.ceiling_amsl_m = 500.0;
        assert!(matches!(plan_route(&g, &r), Err(PlanError::BadRequest(_))));
    }

    #[test]
    fn a_closed_wall_disconnects_the_goal_and_says_how_high_it_is() {
        let mut g = wall_with_pass();
        let w = g.width();
        for r in 0..g.height() {
            for c in 180..220 {
                g.raster.heights_m[r * w + c] = 2000.0;
            }
        }
        // The wall is 2000 m everywhere; with 100 m clearance the goal is reached only
        // above 2100 m, over the 900 m ceiling.
        let e = plan_route(&g, &request()).unwrap_err();
        assert!(
            matches!(
                e,
                PlanError::NotConnected {
                    which: Which::Goal,
                    needed_alt_amsl_m: Some(h),
                    ..
                } if h == 2100.0
            ),
            "{e:?}"
        );
    }

    /// The pass is at 500 m (the plain at 100 m, the wall at 2000 m): with 100 m
    /// clearance the lowest connecting altitude is 600 m. A preference of 550 m does
    /// not connect; the planner says so and plans higher.
    #[test]
    fn the_slice_is_chosen_above_the_pass() {
        let mut g = wall_with_pass();
        let w = g.width();
        for r in 0..g.height() {
            let y = 12_000.0 - (r as f64 + 0.5) * 50.0;
            for c in 180..220 {
                if (5_000.0..=7_000.0).contains(&y) {
                    g.raster.heights_m[r * w + c] = 500.0;
                }
            }
        }
        let mut req = request();
        req.ceiling_amsl_m = 1400.0;
        assert_eq!(lowest_connecting_alt(&g, &req).unwrap(), 600.0);
        req.skeleton_alt_amsl_m = Some(550.0);
        let r = plan_route(&g, &req).unwrap();
        assert!(r.skeleton_alt_amsl_m > 600.0, "{}", r.skeleton_alt_amsl_m);
        assert!(r.notes[0].contains("550"), "{:?}", r.notes);
        assert!(r.feasible);
    }

    /// A valley 5 DEM cells (250 m) wide through a wall: max-pooling to 400 m cells
    /// would close it; at the DEM's own cells it stays open and the route uses it.
    #[test]
    fn a_narrow_valley_stays_open() {
        let mut g = wall_with_pass();
        let w = g.width();
        for r in 0..g.height() {
            let y = 12_000.0 - (r as f64 + 0.5) * 50.0;
            for c in 180..220 {
                g.raster.heights_m[r * w + c] = if (5_875.0..6_125.0).contains(&y) {
                    100.0
                } else {
                    2000.0
                };
            }
        }
        let coarse = FreeMask::from_grid(&g, 600.0, 100.0, 8);
        let labels = free_components(&coarse);
        let (a, b) = (
            coarse.cell_of(3_000.0, 2_000.0).unwrap(),
            coarse.cell_of(17_000.0, 10_000.0).unwrap(),
        );
        assert_ne!(
            labels[a.1 * coarse.width + a.0],
            labels[b.1 * coarse.width + b.0],
            "max-pooling closes the valley"
        );
        let mut req = request();
        req.turn_radius_m = 100.0;
        req.skeleton_alt_amsl_m = None;
        let r = plan_route(&g, &req).unwrap();
        assert!(r.feasible);
        for s in r.samples_m.windows(2) {
            if (s[0][0] - 10_000.0) * (s[1][0] - 10_000.0) <= 0.0 {
                assert!((5_875.0..6_125.0).contains(&s[0][1]), "{:?}", s[0]);
            }
        }
    }

    #[test]
    fn a_refusal_names_the_limit_the_curve_was_held_to() {
        // A curve that clears the ground, turns at 120 m and climbs at 20°, refused: for
        // a multirotor (no curvature limit) with a 150 m turn radius and a 10° climb
        // limit the slope binds, not the turn.
        let mut req = request();
        req.turn_radius_m = 150.0;
        req.turn_check_factor = 0.0;
        req.max_climb_deg = Some(10.0);
        let c = CostTerms {
            j1: 0.0,
            j2: 0.0,
            j3: 0.1,
            j_res: 0.1 / 3.0,
            j4: 0.1,
            j5: 0.5,
            j_cost: 0.2,
            fitness: 1.0 + 0.1 / 3.0,
            feasible: false,
            length_m: 5000.0,
            min_agl_m: req.clearance_m + 50.0,
            worst_xy_m: [0.0; 2],
            min_clearance_m: req.clearance_m + 50.0,
            min_clearance_xy_m: [0.0; 2],
            min_radius_m: 120.0,
            min_radius_xy_m: [0.0; 2],
            steepest_deg: 20.0,
            steepest_xy_m: [0.0; 2],
            max_alt_m: req.ceiling_amsl_m - 10.0,
            min_alt_m: req.floor_amsl_m + 10.0,
        };
        let ((b, _), _) = binding_of(&c, &checked_cost_params(&req));
        assert!(matches!(b, Binding::Slope { .. }), "{b:?}");
        // A fixed wing is held to 1.1 x 150 = 165 m: a curve at 160 m binds on its turn.
        req.turn_check_factor = TURN_RADIUS_CHECK_FACTOR;
        let c = CostTerms {
            min_radius_m: 160.0,
            ..c
        };
        let ((b, _), _) = binding_of(&c, &checked_cost_params(&req));
        assert!(
            matches!(b, Binding::TurnRadius { radius_m } if radius_m == 160.0),
            "{b:?}"
        );
        // The same curve over a void pixel: unknown terrain binds, and the refusal
        // still says the curve turns at 160 m and climbs at 20°, beyond the 10° limit
        // less the margin.
        let c = CostTerms {
            min_clearance_m: f64::NEG_INFINITY,
            min_agl_m: f64::NEG_INFINITY,
            ..c
        };
        let limits = checked_cost_params(&req);
        let ((b, _), also) = binding_of(&c, &limits);
        assert_eq!(b, Binding::UnknownTerrain);
        assert_eq!(
            also,
            vec![
                Binding::TurnRadius { radius_m: 160.0 },
                Binding::Slope { angle_deg: 20.0 },
            ]
        );
        assert_eq!(
            also_text(&also),
            "; besides what binds, the best curve turns at 160 m and climbs at 20.0°"
        );
        // A curve that fails on one requirement alone says nothing more.
        let c = CostTerms {
            min_clearance_m: req.clearance_m - 5.0,
            min_agl_m: req.clearance_m - 5.0,
            min_radius_m: 1000.0,
            steepest_deg: 5.0,
            ..c
        };
        let ((b, _), also) = binding_of(&c, &limits);
        assert_eq!(b, Binding::Clearance { by_m: 5.0 });
        assert_eq!(also, vec![]);
        assert_eq!(also_text(&also), "");
    }

    #[test]
    fn an_impossible_turn_is_refused_with_the_turn_radius_binding() {
        let g = wall_with_pass();
        let mut req = request();
        req.turn_radius_m = 1.0e6;
        req.generations = 2;
        let e = plan_route(&g, &req).unwrap_err();
        let PlanError::NoFeasibleRoute { binding, also, .. } = &e else {
            panic!("{e:?}")
        };
        assert!(matches!(binding, Binding::TurnRadius { .. }), "{binding:?}");
        assert!(
            also.iter()
                .all(|b| !matches!(b, Binding::TurnRadius { .. })),
            "{also:?}"
        );
        assert!(
            e.to_string().contains("what binds is the turn radius"),
            "{e}"
        );
    }
}
