//! Step 6 of the method: restrictions and cost (paper eqs. 17–24) on real terrain.
//!
//! The curve is judged on its dense samples (chords at most half a DEM cell). Per
//! sample the terrain comes from the bilinear DEM; unknown terrain (nodata) and the
//! ground outside the DEM count as *inside terrain*, never as free air.
//!
//! Exact normalizations (all shares are of the curve's 3-D length L, a segment between
//! two samples counting half for each end that violates):
//! - `j1`: share inside terrain (z < ground), over unknown ground or outside the DEM,
//!   or outside the altitude band [floor, ceiling].
//! - `j2`: share above ground but closer than the clearance (0 <= z − ground < clearance),
//!   where the ground is the highest across the paper's lateral "unsafe range" either
//!   side of the track (`lateral_margin_m`; the mission check uses the same corridor).
//! - `j3`: share of the ps − 2 interior samples whose discrete (Menger) curvature exceeds
//!   1 / R_min (outside `turn_free_within_m` of S), or whose chord to the next sample
//!   climbs or descends more steeply than the aircraft can (the waypoint step would have
//!   to raise the curve there).
//! - `j_res = (j1 + j2 + j3) / 3`; feasible iff `j_res == 0`.
//! - `j4 = (L − L0) / L` with L0 = |S G|, the straight line: the curve need not pass
//!   through D (a B-spline only passes through its end points), so |S D| + |D G| is not a
//!   lower bound and would make J4 negative; |S G| is, so J4 is in [0, 1).
//! - `j5 = A / (A + π)`, A = sum over consecutive chords of |heading change| + |pitch
//!   change| (radians), so J5 is in [0, 1).
//! - `j_cost = (w4 j4 + w5 j5) / (w4 + w5)`.
//! - `fitness` (Deb's rule): `j_cost` when feasible, else `1 + j_res`.

use crate::terrain::{ElevationGrid, Ground};

/// Limits and weights the cost is computed with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CostParams {
    pub clearance_m: f64,
    pub ceiling_amsl_m: f64,
    pub floor_amsl_m: f64,
    pub turn_radius_m: f64,
    /// The paper's lateral "unsafe range": ground within this distance either side
    /// of the track counts for J2 (the clearance), as the mission check counts it.
    pub lateral_margin_m: f64,
    /// w4 (length) and w5 (turning).
    pub w_length: f64,
    pub w_turn: f64,
    /// Steepest climb and descent along the curve, degrees (`None`: no limit).
    pub max_climb_deg: Option<f64>,
    pub max_descent_deg: Option<f64>,
    /// Samples closer than this, horizontally, to the curve's first (S) are not held to
    /// the turn radius (0: every sample is): a fixed wing does not fly its curve's
    /// departure, its climb-out does (see `PlanRequest::departure_turn_free_m`).
    pub turn_free_within_m: f64,
}

/// The cost terms of one curve (also the `cost` of a `.route.json`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CostTerms {
    pub j1: f64,
    pub j2: f64,
    pub j3: f64,
    pub j_res: f64,
    pub j4: f64,
    pub j5: f64,
    pub j_cost: f64,
    pub fitness: f64,
    pub feasible: bool,
    /// 3-D length of the sampled curve.
    pub length_m: f64,
    /// Smallest height above ground along the curve (−inf over unknown ground).
    pub min_agl_m: f64,
    /// Where the curve comes closest to (or deepest into) the terrain, local x, y
    /// (not in the route file: its local positions are in `samples_local`).
    #[serde(skip, default)]
    pub worst_xy_m: [f64; 2],
    /// Smallest height above the highest ground across the lateral corridor (the
    /// clearance as the mission check measures it; −inf over unknown ground), and where.
    #[serde(skip, default)]
    pub min_clearance_m: f64,
    #[serde(skip, default)]
    pub min_clearance_xy_m: [f64; 2],
    /// Tightest turn radius of the sampled curve (1 / largest curvature), and where.
    #[serde(skip, default)]
    pub min_radius_m: f64,
    #[serde(skip, default)]
    pub min_radius_xy_m: [f64; 2],
    /// Steepest chord, degrees (positive: climb, negative: descent), and where.
    #[serde(skip, default)]
    pub steepest_deg: f64,
    #[serde(skip, default)]
    pub steepest_xy_m: [f64; 2],
    /// Highest and lowest altitude of the curve.
    #[serde(skip, default)]
    pub max_alt_m: f64,
    #[serde(skip, default)]
    pub min_alt_m: f64,
}

/// Evaluate the cost of a curve given by its samples (first = S, last = G).
pub fn evaluate(grid: &ElevationGrid, samples: &[[f64; 3]], p: &CostParams) -> CostTerms {
    let shape = Shape::of(samples, p);
    let ground = GroundPass::along(grid, samples, p, None).expect("no early stop asked");
    shape.cost(ground)
}

/// [`evaluate`]'s terms when its fitness is below `bound`, else `None`; what it
/// returns is [`evaluate`]'s to the bit. The swarm keeps a particle's new position only
/// when it is fitter than the particle's best, and once that best is feasible (fitness
/// = J_cost < 1; an infeasible curve's is 1 + J_res > 1, Deb's rule) a new position
/// that turns too sharply, costs J_cost >= bound on its shape alone, or comes too near
/// the ground at any sample can only lose; against an infeasible best, so can one whose
/// turns and slopes alone fail by as much. The shape costs a fraction of the ground
/// under it, so such positions are turned down before or part-way through the ground.
pub fn evaluate_below(
    grid: &ElevationGrid,
    samples: &[[f64; 3]],
    p: &CostParams,
    bound: f64,
) -> Option<CostTerms> {
    let shape = Shape::of(samples, p);
    let stop_early = bound <= 1.0;
    if stop_early && (shape.sharp > 0 || shape.j_cost >= bound) {
        return None;
    }
    // Against an infeasible best: J_res = (J1 + J2 + J3) / 3 is at least J3 / 3 (in
    // floating point too: adding what is not negative never lowers a sum).
    if !stop_early && 1.0 + shape.j3 / 3.0 >= bound {
        return None;
    }
    let ground = GroundPass::along(grid, samples, p, stop_early.then_some(&shape.chord_m[..]))?;
    Some(shape.cost(ground))
}

/// What the samples' geometry alone gives: length, turning, curvature and slopes.
struct Shape {
    /// 3-D length of each chord (sample j to j + 1).
    chord_m: Vec<f64>,
    length: f64,
    /// Interior samples that turn more tightly than the turn radius or climb or
    /// descend more steeply than the limits.
    sharp: usize,
    kappa_hi: f64,
    kappa_xy: Option<[f64; 2]>,
    steep_hi: f64,
    steep_xy: Option<[f64; 2]>,
    j3: f64,
    j4: f64,
    j5: f64,
    j_cost: f64,
}

impl Shape {
    fn of(samples: &[[f64; 3]], p: &CostParams) -> Shape {
        let ns = samples.len();
        let mut chord_m = Vec::with_capacity(ns.saturating_sub(1));
        let mut length = 0.0;
        let mut turning = 0.0;
        let mut prev_dir: Option<(f64, f64)> = None;
        for j in 0..ns.saturating_sub(1) {
            let (a, b) = (samples[j], samples[j + 1]);
            let d = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
            let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            chord_m.push(len);
            length += len;
            if len > 0.0 {
                let heading = d[1].atan2(d[0]);
                let pitch = d[2].atan2((d[0] * d[0] + d[1] * d[1]).sqrt());
                if let Some((h0, p0)) = prev_dir {
                    let mut dh = heading - h0;
                    if dh > std::f64::consts::PI {
                        dh -= 2.0 * std::f64::consts::PI;
                    } else if dh < -std::f64::consts::PI {
                        dh += 2.0 * std::f64::consts::PI;
                    }
                    turning += dh.abs() + (pitch - p0).abs();
                }
                prev_dir = Some((heading, pitch));
            }
        }
        let kappa_max = 1.0 / p.turn_radius_m;
        let up = p
            .max_climb_deg
            .map_or(f64::INFINITY, |d| d.to_radians().tan());
        let down = p
            .max_descent_deg
            .map_or(f64::INFINITY, |d| d.to_radians().tan());
        let mut sharp = 0usize;
        let mut kappa_hi = 0.0f64;
        let mut kappa_xy = None;
        let mut steep_hi = 0.0f64;
        let mut steep_xy = None;
        let s0 = samples.first().copied().unwrap_or_default();
        for j in 1..ns.saturating_sub(1) {
            // Only where there is a departure to leave free: every swarm position is
            // scored here, and most curves have none.
            let departure = p.turn_free_within_m > 0.0
                && (samples[j][0] - s0[0]).hypot(samples[j][1] - s0[1]) < p.turn_free_within_m;
            let k = if departure {
                0.0
            } else {
                menger_curvature(samples[j - 1], samples[j], samples[j + 1])
            };
            if k > kappa_hi {
                kappa_hi = k;
                kappa_xy = Some([samples[j][0], samples[j][1]]);
            }
            let (a, b) = (samples[j], samples[j + 1]);
            let run = (b[0] - a[0]).hypot(b[1] - a[1]);
            let slope = if run > 0.0 { (b[2] - a[2]) / run } else { 0.0 };
            if slope.abs() > steep_hi.abs() {
                steep_hi = slope;
                steep_xy = Some([a[0], a[1]]);
            }
            if k > kappa_max || slope > up || -slope > down {
                sharp += 1;
            }
        }
        let j3 = if ns > 2 {
            sharp as f64 / (ns - 2) as f64
        } else {
            0.0
        };
        let straight = super::bspline::dist(samples[0], samples[ns - 1]);
        let j4 = if length > 0.0 {
            ((length - straight) / length).max(0.0)
        } else {
            0.0
        };
        let j5 = turning / (turning + std::f64::consts::PI);
        let wsum = p.w_length + p.w_turn;
        let j_cost = if wsum > 0.0 {
            (p.w_length * j4 + p.w_turn * j5) / wsum
        } else {
            0.0
        };
        Shape {
            chord_m,
            length,
            sharp,
            kappa_hi,
            kappa_xy,
            steep_hi,
            steep_xy,
            j3,
            j4,
            j5,
            j_cost,
        }
    }

    /// All the terms, from the shape and the ground under it.
    fn cost(self, g: GroundPass) -> CostTerms {
        let mut l_inside = 0.0;
        let mut l_unsafe = 0.0;
        for (j, &len) in self.chord_m.iter().enumerate() {
            l_inside += 0.5 * len * (g.inside[j] as u8 + g.inside[j + 1] as u8) as f64;
            l_unsafe += 0.5 * len * (g.unsafe_[j] as u8 + g.unsafe_[j + 1] as u8) as f64;
        }
        let length = self.length;
        let (j1, j2) = if length > 0.0 {
            (l_inside / length, l_unsafe / length)
        } else {
            ((g.inside[0] as u8) as f64, (g.unsafe_[0] as u8) as f64)
        };
        let j3 = self.j3;
        let j_res = (j1 + j2 + j3) / 3.0;
        let feasible = j_res == 0.0;
        CostTerms {
            j1,
            j2,
            j3,
            j_res,
            j4: self.j4,
            j5: self.j5,
            j_cost: self.j_cost,
            fitness: if feasible { self.j_cost } else { 1.0 + j_res },
            feasible,
            length_m: length,
            min_agl_m: g.min_agl,
            worst_xy_m: g.worst,
            min_clearance_m: g.min_clear,
            min_clearance_xy_m: g.min_clear_xy,
            min_radius_m: if self.kappa_hi > 0.0 {
                1.0 / self.kappa_hi
            } else {
                f64::INFINITY
            },
            min_radius_xy_m: self.kappa_xy.unwrap_or(g.worst),
            steepest_deg: self.steep_hi.atan().to_degrees(),
            steepest_xy_m: self.steep_xy.unwrap_or(g.worst),
            max_alt_m: g.max_alt,
            min_alt_m: g.min_alt,
        }
    }
}

/// What the ground under the samples gives: which are inside terrain or the altitude
/// band, which are closer than the clearance, and the lowest heights above ground.
struct GroundPass {
    inside: Vec<bool>,
    unsafe_: Vec<bool>,
    min_agl: f64,
    worst: [f64; 2],
    min_clear: f64,
    min_clear_xy: [f64; 2],
    max_alt: f64,
    min_alt: f64,
}

impl GroundPass {
    /// With `stop_at` (the chord lengths), `None` at the first sample that is inside
    /// or too near and ends a chord of some length: J1 or J2 is then above 0.
    fn along(
        grid: &ElevationGrid,
        samples: &[[f64; 3]],
        p: &CostParams,
        stop_at: Option<&[f64]>,
    ) -> Option<GroundPass> {
        let ns = samples.len();
        let mut inside = vec![false; ns];
        let mut unsafe_ = vec![false; ns];
        let mut min_agl = f64::INFINITY;
        let mut worst = [samples[0][0], samples[0][1]];
        let mut min_clear = f64::INFINITY;
        let mut min_clear_xy = worst;
        let mut max_alt = f64::NEG_INFINITY;
        let mut min_alt = f64::INFINITY;
        for (j, s) in samples.iter().enumerate() {
            let ground = grid.elevation_m(s[0], s[1]);
            let agl = match ground {
                Ok(g) => s[2] - g,
                Err(_) => f64::NEG_INFINITY,
            };
            // Clearance against the highest ground across the corridor (unknown ground
            // in it is as bad as ground at the aircraft's own height).
            let corridor_agl = if p.lateral_margin_m > 0.0
                && let Ok(centre) = ground
            {
                let (a, b) = (samples[j.saturating_sub(1)], samples[(j + 1).min(ns - 1)]);
                let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
                let l = dx.hypot(dy);
                let dir = if l > 0.0 {
                    [dx / l, dy / l]
                } else {
                    [1.0, 0.0]
                };
                match grid.corridor_max_around_m(s[0], s[1], dir, p.lateral_margin_m, centre) {
                    Ok(g) => s[2] - g,
                    Err(_) => f64::NEG_INFINITY,
                }
            } else {
                agl
            };
            if corridor_agl < min_clear {
                min_clear = corridor_agl;
                min_clear_xy = [s[0], s[1]];
            }
            max_alt = max_alt.max(s[2]);
            min_alt = min_alt.min(s[2]);
            if agl < min_agl {
                min_agl = agl;
                worst = [s[0], s[1]];
            }
            let out_of_band = s[2] > p.ceiling_amsl_m || s[2] < p.floor_amsl_m;
            inside[j] = agl < 0.0 || out_of_band;
            unsafe_[j] = !inside[j] && corridor_agl < p.clearance_m;
            if let Some(chord_m) = stop_at
                && (inside[j] || unsafe_[j])
                && ((j > 0 && chord_m[j - 1] > 0.0) || chord_m.get(j).is_some_and(|&c| c > 0.0))
            {
                return None;
            }
        }
        Some(GroundPass {
            inside,
            unsafe_,
            min_agl,
            worst,
            min_clear,
            min_clear_xy,
            max_alt,
            min_alt,
        })
    }
}

/// Curvature of the circle through three points: 4 · area / (a b c); 0 when collinear
/// or degenerate.
pub fn menger_curvature(a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> f64 {
    let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
    let cr = [
        u[1] * v[2] - u[2] * v[1],
        u[2] * v[0] - u[0] * v[2],
        u[0] * v[1] - u[1] * v[0],
    ];
    let twice_area = (cr[0] * cr[0] + cr[1] * cr[1] + cr[2] * cr[2]).sqrt();
    let la = super::bspline::dist(a, b);
    let lb = super::bspline::dist(b, c);
    let lc = super::bspline::dist(a, c);
    let den = la * lb * lc;
    if den == 0.0 {
        0.0
    } else {
        2.0 * twice_area / den
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A synthetic north-south ridge: 100 m everywhere, 600 m on the columns with
    /// x in [400, 600] m; 10 m cells, 100 x 100 cells.
    fn ridge() -> ElevationGrid {
        let n = 100;
        let mut h = vec![100.0f32; n * n];
        for r in 0..n {
            for c in 40..60 {
                h[r * n + c] = 600.0;
            }
        }
        ElevationGrid::new(0.0, 1000.0, 10.0, n, n, h)
    }

    fn params() -> CostParams {
        CostParams {
            clearance_m: 50.0,
            ceiling_amsl_m: 1000.0,
            floor_amsl_m: 0.0,
            turn_radius_m: 100.0,
            lateral_margin_m: 0.0,
            w_length: 0.8,
            w_turn: 0.2,
            max_climb_deg: None,
            max_descent_deg: None,
            turn_free_within_m: 0.0,
        }
    }

    fn line(a: [f64; 3], b: [f64; 3], n: usize) -> Vec<[f64; 3]> {
        (0..=n)
            .map(|i| {
                let u = i as f64 / n as f64;
                [
                    a[0] + u * (b[0] - a[0]),
                    a[1] + u * (b[1] - a[1]),
                    a[2] + u * (b[2] - a[2]),
                ]
            })
            .collect()
    }

    #[test]
    fn straight_line_over_the_ridge_is_feasible_and_free() {
        let s = line([100., 500., 700.], [900., 500., 700.], 160);
        let c = evaluate(&ridge(), &s, &params());
        assert!(c.feasible);
        assert_eq!((c.j1, c.j2, c.j3, c.j4, c.j5), (0.0, 0.0, 0.0, 0.0, 0.0));
        assert!((c.length_m - 800.0).abs() < 1e-9);
        assert!((c.min_agl_m - 100.0).abs() < 1e-9);
    }

    #[test]
    fn straight_line_through_the_ridge() {
        // At z = 300 m, 5 m sample spacing along x from 100 to 900. The bilinear ground
        // crosses 300 m where it ramps between the 100 m and 600 m cell centres
        // (x = 395 -> 405 and 595 -> 605): at x = 399 and 601 (0.4 of the 500 m rise).
        // Inside: x in (399, 601): samples 400..600 -> 41 samples, segments fully
        // inside from 400 to 600 (200 m) plus half-segments 395-400 and 600-605 (2.5 m
        // each): 205 m of 800 m.
        let s = line([100., 500., 300.], [900., 500., 300.], 160);
        let c = evaluate(&ridge(), &s, &params());
        assert!(!c.feasible);
        assert!((c.j1 - 205.0 / 800.0).abs() < 1e-9, "{}", c.j1);
        // Unsafe (0 <= agl < 50, i.e. ground in (250, 300]): ground = 100 + 50 (x - 395)
        // on the ramp: 250 < g <= 300 for x in (398, 399]: no sample lands strictly
        // there except none on the 5 m grid -> j2 = 0.
        assert_eq!(c.j2, 0.0);
        assert!((c.j_res - c.j1 / 3.0).abs() < 1e-12);
        assert!((c.fitness - (1.0 + c.j_res)).abs() < 1e-12);
        assert!(c.worst_xy_m[0] >= 400.0 && c.worst_xy_m[0] <= 600.0);
    }

    #[test]
    fn clearance_band_counts_in_j2() {
        // At z = 630 over the ridge top (600 m): agl = 30 < 50 on x in [405, 595].
        let s = line([100., 500., 630.], [900., 500., 630.], 160);
        let c = evaluate(&ridge(), &s, &params());
        assert_eq!(c.j1, 0.0);
        // ground > 580 for x in (404, 596): samples 405..595 unsafe (39 samples), so
        // 190 m fully plus 2 half-segments of 5 m: 195 m.
        assert!((c.j2 - 195.0 / 800.0).abs() < 1e-9, "{}", c.j2);
    }

    #[test]
    fn curvature_and_turning_on_a_circle_arc() {
        // Quarter circle of radius 80 m (< R_min 100 m): every interior sample too sharp.
        let r = 80.0;
        let n = 90;
        let s: Vec<[f64; 3]> = (0..=n)
            .map(|i| {
                let a = std::f64::consts::FRAC_PI_2 * i as f64 / n as f64;
                [500.0 + r * a.cos(), 500.0 + r * a.sin(), 800.0]
            })
            .collect();
        let c = evaluate(&ridge(), &s, &params());
        assert_eq!(c.j3, 1.0);
        // Menger curvature of three points on a circle is exactly 1/r.
        assert!((menger_curvature(s[0], s[1], s[2]) - 1.0 / r).abs() < 1e-9);
        // Total heading change between the first and last chord: pi/2 - one step.
        let a = std::f64::consts::FRAC_PI_2 * (n - 1) as f64 / n as f64;
        assert!((c.j5 - a / (a + std::f64::consts::PI)).abs() < 1e-9);
        // Length of the chords vs the straight chord S G.
        let chord = 2.0 * r * (std::f64::consts::FRAC_PI_4).sin();
        assert!((c.j4 - (c.length_m - chord) / c.length_m).abs() < 1e-12);
        // The same arc with radius 200 m is gentle enough.
        let s2: Vec<[f64; 3]> = s
            .iter()
            .map(|p| {
                [
                    500.0 + (p[0] - 500.0) * 2.5,
                    500.0 + (p[1] - 500.0) * 2.5,
                    800.0,
                ]
            })
            .collect();
        assert_eq!(evaluate(&ridge(), &s2, &params()).j3, 0.0);
    }

    #[test]
    fn outside_the_dem_and_the_ceiling_count_as_inside() {
        let s = line([-100., 500., 700.], [100., 500., 700.], 40);
        let c = evaluate(&ridge(), &s, &params());
        // x < 0 (samples -100..-5: 20 of them, plus half of the 0 sample's segment... x=0
        // is on the DEM edge and has a height): inside on [-100, 0) -> 100 m of 200 m,
        // minus half of the last 5 m segment: 97.5 m.
        assert!((c.j1 - 97.5 / 200.0).abs() < 1e-9, "{}", c.j1);
        let s = line([100., 500., 1100.], [200., 500., 1100.], 10);
        assert_eq!(evaluate(&ridge(), &s, &params()).j1, 1.0);
    }

    #[test]
    fn a_departure_turn_is_free_only_within_its_radius() {
        // East from S (100, 500) for 200 m, a right-angle corner north at (300, 500),
        // on 300 m, and a second corner east at (300, 800), 360 m from S: at 700 m,
        // clear of the ridge (x 400-600, 600 m high) by more than the 50 m clearance.
        let mut s = line([100., 500., 700.], [300., 500., 700.], 40);
        s.extend(
            line([300., 500., 700.], [300., 800., 700.], 60)
                .into_iter()
                .skip(1),
        );
        s.extend(
            line([300., 800., 700.], [360., 800., 700.], 12)
                .into_iter()
                .skip(1),
        );
        let held = evaluate(&ridge(), &s, &params());
        // Each corner's one sample turns at 5 m / sqrt(2) of radius, far below 100 m.
        assert_eq!(held.j3, 2.0 / (s.len() - 2) as f64);
        let free_first = CostParams {
            turn_free_within_m: 250.0,
            ..params()
        };
        let c = evaluate(&ridge(), &s, &free_first);
        assert_eq!(c.j3, 1.0 / (s.len() - 2) as f64);
        // What is still held is the corner outside the radius, and it is the one named.
        assert_eq!(c.min_radius_xy_m, [300.0, 800.0]);
        let free_both = CostParams {
            turn_free_within_m: 400.0,
            ..params()
        };
        let c = evaluate(&ridge(), &s, &free_both);
        assert_eq!(c.j3, 0.0);
        assert!(c.feasible);
        assert_eq!(c.min_radius_m, f64::INFINITY);
    }

    proptest::proptest! {
        /// The swarm's shortcut turns a curve down only when its fitness is not below
        /// the bound, and otherwise gives `evaluate`'s terms to the bit: curves over
        /// the ridge, into it, off the DEM and above the ceiling, with repeated samples
        /// (chords of no length), tight corners and steep climbs.
        #[test]
        fn evaluate_below_is_evaluate_or_no_better(
            pts in proptest::collection::vec(
                (-100.0f64..1100.0, -100.0f64..1100.0, 0.0f64..1200.0, 0usize..3),
                2..24,
            ),
            margin in proptest::prop_oneof![proptest::strategy::Just(0.0), 5.0f64..40.0],
            climb in proptest::option::of(3.0f64..30.0),
            bound in 0.0f64..1.5,
            near in proptest::option::of(-0.02f64..0.02),
        ) {
            let mut samples = Vec::new();
            for (x, y, z, repeat) in pts {
                for _ in 0..=repeat {
                    samples.push([x, y, z]);
                }
            }
            let p = CostParams {
                lateral_margin_m: margin,
                max_climb_deg: climb,
                max_descent_deg: climb,
                ..params()
            };
            let full = evaluate(&ridge(), &samples, &p);
            // Bounds near the curve's own fitness too, where a wrong shortcut shows.
            let bound = near.map_or(bound, |d| full.fitness + d);
            match evaluate_below(&ridge(), &samples, &p, bound) {
                None => proptest::prop_assert!(full.fitness >= bound, "{full:?} < {bound}"),
                Some(c) => proptest::prop_assert_eq!(c, full),
            }
        }

        /// Feasible curves too (the case the shortcut is for): a gentle climb over the
        /// ridge, bounded just above and just below its own fitness.
        #[test]
        fn evaluate_below_at_a_feasible_curves_own_fitness(
            y0 in 100.0f64..900.0,
            y1 in 100.0f64..900.0,
            z in 660.0f64..900.0,
            n in 3usize..60,
            above in proptest::bool::ANY,
        ) {
            let s = line([50.0, y0, z], [950.0, y1, z], n);
            let full = evaluate(&ridge(), &s, &params());
            proptest::prop_assert!(full.feasible);
            let bound = if above { full.fitness + 1e-12 } else { full.fitness };
            let got = evaluate_below(&ridge(), &s, &params(), bound);
            if above {
                proptest::prop_assert_eq!(got, Some(full));
            } else {
                proptest::prop_assert_eq!(got, None);
            }
        }
    }
}
