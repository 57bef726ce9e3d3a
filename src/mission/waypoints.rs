//! From a planned curve to the fewest waypoints that fly it safely.
//!
//! The route is a dense 3-D curve. An autopilot flies straight legs between
//! waypoints and cuts each corner on its own turn radius, so a waypoint list is
//! only as good as the path it makes the aircraft fly. This step:
//! 1. raises the curve where needed so that no stretch climbs or descends more
//!    steeply than the aircraft can (raising never costs clearance);
//! 2. walks the curve greedily, taking each leg as long as its straight line stays
//!    within `max_deviation_m` of the curve and passes the terrain check (the last
//!    leg end found by doubling, then bisection);
//! 3. checks the whole flown path with its turn arcs and repairs what fails: a turn
//!    whose arc does not fit its legs loses its waypoint when the merged leg passes,
//!    and a leg or arc too close to the ground is raised, then checked again.

use super::check::{CheckLimits, CheckReport, ProblemKind, check_loiter, check_path};
use super::flight_path::{AltMode, FlightPath, Part, PathPoint};
use crate::terrain::Ground;

/// Settings of the curve -> waypoints step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WaypointSettings {
    pub limits: CheckLimits,
    pub turn_radius_m: f64,
    /// Largest horizontal distance of the curve from the leg that replaces it.
    pub max_deviation_m: f64,
    /// How the autopilot will interpolate altitudes between the waypoints (linear
    /// AMSL, or linear above the terrain in the terrain frame). The curve and the
    /// waypoints are in this mode.
    pub mode: AltMode,
    /// Radius of the loiter circle flown around the last waypoint, if the mission ends
    /// in one: the circle must keep the clearance too.
    pub goal_loiter_radius_m: Option<f64>,
    /// The vehicle flies a corner whose fillet does not fit on a tighter arc (a
    /// multirotor), as the mission check models it ([`FlightPath::tightening`]).
    pub tighten_turns: bool,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WaypointError {
    #[error("the route has fewer than two points")]
    TooShort,
    #[error(
        "no safe waypoints near local ({x_m:.0}, {y_m:.0}): {reason}; raise the ceiling, lower the \
         clearance or the turn radius, or plan again"
    )]
    NoSafeLeg { x_m: f64, y_m: f64, reason: String },
}

/// Raise altitudes so that no step of `pts` climbs beyond `climb_deg` or descends
/// beyond `descent_deg` (a climb limit looks backwards, a descent limit forwards).
pub fn enforce_slopes(pts: &mut [PathPoint], climb_deg: f64, descent_deg: f64) {
    let up = climb_deg.to_radians().tan();
    let down = descent_deg.to_radians().tan();
    for k in (0..pts.len().saturating_sub(1)).rev() {
        let d = (pts[k + 1].x_m - pts[k].x_m).hypot(pts[k + 1].y_m - pts[k].y_m);
        pts[k].alt_m = pts[k].alt_m.max(pts[k + 1].alt_m - up * d);
    }
    for k in 1..pts.len() {
        let d = (pts[k].x_m - pts[k - 1].x_m).hypot(pts[k].y_m - pts[k - 1].y_m);
        pts[k].alt_m = pts[k].alt_m.max(pts[k - 1].alt_m - down * d);
    }
}

/// Horizontal distance of point `p` from segment a-b.
fn dist_to_segment(p: &PathPoint, a: &PathPoint, b: &PathPoint) -> f64 {
    let (dx, dy) = (b.x_m - a.x_m, b.y_m - a.y_m);
    let l2 = dx * dx + dy * dy;
    let t = if l2 > 0.0 {
        (((p.x_m - a.x_m) * dx + (p.y_m - a.y_m) * dy) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p.x_m - (a.x_m + t * dx)).hypot(p.y_m - (a.y_m + t * dy))
}

/// The climb and descent limits the waypoint step holds legs to (degrees), a little
/// inside the vehicle's; 90° (none) in the terrain frame.
pub fn limits_of(s: &WaypointSettings) -> (f64, f64) {
    if s.mode == AltMode::Agl {
        // Above-terrain altitudes climb with the ground: an AGL slope says nothing
        // about the aircraft's climb angle, so no limit applies to it.
        return (90.0, 90.0);
    }
    // Slopes are enforced 0.1° inside the limits so that rounding the waypoints to
    // 1e-7 degrees and float32 altitudes in the files never tips a leg over them.
    const MARGIN_DEG: f64 = 0.1;
    (
        s.limits.max_climb_deg.unwrap_or(90.0) - MARGIN_DEG,
        s.limits.max_descent_deg.unwrap_or(90.0) - MARGIN_DEG,
    )
}

/// Whether the straight leg from `a` to curve point `j` (starting at curve index
/// `i`) keeps close to the curve and passes the check.
fn leg_ok(
    curve: &[PathPoint],
    a: PathPoint,
    i: usize,
    j: usize,
    grid: &dyn Ground,
    s: &WaypointSettings,
) -> Result<(), CheckReport> {
    let b = curve[j];
    if curve[i + 1..j]
        .iter()
        .any(|p| dist_to_segment(p, &a, &b) > s.max_deviation_m)
    {
        return Err(CheckReport {
            parts: vec![],
            problems: vec![],
            min_clearance_m: None,
            min_clearance_at_m: None,
            max_alt_amsl_m: None,
        });
    }
    let r = check_path(&FlightPath::new(vec![a, b], 0.0), s.mode, grid, &s.limits);
    if r.ok() { Ok(()) } else { Err(r) }
}

/// The fewest waypoints (by a greedy walk) whose flown path passes the check.
/// `curve` altitudes are in `s.mode`; the first point is where the route starts (the top of
/// the takeoff climb), the last the goal. Returns waypoints with altitudes in the same mode.
pub fn curve_to_waypoints(
    curve_in: &[PathPoint],
    grid: &dyn Ground,
    s: &WaypointSettings,
) -> Result<Vec<PathPoint>, WaypointError> {
    if curve_in.len() < 2 {
        return Err(WaypointError::TooShort);
    }
    let (climb, descent) = limits_of(s);
    let mut curve = curve_in.to_vec();
    enforce_slopes(&mut curve, climb, descent);
    // In AGL mode the ceiling bounds terrain + altitude, checked by `check_path`; the
    // raise loop itself is bounded by the tallest altitude any terrain could allow.
    let ceiling = match s.mode {
        AltMode::Amsl => s.limits.ceiling_amsl_m.unwrap_or(f64::INFINITY),
        AltMode::Agl => s
            .limits
            .ceiling_amsl_m
            .map_or(f64::INFINITY, |c| c - grid.lowest_m().unwrap_or(0.0)),
    };

    let mut wps = vec![curve[0]];
    // Curve index of each waypoint, for splitting legs in `repair`.
    let mut idx = vec![0usize];
    let mut i = 0;
    let mut raises = 0usize;
    while i < curve.len() - 1 {
        let a = *wps.last().expect("starts with one");
        if let Err(r) = leg_ok(&curve, a, i, i + 1, grid, s) {
            // Even the shortest leg fails: the curve itself is too low (or leaves the
            // DEM) here. Raise the next point by the deficit and try again.
            let deficit = r.min_clearance_m.map(|c| s.limits.clearance_m - c);
            let fix = match deficit {
                Some(d)
                    if d > 0.0
                        && r.problems
                            .iter()
                            .all(|p| p.kind != ProblemKind::UnknownGround) =>
                {
                    d + 1.0
                }
                _ => {
                    let p = curve[i + 1];
                    return Err(WaypointError::NoSafeLeg {
                        x_m: p.x_m,
                        y_m: p.y_m,
                        reason: r
                            .problems
                            .first()
                            .map_or("the leg fails the check".into(), |p| p.message.clone()),
                    });
                }
            };
            raises += 1;
            if curve[i + 1].alt_m + fix > ceiling || raises > 10_000 {
                let p = curve[i + 1];
                return Err(WaypointError::NoSafeLeg {
                    x_m: p.x_m,
                    y_m: p.y_m,
                    reason: format!(
                        "the clearance cannot be kept below the {ceiling:.0} m ceiling"
                    ),
                });
            }
            // The low point may be at either end: raise both. Raising the waypoint
            // already placed only lifts the leg before it (re-checked in `repair`).
            curve[i + 1].alt_m += fix;
            let a = wps.last_mut().expect("starts with one");
            a.alt_m = (a.alt_m + fix).min(ceiling);
            curve[i].alt_m = a.alt_m;
            enforce_slopes(&mut curve[i..], climb, descent);
            wps.last_mut().expect("starts with one").alt_m = curve[i].alt_m;
            continue;
        }
        // Doubling, then bisection, for the farthest curve point a leg can reach.
        let last = curve.len() - 1;
        let good =
            crate::gallop::farthest(i + 1, last, |j| leg_ok(&curve, a, i, j, grid, s).is_ok());
        wps.push(curve[good]);
        idx.push(good);
        i = good;
    }
    repair(wps, idx, &curve, grid, s, ceiling)
}

/// The flown path through `wps` (turn arcs, and the goal's loiter circle) and its
/// check.
fn check_waypoints(
    wps: &[PathPoint],
    grid: &dyn Ground,
    s: &WaypointSettings,
) -> (FlightPath, CheckReport) {
    let fp = if s.tighten_turns {
        FlightPath::tightening(wps.to_vec(), s.turn_radius_m)
    } else {
        FlightPath::new(wps.to_vec(), s.turn_radius_m)
    };
    let mut r = check_path(&fp, s.mode, grid, &s.limits);
    if let Some(radius) = s.goal_loiter_radius_m {
        check_loiter(&mut r, &fp, wps.len() - 1, radius, s.mode, grid, &s.limits);
    }
    (fp, r)
}

/// The lowest value in `lo..=hi` at which `passes` holds, to a metre, given that it
/// holds at `hi`. Passing grows with the altitude (the clearance along a leg grows with
/// the altitude of its ends), so the boundary is (nearly always) one crossing; where it
/// is not, a higher value than the lowest that passes is found, never one that fails.
fn lowest_passing(mut lo: f64, mut hi: f64, mut passes: impl FnMut(f64) -> bool) -> f64 {
    if passes(lo) {
        return lo;
    }
    while hi - lo > 1.0 {
        let mid = 0.5 * (lo + hi);
        if passes(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    hi
}

/// Lower waypoint `k` of a path that passes the check towards `floor_m`, as far as
/// the path still passes it (to a metre): a multirotor then climbs along its first
/// leg instead of straight up over the start (`k` = 0, the take-off's top), or comes
/// down along its last leg instead of straight down over the goal. The vertical part
/// is flown either way; along the leg it is flown while going somewhere.
pub fn lower_end(
    wps: &mut [PathPoint],
    k: usize,
    floor_m: f64,
    grid: &dyn Ground,
    s: &WaypointSettings,
) {
    let given = wps[k].alt_m;
    if wps.len() < 2 || given <= floor_m {
        return;
    }
    let alt = lowest_passing(floor_m, given, |alt_m| {
        wps[k].alt_m = alt_m;
        check_waypoints(wps, grid, s).1.ok()
    });
    wps[k].alt_m = alt;
}

/// Cap the altitudes of a path that passes the check by a ramp: from `floor_m` at
/// the start (`from_start`) or the goal, rising at `slope_deg` with the horizontal
/// distance along the path away from it, raised by the least height (to a metre) at
/// which the capped path still passes, plus [`RAMP_SLACK_M`]. The route then climbs
/// from the start (or comes down to the goal) wherever the terrain lets it, instead of
/// standing at the planner's slice altitude from end to end: a fixed wing needs no
/// long helix to reach it. With the ramp at the highest waypoint the path is the one
/// given, which passes, so the result always passes.
pub fn cap_by_ramp(
    wps: &mut [PathPoint],
    from_start: bool,
    floor_m: f64,
    slope_deg: f64,
    grid: &dyn Ground,
    s: &WaypointSettings,
) {
    let n = wps.len();
    if n < 2 {
        return;
    }
    let given: Vec<f64> = wps.iter().map(|p| p.alt_m).collect();
    // Horizontal distance of each waypoint from the ramp's foot, along the path.
    let mut dist = vec![0.0; n];
    let order: Vec<usize> = if from_start {
        (0..n).collect()
    } else {
        (0..n).rev().collect()
    };
    for w in order.windows(2) {
        let (a, b) = (wps[w[0]], wps[w[1]]);
        dist[w[1]] = dist[w[0]] + (b.x_m - a.x_m).hypot(b.y_m - a.y_m);
    }
    let rise = slope_deg.to_radians().tan();
    let top = (given.iter().copied().fold(f64::MIN, f64::max) - floor_m).max(0.0);
    let apply = |wps: &mut [PathPoint], h: f64| {
        for (k, p) in wps.iter_mut().enumerate() {
            p.alt_m = given[k].min(floor_m + h + rise * dist[k]);
        }
    };
    let passes_at = |wps: &mut [PathPoint], h: f64| {
        apply(wps, h);
        check_waypoints(wps, grid, s).1.ok()
    };
    let h = lowest_passing(0.0, top, |h| passes_at(wps, h));
    // The ramp leaves the legs it lowers as close to the clearance as the check
    // allows; a few metres more cost nothing in length and cover what the check's
    // model of a leg (straight in the local frame, the bilinear ground) and an
    // autopilot's (straight in latitude and longitude over the DEM's pixels) differ
    // by on a long leg: half a metre, seen on the shipped Exploradores mission. (A
    // ramp from the floor itself is not raised: it holds the clearance over the start
    // or the goal already.) The last height tried may have failed: the one kept is
    // set again.
    if h > 0.0 && !passes_at(wps, (h + RAMP_SLACK_M).min(top)) {
        apply(wps, h);
    }
}

/// Split every leg from the `from_leg`-th on, of at least `min_leg_m`, at the highest
/// ground beside it (within the lateral margin), and the pieces once more the same
/// way, where both pieces are at least a quarter of the leg: each new waypoint lies on
/// its leg, at the leg's altitude there, so the path flown and its check are the same.
/// A ramp ([`cap_by_ramp`]) can then lower the waypoints before a ridge and after it
/// and hold only the one over its crest high; across one long leg it can lower
/// nothing, since the leg's ends carry it over.
pub fn split_at_crests(
    wps: Vec<PathPoint>,
    grid: &dyn Ground,
    margin_m: f64,
    min_leg_m: f64,
    from_leg: usize,
) -> (Vec<PathPoint>, Vec<bool>) {
    // Per point: whether the leg from it is split (from `from_leg` on, and every
    // piece of a split leg), and whether it is new.
    let mut wps: Vec<(PathPoint, bool, bool)> = wps
        .into_iter()
        .enumerate()
        .map(|(k, p)| (p, k >= from_leg, false))
        .collect();
    for _ in 0..2 {
        let mut out = Vec::with_capacity(2 * wps.len());
        for w in wps.windows(2) {
            let ((a, split, _), (b, _, _)) = (w[0], w[1]);
            out.push(w[0]);
            let (dx, dy) = (b.x_m - a.x_m, b.y_m - a.y_m);
            let len = dx.hypot(dy);
            if !split || len.is_nan() || len < min_leg_m {
                continue;
            }
            let dir = [dx / len, dy / len];
            let n = (len / (0.5 * grid.cell_m())).ceil().max(1.0) as usize;
            let mut best: Option<(f64, f64)> = None;
            for j in 0..=n {
                let t = j as f64 / n as f64;
                if !(0.25..=0.75).contains(&t) {
                    continue;
                }
                let (x, y) = (a.x_m + t * dx, a.y_m + t * dy);
                if let Ok(h) = grid.corridor_max_m(x, y, dir, margin_m)
                    && best.is_none_or(|b| h > b.1)
                {
                    best = Some((t, h));
                }
            }
            if let Some((t, _)) = best {
                let p = PathPoint {
                    x_m: a.x_m + t * dx,
                    y_m: a.y_m + t * dy,
                    alt_m: a.alt_m + t * (b.alt_m - a.alt_m),
                };
                out.push((p, true, true));
            }
        }
        out.push(*wps.last().expect("a path has points"));
        wps = out;
    }
    wps.into_iter().map(|(p, _, new)| (p, new)).unzip()
}

/// Remove the waypoints [`split_at_crests`] added (`added`) that the ramps left on the
/// straight line between their neighbours (within a centimetre, and not above it):
/// they lowered nothing, and without them the path is the same line, as high or
/// higher by less than the centimetre the waypoints are chosen inside the limits by.
pub fn drop_unlowered(wps: Vec<PathPoint>, added: &[bool]) -> Vec<PathPoint> {
    let mut out: Vec<PathPoint> = Vec::with_capacity(wps.len());
    for (k, p) in wps.iter().enumerate() {
        let keep = match (out.last(), wps.get(k + 1)) {
            (Some(a), Some(b)) if added[k] => {
                let (dx, dy) = (b.x_m - a.x_m, b.y_m - a.y_m);
                let len2 = dx * dx + dy * dy;
                let t = ((p.x_m - a.x_m) * dx + (p.y_m - a.y_m) * dy) / len2;
                let off = (p.x_m - a.x_m - t * dx).hypot(p.y_m - a.y_m - t * dy);
                let line_alt = a.alt_m + t * (b.alt_m - a.alt_m);
                let on_line = len2 > 0.0 && (0.0..=1.0).contains(&t) && off < 1e-3;
                !(on_line && p.alt_m <= line_alt + 1e-9 && line_alt - p.alt_m < 0.01)
            }
            _ => true,
        };
        if keep {
            out.push(*p);
        }
    }
    out
}

/// Cap the altitudes of a path that passes the check by the lowest profile a fixed wing
/// can fly along it (AMSL): the path's horizontal line is kept, and every altitude is
/// brought down to that profile, raised by the least height (to a metre) at which the
/// whole path still passes, plus [`RAMP_SLACK_M`] (as [`cap_by_ramp`] does with its
/// ramp). Returns the path with the profile's own waypoints added, and which are new;
/// [`drop_unlowered`] takes out those left on the line.
///
/// The profile, along the horizontal distance `s`:
/// 1. the height needed: the highest ground beside each piece of the path (exactly,
///    over a rectangle at most a DEM cell long and `margin_m` either side; over the
///    triangle a turn's arc cuts across at its corner) plus the clearance, at the
///    pieces' ends (and `start_floor_m` at the start, `goal_floor_m` at the end);
/// 2. raised where the aircraft could not climb to what follows at `climb_deg`, nor
///    come down from what went before at `descent_deg` (a pass each way), and level
///    through each turn, from a little before its arc to a little after it: the
///    lowest altitudes it can fly, `low(s)`;
/// 3. the shortest line above that (its upper convex hull): it rests on the crests
///    that bind and runs straight between them, over the valleys in between. Its
///    corners are the new waypoints. None falls inside a turn, where the profile is
///    level, so every turn keeps the legs its arc needs.
///
/// Every line between two points of `low` climbs and descends within the limits
/// (`low` is held to them), so the hull does too; it lies above `low`, so above the
/// height needed at every piece's end, and since it is straight over each piece, over
/// the whole piece. The check, run on every try, has the last word (a hull that climbs
/// through a turn makes its arc climb steeper than the legs).
#[allow(clippy::too_many_arguments)]
pub fn cap_by_lowest_profile(
    wps: Vec<PathPoint>,
    grid: &dyn Ground,
    s: &WaypointSettings,
    margin_m: f64,
    climb_deg: f64,
    descent_deg: f64,
    start_floor_m: f64,
    goal_floor_m: Option<f64>,
) -> (Vec<PathPoint>, Vec<bool>) {
    let unchanged = |wps: Vec<PathPoint>| {
        let n = wps.len();
        (wps, vec![false; n])
    };
    let n_wp = wps.len();
    if n_wp < 2 || s.mode != AltMode::Amsl {
        return unchanged(wps);
    }
    let horiz = |a: &PathPoint, b: &PathPoint| [b.x_m - a.x_m, b.y_m - a.y_m];
    let legs: Vec<f64> = wps
        .windows(2)
        .map(|w| {
            let d = horiz(&w[0], &w[1]);
            d[0].hypot(d[1])
        })
        .collect();
    // Each interior waypoint's turn: how far before and after it the profile is level
    // (a twentieth more than the arc's tangent length, and a metre), and the
    // triangle its arc cuts across.
    let mut level_m = vec![0.0; n_wp];
    let mut cut: Vec<Option<[[f64; 2]; 3]>> = vec![None; n_wp];
    for k in 1..n_wp - 1 {
        let (u, v) = (horiz(&wps[k - 1], &wps[k]), horiz(&wps[k], &wps[k + 1]));
        let (lu, lv) = (legs[k - 1], legs[k]);
        if lu <= 0.0 || lv <= 0.0 {
            continue;
        }
        let cos = ((u[0] * v[0] + u[1] * v[1]) / (lu * lv)).clamp(-1.0, 1.0);
        let turn = cos.acos();
        if turn < 1e-6 {
            continue;
        }
        let t = s.turn_radius_m * (0.5 * turn).tan();
        level_m[k] = 1.05 * t + 1.0;
        let (tb, ta) = (t.min(lu), t.min(lv));
        let c = [wps[k].x_m, wps[k].y_m];
        cut[k] = Some([
            [c[0] - u[0] / lu * tb, c[1] - u[1] / lu * tb],
            c,
            [c[0] + v[0] / lv * ta, c[1] + v[1] / lv * ta],
        ]);
    }
    // The climb-out joins the route at its second waypoint from wherever its helix or
    // lead ends, so the turn there is not the route's own: the profile is level for as
    // long as a 120° turn needs, on the leg after it (the first leg is not flown).
    if n_wp > 2 {
        level_m[1] = level_m[1].max(1.05 * s.turn_radius_m * 60f64.to_radians().tan() + 1.0);
    }
    // The path's points: every piece at most a DEM cell long, and a point where each
    // turn's level stretch begins and ends. (s, point as given, waypoint index if one.)
    let piece_m = grid.cell_m().max(1.0);
    let mut pts: Vec<(f64, PathPoint, Option<usize>)> = vec![(0.0, wps[0], Some(0))];
    let mut need: Vec<f64> = vec![start_floor_m];
    let mut along = 0.0;
    for (k, w) in wps.windows(2).enumerate() {
        let (a, b) = (w[0], w[1]);
        let len = legs[k];
        let d = horiz(&a, &b);
        let dir = if len > 0.0 {
            [d[0] / len, d[1] / len]
        } else {
            [1.0, 0.0]
        };
        // The first leg stands for the climb-out, which is planned after this: one
        // piece, so that the route still begins at its second waypoint.
        let n = if k == 0 {
            1
        } else {
            (len / piece_m).ceil().max(1.0) as usize
        };
        let mut ts: Vec<f64> = (1..=n).map(|j| j as f64 / n as f64).collect();
        if len > 0.0 && k > 0 {
            for t in [level_m[k] / len, 1.0 - level_m[k + 1] / len] {
                if t > 0.0 && t < 1.0 {
                    ts.push(t);
                }
            }
        }
        ts.sort_by(f64::total_cmp);
        ts.dedup();
        let mut t0 = 0.0;
        for &t in &ts {
            let q = PathPoint {
                x_m: a.x_m + t * d[0],
                y_m: a.y_m + t * d[1],
                alt_m: a.alt_m + t * (b.alt_m - a.alt_m),
            };
            let half = 0.5 * (t - t0) * len;
            let mid = (q.x_m - dir[0] * half, q.y_m - dir[1] * half);
            let Ok(high) = grid.highest_beside_m(mid.0, mid.1, dir, (half, half), margin_m) else {
                // Unknown ground beside the path: the path as given stands.
                return unchanged(wps);
            };
            let needed = high + s.limits.clearance_m;
            let last = need.len() - 1;
            need[last] = need[last].max(needed);
            need.push(needed);
            pts.push((along + t * len, q, (t == 1.0).then_some(k + 1)));
            t0 = t;
        }
        along += len;
    }
    for (i, p) in pts.iter().enumerate() {
        if let Some(tri) = p.2.and_then(|k| cut[k]) {
            let Ok(high) = grid.highest_in_m(&tri) else {
                return unchanged(wps);
            };
            need[i] = need[i].max(high + s.limits.clearance_m);
        }
    }
    if let Some(g) = goal_floor_m {
        let last = need.len() - 1;
        need[last] = need[last].max(g);
    }
    // Whether the step from point i to i + 1 lies in a turn's level stretch: each
    // turn's waypoint (where along the path) and how far either side it is level.
    let level_zones: Vec<(f64, f64)> = pts
        .iter()
        .filter_map(|p| p.2.map(|k| (p.0, level_m[k])))
        .filter(|&(_, l)| l > 0.0)
        .collect();
    let level = |i: usize| {
        let (a, b) = (pts[i].0, pts[i + 1].0);
        level_zones
            .iter()
            .any(|&(c, l)| a < c + l - 1e-9 && b > c - l + 1e-9)
    };
    // 2. The lowest altitudes the limits let the aircraft fly.
    let (up, down) = (climb_deg.to_radians().tan(), descent_deg.to_radians().tan());
    let flat: Vec<bool> = (0..pts.len() - 1).map(level).collect();
    let mut low = need;
    for i in (0..low.len() - 1).rev() {
        let ds = if flat[i] {
            0.0
        } else {
            pts[i + 1].0 - pts[i].0
        };
        low[i] = low[i].max(low[i + 1] - up * ds);
    }
    for i in 1..low.len() {
        let ds = if flat[i - 1] {
            0.0
        } else {
            pts[i].0 - pts[i - 1].0
        };
        low[i] = low[i].max(low[i - 1] - down * ds);
    }
    // 3. Its upper convex hull (a monotone chain: `s` only grows).
    let mut hull: Vec<usize> = Vec::new();
    for i in 0..pts.len() {
        while hull.len() >= 2 {
            let (a, b) = (hull[hull.len() - 2], hull[hull.len() - 1]);
            // b is below the line from a to i, or on it to a millimetre (points on one
            // slope, in floating point): not a corner of the upper hull.
            let f = (pts[b].0 - pts[a].0) / (pts[i].0 - pts[a].0);
            if low[b] <= low[a] + f * (low[i] - low[a]) + 1e-3 {
                hull.pop();
            } else {
                break;
            }
        }
        hull.push(i);
    }
    // The path: the waypoints and the hull's corners, in order along it, each with its
    // altitude as given and on the profile.
    let mut out: Vec<(PathPoint, f64, bool)> = Vec::new();
    let mut h = 0;
    for (i, (si, p, wp)) in pts.iter().enumerate() {
        while h + 1 < hull.len() && hull[h + 1] <= i {
            h += 1;
        }
        let corner = hull[h] == i;
        if wp.is_none() && !corner {
            continue;
        }
        let profile = if corner {
            low[i]
        } else {
            let (a, b) = (hull[h], hull[h + 1]);
            let f = (si - pts[a].0) / (pts[b].0 - pts[a].0);
            low[a] + f * (low[b] - low[a])
        };
        out.push((*p, profile, wp.is_none()));
    }
    let given: Vec<PathPoint> = out.iter().map(|o| o.0).collect();
    let top = out.iter().map(|o| o.0.alt_m - o.1).fold(0.0f64, f64::max);
    let apply = |wps: &mut [PathPoint], lift: f64| {
        for (k, p) in wps.iter_mut().enumerate() {
            p.alt_m = given[k].alt_m.min(out[k].1 + lift);
        }
    };
    let mut path = given.clone();
    let passes_at = |wps: &mut [PathPoint], lift: f64| {
        apply(wps, lift);
        check_waypoints(wps, grid, s).1.ok()
    };
    let lift = lowest_passing(0.0, top, |l| passes_at(&mut path, l));
    if !passes_at(&mut path, (lift + RAMP_SLACK_M).min(top)) {
        apply(&mut path, lift);
    }
    let added = out.iter().map(|o| o.2).collect();
    (path, added)
}

/// The shortest leg [`split_at_crests`] splits: a kilometre, so that the pieces (a
/// quarter of it at least) are far longer than the turns at their ends take.
pub const CREST_SPLIT_MIN_LEG_M: f64 = 1000.0;

/// Height (m) [`cap_by_ramp`] adds to the lowest ramp that passes.
pub const RAMP_SLACK_M: f64 = 5.0;

/// Check the whole flown path with turn arcs and fix what fails, a bounded number of
/// rounds.
fn repair(
    mut wps: Vec<PathPoint>,
    mut idx: Vec<usize>,
    curve: &[PathPoint],
    grid: &dyn Ground,
    s: &WaypointSettings,
    ceiling: f64,
) -> Result<Vec<PathPoint>, WaypointError> {
    let (climb, descent) = limits_of(s);
    for _round in 0..200 {
        // Raising a waypoint (here or in the greedy walk) can steepen the leg before
        // it: restore the slope limits first, by raising only.
        enforce_slopes(&mut wps, climb, descent);
        if let Some(p) = wps.iter().find(|p| p.alt_m > ceiling) {
            return Err(WaypointError::NoSafeLeg {
                x_m: p.x_m,
                y_m: p.y_m,
                reason: format!(
                    "the climb and descent limits cannot be kept below the {ceiling:.0} m ceiling"
                ),
            });
        }
        let (fp, r) = check_waypoints(&wps, grid, s);
        if r.ok() {
            return Ok(wps);
        }
        // Turns that do not fit: drop the waypoint if the merged leg passes.
        if let Some(t) = fp.turns.iter().find(|t| !t.fits) {
            let k = t.waypoint;
            let merged = FlightPath::new(vec![wps[k - 1], wps[k + 1]], 0.0);
            let mr = check_path(&merged, s.mode, grid, &s.limits);
            if mr.ok() && k + 1 < wps.len() {
                wps.remove(k);
                idx.remove(k);
                continue;
            }
            let p = wps[k];
            return Err(WaypointError::NoSafeLeg {
                x_m: p.x_m,
                y_m: p.y_m,
                reason: format!(
                    "a {:.0}° turn cannot be flown at a {:.0} m turn radius between its legs",
                    t.angle_deg, s.turn_radius_m
                ),
            });
        }
        // Too low somewhere: raise the waypoints of the failing part by the deficit.
        // Where that would take one above the ceiling, the part is left to be split
        // below (a turn's arc cuts inside the curve the planner cleared; shorter legs
        // keep the path nearer it), and only with nothing left to split is the
        // ceiling the reason given.
        let mut raised = false;
        let mut capped: Option<PathPoint> = None;
        for pr in r.parts.iter().filter(|p| !p.ok) {
            let Some(c) = pr.min_clearance_m else {
                continue;
            };
            let deficit = s.limits.clearance_m - c;
            if deficit <= 0.0 {
                continue;
            }
            let idx: Vec<usize> = match pr.part {
                Part::Leg(i) => vec![i, i + 1],
                Part::Turn(i) => vec![i],
                Part::Loiter(i) => vec![i],
            };
            if let Some(&k) = idx
                .iter()
                .find(|&&k| wps[k].alt_m + deficit + 1.0 > ceiling)
            {
                capped.get_or_insert(wps[k]);
                continue;
            }
            for k in idx {
                // The first waypoint is the top of the takeoff climb: raising it only
                // lengthens the vertical climb.
                wps[k].alt_m += deficit + 1.0;
            }
            raised = true;
        }
        if !raised {
            // What raising cannot fix (unknown ground in the corridor of an arc or a
            // leg): follow the curve more closely there. Splitting a leg at the curve
            // point halfway along it shortens the leg and halves the turns beside it,
            // so the path, arcs included, stays nearer the curve the planner cleared.
            let mut split: Vec<usize> = Vec::new();
            for pr in r.parts.iter().filter(|p| !p.ok) {
                match pr.part {
                    Part::Leg(i) => split.push(i),
                    Part::Loiter(k) => {
                        let p = wps[k];
                        return Err(WaypointError::NoSafeLeg {
                            x_m: p.x_m,
                            y_m: p.y_m,
                            reason: format!(
                                "the {:.0} m loiter circle at the goal crosses unknown terrain; \
                                 end with `land` or `rtl`, or give a smaller loiter radius",
                                s.goal_loiter_radius_m.unwrap_or(0.0)
                            ),
                        });
                    }
                    Part::Turn(k) => {
                        split.push(k.saturating_sub(1));
                        if k + 1 < wps.len() {
                            split.push(k);
                        }
                    }
                }
            }
            split.sort_unstable();
            split.dedup();
            let mut inserted = false;
            for &leg in split.iter().rev() {
                let (a, b) = (idx[leg], idx[leg + 1]);
                if b - a < 2 {
                    continue;
                }
                let m = (a + b) / 2;
                // Never lower: the new point is at least as high as the leg was there.
                let f = (m - a) as f64 / (b - a) as f64;
                let leg_alt = wps[leg].alt_m + f * (wps[leg + 1].alt_m - wps[leg].alt_m);
                let mut p = curve[m];
                p.alt_m = p.alt_m.max(leg_alt);
                wps.insert(leg + 1, p);
                idx.insert(leg + 1, m);
                inserted = true;
            }
            if inserted {
                continue;
            }
            if let Some(p) = capped {
                return Err(WaypointError::NoSafeLeg {
                    x_m: p.x_m,
                    y_m: p.y_m,
                    reason: format!(
                        "the clearance cannot be kept below the {ceiling:.0} m ceiling"
                    ),
                });
            }
            let p = r.problems.first().expect("a failed check names a problem");
            let at = p.at_m.unwrap_or([wps[0].x_m, wps[0].y_m]);
            return Err(WaypointError::NoSafeLeg {
                x_m: at[0],
                y_m: at[1],
                reason: p.message.clone(),
            });
        }
        enforce_slopes(&mut wps, climb, descent);
    }
    let p = wps[wps.len() / 2];
    Err(WaypointError::NoSafeLeg {
        x_m: p.x_m,
        y_m: p.y_m,
        reason: "the waypoints could not be repaired in 200 rounds".into(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::terrain::ElevationGrid;

    fn pt(x: f64, y: f64, a: f64) -> PathPoint {
        PathPoint {
            x_m: x,
            y_m: y,
            alt_m: a,
        }
    }

    fn flat(h: f32) -> ElevationGrid {
        ElevationGrid::new(0.0, 10_000.0, 50.0, 200, 200, vec![h; 200 * 200])
    }

    #[test]
    fn legs_split_at_their_crests_on_the_leg_and_at_its_altitude() {
        // A 10 km square of 50 m cells, a ridge running north-south whose top is the
        // column of cell centres at x = 3025 m, falling 1 m per metre either side.
        let h: Vec<f32> = (0..200 * 200)
            .map(|i| {
                let x = (i % 200) as f64 * 50.0 + 25.0;
                (1000.0 - (x - 3025.0).abs()).max(0.0) as f32
            })
            .collect();
        let g = ElevationGrid::new(0.0, 10_000.0, 50.0, 200, 200, h);
        // A 4 km leg east along y = 5000, climbing from 100 to 500 m, after a first
        // leg that is not split.
        let wps = vec![
            pt(0.0, 4000.0, 100.0),
            pt(25.0, 5000.0, 100.0),
            pt(4025.0, 5000.0, 500.0),
        ];
        let (out, added) = split_at_crests(wps.clone(), &g, 0.0, 1000.0, 1);
        assert_eq!(added, [false, false, true, true, true, false]);
        let xs: Vec<f64> = out.iter().map(|p| p.x_m).collect();
        // The crest, 3 km along (75 %, the edge of the middle half), then the pieces:
        // 0..3 km split at the point of its middle half nearest the crest, 2250 m along
        // (x = 2275); 3..4 km split where its middle half starts, 250 m along
        // (x = 3275), the highest ground of the descending flank there. Probes are
        // 25 m apart, so each split is within 25 m of those.
        let want = [0.0, 25.0, 2275.0, 3025.0, 3275.0, 4025.0];
        assert_eq!(xs.len(), want.len(), "{xs:?}");
        for (x, w) in xs.iter().zip(want) {
            assert!((x - w).abs() <= 25.0, "{xs:?}");
        }
        // On the leg, at its altitude there: 100 m plus 0.1 m per metre along.
        for p in &out[1..] {
            assert_eq!(p.y_m, 5000.0);
            assert!(
                (p.alt_m - (100.0 + 0.1 * (p.x_m - 25.0))).abs() < 1e-9,
                "{p:?}"
            );
        }
        // A leg under the shortest split is left whole, and so is the first one.
        assert_eq!(split_at_crests(wps.clone(), &g, 0.0, 5000.0, 1).0, wps);
        assert_eq!(
            split_at_crests(wps[..2].to_vec(), &g, 0.0, 500.0, 1).0,
            wps[..2].to_vec()
        );
        // Left on the line by the ramps, the added waypoints go again; lowered, one
        // stays (and the others beside it, no longer on a line through it, too).
        assert_eq!(drop_unlowered(out.clone(), &added), wps);
        let mut lowered = out.clone();
        lowered[3].alt_m -= 50.0;
        assert_eq!(drop_unlowered(lowered.clone(), &added), lowered);
        // Lowered at the piece before the crest instead (2275 m, by 50 m), the crest
        // point stays above the line from it to the next: kept; the piece after the
        // crest, on the line from the crest to the goal, goes.
        let mut before = out.clone();
        before[2].alt_m -= 50.0;
        assert_eq!(
            drop_unlowered(before.clone(), &added),
            vec![before[0], before[1], before[2], before[3], before[5]]
        );
    }

    #[test]
    fn the_lowest_profile_rests_on_the_crests_that_bind() {
        // Flat ground at 0 with two ridges running north-south, tents falling 1 m per
        // metre: 600 m high at x = 3025 and 400 m at x = 7025 (the columns of cell
        // centres there, so the bilinear ground peaks exactly on them). The path runs
        // east along y = 5000 at 1500 m: the take-off leg to x = 1025, then one leg to
        // the goal at x = 9025. Clearance 50 m, the profile at 20° up and down, the
        // start and the goal at 100 m.
        let h: Vec<f32> = (0..200 * 200)
            .map(|i| {
                let x = (i % 200) as f64 * 50.0 + 25.0;
                (600.0 - (x - 3025.0).abs())
                    .max(400.0 - (x - 7025.0).abs())
                    .max(0.0) as f32
            })
            .collect();
        let g = ElevationGrid::new(0.0, 10_000.0, 50.0, 200, 200, h);
        let mut s = settings();
        s.limits.max_climb_deg = Some(30.0);
        s.limits.max_descent_deg = Some(30.0);
        let wps = vec![
            pt(25.0, 5000.0, 1500.0),
            pt(1025.0, 5000.0, 1500.0),
            pt(9025.0, 5000.0, 1500.0),
        ];
        let (out, added) =
            cap_by_lowest_profile(wps.clone(), &g, &s, 0.0, 20.0, 20.0, 100.0, Some(100.0));
        // The height needed at a point is the highest ground of the pieces (50 m, a
        // cell) either side of it, plus 50 m: 650 m at x = 2975..3075 round the first
        // crest, 450 m at 6975..7075. Both crests bind: the line from the first crest
        // to the goal passes 4000 / 5950 of the way down from 650 to 100 at x = 7075,
        // 280 m, under the 450 needed there. The cones of 20° the limits spread from
        // them lie below the hull. So the hull runs from the start (100 m) to the
        // first crest plateau (2975, 650), along it to (3075, 650), down to the second
        // crest (7075, 450) and down to the goal (100 m); waypoint 1 takes the line's
        // altitude there, 100 + 550 * 1000 / 2950. Everything is then raised by the
        // 5 m slack, which passes.
        let want = [
            (25.0, 105.0, false),
            (1025.0, 100.0 + 550.0 * 1000.0 / 2950.0 + 5.0, false),
            (2975.0, 655.0, true),
            (3075.0, 655.0, true),
            (7075.0, 455.0, true),
            (9025.0, 105.0, false),
        ];
        assert_eq!(out.len(), want.len(), "{out:?}");
        for ((p, new), (x, alt, w_new)) in out.iter().zip(&added).zip(want) {
            assert!((p.x_m - x).abs() < 1e-6 && p.y_m == 5000.0, "{out:?}");
            assert!((p.alt_m - alt).abs() < 1e-6, "{out:?}");
            assert_eq!(*new, w_new);
        }
        assert!(check_waypoints(&out, &g, &s).1.ok());
        // Where the path as given is lower than the profile, it stays as given; and
        // with unknown ground beside it, the path is left as it was.
        let low_path: Vec<PathPoint> = wps.iter().map(|p| pt(p.x_m, p.y_m, 700.0)).collect();
        let (out, _) = cap_by_lowest_profile(
            low_path.clone(),
            &g,
            &s,
            0.0,
            20.0,
            20.0,
            100.0,
            Some(100.0),
        );
        assert!(out.iter().all(|p| p.alt_m <= 700.0));
        let mut holed = g.clone();
        holed.raster.heights_m[100 * 200 + 150] = f32::NAN;
        let (out, added) =
            cap_by_lowest_profile(wps.clone(), &holed, &s, 0.0, 20.0, 20.0, 100.0, Some(100.0));
        assert_eq!((out, added), (wps, vec![false; 3]));
    }

    fn settings() -> WaypointSettings {
        WaypointSettings {
            limits: CheckLimits {
                clearance_m: 50.0,
                lateral_margin_m: 20.0,
                ceiling_amsl_m: Some(2000.0),
                max_climb_deg: Some(10.0),
                max_descent_deg: Some(10.0),
                step_m: 25.0,
            },
            turn_radius_m: 60.0,
            max_deviation_m: 30.0,
            mode: AltMode::Amsl,
            goal_loiter_radius_m: None,
            tighten_turns: false,
        }
    }

    #[test]
    fn a_straight_curve_becomes_one_leg() {
        let curve: Vec<PathPoint> = (0..=100)
            .map(|k| pt(1000.0 + 50.0 * k as f64, 5000.0, 300.0))
            .collect();
        let w = curve_to_waypoints(&curve, &flat(100.0), &settings()).unwrap();
        assert_eq!(w.len(), 2);
        assert_eq!(w[0], curve[0]);
        assert_eq!(w[1], curve[100]);
    }

    #[test]
    fn a_circular_arc_needs_waypoints_by_the_deviation_rule() {
        // A quarter circle of radius 3000 m: a chord of half-angle a deviates by
        // R (1 - cos a) from the arc; with 30 m allowed, a ≤ acos(1 - 0.01) = 8.11°,
        // so a chord spans at most 16.2° and a 90° arc needs at least 6 legs.
        let c = [5000.0, 5000.0];
        let curve: Vec<PathPoint> = (0..=900)
            .map(|k| {
                let a = (k as f64 / 10.0).to_radians();
                pt(c[0] + 3000.0 * a.cos(), c[1] + 3000.0 * a.sin(), 300.0)
            })
            .collect();
        let w = curve_to_waypoints(&curve, &flat(100.0), &settings()).unwrap();
        assert!(w.len() >= 7, "{}", w.len());
        // And the greedy walk is not wasteful: within two legs of the minimum.
        assert!(w.len() <= 9, "{}", w.len());
        for leg in w.windows(2) {
            for p in &curve {
                let ang = (p.y_m - c[1]).atan2(p.x_m - c[0]);
                let a0 = (leg[0].y_m - c[1]).atan2(leg[0].x_m - c[0]);
                let a1 = (leg[1].y_m - c[1]).atan2(leg[1].x_m - c[0]);
                if ang >= a0 && ang <= a1 {
                    assert!(dist_to_segment(p, &leg[0], &leg[1]) <= 30.0 + 1e-9);
                }
            }
        }
    }

    #[test]
    fn too_steep_curves_are_raised_not_lowered() {
        let mut pts = vec![
            pt(0.0, 0.0, 100.0),
            pt(1000.0, 0.0, 500.0),
            pt(2000.0, 0.0, 100.0),
        ];
        enforce_slopes(&mut pts, 10.0, 10.0);
        let t = 10f64.to_radians().tan();
        // Climb limit raises the start: 500 - 1000 tan 10° = 323.7; descent raises the end.
        assert!((pts[0].alt_m - (500.0 - 1000.0 * t)).abs() < 1e-9);
        assert_eq!(pts[1].alt_m, 500.0);
        assert!((pts[2].alt_m - (500.0 - 1000.0 * t)).abs() < 1e-9);
    }

    #[test]
    fn a_curve_below_the_clearance_is_raised_until_it_passes() {
        // The curve runs 20 m above flat ground; the clearance is 50 m.
        let curve: Vec<PathPoint> = (0..=40)
            .map(|k| pt(1000.0 + 100.0 * k as f64, 5000.0, 120.0))
            .collect();
        let w = curve_to_waypoints(&curve, &flat(100.0), &settings()).unwrap();
        let fp = FlightPath::new(w.clone(), 60.0);
        let r = check_path(&fp, AltMode::Amsl, &flat(100.0), &settings().limits);
        assert!(r.ok(), "{:?}", r.problems);
        assert!(r.min_clearance_m.unwrap() >= 50.0);
    }

    #[test]
    fn refuses_when_the_ceiling_leaves_no_room() {
        let mut s = settings();
        s.limits.ceiling_amsl_m = Some(130.0);
        let curve: Vec<PathPoint> = (0..=10)
            .map(|k| pt(1000.0 + 100.0 * k as f64, 5000.0, 120.0))
            .collect();
        let e = curve_to_waypoints(&curve, &flat(100.0), &s).unwrap_err();
        assert!(e.to_string().contains("ceiling"), "{e}");
    }
}
