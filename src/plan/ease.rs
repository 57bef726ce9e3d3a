//! Repair before refusal, for the one way a safe polyline most often fails: a corner
//! the curve turns (or climbs) too sharply at. A candidate's string-pulled polyline
//! keeps the clearance, but where two of its corners stand closer than their fillets
//! need, the B-spline through the rounded polyline turns tighter than the turn radius
//! there (on rainier-19 a route 12 % shorter than the one flown failed on 0.3 % of its
//! samples). Deb's rule then ranks it behind every feasible way, however long.
//!
//! Easing: at the sharpest sample, the nearest movable vertex is taken out, or moved
//! half way towards the middle of its neighbours (in 3-D, which also eases a slope),
//! or one of its neighbours is taken out; the variant that keeps the curve clear of the
//! terrain and leaves the fewest sharp samples is kept, and the next sharpest sample
//! is eased, a bounded number of rounds. Pure: only the cost is evaluated.

use rayon::prelude::*;

use super::cost::CostTerms;
use super::pso::CurveProblem;

/// Rounds of easing before giving up: each eases one corner.
pub const EASE_ROUNDS: usize = 8;

/// `movable` (the polyline's free vertices, x y z each), whose cost under `problem` is
/// `cost` (the caller has it already), eased until its curve is feasible, with its
/// cost; `None` when the curve fails on anything but its turns and slopes (the
/// clearance, the terrain, the ceiling), or no easing makes it feasible.
pub fn ease_sharp_corners(
    problem: &CurveProblem,
    movable: &[f64],
    cost: CostTerms,
) -> Option<(CostTerms, Vec<f64>)> {
    let mut x = movable.to_vec();
    let mut cost = cost;
    for _ in 0..EASE_ROUNDS {
        if cost.feasible {
            return Some((cost, x));
        }
        if cost.j1 > 0.0 || cost.j2 > 0.0 || x.len() < 3 {
            return None;
        }
        let at = if cost.min_radius_m < problem.cost.turn_radius_m {
            cost.min_radius_xy_m
        } else {
            cost.steepest_xy_m
        };
        let m = nearest_movable(&x, at);
        // Scored in parallel, then chosen in order as before.
        let scored: Vec<(CostTerms, Vec<f64>)> = variants(problem, &x, m)
            .into_par_iter()
            .map(|v| (problem.score(&v), v))
            .collect();
        let best = scored
            .into_iter()
            .filter(|(c, _)| c.j1 == 0.0 && c.j2 == 0.0 && c.j3 < cost.j3)
            .min_by(|a, b| {
                (a.0.j3, a.0.j_cost)
                    .partial_cmp(&(b.0.j3, b.0.j_cost))
                    .unwrap_or(std::cmp::Ordering::Equal)
            })?;
        (cost, x) = best;
    }
    cost.feasible.then_some((cost, x))
}

/// Index (in points) of the movable vertex nearest to `at`, horizontally.
fn nearest_movable(x: &[f64], at: [f64; 2]) -> usize {
    x.chunks_exact(3)
        .enumerate()
        .map(|(i, p)| (i, (p[0] - at[0]).hypot(p[1] - at[1])))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map_or(0, |(i, _)| i)
}

/// The ways of easing the corner at movable vertex `m`: without it, moved half way to
/// the middle of its neighbours, without the one before it, without the one after it.
fn variants(problem: &CurveProblem, x: &[f64], m: usize) -> Vec<Vec<f64>> {
    let n = x.len() / 3;
    let without = |k: usize| -> Vec<f64> {
        x.chunks_exact(3)
            .enumerate()
            .filter(|&(i, _)| i != k)
            .flat_map(|(_, p)| p.iter().copied())
            .collect()
    };
    // Vertices of the whole polyline: S, D, the movable ones, G; movable m is m + 2.
    let v = problem.vertices(x);
    let (prev, next) = (v[m + 1], v[m + 3]);
    let mut moved = x.to_vec();
    for a in 0..3 {
        let mid = 0.5 * (prev[a] + next[a]);
        moved[3 * m + a] += 0.5 * (mid - x[3 * m + a]);
    }
    let mut out = vec![moved];
    if n > 1 {
        out.push(without(m));
        if m > 0 {
            out.push(without(m - 1));
        }
        if m + 1 < n {
            out.push(without(m + 1));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::cost::CostParams;
    use crate::terrain::ElevationGrid;

    /// Flat ground at 0 m, 2 km square, 20 m cells; S, D on the line y = 1000 heading
    /// east, G 1.6 km on; a cubic B-spline on the polyline rounded with 150 m fillets,
    /// checked against a 100 m turn radius.
    fn problem(g: &ElevationGrid) -> CurveProblem<'_> {
        CurveProblem {
            grid: g,
            head: [[200.0, 1000.0, 500.0], [300.0, 1000.0, 500.0]],
            tail: [1800.0, 1000.0, 500.0],
            order: Some(4),
            fillet_m: Some(150.0),
            cost: CostParams {
                clearance_m: 50.0,
                ceiling_amsl_m: 700.0,
                floor_amsl_m: 300.0,
                turn_radius_m: 100.0,
                lateral_margin_m: 0.0,
                w_length: 0.8,
                w_turn: 0.2,
                max_climb_deg: None,
                max_descent_deg: None,
                turn_free_within_m: 0.0,
            },
            sample_step_m: 5.0,
            lo: [0.0, 0.0, 300.0],
            hi: [2000.0, 2000.0, 700.0],
            disturb_m: [100.0, 100.0, 50.0],
        }
    }

    fn flat() -> ElevationGrid {
        ElevationGrid::new(0.0, 2000.0, 20.0, 100, 100, vec![0.0; 100 * 100])
    }

    #[test]
    fn a_jog_too_tight_for_the_turn_radius_is_eased_into_a_feasible_curve() {
        let g = flat();
        let p = problem(&g);
        // A 40 m jog sideways over 40 m, half way along: four corners of 45° within
        // 100 m of one another, where 150 m fillets need R tan(22.5°) = 62 m of leg
        // each side: the fillets cannot fit, and the curve turns far tighter than
        // 100 m there (the cost finds it infeasible on its turns only).
        let jog = vec![
            980.0, 1000.0, 500.0, 1020.0, 1040.0, 500.0, 1060.0, 1040.0, 500.0,
        ];
        let before = p.score(&jog);
        assert!(!before.feasible);
        assert_eq!((before.j1, before.j2), (0.0, 0.0));
        assert!(before.j3 > 0.0 && before.min_radius_m < 100.0);
        let (after, eased) = ease_sharp_corners(&p, &jog, before).expect("the jog can be eased");
        // Feasible, by the cost's own definition, and on a fresh evaluation.
        assert!(after.feasible);
        assert_eq!(p.score(&eased), after);
        assert!(after.min_radius_m >= 100.0);
        // Easing takes corners out or flattens them: never a longer way.
        assert!(after.length_m <= before.length_m);
        assert!(eased.len() < jog.len() || eased != jog);
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(48))]
        /// Whatever polyline it is given over flat ground, easing either hands back a
        /// curve its own cost calls feasible (and a fresh evaluation agrees), with no
        /// more vertices than it was given, or nothing.
        #[test]
        fn an_eased_curve_is_feasible_or_none_is_offered(
            pts in proptest::collection::vec((400.0f64..1600.0, 800.0f64..1200.0, 360.0f64..640.0), 1..6)
        ) {
            let g = flat();
            let p = problem(&g);
            let mut x: Vec<f64> = pts.iter().flat_map(|&(a, b, c)| [a, b, c]).collect();
            // In order along x, as a string-pulled polyline runs.
            let mut chunks: Vec<[f64; 3]> = x.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
            chunks.sort_by(|a, b| a[0].total_cmp(&b[0]));
            x = chunks.iter().flatten().copied().collect();
            if let Some((cost, eased)) = ease_sharp_corners(&p, &x, p.score(&x)) {
                proptest::prop_assert!(cost.feasible);
                proptest::prop_assert_eq!(p.score(&eased), cost);
                proptest::prop_assert!(eased.len() <= x.len());
            }
        }
    }

    #[test]
    fn a_feasible_curve_is_returned_as_it_is() {
        let g = flat();
        let p = problem(&g);
        let straight = vec![1000.0, 1000.0, 500.0];
        let (c, x) = ease_sharp_corners(&p, &straight, p.score(&straight)).expect("feasible");
        assert!(c.feasible);
        assert_eq!(x, straight);
    }

    #[test]
    fn a_curve_that_fails_on_the_terrain_is_not_eased() {
        // A wall 600 m high across x = 1000..1100, which the curve at 500 m runs into:
        // no easing of turns helps (the clearance binds), so none is offered.
        let mut z = vec![0.0f32; 100 * 100];
        for r in 0..100 {
            for c in 50..55 {
                z[r * 100 + c] = 600.0;
            }
        }
        let g = ElevationGrid::new(0.0, 2000.0, 20.0, 100, 100, z);
        let p = problem(&g);
        let jog = vec![
            980.0, 1000.0, 500.0, 1020.0, 1040.0, 500.0, 1060.0, 1040.0, 500.0,
        ];
        let cost = p.score(&jog);
        assert!(cost.j1 > 0.0);
        assert!(ease_sharp_corners(&p, &jog, cost).is_none());
    }
}
