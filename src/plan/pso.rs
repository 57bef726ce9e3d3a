//! Step 7 of the method: particle swarm optimization with disturbance (eqs. 12–16, 18).
//!
//! A particle is the flattened (x, y, z) of the movable control points (all but S, D and
//! G, which stay fixed). Velocity update (eqs. 12–13, no inertia weight, as in the
//! paper): `v <- v + c1 r1 (Pb − p) + c2 r2 (Gb − p)`, `p <- p + v`, with r1, r2 uniform
//! in [0, 1) per dimension. With probability q per particle and generation the
//! disturbance of eq. 16 replaces that step: `p <- p + e`, `v <- e'`, with e, e' uniform
//! in ±`disturb_m` per axis. Positions are clamped into the search box. Personal and
//! global bests follow eqs. 14–15; the global best is updated once per generation
//! (synchronous PSO), ties keep the earlier particle. All randomness comes from the
//! generator passed in, consumed in a fixed order: same seed, same result.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::bspline::BSpline;
use super::cost::{CostParams, CostTerms, evaluate, evaluate_below};
use crate::terrain::ElevationGrid;

/// PSO settings (paper §4.2 defaults: 10 particles, 30 generations, q = 0.1,
/// c1 = c2 = 0.4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PsoParams {
    pub particles: usize,
    pub generations: usize,
    pub q: f64,
    pub c1: f64,
    pub c2: f64,
    /// Stop after this many generations in a row that do not improve the global
    /// best (None: always run every generation, as the paper does).
    pub patience: Option<usize>,
}

impl Default for PsoParams {
    fn default() -> Self {
        PsoParams {
            particles: 10,
            generations: 30,
            q: 0.1,
            c1: 0.4,
            c2: 0.4,
            patience: None,
        }
    }
}

/// Everything needed to turn a particle into a scored curve.
#[derive(Debug, Clone)]
pub struct CurveProblem<'a> {
    pub grid: &'a ElevationGrid,
    /// S and D (fixed, in this order).
    pub head: [[f64; 3]; 2],
    /// G (fixed).
    pub tail: [f64; 3],
    /// B-spline order K; `None` = number of control points (a Bézier curve).
    pub order: Option<usize>,
    /// When set, S, D, the particle's points and G are the *vertices* of a polyline
    /// whose corners become fillets of this radius (see [`super::shortcut`]); the
    /// B-spline's control points are those of the rounded polyline. `None`: they are
    /// the control points themselves (the paper's curve).
    pub fillet_m: Option<f64>,
    pub cost: CostParams,
    /// Largest chord between curve samples.
    pub sample_step_m: f64,
    /// Search box per axis (x, y, z): lower and upper bounds.
    pub lo: [f64; 3],
    pub hi: [f64; 3],
    /// Half-width of the disturbance per axis.
    pub disturb_m: [f64; 3],
}

impl CurveProblem<'_> {
    /// Control points S, D, movable..., G of a particle.
    pub fn control_points(&self, x: &[f64]) -> Vec<[f64; 3]> {
        let v = self.vertices(x);
        match self.fillet_m {
            Some(r) => super::shortcut::fillet_polygon(&v, r),
            None => v,
        }
    }

    /// S, D, the particle's points, G.
    pub fn vertices(&self, x: &[f64]) -> Vec<[f64; 3]> {
        let mut v = Vec::with_capacity(x.len() / 3 + 3);
        v.extend_from_slice(&self.head);
        v.extend(x.chunks_exact(3).map(|c| [c[0], c[1], c[2]]));
        v.push(self.tail);
        v
    }

    /// The curve of a particle; an order larger than the point count is capped to it.
    pub fn curve(&self, x: &[f64]) -> BSpline {
        let cps = self.control_points(x);
        let k = self.order.unwrap_or(cps.len()).clamp(2, cps.len());
        BSpline::new(cps, k).expect("at least S, D, G and 2 <= K <= points")
    }

    /// Cost of a particle's curve.
    pub fn score(&self, x: &[f64]) -> CostTerms {
        let c = self.curve(x);
        evaluate(self.grid, &c.sample(self.sample_step_m), &self.cost)
    }

    /// [`CurveProblem::score`] when its fitness is below `bound`, else `None` (see
    /// [`evaluate_below`]).
    pub fn score_below(&self, x: &[f64], bound: f64) -> Option<CostTerms> {
        let c = self.curve(x);
        evaluate_below(self.grid, &c.sample(self.sample_step_m), &self.cost, bound)
    }

    fn clamp(&self, x: &mut [f64]) {
        for (i, v) in x.iter_mut().enumerate() {
            let a = i % 3;
            *v = v.clamp(self.lo[a], self.hi[a]);
        }
    }
}

/// The outcome of one swarm.
#[derive(Debug, Clone)]
pub struct PsoResult {
    /// The global best particle (movable control points, flattened).
    pub best: Vec<f64>,
    pub best_cost: CostTerms,
    /// Global best fitness after initialization (index 0) and after each generation.
    pub convergence: Vec<f64>,
}

/// Run the swarm from `initial` positions (each a flattened particle of equal length).
pub fn optimize(
    problem: &CurveProblem<'_>,
    initial: Vec<Vec<f64>>,
    params: &PsoParams,
    rng: &mut ChaCha8Rng,
) -> PsoResult {
    optimize_with_progress(problem, initial, params, rng, &|| {})
}

/// [`optimize`] calling `on_generation` after each generation (for a progress bar; it
/// cannot influence the result).
pub fn optimize_with_progress(
    problem: &CurveProblem<'_>,
    initial: Vec<Vec<f64>>,
    params: &PsoParams,
    rng: &mut ChaCha8Rng,
    on_generation: &(dyn Fn() + Sync),
) -> PsoResult {
    let mut pos = initial;
    for p in &mut pos {
        problem.clamp(p);
    }
    let dim = pos[0].len();
    let mut vel = vec![vec![0.0; dim]; pos.len()];
    let mut pcost: Vec<CostTerms> = pos.par_iter().map(|p| problem.score(p)).collect();
    let mut pbest = pos.clone();
    let mut g = argmin(&pcost);
    let mut gbest = pbest[g].clone();
    let mut gcost = pcost[g];
    let mut convergence = vec![gcost.fitness];
    let mut stalled = 0usize;
    for generation in 0..params.generations {
        if params.patience.is_some_and(|p| stalled >= p) {
            // The rest would only be counted, never run: report them done at once.
            for _ in generation..params.generations {
                on_generation();
            }
            break;
        }
        // Every particle moves first, drawing from the generator in particle order;
        // then all are scored at once. A particle's move reads only its own best and
        // the global best of the last generation, so this is the sequential swarm's
        // result, and the scores (nearly all of the time) share the cores.
        for i in 0..pos.len() {
            if rng.random::<f64>() < params.q {
                for d in 0..dim {
                    let e = problem.disturb_m[d % 3];
                    pos[i][d] += rng.random_range(-1.0..=1.0) * e;
                    vel[i][d] = rng.random_range(-1.0..=1.0) * e;
                }
            } else {
                for d in 0..dim {
                    let r1: f64 = rng.random();
                    let r2: f64 = rng.random();
                    vel[i][d] += params.c1 * r1 * (pbest[i][d] - pos[i][d])
                        + params.c2 * r2 * (gbest[d] - pos[i][d]);
                    pos[i][d] += vel[i][d];
                }
            }
            problem.clamp(&mut pos[i]);
        }
        let scores: Vec<Option<CostTerms>> = pos
            .par_iter()
            .zip(&pcost)
            .map(|(p, best)| problem.score_below(p, best.fitness))
            .collect();
        for (i, c) in scores.into_iter().enumerate() {
            if let Some(c) = c
                && c.fitness < pcost[i].fitness
            {
                pcost[i] = c;
                pbest[i] = pos[i].clone();
            }
        }
        g = argmin(&pcost);
        if pcost[g].fitness < gcost.fitness {
            gcost = pcost[g];
            gbest = pbest[g].clone();
            stalled = 0;
        } else {
            stalled += 1;
        }
        convergence.push(gcost.fitness);
        on_generation();
    }
    PsoResult {
        best: gbest,
        best_cost: gcost,
        convergence,
    }
}

fn argmin(c: &[CostTerms]) -> usize {
    let mut b = 0;
    for (i, x) in c.iter().enumerate() {
        if x.fitness < c[b].fitness {
            b = i;
        }
    }
    b
}

/// Eq. 18: the candidate itself plus `n − 1` copies whose coordinates are scaled about
/// `centre` by independent factors uniform in (0.8, 1.2). Scaling about the mission's
/// centre (x, y) and the floor (z) keeps the spread independent of where the map origin
/// is.
pub fn swarm_around(
    candidate: &[f64],
    n: usize,
    centre: [f64; 3],
    rng: &mut ChaCha8Rng,
) -> Vec<Vec<f64>> {
    let mut out = vec![candidate.to_vec()];
    for _ in 1..n {
        out.push(
            candidate
                .iter()
                .enumerate()
                .map(|(d, &v)| {
                    let f = rng.random_range(0.8..1.2);
                    centre[d % 3] + (v - centre[d % 3]) * f
                })
                .collect(),
        );
    }
    out
}

/// A swarm for fine-tuning a safe candidate: the candidate itself plus `n − 1` copies
/// with every coordinate moved by an offset uniform in ±`spread_m` of its axis. (Eq.
/// 18's factors in (0.8, 1.2) about the mission centre move a point by up to a fifth of
/// its distance from the centre, kilometres on a real mission: right for exploring from
/// the skeleton's rough control points, but it throws away a candidate that is already
/// a safe, short polyline.)
pub fn swarm_near(
    candidate: &[f64],
    n: usize,
    spread_m: [f64; 3],
    rng: &mut ChaCha8Rng,
) -> Vec<Vec<f64>> {
    let mut out = vec![candidate.to_vec()];
    for _ in 1..n {
        out.push(
            candidate
                .iter()
                .enumerate()
                .map(|(d, &v)| v + rng.random_range(-1.0..=1.0) * spread_m[d % 3])
                .collect(),
        );
    }
    out
}

/// Method II: `n` particles of `m` control points uniform in the search box.
pub fn swarm_random(
    problem: &CurveProblem<'_>,
    n: usize,
    m: usize,
    rng: &mut ChaCha8Rng,
) -> Vec<Vec<f64>> {
    (0..n)
        .map(|_| {
            (0..3 * m)
                .map(|d| {
                    let a = d % 3;
                    rng.random_range(problem.lo[a]..=problem.hi[a])
                })
                .collect()
        })
        .collect()
}

/// Method III: `n` particles whose `m` control points lie on the straight line S -> G
/// at sorted uniform fractions.
pub fn swarm_line(
    problem: &CurveProblem<'_>,
    n: usize,
    m: usize,
    rng: &mut ChaCha8Rng,
) -> Vec<Vec<f64>> {
    let s = problem.head[0];
    let g = problem.tail;
    (0..n)
        .map(|_| {
            let mut u: Vec<f64> = (0..m).map(|_| rng.random_range(0.0..1.0)).collect();
            u.sort_by(f64::total_cmp);
            u.iter()
                .flat_map(|&u| (0..3).map(move |a| s[a] + u * (g[a] - s[a])))
                .collect()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn hill() -> ElevationGrid {
        // A round hill of 900 m in a 100 m plain; 20 m cells, 100 x 100.
        let n = 100;
        let h = (0..n * n)
            .map(|i| {
                let (x, y) = (
                    (i % n) as f64 * 20.0 + 10.0,
                    2000.0 - (i / n) as f64 * 20.0 - 10.0,
                );
                let d2 = (x - 1000.0).powi(2) + (y - 1000.0).powi(2);
                (100.0 + 800.0 * (-d2 / (2.0 * 250.0f64.powi(2))).exp()) as f32
            })
            .collect();
        ElevationGrid::new(0.0, 2000.0, 20.0, n, n, h)
    }

    fn problem(g: &ElevationGrid) -> CurveProblem<'_> {
        CurveProblem {
            grid: g,
            head: [[200.0, 1000.0, 500.0], [300.0, 1000.0, 500.0]],
            tail: [1800.0, 1000.0, 500.0],
            order: None,
            fillet_m: None,
            cost: CostParams {
                clearance_m: 50.0,
                ceiling_amsl_m: 700.0,
                floor_amsl_m: 300.0,
                turn_radius_m: 60.0,
                lateral_margin_m: 0.0,
                w_length: 0.8,
                w_turn: 0.2,
                max_climb_deg: None,
                max_descent_deg: None,
                turn_free_within_m: 0.0,
            },
            sample_step_m: 10.0,
            lo: [0.0, 0.0, 300.0],
            hi: [2000.0, 2000.0, 700.0],
            disturb_m: [200.0, 200.0, 50.0],
        }
    }

    #[test]
    fn same_seed_same_result_and_pso_goes_round_the_hill() {
        let g = hill();
        let p = problem(&g);
        // Start on the straight line, right through the hill (infeasible).
        let cand = vec![700.0, 1000.0, 500.0, 1300.0, 1000.0, 500.0];
        assert!(!p.score(&cand).feasible);
        let run = |seed| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let init = swarm_around(&cand, 20, [1000.0, 1000.0, 300.0], &mut rng);
            let params = PsoParams {
                particles: 20,
                generations: 60,
                q: 0.1,
                ..Default::default()
            };
            optimize(&p, init, &params, &mut rng)
        };
        let a = run(7);
        let b = run(7);
        assert_eq!(a.best, b.best);
        assert_eq!(a.convergence, b.convergence);
        // Convergence never gets worse.
        assert!(a.convergence.windows(2).all(|w| w[1] <= w[0]));
        assert!(a.best_cost.feasible, "{:?}", a.best_cost);
        let c = run(8);
        assert_ne!(a.best, c.best);
    }
}
