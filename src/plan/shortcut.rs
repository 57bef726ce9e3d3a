//! From a skeleton candidate to a safe, short polyline and a curve that follows it.
//!
//! 1. **String-pulling.** The candidate's skeleton pixels (at the slice altitude) are
//!    shortcut greedily: from each kept vertex, the farthest pixel further along that is
//!    in *line of sight* — every point of the straight leg keeps the clearance above the
//!    highest ground across the lateral corridor, over known terrain, inside
//!    [floor, ceiling] — becomes the next vertex (found by doubling, then bisection, as
//!    the waypoint step finds its legs). Consecutive skeleton pixels are always joined
//!    (they are free at the slice by construction), so a polyline always comes out.
//! 2. **Rounding.** Each interior vertex becomes a circular fillet tangent to its two
//!    legs (the arc an autopilot flies through a waypoint), given as control points on a
//!    circle slightly larger than the arc so that the cubic B-spline through them (which
//!    runs inside its control polygon) follows the arc. Where two fillets would overlap
//!    on a short leg, both shrink to fit (the curvature check then says whether the
//!    tighter turn can be flown). The legs between fillets are straight: four collinear
//!    control points give a straight cubic piece, and each piece stays inside the
//!    convex hull of its four control points, so the curve stays near the safe polyline.

use crate::memo::Memo;
use crate::terrain::{ElevationGrid, Ground};

/// What a leg must keep to be in line of sight.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SightLimits {
    pub clearance_m: f64,
    /// Ground within this distance either side counts.
    pub margin_m: f64,
    pub ceiling_amsl_m: f64,
    pub floor_amsl_m: f64,
    /// Probe spacing along the leg (at most half a DEM cell).
    pub step_m: f64,
}

/// Line of sight over one grid under one set of limits, each leg's answer remembered.
/// The candidates of a slice are the k shortest skeleton paths, which share most of
/// their pixels, so their string-pulling, fillets and departures ask about the same
/// legs again and again: on the shipped Rainier and Everest missions only a quarter
/// to a third of the legs asked are distinct. The answer is [`in_sight`]'s, so a
/// remembered leg comes to the same polyline.
pub struct Sight<'g> {
    grid: &'g ElevationGrid,
    limits: SightLimits,
    /// A leg's end points (their bits) -> in sight.
    legs: Memo<[u64; 6], bool>,
}

impl<'g> Sight<'g> {
    pub fn new(grid: &'g ElevationGrid, limits: SightLimits) -> Self {
        Sight {
            grid,
            limits,
            legs: Memo::default(),
        }
    }

    /// [`in_sight`] of a -> b, asked of the grid once per leg.
    pub fn sees(&self, a: [f64; 3], b: [f64; 3]) -> bool {
        let key = [a[0], a[1], a[2], b[0], b[1], b[2]].map(f64::to_bits);
        self.legs
            .remembered(key, || in_sight(self.grid, a, b, &self.limits))
    }
}

/// Whether the straight 3-D leg a -> b keeps the limits everywhere.
pub fn in_sight(grid: &ElevationGrid, a: [f64; 3], b: [f64; 3], l: &SightLimits) -> bool {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len = dx.hypot(dy);
    let dir = if len > 0.0 {
        [dx / len, dy / len]
    } else {
        [1.0, 0.0]
    };
    let top = a[2].max(b[2]);
    let bottom = a[2].min(b[2]);
    if top > l.ceiling_amsl_m || bottom < l.floor_amsl_m {
        return false;
    }
    let n = ((len / l.step_m).ceil() as usize).max(1);
    let clear = |k: usize| {
        let u = k as f64 / n as f64;
        let (x, y, z) = (a[0] + u * dx, a[1] + u * dy, a[2] + u * (b[2] - a[2]));
        grid.corridor_clears_m(x, y, dir, l.margin_m, z, l.clearance_m)
    };
    // Every fourth probe first: most legs the search tries are out of sight, and a
    // coarse pass finds the ground in the way sooner; a leg in sight costs the same.
    const COARSE: usize = 4;
    (0..=n).step_by(COARSE).all(clear) && (0..=n).filter(|k| k % COARSE != 0).all(clear)
}

/// Greedy line-of-sight shortcut of `pts`, keeping `pts[..=fixed]` (S and D) as they
/// are. Returns the kept vertices (first and last always).
pub fn pull(sight: &Sight, pts: &[[f64; 3]], fixed: usize) -> Vec<[f64; 3]> {
    if pts.len() <= fixed + 2 {
        return pts.to_vec();
    }
    let mut out: Vec<[f64; 3]> = pts[..=fixed].to_vec();
    let last = pts.len() - 1;
    let mut i = fixed;
    while i < last {
        let a = pts[i];
        let good = crate::gallop::farthest(i + 1, last, |j| sight.sees(a, pts[j]));
        out.push(pts[good]);
        i = good;
    }
    // The greedy walk keeps the first pixel after which sight is lost; a second look
    // over the vertices drops those whose neighbours see each other.
    let mut changed = true;
    while changed {
        changed = false;
        let mut k = fixed + 1;
        while k + 1 < out.len() {
            if sight.sees(out[k - 1], out[k + 1]) {
                out.remove(k);
                changed = true;
            } else {
                k += 1;
            }
        }
    }
    out
}

/// Tangent length of the fillet of radius `rho` at each vertex (0 at the ends), and the
/// horizontal leg lengths.
fn tangents(v: &[[f64; 3]], rho: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let n = v.len();
    let legs: Vec<f64> = v
        .windows(2)
        .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
        .collect();
    let mut tan_len = vec![0.0; n];
    let mut cross = vec![0.0; n];
    for k in 1..n.saturating_sub(1) {
        if legs[k - 1] <= 0.0 || legs[k] <= 0.0 {
            continue;
        }
        let u = [
            (v[k][0] - v[k - 1][0]) / legs[k - 1],
            (v[k][1] - v[k - 1][1]) / legs[k - 1],
        ];
        let w = [
            (v[k + 1][0] - v[k][0]) / legs[k],
            (v[k + 1][1] - v[k][1]) / legs[k],
        ];
        let theta = (u[0] * w[0] + u[1] * w[1]).clamp(-1.0, 1.0).acos();
        tan_len[k] = if theta < std::f64::consts::PI - 1e-6 {
            rho * (0.5 * theta).tan()
        } else {
            f64::INFINITY
        };
        cross[k] = u[0] * w[1] - u[1] * w[0];
    }
    (legs, tan_len, cross)
}

/// Where the lines through a-b and c-d meet (horizontally), if they do ahead of b and
/// behind c; the altitude is the mean of b's and c's.
fn meet(a: [f64; 3], b: [f64; 3], c: [f64; 3], d: [f64; 3]) -> Option<[f64; 3]> {
    let r = [b[0] - a[0], b[1] - a[1]];
    let s = [d[0] - c[0], d[1] - c[1]];
    let den = r[0] * s[1] - r[1] * s[0];
    if den.abs() < 1e-12 {
        return None;
    }
    let q = [c[0] - a[0], c[1] - a[1]];
    let t = (q[0] * s[1] - q[1] * s[0]) / den;
    let u = (q[0] * r[1] - q[1] * r[0]) / den;
    (t >= 1.0 && u <= 0.0).then(|| [a[0] + t * r[0], a[1] + t * r[1], 0.5 * (b[2] + c[2])])
}

/// Make room for the fillets of radius `rho_m`: where two fillets would overlap on a
/// short leg, replace its two corners by one (where the legs before and after meet,
/// when both turn the same way) or drop one of them, whichever keeps every leg in
/// sight. The vertices up to `fixed` stay. What cannot be fixed is left for the
/// curvature check.
pub fn fit_fillets(sight: &Sight, v: &mut Vec<[f64; 3]>, fixed: usize, rho_m: f64) {
    let mut skip_until = 0;
    for _round in 0..4 * v.len() + 8 {
        let (legs, tl, cross) = tangents(v, rho_m);
        let Some(k) =
            (skip_until..legs.len()).find(|&k| tl[k] + tl[k + 1] > legs[k] * (1.0 + 1e-9))
        else {
            return;
        };
        let last = v.len() - 1;
        // Leg k runs from v[k] to v[k + 1].
        if k >= 1
            && k + 2 <= last
            && k > fixed
            && cross[k] * cross[k + 1] > 0.0
            && let Some(x) = meet(v[k - 1], v[k], v[k + 1], v[k + 2])
            && sight.sees(v[k - 1], x)
            && sight.sees(x, v[k + 2])
        {
            v[k] = x;
            v.remove(k + 1);
            continue;
        }
        if k > fixed && k >= 1 && sight.sees(v[k - 1], v[k + 1]) {
            v.remove(k);
            continue;
        }
        if k + 1 < last && k + 1 > fixed && sight.sees(v[k], v[k + 2]) {
            v.remove(k + 1);
            continue;
        }
        skip_until = k + 1;
    }
}

/// Where [`fix_departure`] puts a turn it moves beyond D.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DepartureRoom {
    /// Its fillet's tangent measured from S, as if S -> D -> D* were one leg. D is a
    /// vertex (the curve's second point), so `fit_fillets` usually removes such a
    /// corner as overlapping D's end of the leg, and the turn goes back to D with its
    /// fillet shrunk into S -> D: often still within the curvature check, and the
    /// shortest departure then.
    FromStart,
    /// Its fillet's whole tangent on D -> D*, so the corner stays and the fillet keeps
    /// its radius. Where the shrunk fillet at D turns too tightly, this one passes
    /// (everest-17: every candidate that turned towards the goal, 10 % shorter than
    /// the way that passed, turned at 424-490 m near its start against the 495 m the
    /// curve is checked at).
    PastD,
}

/// Make the departure flyable: the curve leaves S towards the direction point D, and
/// when the polyline turns at D more than the leg S -> D leaves room for (the next
/// vertex far to the side or behind), the turn is moved further along the ray S -> D
/// (a new corner D*), and a turn of more than 90° is split into two quarter turns with
/// a leg of about two radii between them (corner E to the side of the next vertex),
/// the way an aircraft turns round after its initial heading. New corners are kept
/// only when their legs are in sight. `v` is S, D, ..., G.
pub fn fix_departure(sight: &Sight, v: &mut Vec<[f64; 3]>, rho_m: f64, room: DepartureRoom) {
    if v.len() < 3 {
        return;
    }
    let (s, d, nx) = (v[0], v[1], v[2]);
    let sd = (d[0] - s[0]).hypot(d[1] - s[1]);
    let dn = (nx[0] - d[0]).hypot(nx[1] - d[1]);
    if sd <= 0.0 || dn <= 0.0 {
        return;
    }
    let h = [(d[0] - s[0]) / sd, (d[1] - s[1]) / sd];
    let w = [(nx[0] - d[0]) / dn, (nx[1] - d[1]) / dn];
    let theta = (h[0] * w[0] + h[1] * w[1]).clamp(-1.0, 1.0).acos();
    let along = |dist: f64| [s[0] + h[0] * dist, s[1] + h[1] * dist, d[2]];
    let beyond_d = |tangent_m: f64| match room {
        DepartureRoom::FromStart => 1.1 * tangent_m,
        DepartureRoom::PastD => sd + 1.1 * tangent_m,
    };
    if theta <= std::f64::consts::FRAC_PI_2 {
        let tangent_m = rho_m * (0.5 * theta).tan();
        if 1.1 * tangent_m <= sd {
            return;
        }
        // The nearest corner first, then further on, where the way on to the next
        // vertex may pass between obstacles that hide it from nearer corners.
        let first = beyond_d(tangent_m);
        for extra_m in [0.0, 0.5 * rho_m, rho_m, 2.0 * rho_m] {
            let ds = along(first + extra_m);
            if sight.sees(d, ds) && sight.sees(ds, nx) {
                v.insert(2, ds);
                return;
            }
        }
        return;
    }
    // Try the quarter turns towards the next vertex's side first, then the other way;
    // at D (or, where S -> D is shorter than the turn needs, beyond D as above), then
    // further along the ray where the valley may be wider; with a leg of 2.2 radii,
    // then 1.8 (the fillets then shrink a little).
    let toward = if h[0] * w[1] - h[1] * w[0] >= 0.0 {
        1.0
    } else {
        -1.0
    };
    let first = if sd >= 1.1 * rho_m {
        sd
    } else {
        beyond_d(rho_m)
    };
    let mut reaches = vec![first];
    for r in [2.0 * sd, 3.0 * sd] {
        if r > first {
            reaches.push(r);
        }
    }
    for reach in reaches {
        for gap in [2.2, 1.8] {
            for side in [toward, -toward] {
                let nrm = [-h[1] * side, h[0] * side];
                let ds = along(reach);
                let e = [
                    ds[0] + nrm[0] * gap * rho_m,
                    ds[1] + nrm[1] * gap * rho_m,
                    d[2],
                ];
                let extra: Vec<[f64; 3]> = if reach > sd { vec![ds, e] } else { vec![e] };
                let mut prev = d;
                let ok = extra.iter().chain(std::iter::once(&nx)).all(|&p| {
                    let seen = sight.sees(prev, p);
                    prev = p;
                    seen
                });
                if ok {
                    for (i, p) in extra.into_iter().enumerate() {
                        v.insert(2 + i, p);
                    }
                    return;
                }
            }
        }
    }
}

/// Control points sit on a circle this much larger than the arc: a uniform cubic
/// B-spline through points on a circle of radius r at angle step φ passes at radius
/// r (2 + cos φ) / 3 at its knots.
fn outer_radius(rho: f64, step_rad: f64) -> f64 {
    rho * 3.0 / (2.0 + step_rad.cos())
}

/// Largest angle between consecutive arc control points.
pub const ARC_STEP_DEG: f64 = 15.0;

/// The control polygon of the rounded polyline: `v[0]`, then for each interior vertex
/// its fillet of radius `rho_m` (shrunk where legs are too short for it), then the last
/// vertex. Altitudes along a fillet change linearly with the angle between the
/// altitudes of its two tangent points (each on its leg, linear along the leg).
pub fn fillet_polygon(v: &[[f64; 3]], rho_m: f64) -> Vec<[f64; 3]> {
    let n = v.len();
    if n < 3 {
        return v.to_vec();
    }
    let hlen = |a: [f64; 3], b: [f64; 3]| (b[0] - a[0]).hypot(b[1] - a[1]);
    let legs: Vec<f64> = v.windows(2).map(|w| hlen(w[0], w[1])).collect();
    // Turn angle and tangent length at each interior vertex.
    let mut theta = vec![0.0; n];
    let mut tan_len = vec![0.0; n];
    for k in 1..n - 1 {
        if legs[k - 1] <= 0.0 || legs[k] <= 0.0 {
            continue;
        }
        let u = [
            (v[k][0] - v[k - 1][0]) / legs[k - 1],
            (v[k][1] - v[k - 1][1]) / legs[k - 1],
        ];
        let w = [
            (v[k + 1][0] - v[k][0]) / legs[k],
            (v[k + 1][1] - v[k][1]) / legs[k],
        ];
        let c = (u[0] * w[0] + u[1] * w[1]).clamp(-1.0, 1.0);
        theta[k] = c.acos();
        // A near-reversal has no fillet inside its legs; cap it at the legs.
        tan_len[k] = if theta[k] < std::f64::consts::PI - 1e-6 {
            rho_m * (0.5 * theta[k]).tan()
        } else {
            0.5 * legs[k - 1].min(legs[k])
        };
    }
    // Shrink fillets that do not fit their legs (both ends of a leg share it).
    let mut scale = vec![1.0f64; n];
    for k in 0..n - 1 {
        let need = tan_len[k] + tan_len[k + 1];
        if need > legs[k] {
            // Leave a little straight between the two, so their tangent points do not
            // coincide.
            let f = 0.95 * legs[k] / need;
            scale[k] = scale[k].min(f);
            scale[k + 1] = scale[k + 1].min(f);
        }
    }
    // Each corner's arc (tangent point, points between, tangent point) and the spacing
    // of its control points; S and G are arcs of one point.
    let mut arcs: Vec<(Vec<[f64; 3]>, f64)> = vec![(vec![v[0]], 0.0)];
    for k in 1..n - 1 {
        let t = tan_len[k] * scale[k];
        if theta[k] < 1e-6 || t <= 0.0 {
            arcs.push((vec![v[k]], 0.0));
            continue;
        }
        let rho = t / (0.5 * theta[k]).tan();
        let (a, b, c) = (v[k - 1], v[k], v[k + 1]);
        let fa = t / legs[k - 1];
        let fb = t / legs[k];
        let t1 = [
            b[0] + fa * (a[0] - b[0]),
            b[1] + fa * (a[1] - b[1]),
            b[2] + fa * (a[2] - b[2]),
        ];
        let t2 = [
            b[0] + fb * (c[0] - b[0]),
            b[1] + fb * (c[1] - b[1]),
            b[2] + fb * (c[2] - b[2]),
        ];
        let u = [(b[0] - a[0]) / legs[k - 1], (b[1] - a[1]) / legs[k - 1]];
        let w = [(c[0] - b[0]) / legs[k], (c[1] - b[1]) / legs[k]];
        let left = u[0] * w[1] - u[1] * w[0] > 0.0;
        let nrm = if left { [-u[1], u[0]] } else { [u[1], -u[0]] };
        let centre = [t1[0] + nrm[0] * rho, t1[1] + nrm[1] * rho];
        let steps = ((theta[k].to_degrees() / ARC_STEP_DEG).ceil() as usize).max(2);
        let phi = theta[k] / steps as f64;
        let r_out = outer_radius(rho, phi);
        let sign = if left { 1.0 } else { -1.0 };
        // Radial unit vector of the arc's start (centre -> t1).
        let r0 = [-nrm[0], -nrm[1]];
        // The tangent points lie on the legs; the points between them on the slightly
        // larger circle.
        let mut pts = vec![t1];
        for j in 1..steps {
            let ang = sign * phi * j as f64;
            let (sn, cs) = ang.sin_cos();
            let rv = [r0[0] * cs - r0[1] * sn, r0[0] * sn + r0[1] * cs];
            let f = j as f64 / steps as f64;
            pts.push([
                centre[0] + r_out * rv[0],
                centre[1] + r_out * rv[1],
                t1[2] + f * (t2[2] - t1[2]),
            ]);
        }
        pts.push(t2);
        arcs.push((pts, rho * phi));
    }
    arcs.push((vec![v[n - 1]], 0.0));
    // Between two arcs the leg is straight. With uniform knots a long control-polygon
    // leg next to the short ones of an arc makes the curve decelerate sharply while it
    // starts to turn, which bends it far tighter than the arc; two points on the leg at
    // the arc's own spacing before and after each arc keep that change of pace on the
    // straight, where it bends nothing (collinear control points give a straight piece).
    let mut out: Vec<[f64; 3]> = Vec::new();
    for (i, (pts, sp)) in arcs.iter().enumerate() {
        if i > 0 {
            let e = *out.last().expect("S first");
            let s_e = arcs[i - 1].1;
            let b = pts[0];
            let g = hlen(e, b);
            if g > 0.0 {
                let at = |d: f64| {
                    let f = d / g;
                    [
                        e[0] + f * (b[0] - e[0]),
                        e[1] + f * (b[1] - e[1]),
                        e[2] + f * (b[2] - e[2]),
                    ]
                };
                for m in [1.0, 2.0] {
                    if s_e > 0.0 && m * s_e < g / 3.0 {
                        out.push(at(m * s_e));
                    }
                }
                for m in [2.0, 1.0] {
                    if *sp > 0.0 && m * sp < g / 3.0 {
                        out.push(at(g - m * sp));
                    }
                }
            }
        }
        for &p in pts {
            if out
                .last()
                .is_none_or(|q| hlen(*q, p) > 1e-6 || (q[2] - p[2]).abs() > 1e-6)
            {
                out.push(p);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::bspline::BSpline;
    use crate::plan::cost::menger_curvature;

    /// 100 x 100 cells of 10 m, flat at 0 with a wall 500 m high across x in
    /// [400, 600] where y < `north_end_m`.
    fn wall(north_end_m: f64) -> ElevationGrid {
        let n = 100;
        let mut z = vec![0.0f32; n * n];
        for r in 0..n {
            let y = 1000.0 - (r as f64 + 0.5) * 10.0;
            for c in 40..60 {
                if y < north_end_m {
                    z[r * n + c] = 500.0;
                }
            }
        }
        ElevationGrid::new(0.0, 1000.0, 10.0, n, n, z)
    }

    proptest::proptest! {
        /// A remembered leg is answered as `in_sight` answers it, however the legs are
        /// asked again: the same ends at other heights, reversed, repeated.
        #[test]
        fn sight_remembers_what_in_sight_says(
            legs in proptest::collection::vec(
                (0.0f64..1000.0, 0.0f64..1000.0, 0.0f64..1000.0, 0.0f64..1000.0, 350.0f64..700.0, 350.0f64..700.0),
                1..12,
            ),
            asks in proptest::collection::vec((0usize..12, proptest::bool::ANY, -200.0f64..200.0), 1..60),
        ) {
            // A wall 500 m high across x in [400, 600], the whole way north.
            let g = wall(1000.0);
            let l = SightLimits {
                clearance_m: 50.0,
                margin_m: 20.0,
                ceiling_amsl_m: 800.0,
                floor_amsl_m: 0.0,
                step_m: 5.0,
            };
            let sight = Sight::new(&g, l);
            for (k, reversed, dz) in asks {
                let (x0, y0, x1, y1, z0, z1) = legs[k % legs.len()];
                // The same horizontal leg at another height is another leg.
                let (a, b) = ([x0, y0, z0 + dz], [x1, y1, z1]);
                let (a, b) = if reversed { (b, a) } else { (a, b) };
                proptest::prop_assert_eq!(sight.sees(a, b), in_sight(&g, a, b, &l));
            }
        }
    }

    #[test]
    fn a_right_angle_becomes_an_arc_of_the_radius() {
        // An L: 0,0 -> 2000,0 -> 2000,2000 at 500 m; fillet radius 300 m. The arc's
        // centre is at (1700, 300); the curve between the tangent points (1700, 0) and
        // (2000, 300) stays within a few metres of radius 300 about it. Where the arc
        // starts, the tangent point on the leg (radius 300) next to arc points on the
        // larger circle gives a second difference of about 0.081 rho against a first
        // of 0.262 rho (15° steps): the curve turns there at about 0.85 rho, which is
        // why the planner rounds at 1.5 R to keep 1.1 R.
        let v = [
            [0.0, 0.0, 500.0],
            [2000.0, 0.0, 500.0],
            [2000.0, 2000.0, 500.0],
        ];
        let cps = fillet_polygon(&v, 300.0);
        // S, two points on the leg, the arc (tangent points and 5 between), two on the
        // leg, G.
        assert_eq!(cps.len(), 2 + 4 + 7);
        let c = BSpline::new(cps, 4).unwrap();
        let s = c.sample(5.0);
        let mut kmax = 0.0f64;
        for w in s.windows(3) {
            kmax = kmax.max(menger_curvature(w[0], w[1], w[2]));
        }
        assert!(1.0 / kmax > 0.8 * 300.0, "radius {}", 1.0 / kmax);
        assert!(1.0 / kmax < 0.95 * 300.0, "radius {}", 1.0 / kmax);
        for p in &s {
            assert!((p[2] - 500.0).abs() < 1e-9);
            if p[0] > 1750.0 && p[1] < 250.0 {
                let r = (p[0] - 1700.0).hypot(p[1] - 300.0);
                assert!((r - 300.0).abs() < 10.0, "{p:?} at {r}");
            }
        }
        assert_eq!(s[0], v[0]);
        assert_eq!(*s.last().unwrap(), v[2]);
    }

    #[test]
    fn short_legs_shrink_the_fillets_to_fit() {
        // A zig-zag with 200 m middle leg and 90° turns at 300 m: tangents 300 m each
        // would need 600 m; both shrink to 100 m (radius 100 m).
        let v = [
            [0.0, 0.0, 0.0],
            [1000.0, 0.0, 0.0],
            [1000.0, 200.0, 0.0],
            [2000.0, 200.0, 0.0],
        ];
        let cps = fillet_polygon(&v, 300.0);
        // Each needs 300 m of the 200 m leg: both shrink to 0.95 * 200 / 600 of it,
        // 95 m, so the first arc starts 95 m before the corner.
        let t1 = cps.iter().position(|p| p[0] > 900.0).unwrap();
        assert!(
            (cps[t1][0] - 905.0).abs() < 1e-9 && cps[t1][1] == 0.0,
            "{:?}",
            cps[t1]
        );
    }

    /// The tightest radius of the curve the planner makes of `v` (fillets of `rho`,
    /// cubic B-spline), measured on samples `step_m` apart.
    fn tightest_radius_m(v: &[[f64; 3]], rho: f64, step_m: f64) -> f64 {
        let c = BSpline::new(fillet_polygon(v, rho), 4).unwrap();
        let s = c.sample(step_m);
        let kmax = s
            .windows(3)
            .map(|w| menger_curvature(w[0], w[1], w[2]))
            .fold(0.0, f64::max);
        1.0 / kmax
    }

    #[test]
    fn a_departure_turn_past_a_short_first_leg_keeps_its_radius() {
        // Open flat ground, 40 km square. The aircraft (turn radius 450 m, fillets at
        // 1.5 R = 675 m) takes off south towards D 530 m away; the way goes on far to
        // the east-south-east or north-north-east (80° and 150° turns at D). A turn
        // of 80° at D needs a 675 tan(40°) = 566 m tangent on S -> D (530 m): its
        // fillet shrinks into it, and the curve, which starts on the arc, turns far
        // tighter than the 1.1 R = 495 m it is checked at. Moved beyond D with its
        // whole tangent on D -> D* (quarter turns for the 150°), the turn keeps its
        // radius.
        let g = ElevationGrid::new(0.0, 40_000.0, 100.0, 400, 400, vec![0.0; 400 * 400]);
        let l = SightLimits {
            clearance_m: 50.0,
            margin_m: 0.0,
            ceiling_amsl_m: 1000.0,
            floor_amsl_m: 0.0,
            step_m: 50.0,
        };
        let (r, rho) = (450.0, 675.0);
        let s = [10_000.0, 12_000.0, 500.0];
        let d = [10_000.0, 11_470.0, 500.0];
        for turn_deg in [80.0f64, 150.0] {
            // The next vertex 20 km on, `turn_deg` left of south.
            let a = (-90.0 + turn_deg).to_radians();
            let nx = [d[0] + 20_000.0 * a.cos(), d[1] + 20_000.0 * a.sin(), 500.0];
            let g_pt = [nx[0] + 1000.0 * a.cos(), nx[1] + 1000.0 * a.sin(), 500.0];
            let mut v = vec![s, d, nx, g_pt];
            let before = tightest_radius_m(&v, rho, 20.0);
            assert!(
                before < 1.1 * r,
                "{turn_deg}°: the turn at D was {before:.0} m"
            );
            let sight = Sight::new(&g, l);
            fix_departure(&sight, &mut v, rho, DepartureRoom::PastD);
            fit_fillets(&sight, &mut v, 1, rho);
            assert_eq!(v[..2], [s, d]);
            let after = tightest_radius_m(&v, rho, 20.0);
            assert!(after >= 1.1 * r, "{turn_deg}°: {after:.0} m, {v:?}");
        }
    }

    #[test]
    fn pulling_keeps_the_corner_around_a_wall() {
        let g = wall(700.0);
        let l = SightLimits {
            clearance_m: 50.0,
            margin_m: 0.0,
            ceiling_amsl_m: 300.0,
            floor_amsl_m: 0.0,
            step_m: 5.0,
        };
        // A staircase of points up, across above the wall, and down.
        let mut pts = vec![[100.0, 100.0, 100.0], [110.0, 110.0, 100.0]];
        for k in 0..80 {
            pts.push([200.0, 120.0 + 10.0 * k as f64, 100.0]);
        }
        for k in 0..60 {
            pts.push([200.0 + 10.0 * k as f64, 900.0, 100.0]);
        }
        for k in 0..80 {
            pts.push([800.0, 900.0 - 10.0 * k as f64, 100.0]);
        }
        let out = pull(&Sight::new(&g, l), &pts, 1);
        assert_eq!(out[..2], pts[..2]);
        assert!(out.len() >= 4 && out.len() <= 6, "{out:?}");
        for w in out.windows(2) {
            assert!(in_sight(&g, w[0], w[1], &l));
        }
        // Above the wall's top edge (y = 700) at the crossing of x = 500.
        for w in out.windows(2) {
            if (w[0][0] - 500.0) * (w[1][0] - 500.0) < 0.0 {
                let u = (500.0 - w[0][0]) / (w[1][0] - w[0][0]);
                assert!(w[0][1] + u * (w[1][1] - w[0][1]) > 700.0);
            }
        }
    }
}
