//! Step 5 of the method: the paper's clamped B-spline (eqs. 1–4).
//!
//! `n + 1` control points, order `K` (degree `K - 1`; the paper calls K the degree),
//! `2 <= K <= n + 1`. Knot(i) = 0 for i < K, i − K + 1 for K <= i <= n, n − K + 2 for
//! i > n (0 <= i <= n + K): a clamped, uniform knot vector, so the curve starts at P_0,
//! ends at P_n, and is tangent to the control polygon there. K = n + 1 is a Bézier curve.
//! Evaluation uses de Boor's algorithm, which is the Cox–de Boor sum (kept as
//! [`BSpline::basis`] for tests) evaluated stably.

/// Why a B-spline cannot be built.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BSplineError {
    #[error("a B-spline needs at least 2 control points, got {0}")]
    TooFewPoints(usize),
    #[error("order K = {order} must be between 2 and the number of control points ({points})")]
    BadOrder { order: usize, points: usize },
}

/// The paper's knot vector for `points` = n + 1 control points and order `order` = K.
pub fn clamped_knots(points: usize, order: usize) -> Vec<f64> {
    let n = points - 1;
    (0..=n + order)
        .map(|i| {
            if i < order {
                0.0
            } else if i <= n {
                (i + 1 - order) as f64
            } else {
                (n + 2 - order) as f64
            }
        })
        .collect()
}

/// A 3-D clamped B-spline curve.
#[derive(Debug, Clone, PartialEq)]
pub struct BSpline {
    pub order: usize,
    pub control_points: Vec<[f64; 3]>,
    pub knots: Vec<f64>,
}

impl BSpline {
    pub fn new(control_points: Vec<[f64; 3]>, order: usize) -> Result<Self, BSplineError> {
        let m = control_points.len();
        if m < 2 {
            return Err(BSplineError::TooFewPoints(m));
        }
        if order < 2 || order > m {
            return Err(BSplineError::BadOrder { order, points: m });
        }
        Ok(BSpline {
            order,
            knots: clamped_knots(m, order),
            control_points,
        })
    }

    /// The parameter's upper end, `n − K + 2`.
    pub fn t_max(&self) -> f64 {
        (self.control_points.len() + 1 - self.order) as f64
    }

    /// The knot span `s` with Knot(s) <= t < Knot(s + 1), `K − 1 <= s <= n`
    /// (the last span at t = t_max).
    fn span(&self, t: f64) -> usize {
        let n = self.control_points.len() - 1;
        let k = self.order;
        let t = t.clamp(0.0, self.t_max());
        // Interior knots are the integers 1..t_max: the span index follows directly.
        let s = (t as usize) + k - 1; // t >= 0: truncation is the floor
        s.min(n)
    }

    /// C(t) by de Boor's algorithm, t clamped to [0, t_max].
    pub fn eval(&self, t: f64) -> [f64; 3] {
        let t = t.clamp(0.0, self.t_max());
        if self.order == self.control_points.len() {
            return bezier_bernstein(&self.control_points, t);
        }
        let p = self.order - 1;
        let s = self.span(t);
        let kn = &self.knots;
        // The working points on the stack for the orders used (cubic by default):
        // this runs for every sample of every particle.
        crate::scratch::with_scratch(p + 1, [0.0f64; 3], |d| {
            d.copy_from_slice(&self.control_points[s - p..=s]);
            for r in 1..=p {
                for j in (r..=p).rev() {
                    let lo = kn[j + s - p];
                    let hi = kn[j + 1 + s - r];
                    let a = if hi > lo { (t - lo) / (hi - lo) } else { 0.0 };
                    for c in 0..3 {
                        d[j][c] = (1.0 - a) * d[j - 1][c] + a * d[j][c];
                    }
                }
            }
            d[p]
        })
    }

    /// Basis function B_{i,K}(t) by the Cox–de Boor recursion of method.md §5
    /// (0/0 = 0; the last span is closed at t = t_max).
    pub fn basis(&self, i: usize, t: f64) -> f64 {
        basis_rec(&self.knots, i, self.order, t, self.t_max())
    }

    /// Points along the curve no farther apart than `max_step_m` (chord length), from
    /// P_0 to P_n: uniform in t, then bisected where a chord is too long.
    pub fn sample(&self, max_step_m: f64) -> Vec<[f64; 3]> {
        let poly: f64 = self
            .control_points
            .windows(2)
            .map(|w| dist(w[0], w[1]))
            .sum();
        let tm = self.t_max();
        // The curve is never longer than its control polygon.
        let n0 = ((poly / max_step_m).ceil() as usize).clamp(8, 1_000_000);
        let mut out = Vec::with_capacity(n0 + 1);
        let mut prev_t = 0.0;
        let mut prev = self.eval(0.0);
        out.push(prev);
        for i in 1..=n0 {
            let t = tm * i as f64 / n0 as f64;
            let p = self.eval(t);
            self.refine(prev_t, prev, t, p, max_step_m, &mut out, 0);
            prev_t = t;
            prev = p;
        }
        out
    }

    /// Push points after `a` up to and including `b` so that no chord exceeds `step`.
    #[allow(clippy::too_many_arguments)]
    fn refine(
        &self,
        ta: f64,
        a: [f64; 3],
        tb: f64,
        b: [f64; 3],
        step: f64,
        out: &mut Vec<[f64; 3]>,
        depth: u32,
    ) {
        if dist(a, b) <= step || depth > 30 {
            out.push(b);
            return;
        }
        let tm = 0.5 * (ta + tb);
        let m = self.eval(tm);
        self.refine(ta, a, tm, m, step, out, depth + 1);
        self.refine(tm, m, tb, b, step, out, depth + 1);
    }
}

/// A Bézier curve (K = n + 1, t in [0, 1]) as the Bernstein sum
/// `sum C(n, i) t^i (1 − t)^(n − i) P_i`: O(n) per point instead of de Boor's O(n²),
/// which matters because the skeleton candidates have dozens of control points and the
/// swarm evaluates thousands of samples per particle. All terms are positive, so the
/// sum is as accurate as de Casteljau's for the degrees used here.
fn bezier_bernstein(cps: &[[f64; 3]], t: f64) -> [f64; 3] {
    let n = cps.len() - 1;
    if t <= 0.0 {
        return cps[0];
    }
    if t >= 1.0 {
        return cps[n];
    }
    let u = 1.0 - t;
    // (1 − t)^(n − i) for i = n down to 0, built from the right.
    let mut upow = [1.0f64; 64];
    let mut upow_v;
    let upow: &mut [f64] = if n < 64 {
        &mut upow[..=n]
    } else {
        upow_v = vec![1.0; n + 1];
        &mut upow_v
    };
    for k in 1..=n {
        upow[k] = upow[k - 1] * u;
    }
    let mut acc = [0.0; 3];
    let mut binom = 1.0f64;
    let mut tpow = 1.0f64;
    for (i, p) in cps.iter().enumerate() {
        let b = binom * tpow * upow[n - i];
        acc[0] += b * p[0];
        acc[1] += b * p[1];
        acc[2] += b * p[2];
        binom = binom * (n - i) as f64 / (i + 1) as f64;
        tpow *= t;
    }
    acc
}

fn basis_rec(kn: &[f64], i: usize, k: usize, t: f64, t_max: f64) -> f64 {
    if k == 1 {
        let inside = kn[i] <= t && t < kn[i + 1];
        // At t = t_max the last non-empty span is closed on the right.
        let at_end = t == t_max && kn[i] < kn[i + 1] && kn[i + 1] == t_max;
        return if inside || at_end { 1.0 } else { 0.0 };
    }
    let mut v = 0.0;
    let d1 = kn[i + k - 1] - kn[i];
    if d1 != 0.0 {
        v += (t - kn[i]) * basis_rec(kn, i, k - 1, t, t_max) / d1;
    }
    let d2 = kn[i + k] - kn[i + 1];
    if d2 != 0.0 {
        v += (kn[i + k] - t) * basis_rec(kn, i + 1, k - 1, t, t_max) / d2;
    }
    v
}

#[inline]
pub(crate) fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: [f64; 3], b: [f64; 3]) -> bool {
        (0..3).all(|i| (a[i] - b[i]).abs() < 1e-9)
    }

    #[test]
    fn knots_follow_the_paper() {
        // n = 4 (5 points), K = 3: knots i = 0..7: 0,0,0,1,2,3,3,3.
        assert_eq!(clamped_knots(5, 3), vec![0., 0., 0., 1., 2., 3., 3., 3.]);
        // K = n + 1 = 5: Bézier: 0 x5, 1 x5.
        assert_eq!(
            clamped_knots(5, 5),
            vec![0., 0., 0., 0., 0., 1., 1., 1., 1., 1.]
        );
        // K = 2: polyline: 0,0,1,2,3,4,4.
        assert_eq!(clamped_knots(5, 2), vec![0., 0., 1., 2., 3., 4., 4.]);
    }

    #[test]
    fn hand_computed_quadratic() {
        // Three points, K = 3 (a quadratic Bézier): C(1/2) = P0/4 + P1/2 + P2/4.
        let s = BSpline::new(vec![[0., 0., 0.], [2., 4., 0.], [4., 0., 8.]], 3).unwrap();
        assert!(close(s.eval(0.5), [2.0, 2.0, 2.0]));
        // Four points, K = 3, knots 0,0,0,1,2,2,2. At t = 1 (the interior knot) the
        // quadratic B-spline is the midpoint of P1 and P2: B_1 = B_2 = 1/2.
        let s = BSpline::new(
            vec![[0., 0., 0.], [2., 0., 0.], [2., 2., 0.], [0., 2., 4.]],
            3,
        )
        .unwrap();
        assert!(close(s.eval(1.0), [2.0, 1.0, 0.0]));
        assert!((s.basis(1, 1.0) - 0.5).abs() < 1e-12);
        assert!((s.basis(2, 1.0) - 0.5).abs() < 1e-12);
        // At t = 0.5: B_0 = (1 - t)^2 = 1/4, B_1 = t(2 - 3t/2)... by hand:
        // B_{0,3} = (1-t)^2 = 0.25, B_{2,3} = t^2/2 = 0.125, B_{1,3} = 1 - 0.375 = 0.625.
        assert!((s.basis(0, 0.5) - 0.25).abs() < 1e-12);
        assert!((s.basis(2, 0.5) - 0.125).abs() < 1e-12);
        assert!((s.basis(1, 0.5) - 0.625).abs() < 1e-12);
        let want = [0.625 * 2.0 + 0.125 * 2.0, 0.125 * 2.0, 0.0];
        assert!(close(s.eval(0.5), want), "{:?}", s.eval(0.5));
    }

    fn pts(m: usize) -> Vec<[f64; 3]> {
        (0..m)
            .map(|i| {
                let x = i as f64;
                [
                    x * 100.0,
                    (x * 1.7).sin() * 300.0,
                    1000.0 + (x * 0.9).cos() * 50.0,
                ]
            })
            .collect()
    }

    #[test]
    fn partition_of_unity_and_end_points() {
        for m in 2..9 {
            for k in 2..=m {
                let s = BSpline::new(pts(m), k).unwrap();
                for j in 0..=40 {
                    let t = s.t_max() * j as f64 / 40.0;
                    let sum: f64 = (0..m).map(|i| s.basis(i, t)).sum();
                    assert!((sum - 1.0).abs() < 1e-12, "m {m} k {k} t {t}: {sum}");
                    // de Boor equals the Cox–de Boor sum.
                    let mut c = [0.0; 3];
                    for i in 0..m {
                        let b = s.basis(i, t);
                        for d in 0..3 {
                            c[d] += b * s.control_points[i][d];
                        }
                    }
                    assert!(close(c, s.eval(t)), "m {m} k {k} t {t}");
                }
                assert!(close(s.eval(0.0), s.control_points[0]));
                assert!(close(s.eval(s.t_max()), s.control_points[m - 1]));
            }
        }
    }

    fn de_casteljau(p: &[[f64; 3]], u: f64) -> [f64; 3] {
        let mut q = p.to_vec();
        for r in 1..q.len() {
            for i in 0..q.len() - r {
                for d in 0..3 {
                    q[i][d] = (1.0 - u) * q[i][d] + u * q[i + 1][d];
                }
            }
        }
        q[0]
    }

    #[test]
    fn full_order_is_bezier() {
        for m in 2..10 {
            let s = BSpline::new(pts(m), m).unwrap();
            assert_eq!(s.t_max(), 1.0);
            for j in 0..=20 {
                let u = j as f64 / 20.0;
                assert!(close(s.eval(u), de_casteljau(&s.control_points, u)));
            }
        }
    }

    #[test]
    fn samples_are_close_enough_and_end_on_the_end_points() {
        let s = BSpline::new(pts(7), 4).unwrap();
        let samp = s.sample(15.0);
        assert!(close(samp[0], s.control_points[0]));
        assert!(close(*samp.last().unwrap(), s.control_points[6]));
        assert!(samp.windows(2).all(|w| dist(w[0], w[1]) <= 15.0));
    }

    #[test]
    fn bad_orders_are_errors() {
        assert_eq!(BSpline::new(pts(1), 2), Err(BSplineError::TooFewPoints(1)));
        assert!(BSpline::new(pts(3), 4).is_err());
        assert!(BSpline::new(pts(3), 1).is_err());
    }
}
