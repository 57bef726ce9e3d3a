//! The path an autopilot actually flies through a list of waypoints: straight legs,
//! and at each interior waypoint a circular fillet of the turn radius that starts
//! `R tan(θ/2)` before the waypoint and ends as far after it (θ the heading change).
//!
//! Everything is in local metres (x east, y north). Altitudes are either AMSL or
//! above the terrain under the aircraft, and in both cases vary linearly with the
//! distance flown along the waypoint polyline, as autopilots interpolate them.

use serde::Serialize;

/// How the altitudes of a path are measured.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum AltMode {
    /// Metres above mean sea level (the AMSL and home-relative frames).
    Amsl,
    /// Metres above the terrain under the aircraft (the terrain frame).
    Agl,
}

/// One waypoint of a flight path.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PathPoint {
    pub x_m: f64,
    pub y_m: f64,
    /// Altitude in the path's [`AltMode`].
    pub alt_m: f64,
}

/// The fillet at an interior waypoint.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Turn {
    /// Index of the waypoint in the path.
    pub waypoint: usize,
    /// Heading change in degrees (0 = straight on).
    pub angle_deg: f64,
    /// Distance before and after the waypoint at which the arc starts and ends.
    pub tangent_m: f64,
    /// Radius of the arc flown: the turn radius, or less where a vehicle that may turn
    /// tighter does so ([`FlightPath::tightening`]).
    pub radius_m: f64,
    /// Whether the arc fits: it starts after the previous turn ends and ends before
    /// the next one starts.
    pub fits: bool,
}

/// Where a sample lies on the flown path.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase", tag = "on", content = "index")]
pub enum Part {
    /// On the straight part of leg i (from waypoint i to i + 1).
    Leg(usize),
    /// On the turn arc at waypoint i.
    Turn(usize),
    /// On the loiter circle around waypoint i.
    Loiter(usize),
}

/// A sampled point of the flown path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub x_m: f64,
    pub y_m: f64,
    /// Altitude in the path's mode, linear in the polyline distance.
    pub alt_m: f64,
    /// Unit horizontal direction of travel (for lateral margins).
    pub dir: [f64; 2],
    pub part: Part,
}

fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

fn norm(a: [f64; 2]) -> f64 {
    a[0].hypot(a[1])
}

/// The flown path through `points` with turn radius `turn_radius_m`.
#[derive(Debug, Clone)]
pub struct FlightPath {
    pub points: Vec<PathPoint>,
    pub turn_radius_m: f64,
    /// Horizontal length of each leg.
    pub leg_len_m: Vec<f64>,
    /// Polyline distance of each waypoint from the first.
    pub cum_m: Vec<f64>,
    /// The turn at each interior waypoint (index 1..n-1), in order.
    pub turns: Vec<Turn>,
}

impl FlightPath {
    pub fn new(points: Vec<PathPoint>, turn_radius_m: f64) -> FlightPath {
        let n = points.len();
        let mut leg_len_m = Vec::with_capacity(n.saturating_sub(1));
        let mut cum_m = vec![0.0; n];
        for i in 1..n {
            let l = norm(sub(xy(&points[i]), xy(&points[i - 1])));
            leg_len_m.push(l);
            cum_m[i] = cum_m[i - 1] + l;
        }
        let mut turns = Vec::new();
        for i in 1..n.saturating_sub(1) {
            let (Some(u), Some(v)) = (
                unit(sub(xy(&points[i]), xy(&points[i - 1]))),
                unit(sub(xy(&points[i + 1]), xy(&points[i]))),
            ) else {
                // A zero-length leg (a vertical climb, a repeated point) has no heading.
                continue;
            };
            let cos = (u[0] * v[0] + u[1] * v[1]).clamp(-1.0, 1.0);
            let theta = cos.acos();
            let tangent_m = if theta >= std::f64::consts::PI - 1e-9 {
                f64::INFINITY // a full reversal cannot be flown on a fillet
            } else {
                turn_radius_m * (theta / 2.0).tan()
            };
            turns.push(Turn {
                waypoint: i,
                angle_deg: theta.to_degrees(),
                tangent_m,
                radius_m: turn_radius_m,
                fits: true,
            });
        }
        // Fit: each fillet within its two legs, and adjacent fillets not overlapping.
        let tangent_at = |turns: &[Turn], wp: usize| {
            turns
                .iter()
                .find(|t| t.waypoint == wp)
                .map_or(0.0, |t| t.tangent_m)
        };
        let snapshot = turns.clone();
        for t in turns.iter_mut() {
            let i = t.waypoint;
            let before = leg_len_m[i - 1] - tangent_at(&snapshot, i - 1);
            let after = leg_len_m[i] - tangent_at(&snapshot, i + 1);
            t.fits = t.tangent_m.is_finite()
                && t.tangent_m <= before + 1e-9
                && t.tangent_m <= after + 1e-9;
        }
        FlightPath {
            points,
            turn_radius_m,
            leg_len_m,
            cum_m,
            turns,
        }
    }

    /// The path a vehicle that may turn tighter than `turn_radius_m` flies (a
    /// multirotor slows down for a corner instead of overshooting it): a turn whose
    /// fillet does not fit between its legs is flown on the largest arc that does,
    /// sharing a leg evenly with a neighbour that does not fit either; a reversal
    /// stops and turns on the spot. Turns that fit keep the turn radius.
    pub fn tightening(points: Vec<PathPoint>, turn_radius_m: f64) -> FlightPath {
        let mut fp = FlightPath::new(points, turn_radius_m);
        let fixed: Vec<Option<f64>> = fp
            .turns
            .iter()
            .map(|t| t.fits.then_some(t.tangent_m))
            .collect();
        // What a neighbour at waypoint `wp` takes of the leg shared with it: all of its
        // tangent when it fits, half the leg when it does not (both shrink), nothing
        // when there is no turn there.
        let taken = |wp: usize, leg: f64| {
            fp.turns
                .iter()
                .position(|t| t.waypoint == wp)
                .map_or(0.0, |k| fixed[k].unwrap_or(0.5 * leg))
        };
        let mut shrunk = Vec::new();
        for t in fp.turns.iter().filter(|t| !t.fits) {
            let i = t.waypoint;
            let (before, after) = (fp.leg_len_m[i - 1], fp.leg_len_m[i]);
            let room = (before - taken(i - 1, before))
                .min(after - taken(i + 1, after))
                .max(0.0);
            let half = (0.5 * t.angle_deg.to_radians()).tan();
            let (tangent, radius) = if half.is_finite() && half > 1e-9 && t.tangent_m.is_finite() {
                let tangent = t.tangent_m.min(room);
                (tangent, tangent / half)
            } else {
                (0.0, 0.0) // a reversal: stop, turn, go back
            };
            shrunk.push((i, tangent, radius));
        }
        for (i, tangent, radius) in shrunk {
            if let Some(t) = fp.turns.iter_mut().find(|t| t.waypoint == i) {
                t.tangent_m = tangent;
                t.radius_m = radius;
                t.fits = true;
            }
        }
        fp
    }

    /// Total horizontal length of the flown path (legs shortened by the arcs, plus the
    /// arcs), in metres.
    pub fn flown_length_m(&self) -> f64 {
        self.flown_length_by(|_| 1.0)
    }

    /// The length flown along the legs and turns with their climbs and descents:
    /// each leg's straight part at its own slope, each turn's arc at the mean slope of
    /// the legs beside it (altitudes change linearly along the polyline). Meaningful
    /// where the altitudes are AMSL.
    pub fn flown_length_3d_m(&self) -> f64 {
        let dz = |k: usize| self.points[k + 1].alt_m - self.points[k].alt_m;
        let secant = |k: usize| {
            let h = self.leg_len_m[k];
            if h > 0.0 { h.hypot(dz(k)) / h } else { 1.0 }
        };
        // A leg of no length still climbs (a waypoint stacked on another).
        let stacked: f64 = (0..self.leg_len_m.len())
            .filter(|&k| self.leg_len_m[k] <= 0.0)
            .map(|k| dz(k).abs())
            .sum();
        self.flown_length_by(secant) + stacked
    }

    /// The flown length with each leg's horizontal length times `per_leg(k)`, and each
    /// arc's times the mean of its two legs'.
    fn flown_length_by(&self, per_leg: impl Fn(usize) -> f64) -> f64 {
        let mut l: f64 = (0..self.leg_len_m.len())
            .map(|k| self.leg_len_m[k] * per_leg(k))
            .sum();
        for t in &self.turns {
            if t.fits {
                let f = 0.5 * (per_leg(t.waypoint - 1) + per_leg(t.waypoint));
                let theta = t.angle_deg.to_radians();
                l += (t.radius_m * theta - 2.0 * t.tangent_m) * f;
            }
        }
        l
    }

    /// Altitude (path mode) at polyline distance `s_m`, linear between waypoints.
    pub fn alt_at(&self, s_m: f64) -> f64 {
        let n = self.points.len();
        if n == 1 {
            return self.points[0].alt_m;
        }
        let i = match self.cum_m.partition_point(|&c| c <= s_m) {
            0 => 0,
            k => (k - 1).min(n - 2),
        };
        let l = self.leg_len_m[i];
        let f = if l > 0.0 {
            ((s_m - self.cum_m[i]) / l).clamp(0.0, 1.0)
        } else {
            1.0
        };
        self.points[i].alt_m + f * (self.points[i + 1].alt_m - self.points[i].alt_m)
    }

    fn tangent_of(&self, wp: usize) -> f64 {
        self.turns
            .iter()
            .find(|t| t.waypoint == wp && t.fits)
            .map_or(0.0, |t| t.tangent_m)
    }

    /// Samples of the flown path at most `step_m` apart: the straight part of each
    /// leg, then the arc at its end waypoint. A turn that does not fit is sampled as
    /// the sharp corner (its failure is reported separately).
    pub fn samples(&self, step_m: f64) -> Vec<Sample> {
        let mut out = Vec::new();
        let n = self.points.len();
        for i in 0..n.saturating_sub(1) {
            let a = xy(&self.points[i]);
            let b = xy(&self.points[i + 1]);
            let l = self.leg_len_m[i];
            let dir = unit(sub(b, a)).unwrap_or([1.0, 0.0]);
            let s0 = self.tangent_of(i);
            let s1 = l - self.tangent_of(i + 1);
            let span = (s1 - s0).max(0.0);
            let k = (span / step_m).ceil().max(1.0) as usize;
            for j in 0..=k {
                let s = s0 + span * j as f64 / k as f64;
                out.push(Sample {
                    x_m: a[0] + dir[0] * s,
                    y_m: a[1] + dir[1] * s,
                    alt_m: self.alt_at(self.cum_m[i] + s),
                    dir,
                    part: Part::Leg(i),
                });
            }
            if i + 1 < n - 1 {
                self.sample_turn(i + 1, step_m, &mut out);
            }
        }
        if n == 1 {
            out.push(Sample {
                x_m: self.points[0].x_m,
                y_m: self.points[0].y_m,
                alt_m: self.points[0].alt_m,
                dir: [1.0, 0.0],
                part: Part::Leg(0),
            });
        }
        out
    }

    fn sample_turn(&self, wp: usize, step_m: f64, out: &mut Vec<Sample>) {
        let Some(t) = self.turns.iter().find(|t| t.waypoint == wp) else {
            return;
        };
        if !t.fits || t.tangent_m <= 0.0 || t.radius_m <= 0.0 {
            return;
        }
        let w = xy(&self.points[wp]);
        let u = unit(sub(w, xy(&self.points[wp - 1]))).expect("turns have headings");
        let v = unit(sub(xy(&self.points[wp + 1]), w)).expect("turns have headings");
        let left = u[0] * v[1] - u[1] * v[0] > 0.0;
        // Normal from the arc's start towards its centre, on the inside of the turn.
        let nrm = if left { [-u[1], u[0]] } else { [u[1], -u[0]] };
        let r = t.radius_m;
        let t1 = [w[0] - u[0] * t.tangent_m, w[1] - u[1] * t.tangent_m];
        let c = [t1[0] + nrm[0] * r, t1[1] + nrm[1] * r];
        let theta = t.angle_deg.to_radians();
        let k = ((r * theta) / step_m).ceil().max(1.0) as usize;
        let sign = if left { 1.0 } else { -1.0 };
        let s_start = self.cum_m[wp] - t.tangent_m;
        let (z_in, z_out) = (
            self.alt_at(s_start),
            self.alt_at(s_start + 2.0 * t.tangent_m),
        );
        for j in 1..k {
            let f = j as f64 / k as f64;
            let phi = sign * theta * f;
            // Rotate the vector centre -> start by phi.
            let (sn, cs) = phi.sin_cos();
            let rx = -nrm[0] * r;
            let ry = -nrm[1] * r;
            let p = [c[0] + rx * cs - ry * sn, c[1] + rx * sn + ry * cs];
            let (dsn, dcs) = phi.sin_cos();
            let dir = [u[0] * dcs - u[1] * dsn, u[0] * dsn + u[1] * dcs];
            out.push(Sample {
                x_m: p[0],
                y_m: p[1],
                // The arc replaces the polyline from tangent point to tangent point.
                // Its altitude may follow that stretch of the polyline (kinked at the
                // waypoint) or run straight from one tangent point's altitude to the
                // other's, as an autopilot blending the legs flies it; the lower of
                // the two counts. Where a climb levels off at the waypoint the
                // straight one is lower, by up to a tangent's length times half the
                // change of gradient (tujunga-07: 1.7 m at a 60 m clearance, found by
                // the corpus's independent check).
                alt_m: self
                    .alt_at(s_start + 2.0 * t.tangent_m * f)
                    .min(z_in + (z_out - z_in) * f),
                dir,
                part: Part::Turn(wp),
            });
        }
    }
}

fn xy(p: &PathPoint) -> [f64; 2] {
    [p.x_m, p.y_m]
}

fn unit(a: [f64; 2]) -> Option<[f64; 2]> {
    let l = norm(a);
    (l > 1e-9).then(|| [a[0] / l, a[1] / l])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(x: f64, y: f64, alt: f64) -> PathPoint {
        PathPoint {
            x_m: x,
            y_m: y,
            alt_m: alt,
        }
    }

    #[test]
    fn a_turn_arc_is_sampled_at_the_lower_of_the_polyline_and_the_chord() {
        // East 1000 m climbing 100 m, then north 1000 m level, R = 100 m: the 90° fillet
        // starts 100 m before the corner (R tan 45°), where the climb is at 190 m, and
        // ends 100 m after it at 200 m. Halfway round, the polyline is at the corner's
        // 200 m and the chord at 195 m: 195 m counts. Reversed (level, then a climb),
        // the polyline is the lower: 100 m at the corner, against 105 m on the chord.
        let arc_mid = |pts: Vec<PathPoint>| {
            let fp = FlightPath::new(pts, 100.0);
            let arc: Vec<_> = fp
                .samples(0.5)
                .into_iter()
                .filter(|s| s.part == Part::Turn(1))
                .collect();
            // The sample nearest the arc's middle: the point of the arc nearest the
            // corner, R (sqrt 2 - 1) from it.
            arc.into_iter()
                .min_by(|a, b| {
                    let d = |s: &Sample| (s.x_m - 1000.0).hypot(s.y_m);
                    d(a).total_cmp(&d(b))
                })
                .unwrap()
        };
        let m = arc_mid(vec![
            p(0.0, 0.0, 100.0),
            p(1000.0, 0.0, 200.0),
            p(1000.0, 1000.0, 200.0),
        ]);
        assert!((m.alt_m - 195.0).abs() < 0.05, "{}", m.alt_m);
        let m = arc_mid(vec![
            p(0.0, 0.0, 100.0),
            p(1000.0, 0.0, 100.0),
            p(1000.0, 1000.0, 200.0),
        ]);
        assert!((m.alt_m - 100.0).abs() < 0.05, "{}", m.alt_m);
    }

    #[test]
    fn a_multirotor_flies_a_corner_that_does_not_fit_tighter() {
        // East 100 m, then north 40 m, R = 100 m: the 90° fillet needs 100 m of each
        // leg (R tan 45°), the second leg has 40. A fixed wing cannot fly it; a
        // multirotor turns on the largest arc that fits: tangent 40 m, radius 40 m.
        let pts = vec![p(0.0, 0.0, 0.0), p(100.0, 0.0, 0.0), p(100.0, 40.0, 0.0)];
        let fixed = FlightPath::new(pts.clone(), 100.0);
        assert!(!fixed.turns[0].fits);
        let multi = FlightPath::tightening(pts, 100.0);
        let t = multi.turns[0];
        assert!(t.fits);
        assert!(
            (t.tangent_m - 40.0).abs() < 1e-9 && (t.radius_m - 40.0).abs() < 1e-9,
            "{t:?}"
        );
        // Every arc sample is 40 m from the arc's centre (60, 40).
        let arc: Vec<_> = multi
            .samples(1.0)
            .into_iter()
            .filter(|s| s.part == Part::Turn(1))
            .collect();
        assert!(!arc.is_empty());
        for s in arc {
            assert!(((s.x_m - 60.0).hypot(s.y_m - 40.0) - 40.0).abs() < 1e-6);
        }
        // A reversal stops and turns on the spot: nothing cut, nothing sampled as an arc.
        let back = FlightPath::tightening(
            vec![p(0.0, 0.0, 0.0), p(100.0, 0.0, 0.0), p(0.0, 0.0, 0.0)],
            100.0,
        );
        assert!(back.turns[0].fits && back.turns[0].tangent_m == 0.0);
        assert!((back.flown_length_m() - 200.0).abs() < 1e-9);
    }

    #[test]
    fn the_3d_length_adds_each_legs_climb_hand_worked() {
        // East 1000 m level at 0, then north 1000 m climbing 100 m; R = 100 m. The
        // fillet takes 100 m of each leg (R tan 45°) and flies 50π m of arc.
        // Horizontally: 900 + 900 + 50π. In 3-D the second leg's straight part
        // is 900 sqrt(1 + 0.1²) and the arc flies at the mean of the two slopes:
        // 50π (1 + sqrt(1.01)) / 2.
        let fp = FlightPath::new(
            vec![
                p(0.0, 0.0, 0.0),
                p(1000.0, 0.0, 0.0),
                p(1000.0, 1000.0, 100.0),
            ],
            100.0,
        );
        let arc = 50.0 * std::f64::consts::PI;
        let secant = 1.01f64.sqrt();
        assert!((fp.flown_length_m() - (1800.0 + arc)).abs() < 1e-9);
        let expect = 900.0 + 900.0 * secant + arc * (1.0 + secant) / 2.0;
        assert!(
            (fp.flown_length_3d_m() - expect).abs() < 1e-9,
            "{} against {expect}",
            fp.flown_length_3d_m()
        );
        // A stacked waypoint (no horizontal leg) climbs straight up: its height counts.
        let stacked = FlightPath::new(
            vec![p(0.0, 0.0, 0.0), p(300.0, 0.0, 40.0), p(300.0, 0.0, 90.0)],
            100.0,
        );
        let expect = 300.0f64.hypot(40.0) + 50.0;
        assert!((stacked.flown_length_3d_m() - expect).abs() < 1e-9);
    }

    #[test]
    fn right_angle_fillet_hand_worked() {
        // East 1000 m, then north 1000 m, R = 100 m: θ = 90°, tangent = R tan 45° = 100 m.
        // The arc's centre is at (900, 100); every arc point is 100 m from it, and the
        // arc's midpoint is at 45° between the two tangent points.
        let fp = FlightPath::new(
            vec![
                p(0.0, 0.0, 0.0),
                p(1000.0, 0.0, 0.0),
                p(1000.0, 1000.0, 0.0),
            ],
            100.0,
        );
        assert_eq!(fp.turns.len(), 1);
        let t = fp.turns[0];
        assert!((t.angle_deg - 90.0).abs() < 1e-9);
        assert!((t.tangent_m - 100.0).abs() < 1e-9);
        assert!(t.fits);
        let arc: Vec<Sample> = fp
            .samples(5.0)
            .into_iter()
            .filter(|s| s.part == Part::Turn(1))
            .collect();
        assert!(!arc.is_empty());
        for s in &arc {
            let d = (s.x_m - 900.0).hypot(s.y_m - 100.0);
            assert!((d - 100.0).abs() < 1e-6, "{s:?}");
            assert!(s.x_m >= 900.0 - 1e-9 && s.y_m <= 100.0 + 1e-9);
        }
        // Flown length: 2 x 900 straight + quarter circle of 100 m.
        let expect = 1800.0 + std::f64::consts::FRAC_PI_2 * 100.0;
        assert!((fp.flown_length_m() - expect).abs() < 1e-6);
    }

    #[test]
    fn right_turn_arc_lies_on_the_inside() {
        // East then south: a right turn; centre at (900, -100).
        let fp = FlightPath::new(
            vec![
                p(0.0, 0.0, 0.0),
                p(1000.0, 0.0, 0.0),
                p(1000.0, -1000.0, 0.0),
            ],
            100.0,
        );
        for s in fp.samples(5.0).iter().filter(|s| s.part == Part::Turn(1)) {
            assert!(((s.x_m - 900.0).hypot(s.y_m + 100.0) - 100.0).abs() < 1e-6);
        }
    }

    #[test]
    fn hairpin_does_not_fit_and_overlapping_fillets_are_caught() {
        // A 179° reversal at R = 100 m needs a tangent of 100 tan(89.5°) ≈ 11 459 m.
        let fp = FlightPath::new(
            vec![p(0.0, 0.0, 0.0), p(1000.0, 0.0, 0.0), p(0.0, 17.0, 0.0)],
            100.0,
        );
        assert!(!fp.turns[0].fits);
        // Two right angles 150 m apart at R = 100 m: tangents 100 + 100 > 150.
        let fp = FlightPath::new(
            vec![
                p(0.0, 0.0, 0.0),
                p(1000.0, 0.0, 0.0),
                p(1000.0, 150.0, 0.0),
                p(0.0, 150.0, 0.0),
            ],
            100.0,
        );
        assert!(fp.turns.iter().all(|t| !t.fits));
    }

    #[test]
    fn altitude_is_linear_in_polyline_distance() {
        let fp = FlightPath::new(vec![p(0.0, 0.0, 100.0), p(300.0, 400.0, 600.0)], 0.0);
        assert!((fp.alt_at(250.0) - 350.0).abs() < 1e-9);
        let s = fp.samples(10.0);
        assert!(
            s.windows(2)
                .all(|w| (w[1].x_m - w[0].x_m).hypot(w[1].y_m - w[0].y_m) <= 10.0 + 1e-9)
        );
        assert_eq!(s.first().unwrap().alt_m, 100.0);
        assert_eq!(s.last().unwrap().alt_m, 600.0);
    }
}
