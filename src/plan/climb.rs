//! The climb from the ground that a fixed wing flies before it can follow a path: the
//! planner's cost sees a curve at its slice, and a path whose ground rises faster
//! than the aircraft climbs from the start is flown longer than it is (the mission
//! step circles up to it). [`least_flight_m`] estimates how much longer.

use crate::terrain::Ground;

/// How a fixed wing climbs from the ground, as the mission check holds it (the caller
/// gives the check's rule: the planner does not depend on the mission step).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundClimb {
    /// The steepest climb, degrees.
    pub climb_deg: f64,
    /// The share of the climb gradient at which the height needed above the ground
    /// grows from the launch, up to the clearance (`mission::check`'s
    /// `CLIMB_OUT_CLEARANCE_SHARE`).
    pub clearance_share: f64,
}

/// About the least a fixed wing climbing as `c` says from the ground at the path's
/// first point flies along `path_m` (local x, y, z; only x and y are read): the path's
/// horizontal length, or more where the ground under it rises faster than that climb.
/// To be over a point's ground (with `clearance_m`, once beyond where the climb-out's
/// growing height reaches it) it has flown at least that height over the climb
/// gradient, and from there at least the rest of the path. Points over unknown ground
/// are passed over. A guide, not a bound: the climb-out may join the path a little way
/// along.
pub fn least_flight_m(
    ground: &dyn Ground,
    path_m: &[[f64; 3]],
    c: &GroundClimb,
    clearance_m: f64,
) -> f64 {
    let climb = c.climb_deg.to_radians().tan().max(1e-6);
    let Some(home_m) = path_m
        .first()
        .and_then(|p| ground.elevation_m(p[0], p[1]).ok())
    else {
        return 0.0;
    };
    let full_from_m = ground.cell_m() + clearance_m / (c.clearance_share.max(1e-6) * climb);
    let mut along_m = vec![0.0; path_m.len()];
    for i in 1..path_m.len() {
        let (a, b) = (path_m[i - 1], path_m[i]);
        along_m[i] = along_m[i - 1] + (b[0] - a[0]).hypot(b[1] - a[1]);
    }
    let total_m = along_m.last().copied().unwrap_or(0.0);
    path_m
        .iter()
        .zip(&along_m)
        .filter_map(|(p, &s)| {
            let g = ground.elevation_m(p[0], p[1]).ok()?;
            let need = g + if s >= full_from_m { clearance_m } else { 0.0 };
            Some((need - home_m).max(0.0) / climb + (total_m - s))
        })
        .fold(total_m, f64::max)
}

/// `polyline_m` with points inserted so that none is more than `step_m` from the next
/// (the ground under a long straight piece is read along it).
pub fn densified(polyline_m: &[[f64; 3]], step_m: f64) -> Vec<[f64; 3]> {
    let mut out = Vec::with_capacity(polyline_m.len());
    for w in polyline_m.windows(2) {
        let (a, b) = (w[0], w[1]);
        let n = ((b[0] - a[0]).hypot(b[1] - a[1]) / step_m.max(1e-3))
            .ceil()
            .max(1.0) as usize;
        for j in 0..n {
            let t = j as f64 / n as f64;
            out.push([
                a[0] + t * (b[0] - a[0]),
                a[1] + t * (b[1] - a[1]),
                a[2] + t * (b[2] - a[2]),
            ]);
        }
    }
    out.extend(polyline_m.last().copied());
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::terrain::ElevationGrid;

    const FIXED_WING: GroundClimb = GroundClimb {
        climb_deg: 12.0,
        clearance_share: 0.24,
    };

    /// A plain at 500 m (30 m cells, 9 km square) with a ridge 600 m high over the
    /// columns from 3000 to 4020 m east of the grid's west edge.
    fn ridge() -> ElevationGrid {
        let n = 300;
        let mut z = vec![500.0f32; n * n];
        for row in 0..n {
            for col in 100..134 {
                z[row * n + col] = 1100.0;
            }
        }
        ElevationGrid::new(0.0, 9000.0, 30.0, n, n, z)
    }

    #[test]
    fn a_path_over_a_ridge_it_cannot_climb_to_is_flown_longer_by_the_climb() {
        let g = ridge();
        // East along y = 4500 from x = 1000 to 8000 m. The bilinear ground reaches the
        // ridge's full height at its first pixel's centre, x = 3015 m, 2015 m along:
        // past where the climb-out's height has grown to the 100 m clearance (30 m of
        // launch field + 100 / (0.24 tan 12°) = 1990 m). At 12° the 600 m + 100 m
        // take 700 / tan 12° = 3293 m of climb, then the path's rest from there on.
        let path = densified(&[[1000.0, 4500.0, 0.0], [8000.0, 4500.0, 0.0]], 10.0);
        let l = least_flight_m(&g, &path, &FIXED_WING, 100.0);
        let climb_m = 700.0 / 12f64.to_radians().tan();
        // Within a cell of that point.
        let lo = climb_m + (8000.0 - 3000.0) - 30.0;
        let hi = climb_m + (8000.0 - 3000.0) + 30.0;
        assert!(l > lo && l < hi, "{l} not in {lo}..{hi}");
        // A path over the plain only is flown as long as it is.
        let flat = densified(&[[1000.0, 4500.0, 0.0], [2500.0, 4500.0, 0.0]], 10.0);
        assert!((least_flight_m(&g, &flat, &FIXED_WING, 100.0) - 1500.0).abs() < 1e-6);
    }

    #[test]
    fn densified_keeps_the_ends_and_spaces_the_points() {
        let d = densified(
            &[[0.0, 0.0, 0.0], [100.0, 0.0, 10.0], [100.0, 25.0, 10.0]],
            30.0,
        );
        assert_eq!(d.first(), Some(&[0.0, 0.0, 0.0]));
        assert_eq!(d.last(), Some(&[100.0, 25.0, 10.0]));
        assert!(
            d.windows(2)
                .all(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]) <= 30.0 + 1e-9)
        );
        assert_eq!(d.len(), 4 + 1 + 1);
    }
}
