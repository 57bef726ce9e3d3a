//! Route planning after Sun et al. (2011), one module per step of `docs/method.md`:
//! [`free`] (free area at the skeleton altitude) -> [`thinning`] (Zhang–Suen) ->
//! [`graph`] (junctions, segments, candidate paths) -> [`bspline`] (the curve) ->
//! [`cost`] (restrictions and cost) -> [`pso`] (optimization) -> [`planner`] (all of it)
//! -> [`route`] (the serializable result in WGS84 and local metres). [`climb`] weighs a
//! fixed wing's climb from the ground along a candidate (one more swarm).

// The numeric kernels index several parallel arrays (pixels, neighbours, coordinates)
// with one index; iterator chains would hide the arithmetic the comments explain.
#[allow(clippy::needless_range_loop)]
pub mod bspline;
pub mod climb;
pub mod cost;
pub mod ease;
pub mod free;
#[allow(clippy::needless_range_loop)]
pub mod graph;
pub mod planner;
pub mod pso;
pub mod route;
pub mod shortcut;
pub mod slice;
#[allow(clippy::needless_range_loop)]
pub mod thinning;

pub use planner::{
    Binding, Candidate, Init, PlanError, PlanRequest, RouteLocal, Skeletonized, StageTimes, Which,
    plan_route, plan_route_with_progress, skeletonize,
};
pub use route::Route;
