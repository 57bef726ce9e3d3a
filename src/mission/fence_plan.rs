//! The geometry of a planned fence and of rally points, in local metres (x east,
//! y north), pure: the pipeline feeds it the flight as flown and converts the result
//! to degrees.
//!
//! - [`enclosing_polygon`]: a convex polygon of at most `max_vertices` vertices that
//!   holds every point at `distance_m` or more from its edges. Convex, because then
//!   "every point keeps the distance" follows from the construction (a hull of
//!   circumscribed polygons, then corners cut only outward) instead of needing a check.
//! - [`rally_positions`]: where along a path to put a rally point every so many metres.
//! - point-in-polygon and distance helpers the check uses.

use super::aircraft::VehicleKind;
use super::model::Firmware;
use geo::{
    Contains, ConvexHull, Distance, Euclidean, Intersects, Line, LineString, MultiPoint, Point,
    Polygon,
};

/// Fence items both autopilots store, all polygons together: PX4 keeps at most
/// `DM_KEY_FENCE_POINTS_MAX` = 64 fence items (src/modules/dataman/dataman.h; 16 on
/// boards built MEMORY_CONSTRAINED), ArduPilot `AC_PolyFence_loader::max_items()` =
/// its fence storage / 8 bytes, 84 on a Pixhawk (and never more than 255, the vertex
/// count being 8 bits). The smaller, 64, is the budget of the inclusion polygon and the
/// exclusion polygons together.
pub const MAX_FENCE_ITEMS: usize = 64;

/// Rally points both autopilots store: PX4 keeps at most `DM_KEY_SAFE_POINTS_MAX` = 8
/// (dataman.h); ArduPilot's `RALLY_TOTAL` takes more.
pub const MAX_RALLY_POINTS: usize = 8;

fn cross(o: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

/// A ring of local points as a geo polygon (geo closes it).
pub fn polygon(ring: &[[f64; 2]]) -> Polygon<f64> {
    Polygon::new(
        LineString::from(ring.iter().map(|p| (p[0], p[1])).collect::<Vec<_>>()),
        Vec::new(),
    )
}

fn open_ring(p: &Polygon<f64>) -> Vec<[f64; 2]> {
    let mut v: Vec<[f64; 2]> = p.exterior().coords().map(|c| [c.x, c.y]).collect();
    if v.len() > 1 && v.first() == v.last() {
        v.pop();
    }
    v
}

/// The convex hull (geo's), counter-clockwise from its lowest (x, then y) vertex, no
/// three vertices in a line. Fewer than three distinct points give what there is.
pub fn convex_hull(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let pts: Vec<Point<f64>> = points
        .iter()
        .filter(|q| q[0].is_finite() && q[1].is_finite())
        .map(|q| Point::new(q[0], q[1]))
        .collect();
    let mut hull = open_ring(&MultiPoint::from(pts).convex_hull());
    if let Some(first) = hull
        .iter()
        .enumerate()
        .min_by(|(_, a), (_, b)| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])))
        .map(|(i, _)| i)
    {
        hull.rotate_left(first);
    }
    hull
}

/// Where the lines through edges (a0, a1) and (b0, b1) meet; None when parallel.
fn line_meet(a0: [f64; 2], a1: [f64; 2], b0: [f64; 2], b1: [f64; 2]) -> Option<[f64; 2]> {
    let (dx, dy) = (a1[0] - a0[0], a1[1] - a0[1]);
    let (ex, ey) = (b1[0] - b0[0], b1[1] - b0[1]);
    let den = dx * ey - dy * ex;
    if den.abs() < 1e-12 * (dx.hypot(dy) * ex.hypot(ey)).max(1e-300) {
        return None;
    }
    let t = ((b0[0] - a0[0]) * ey - (b0[1] - a0[1]) * ex) / den;
    Some([a0[0] + t * dx, a0[1] + t * dy])
}

fn area(poly: &[[f64; 2]]) -> f64 {
    let n = poly.len();
    0.5 * (0..n)
        .map(|i| {
            let (a, b) = (poly[i], poly[(i + 1) % n]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum::<f64>()
}

/// A convex polygon (counter-clockwise) of at most `max_vertices` (at least 3)
/// vertices that holds every point with at least `distance_m` to spare.
///
/// Each point is replaced by the 16-gon circumscribed about its circle of
/// `distance_m` (which holds the circle), the hull of them all is taken (which holds
/// every 16-gon, so every circle), and while there are too many vertices the edge
/// whose removal adds the least area is removed by extending its two neighbours to
/// where they meet. That only ever adds area outside the polygon, so what it held it
/// still holds. An edge can be removed only when its neighbours meet beyond it (their
/// turns add up to less than half a circle), which a convex polygon of more than four
/// vertices always has.
pub fn enclosing_polygon(
    points: &[[f64; 2]],
    distance_m: f64,
    max_vertices: usize,
) -> Vec<[f64; 2]> {
    const SIDES: usize = 16;
    let r = distance_m.max(0.01) / (std::f64::consts::PI / SIDES as f64).cos();
    let mut spread = Vec::with_capacity(points.len() * SIDES);
    for p in points {
        for k in 0..SIDES {
            let a = std::f64::consts::TAU * k as f64 / SIDES as f64;
            spread.push([p[0] + r * a.cos(), p[1] + r * a.sin()]);
        }
    }
    let mut hull = convex_hull(&spread);
    let max_vertices = max_vertices.max(3);
    while hull.len() > max_vertices {
        let n = hull.len();
        let mut best: Option<(f64, usize, [f64; 2])> = None;
        for i in 0..n {
            // Edge i runs from hull[i] to hull[i+1]; its neighbours are the edges
            // (i-1 -> i) and (i+1 -> i+2).
            let (p0, p1) = (hull[(i + n - 1) % n], hull[i]);
            let (q0, q1) = (hull[(i + 1) % n], hull[(i + 2) % n]);
            let Some(m) = line_meet(p0, p1, q0, q1) else {
                continue;
            };
            // The meeting point must lie ahead of edge (p0 -> p1) and behind
            // (q0 -> q1), i.e. outside the edge being removed.
            let ahead = (m[0] - p1[0]) * (p1[0] - p0[0]) + (m[1] - p1[1]) * (p1[1] - p0[1]);
            let behind = (q0[0] - m[0]) * (q1[0] - q0[0]) + (q0[1] - m[1]) * (q1[1] - q0[1]);
            if ahead < 0.0 || behind < 0.0 || cross(p1, q0, m) > 0.0 {
                continue;
            }
            let added = 0.5 * cross(p1, m, q0).abs();
            if best.is_none_or(|b| added < b.0) {
                best = Some((added, i, m));
            }
        }
        let Some((_, i, m)) = best else { break };
        let j = (i + 1) % n;
        hull[i] = m;
        hull.remove(j);
    }
    if area(&hull) < 0.0 {
        hull.reverse();
    }
    hull
}

/// Whether `p` is inside the polygon (a point on an edge may count either way).
pub fn inside(poly: &[[f64; 2]], p: [f64; 2]) -> bool {
    polygon(poly).contains(&Point::new(p[0], p[1]))
}

/// Distance from `p` to the polygon's boundary.
pub fn distance_to_edges(poly: &[[f64; 2]], p: [f64; 2]) -> f64 {
    Euclidean.distance(polygon(poly).exterior(), &Point::new(p[0], p[1]))
}

/// Whether a segment comes within `margin_m` of the polygon (crosses it, or lies in it,
/// or passes that close).
pub fn segment_near(poly: &[[f64; 2]], a: [f64; 2], b: [f64; 2], margin_m: f64) -> bool {
    let (zone, seg) = (polygon(poly), Line::new((a[0], a[1]), (b[0], b[1])));
    zone.intersects(&seg) || Euclidean.distance(&seg, &zone) < margin_m
}

/// The polygon circumscribed about a circle (holds the whole disc): what the
/// terrain under a loiter circle is read over.
pub fn circle_polygon(c: [f64; 2], radius_m: f64) -> Vec<[f64; 2]> {
    const SIDES: usize = 24;
    let r = radius_m.max(0.0) / (std::f64::consts::PI / SIDES as f64).cos();
    (0..SIDES)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / SIDES as f64;
            [c[0] + r * a.cos(), c[1] + r * a.sin()]
        })
        .collect()
}

/// Positions along a path (local metres) a rally point is wanted at: every
/// `spacing_m` of path length from the start (not at the start itself, which is
/// home), and the path's end. When that makes more than `max_points`, the spacing is
/// widened until it does not (the end is always kept). Each position comes with its
/// distance along the path.
pub fn rally_positions(
    path: &[[f64; 2]],
    spacing_m: f64,
    max_points: usize,
) -> Vec<([f64; 2], f64)> {
    if path.is_empty() || max_points == 0 {
        return Vec::new();
    }
    let mut cum = vec![0.0];
    for w in path.windows(2) {
        let l = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
        cum.push(cum.last().copied().unwrap_or(0.0) + l);
    }
    let total = *cum.last().unwrap_or(&0.0);
    let end = (path[path.len() - 1], total);
    if !(spacing_m.is_finite() && spacing_m > 0.0) || total <= 0.0 {
        return vec![end];
    }
    // Points strictly inside (0, total): floor((total - eps) / spacing) of them.
    let inner = |s: f64| ((total / s).ceil() as usize).saturating_sub(1);
    let mut s = spacing_m;
    while inner(s) + 1 > max_points {
        s = total / max_points as f64 * 1.0001;
    }
    let mut out = Vec::new();
    for k in 1..=inner(s) {
        let d = s * k as f64;
        out.push((point_at(path, &cum, d), d));
    }
    out.push(end);
    out
}

/// The point `d_m` along the path.
pub fn point_at(path: &[[f64; 2]], cum: &[f64], d_m: f64) -> [f64; 2] {
    let i = cum
        .partition_point(|&c| c <= d_m)
        .clamp(1, path.len().max(2) - 1);
    if path.len() < 2 {
        return path[0];
    }
    let (a, b) = (path[i - 1], path[i]);
    let l = cum[i] - cum[i - 1];
    let t = if l > 0.0 {
        ((d_m - cum[i - 1]) / l).clamp(0.0, 1.0)
    } else {
        0.0
    };
    [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
}

/// ArduPilot's `RALLY_LIMIT_KM` and `RALLY_INCL_HOME` defaults (libraries/AP_Rally):
/// 0.3 km and 1 on Copter, 5 km and 0 on Plane.
pub fn ardupilot_rally_defaults(kind: VehicleKind) -> (f64, bool) {
    match kind {
        VehicleKind::Multirotor => (300.0, true),
        VehicleKind::FixedWing => (5000.0, false),
    }
}

/// How far apart (as a share of the distance) our local-frame distances and a
/// firmware's may be: both are near-exact over a mission's tens of kilometres, but a
/// choice between two places at almost the same distance is not one to trust.
pub const RTL_DISTANCE_TOLERANCE: f64 = 0.005;

/// The rally point an RTL may go to instead of home, begun anywhere within
/// `slack_m` of `from_m` (where the mission's last waypoint counts as reached), by
/// the firmware's own choice at its default parameters (None: home):
/// - PX4 (`RTL_TYPE` 0): the closest of home and the rally ("safe") points;
/// - ArduPilot (`AP_Rally::calc_best_rally_or_home_location`): the nearest rally point
///   unless it is beyond `RALLY_LIMIT_KM`, and then only if it is nearer than home
///   when `RALLY_INCL_HOME` is set ([`ardupilot_rally_defaults`]).
///
/// Distances are horizontal. A rally point is returned when it wins from some place in
/// the slack circle, or when the two distances are within [`RTL_DISTANCE_TOLERANCE`].
pub fn rtl_rally_choice(
    firmware: Firmware,
    kind: VehicleKind,
    from_m: [f64; 2],
    home_m: [f64; 2],
    rally_m: &[[f64; 2]],
    slack_m: f64,
) -> Option<usize> {
    let d = |p: [f64; 2]| (p[0] - from_m[0]).hypot(p[1] - from_m[1]);
    let tol = |a: f64| slack_m + RTL_DISTANCE_TOLERANCE * a;
    let home = d(home_m);
    // The nearest rally point, and whether it may be nearer than home somewhere.
    let (k, near) = rally_m
        .iter()
        .enumerate()
        .map(|(k, p)| (k, d(*p)))
        .min_by(|a, b| a.1.total_cmp(&b.1))?;
    let beats_home = near - tol(near) <= home + tol(home);
    match firmware {
        Firmware::Px4 => beats_home.then_some(k),
        Firmware::ArduPilot => {
            let (limit_m, incl_home) = ardupilot_rally_defaults(kind);
            let within_limit = near - tol(near) <= limit_m;
            (within_limit && (!incl_home || beats_home)).then_some(k)
        }
    }
}

/// [`rtl_rally_choice`]'s rule for `firmware`, in words.
pub fn rtl_rule(firmware: Firmware, kind: VehicleKind) -> String {
    match firmware {
        Firmware::Px4 => {
            "PX4's RTL (RTL_TYPE 0) goes to the closest of home and the rally points".to_string()
        }
        Firmware::ArduPilot => {
            let (limit_m, incl_home) = ardupilot_rally_defaults(kind);
            format!(
                "ArduPilot's RTL goes to the nearest rally point within RALLY_LIMIT_KM ({:.1} by \
                 default){}",
                limit_m / 1000.0,
                if incl_home {
                    ", if nearer than home (RALLY_INCL_HOME 1)"
                } else {
                    ", even if home is nearer (RALLY_INCL_HOME 0)"
                }
            )
        }
    }
}

/// The rally points a mission that ends in RTL can carry without its own return
/// going anywhere but home: indices into `rally_m` of those kept, the nearest dropped
/// while the firmware's rule ([`rtl_rally_choice`]) would pick it. On PX4 that leaves
/// only points farther from the RTL's start than home is (none along a straight
/// route); on ArduPilot those beyond `RALLY_LIMIT_KM`'s default.
pub fn rally_kept_for_rtl(
    firmware: Firmware,
    kind: VehicleKind,
    from_m: [f64; 2],
    home_m: [f64; 2],
    rally_m: &[[f64; 2]],
    slack_m: f64,
) -> Vec<usize> {
    let mut kept: Vec<usize> = (0..rally_m.len()).collect();
    loop {
        let pts: Vec<[f64; 2]> = kept.iter().map(|&i| rally_m[i]).collect();
        match rtl_rally_choice(firmware, kind, from_m, home_m, &pts, slack_m) {
            Some(j) => {
                kept.remove(j);
            }
            None => return kept,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MR: VehicleKind = VehicleKind::Multirotor;
    const FW: VehicleKind = VehicleKind::FixedWing;

    #[test]
    fn px4_returns_to_a_rally_point_nearer_than_home_and_to_home_otherwise() {
        // From the origin, home 10 km east.
        let home = [10_000.0, 0.0];
        let pick = |r: [f64; 2], slack: f64| {
            rtl_rally_choice(Firmware::Px4, FW, [0.0, 0.0], home, &[r], slack)
        };
        assert_eq!(pick([-6_000.0, 0.0], 0.0), Some(0));
        // 11 km against 10 km: home, however the two distances are measured (0.5 %).
        assert_eq!(pick([-11_000.0, 0.0], 0.0), None);
        // Reached 500 m short of the waypoint, towards the rally point: 10.5 km to
        // each, a tie.
        assert_eq!(pick([-11_000.0, 0.0], 500.0), Some(0));
    }

    #[test]
    fn arducopter_takes_a_rally_point_only_within_300_m_and_nearer_than_home() {
        let pick = |r: [f64; 2], home: [f64; 2]| {
            rtl_rally_choice(Firmware::ArduPilot, MR, [0.0, 0.0], home, &[r], 2.0)
        };
        // 1 km away, beyond RALLY_LIMIT_KM 0.3: home, though home is 10 km off.
        assert_eq!(pick([1_000.0, 0.0], [10_000.0, 0.0]), None);
        assert_eq!(pick([200.0, 0.0], [10_000.0, 0.0]), Some(0));
        // 200 m away but home 100 m away (RALLY_INCL_HOME 1): home.
        assert_eq!(pick([200.0, 0.0], [0.0, 100.0]), None);
    }

    #[test]
    fn arduplane_takes_a_rally_point_within_5_km_even_when_home_is_nearer() {
        let pick = |r: [f64; 2], home: [f64; 2]| {
            rtl_rally_choice(Firmware::ArduPilot, FW, [0.0, 0.0], home, &[r], 0.0)
        };
        // RALLY_INCL_HOME 0: the 4 km rally point wins over a home 2 km away.
        assert_eq!(pick([4_000.0, 0.0], [2_000.0, 0.0]), Some(0));
        assert_eq!(pick([6_000.0, 0.0], [50_000.0, 0.0]), None);
    }

    #[test]
    fn an_rtl_mission_keeps_the_rally_points_its_return_does_not_pick() {
        // A straight route from home, 20 km east, to the goal at the origin, a rally
        // point every 4 km and at the goal.
        let rally: Vec<[f64; 2]> = (0..5).map(|k| [k as f64 * 4_000.0, 0.0]).collect();
        let home = [20_000.0, 0.0];
        // ArduCopter: only the goal's is within 300 m.
        assert_eq!(
            rally_kept_for_rtl(Firmware::ArduPilot, MR, [0.0, 0.0], home, &rally, 2.0),
            vec![1, 2, 3, 4]
        );
        // ArduPlane: the goal's and the one 4 km away are within 5 km (with 400 m of
        // slack, the one at 4 km is; the one at 8 km is not).
        assert_eq!(
            rally_kept_for_rtl(Firmware::ArduPilot, FW, [0.0, 0.0], home, &rally, 400.0),
            vec![2, 3, 4]
        );
        // PX4: every point of a straight route is nearer its end than home is.
        assert!(rally_kept_for_rtl(Firmware::Px4, MR, [0.0, 0.0], home, &rally, 2.0).is_empty());
        // A point behind home (farther than home from the goal) stays.
        let behind = [[0.0, 0.0], [24_000.0, 0.0]];
        assert_eq!(
            rally_kept_for_rtl(Firmware::Px4, MR, [0.0, 0.0], home, &behind, 2.0),
            vec![1]
        );
    }

    #[test]
    fn a_hull_of_a_square_and_its_inside_points_is_the_square() {
        let pts = [
            [0.0, 0.0],
            [1.0, 0.0],
            [1.0, 1.0],
            [0.0, 1.0],
            [0.5, 0.5],
            [0.5, 0.0],
        ];
        let h = convex_hull(&pts);
        assert_eq!(h, vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]);
    }

    #[test]
    fn the_enclosing_polygon_keeps_the_distance_within_the_vertex_limit() {
        // A route that zigzags in the rectangle 0..4000 x 0..1000.
        let pts: Vec<[f64; 2]> = (0..=40)
            .map(|i| [i as f64 * 100.0, if i % 2 == 0 { 0.0 } else { 1000.0 }])
            .collect();
        for max in [4, 6, 8, 12, 64] {
            let poly = enclosing_polygon(&pts, 150.0, max);
            assert!(
                poly.len() <= max && poly.len() >= 3,
                "{max}: {}",
                poly.len()
            );
            for p in &pts {
                assert!(inside(&poly, *p));
                assert!(distance_to_edges(&poly, *p) >= 150.0 - 1e-6, "{max}");
            }
            // Hand bound: the 4300 x 1300 rectangle around it has area 5.59 km²; a
            // polygon cut from the 16-gon hull stays within the rectangle's
            // circumscribed growth (never more than twice it).
            assert!(
                area(&poly) < 2.0 * 4300.0 * 1300.0,
                "{max}: {}",
                area(&poly)
            );
            assert!(area(&poly) >= 4300.0 * 1300.0 * 0.9, "{max}");
        }
    }

    #[test]
    fn rally_positions_every_spacing_and_at_the_end() {
        let path = [[0.0, 0.0], [10_000.0, 0.0], [10_000.0, 2_500.0]];
        let r = rally_positions(&path, 5_000.0, 8);
        let got: Vec<[f64; 2]> = r.iter().map(|p| p.0).collect();
        assert_eq!(
            got,
            vec![[5_000.0, 0.0], [10_000.0, 0.0], [10_000.0, 2_500.0]]
        );
        // At most 3: spacing widened to 12.5 km / 3.
        let r = rally_positions(&path, 1_000.0, 3);
        assert_eq!(r.len(), 3);
        assert_eq!(r[2].0, [10_000.0, 2_500.0]);
    }

    #[test]
    fn a_segment_across_a_square_is_near_it() {
        let sq = [[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]];
        assert!(segment_near(&sq, [-5.0, 5.0], [15.0, 5.0], 0.0));
        assert!(!segment_near(&sq, [-5.0, 12.0], [15.0, 12.0], 1.0));
        assert!(segment_near(&sq, [-5.0, 12.0], [15.0, 12.0], 3.0));
    }
}
