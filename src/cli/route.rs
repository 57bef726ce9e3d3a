//! `mavplan route`: plan a terrain-following B-spline route across a DEM.
//!
//! The pipeline wiring lives in [`plan_on_dem`] (points WGS84 -> local, plan, route
//! back to WGS84) so other commands (`mavplan plan`) reuse it with their own I/O.

use std::path::PathBuf;

use clap::{Args, ValueEnum};

use crate::coords::Wgs84;
use crate::error::{CliResult, Exit, Failure, OrExit};
use crate::plan::{Init, PlanError, PlanRequest, Route, RouteLocal, plan_route_with_progress};
use crate::terrain::{Dem, ElevationGrid, LocalFrame};

/// Initial swarm: the paper's Methods I (skeleton), II (random), III (line).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum InitArg {
    Skeleton,
    Random,
    Line,
}

impl From<InitArg> for Init {
    fn from(a: InitArg) -> Init {
        match a {
            InitArg::Skeleton => Init::Skeleton,
            InitArg::Random => Init::Random,
            InitArg::Line => Init::Line,
        }
    }
}

/// Weights `LEN,TURN` (w4, w5 of the paper).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Weights(pub f64, pub f64);

impl std::str::FromStr for Weights {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let err = || format!("'{s}' is not LEN,TURN weights, e.g. 0.8,0.2");
        let (a, b) = s.split_once(',').ok_or_else(err)?;
        let a: f64 = a.trim().parse().map_err(|_| err())?;
        let b: f64 = b.trim().parse().map_err(|_| err())?;
        if !(a.is_finite() && b.is_finite() && a >= 0.0 && b >= 0.0 && a + b > 0.0) {
            return Err(format!("weights must be >= 0 and not both 0, got {s}"));
        }
        Ok(Weights(a, b))
    }
}

/// The planning parameters of a mission (shared by `route` and `plan`).
#[derive(Debug, Clone, Args)]
pub struct PlanArgs {
    /// Take-off point (fixed first control point).
    #[arg(long, allow_hyphen_values = true, value_name = "LAT,LON")]
    pub start: Wgs84,
    /// Direction point: sets the initial heading start -> direction (second control point).
    #[arg(long, allow_hyphen_values = true, value_name = "LAT,LON")]
    pub direction: Wgs84,
    /// Destination (fixed last control point).
    #[arg(long, allow_hyphen_values = true, value_name = "LAT,LON")]
    pub goal: Wgs84,
    /// Preferred altitude at which the free area is sliced and skeletonized, metres
    /// AMSL; the route starts and ends at the slice it is planned at [default: the
    /// planner chooses: the lowest that connects the points, and a few above it].
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    pub skeleton_alt: Option<f64>,
    /// Minimum height above terrain, metres.
    #[arg(long, value_name = "M")]
    pub clearance: f64,
    /// Highest altitude the route may use, metres AMSL.
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    pub ceiling: f64,
    /// Lowest altitude the route may use, metres AMSL [default: the DEM's lowest
    /// terrain + clearance].
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    pub floor: Option<f64>,
    /// Minimum turn radius, metres (curvature limit 1/R).
    #[arg(long, value_name = "M")]
    pub turn_radius: f64,
    /// Ground within this distance either side of the track counts for the
    /// clearance, metres (as `mavplan check --lateral-margin`).
    #[arg(long, value_name = "M", default_value_t = 30.0)]
    pub lateral_margin: f64,
    /// Skeleton cell size, metres (rounded to whole DEM cells) [default: ~300 cells across].
    #[arg(long, value_name = "M")]
    pub cell: Option<f64>,
    /// B-spline order K [default: number of control points, a Bézier curve].
    #[arg(long, value_name = "K")]
    pub order: Option<usize>,
    /// Candidate paths to enumerate on the skeleton (Yen's k).
    #[arg(long, value_name = "K", default_value_t = 25)]
    pub candidates: usize,
    /// How many of the cheapest candidates PSO optimizes.
    #[arg(long, value_name = "N", default_value_t = 3)]
    pub optimize_best: usize,
    /// PSO particles.
    #[arg(long, value_name = "N", default_value_t = 10)]
    pub particles: usize,
    /// PSO generations.
    #[arg(long, value_name = "N", default_value_t = 30)]
    pub generations: usize,
    /// Disturbance probability q per particle and generation.
    #[arg(long, value_name = "Q", default_value_t = 0.1)]
    pub q: f64,
    /// Random seed: the same seed gives the same route, byte for byte.
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub seed: u64,
    /// Cost weights for length and turning (w4, w5).
    #[arg(long, value_name = "LEN,TURN", default_value = "0.8,0.2")]
    pub weights: Weights,
    /// Initial swarm (paper Methods I, II, III).
    #[arg(long, value_enum, default_value_t = InitArg::Skeleton)]
    pub init: InitArg,
    /// Steepest climb and descent of the curve, degrees (set by `plan` from the aircraft).
    #[arg(skip)]
    pub max_climb_deg: Option<f64>,
    #[arg(skip)]
    pub max_descent_deg: Option<f64>,
}

#[derive(Debug, Args)]
pub struct RouteArgs {
    /// Any GDAL raster DEM.
    #[arg(long, value_name = "FILE")]
    pub dem: PathBuf,
    #[command(flatten)]
    pub plan: PlanArgs,
    /// Output route file (.route.json); written only when a feasible route is found.
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
}

fn which_point(a: &PlanArgs, w: crate::plan::Which) -> Wgs84 {
    match w {
        crate::plan::Which::Start => a.start,
        crate::plan::Which::Direction => a.direction,
        crate::plan::Which::Goal => a.goal,
    }
}

/// Plan on a DEM already in its local frame: WGS84 points -> local, plan, route back to
/// WGS84. Errors carry exit 3 (bad request) or 4 (no safe plan), with the point's
/// latitude/longitude or the WGS84 position where the best curve meets the ground.
pub fn plan_on_dem(
    grid: &ElevationGrid,
    frame: &LocalFrame,
    a: &PlanArgs,
) -> Result<(RouteLocal, Route), Failure> {
    let pts = frame
        .to_local_many(&[a.start, a.direction, a.goal])
        .or_exit(Exit::BadInput)?;
    let floor = match a.floor {
        Some(f) => f,
        None => {
            let lo = grid
                .raster
                .min_max_m()
                .ok_or_else(|| Failure::msg(Exit::BadInput, "the DEM has no known height"))?
                .0;
            let f = lo + a.clearance;
            a.skeleton_alt.map_or(f, |h| f.min(h))
        }
    };
    let mut req = PlanRequest::new(
        [pts[0].0, pts[0].1],
        [pts[1].0, pts[1].1],
        [pts[2].0, pts[2].1],
        a.skeleton_alt,
        a.clearance,
        a.ceiling,
        floor,
        a.turn_radius,
    );
    req.cell_m = a.cell;
    req.lateral_margin_m = a.lateral_margin;
    req.order = a.order;
    req.candidates = a.candidates;
    req.optimize_best = a.optimize_best;
    req.particles = a.particles;
    req.generations = a.generations;
    req.q = a.q;
    req.seed = a.seed;
    req.weights = (a.weights.0, a.weights.1);
    req.init = a.init.into();
    req.max_climb_deg = a.max_climb_deg;
    req.max_descent_deg = a.max_descent_deg;
    // A bar on a terminal only (indicatif draws nothing when stderr is not a tty).
    let bar = indicatif::ProgressBar::new((req.optimize_best * req.generations) as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("PSO {bar:30} {pos}/{len} generations")
            .expect("static template"),
    );
    let result = plan_route_with_progress(grid, &req, &|d, _| bar.set_position(d as u64));
    bar.finish_and_clear();
    let local = result.map_err(|e| explain(e, a, frame))?;
    let route = Route::from_local(&local, frame).or_exit(Exit::BadInput)?;
    Ok((local, route))
}

fn explain(e: PlanError, a: &PlanArgs, frame: &LocalFrame) -> Failure {
    match &e {
        PlanError::BadRequest(_) => Failure::new(Exit::BadInput, e),
        PlanError::OutsideDem { which, .. }
        | PlanError::InsideTerrain { which, .. }
        | PlanError::NotConnected { which, .. } => {
            let p = which_point(a, *which);
            Failure::msg(Exit::NoSafePlan, format!("{which} {p}: {e}"))
        }
        PlanError::NoFeasibleRoute { x_m, y_m, .. } => {
            let at = frame
                .to_wgs84(*x_m, *y_m)
                .map(|w| format!(" (lat,lon {w})"))
                .unwrap_or_default();
            Failure::msg(Exit::NoSafePlan, format!("{e}{at}"))
        }
        PlanError::NoCandidate => Failure::new(Exit::NoSafePlan, e),
    }
}

pub fn run(a: RouteArgs) -> CliResult {
    let dem = Dem::open(&a.dem).or_exit(Exit::BadInput)?;
    let (grid, frame) = dem.elevation_grid().or_exit(Exit::BadInput)?;
    let (local, route) = plan_on_dem(&grid, &frame, &a.plan)?;
    crate::io_util::write_atomic(&a.out, route.to_json().as_bytes())
        .map_err(|e| Failure::msg(Exit::BadInput, format!("{}: {e}", a.out.display())))?;
    let t = local.times;
    eprintln!(
        "route: slice {:.0} m AMSL, {} control points, order {}, {:.1} km, J_cost {:.4}, min {:.0} m above ground; \
         {} candidates; slices {:.3} s, free {:.3} s, thinning {:.3} s, graph {:.3} s, candidates {:.3} s, PSO {:.3} s",
        local.skeleton_alt_amsl_m,
        local.control_points_m.len(),
        local.order,
        local.cost.length_m / 1000.0,
        local.cost.j_cost,
        local.cost.min_agl_m,
        local.candidates.len(),
        t.slices_s,
        t.free_s,
        t.thinning_s,
        t.graph_s,
        t.candidates_s,
        t.pso_s
    );
    for n in &local.notes {
        eprintln!("note: {n}");
    }
    println!("{}", a.out.display());
    Ok(())
}
