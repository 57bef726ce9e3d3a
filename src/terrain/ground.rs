//! The ground a mission is checked against.
//!
//! The planner works on an [`ElevationGrid`] in a local metric frame. For a DEM in
//! geographic degrees that grid is a bilinear resampling of the DEM, and a bilinear
//! surface sampled and interpolated again runs below the original on every crest (on
//! the shipped SRTM DEMs by up to 9 m). A check made on the resampled grid could so
//! pass a leg that clips a ridge by a few metres. The check therefore asks a
//! [`Ground`], and for a resampled DEM that is a [`SourceGround`]: the DEM's own
//! pixels, bilinear in the DEM's own CRS, exactly what GDAL reads from the file.

use super::TerrainError;
use super::frame::{LocalFrame, Wgs84Transform};
use super::grid::{ElevationGrid, NoHeight, Raster};
use crate::memo::Memo;

/// Terrain heights at local metres (x east, y north): what the check, the waypoint
/// step and the mission builder ask of the ground.
pub trait Ground: Sync {
    /// Terrain height (metres AMSL) at a local position.
    fn elevation_m(&self, x_m: f64, y_m: f64) -> Result<f64, NoHeight>;

    /// The finest pixel side in metres: probes half of it apart miss no pixel.
    fn cell_m(&self) -> f64;

    /// The lowest known height, metres AMSL (None when nothing is known).
    fn lowest_m(&self) -> Option<f64>;

    /// The highest ground over a polygon of local positions, exactly (see
    /// [`Raster::max_in_polygon`]).
    fn highest_in_m(&self, poly_m: &[[f64; 2]]) -> Result<f64, NoHeight>;

    /// The highest ground, exactly, over the rectangle around (x, y) that reaches
    /// `behind_m` back and `ahead_m` forward along the unit horizontal direction `dir`
    /// and `margin_m` either side of it.
    fn highest_beside_m(
        &self,
        x_m: f64,
        y_m: f64,
        dir: [f64; 2],
        (behind_m, ahead_m): (f64, f64),
        margin_m: f64,
    ) -> Result<f64, NoHeight> {
        let (bx, by) = (dir[0] * behind_m, dir[1] * behind_m);
        let (ax, ay) = (dir[0] * ahead_m, dir[1] * ahead_m);
        let (nx, ny) = (-dir[1] * margin_m, dir[0] * margin_m);
        self.highest_in_m(&[
            [x_m - bx - nx, y_m - by - ny],
            [x_m + ax - nx, y_m + ay - ny],
            [x_m + ax + nx, y_m + ay + ny],
            [x_m - bx + nx, y_m - by + ny],
        ])
    }

    /// The highest ground across a corridor of `margin_m` either side of (x, y),
    /// perpendicular to the unit horizontal direction `dir`, probed at most half a
    /// cell apart so that no ridge between two probes is missed. Unknown ground
    /// anywhere in the corridor makes the corridor unknown.
    fn corridor_max_m(
        &self,
        x_m: f64,
        y_m: f64,
        dir: [f64; 2],
        margin_m: f64,
    ) -> Result<f64, NoHeight> {
        let mut hi = f64::NEG_INFINITY;
        for (px, py) in corridor_probes(self.cell_m(), x_m, y_m, dir, margin_m) {
            hi = hi.max(self.elevation_m(px, py)?);
        }
        Ok(hi)
    }

    /// Whether an aircraft at `z_m` over (x, y) clears the corridor's highest ground
    /// by `clearance_m`: `corridor_max_m` is known and `z_m - max >= clearance_m`.
    /// It stops at the first probe that fails, which comes to the same answer
    /// (z - h falls as h rises, rounding included, so the least z - h is z - max).
    fn corridor_clears_m(
        &self,
        x_m: f64,
        y_m: f64,
        dir: [f64; 2],
        margin_m: f64,
        z_m: f64,
        clearance_m: f64,
    ) -> bool {
        corridor_probes(self.cell_m(), x_m, y_m, dir, margin_m)
            .all(|(px, py)| matches!(self.elevation_m(px, py), Ok(h) if z_m - h >= clearance_m))
    }

    /// [`Ground::corridor_max_m`] where the ground at (x, y) itself is already known
    /// (`centre_m`): the same answer, one probe fewer.
    fn corridor_max_around_m(
        &self,
        x_m: f64,
        y_m: f64,
        dir: [f64; 2],
        margin_m: f64,
        centre_m: f64,
    ) -> Result<f64, NoHeight> {
        let mut hi = centre_m;
        for (px, py) in corridor_probes(self.cell_m(), x_m, y_m, dir, margin_m) {
            if (px, py) != (x_m, y_m) {
                hi = hi.max(self.elevation_m(px, py)?);
            }
        }
        Ok(hi)
    }
}

/// The probes of a corridor of `margin_m` either side of (x, y) across the unit
/// direction `dir`, at most half a cell of `cell_m` apart, the centre included.
fn corridor_probes(
    cell_m: f64,
    x_m: f64,
    y_m: f64,
    dir: [f64; 2],
    margin_m: f64,
) -> impl Iterator<Item = (f64, f64)> {
    let (nx, ny) = (-dir[1], dir[0]);
    let k = if margin_m > 0.0 {
        (margin_m / (0.5 * cell_m)).ceil() as i64
    } else {
        0
    };
    (-k..=k).map(move |j| {
        let off = if k == 0 {
            0.0
        } else {
            margin_m * j as f64 / k as f64
        };
        (x_m + nx * off, y_m + ny * off)
    })
}

impl Ground for ElevationGrid {
    #[inline]
    fn elevation_m(&self, x_m: f64, y_m: f64) -> Result<f64, NoHeight> {
        ElevationGrid::elevation_m(self, x_m, y_m)
    }

    fn cell_m(&self) -> f64 {
        self.raster.dx.min(self.raster.dy)
    }

    fn lowest_m(&self) -> Option<f64> {
        self.raster.min_max_m().map(|m| m.0)
    }

    fn highest_in_m(&self, poly_m: &[[f64; 2]]) -> Result<f64, NoHeight> {
        crate::scratch::with_scratch(poly_m.len(), (0.0, 0.0), |poly| {
            for (q, p) in poly.iter_mut().zip(poly_m) {
                *q = (p[0], p[1]);
            }
            self.raster.max_in_polygon(poly)
        })
    }
}

/// Another ground, with its answers over polygons remembered. A bisection on
/// altitudes alone (`waypoints::lower_end`, `cap_by_ramp`) checks the same flown
/// path, at the same horizontal positions, a dozen times: the ground under it, the
/// costly part of a check, is then read once. Answers are the inner ground's, so a
/// check through this one comes to the same verdict.
pub struct MemoGround<'a> {
    inner: &'a dyn Ground,
    /// Polygon corners (their bits) -> the highest ground over them.
    polygons: Memo<Vec<u64>, Result<f64, NoHeight>>,
}

impl<'a> MemoGround<'a> {
    pub fn new(inner: &'a dyn Ground) -> Self {
        MemoGround {
            inner,
            polygons: Memo::default(),
        }
    }
}

impl Ground for MemoGround<'_> {
    fn elevation_m(&self, x_m: f64, y_m: f64) -> Result<f64, NoHeight> {
        self.inner.elevation_m(x_m, y_m)
    }

    fn cell_m(&self) -> f64 {
        self.inner.cell_m()
    }

    fn lowest_m(&self) -> Option<f64> {
        self.inner.lowest_m()
    }

    fn highest_in_m(&self, poly_m: &[[f64; 2]]) -> Result<f64, NoHeight> {
        // Keyed by the exact bits: the same positions computed the same way.
        let key = poly_m.iter().flat_map(|p| [p[0].to_bits(), p[1].to_bits()]);
        self.polygons
            .remembered(key.collect(), || self.inner.highest_in_m(poly_m))
    }
    // `highest_beside_m` and `corridor_max_m` are the trait's own, through the two
    // above: the rectangle beside a probe is remembered as any polygon is.
}

/// How far (metres) an interpolated position may stray from OSR's exact one. A
/// position error moves the height read by at most this times the ground's slope:
/// a centimetre is far below any DEM's own error and any clearance.
pub const LATTICE_TOLERANCE_M: f64 = 0.01;

/// A DEM's own raster in its own CRS, read at local metres.
///
/// Transforming every probe through OSR would cost microseconds each, and a check
/// makes hundreds of thousands. The map from local metres to the DEM's CRS is smooth
/// (a projection's curvature is that of the Earth), so it is transformed exactly by
/// OSR at the nodes of a lattice and interpolated bilinearly between them. The
/// lattice is made finer until the interpolated position of every lattice cell's
/// centre is within [`LATTICE_TOLERANCE_M`] of OSR's, measured when it is built.
pub struct SourceGround {
    raster: Raster,
    lattice: Lattice,
    cell_m: f64,
    lowest_m: Option<f64>,
}

impl std::fmt::Debug for SourceGround {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SourceGround")
            .field("width", &self.raster.width)
            .field("height", &self.raster.height)
            .field("cell_m", &self.cell_m)
            .field("lattice_spacing_m", &self.lattice.spacing_m)
            .field("lattice_error_m", &self.lattice.error_m)
            .finish_non_exhaustive()
    }
}

/// Local metres -> DEM CRS coordinates, exact at the nodes.
struct Lattice {
    x0_m: f64,
    y0_m: f64,
    spacing_m: f64,
    nx: usize,
    ny: usize,
    /// Row-major from (x0, y0) eastwards then northwards: DEM CRS (x, y) of each node.
    nodes: Vec<(f64, f64)>,
    /// The largest position error measured at the cell centres, metres.
    error_m: f64,
}

impl Lattice {
    /// The DEM CRS position of a local position, None outside the lattice.
    #[inline]
    fn map(&self, x_m: f64, y_m: f64) -> Option<(f64, f64)> {
        let u = (x_m - self.x0_m) / self.spacing_m;
        let v = (y_m - self.y0_m) / self.spacing_m;
        let (umax, vmax) = ((self.nx - 1) as f64, (self.ny - 1) as f64);
        if !(u >= 0.0 && v >= 0.0 && u <= umax && v <= vmax) {
            return None;
        }
        let i = (u as usize).min(self.nx - 2);
        let j = (v as usize).min(self.ny - 2);
        let (tx, ty) = (u - i as f64, v - j as f64);
        let n = |i: usize, j: usize| self.nodes[j * self.nx + i];
        let (a, b, c, d) = (n(i, j), n(i + 1, j), n(i, j + 1), n(i + 1, j + 1));
        let w = [
            (1.0 - tx) * (1.0 - ty),
            tx * (1.0 - ty),
            (1.0 - tx) * ty,
            tx * ty,
        ];
        Some((
            w[0] * a.0 + w[1] * b.0 + w[2] * c.0 + w[3] * d.0,
            w[0] * a.1 + w[1] * b.1 + w[2] * c.1 + w[3] * d.1,
        ))
    }
}

impl SourceGround {
    /// The DEM's raster (in the CRS `native` maps WGS84 to) read over the local extent
    /// `(min_x, min_y, max_x, max_y)` of `frame`. `metres_per_unit` converts DEM CRS
    /// offsets near the extent to metres, (x, y): it turns the tolerance into DEM units.
    pub(crate) fn new(
        raster: Raster,
        native: &Wgs84Transform,
        frame: &LocalFrame,
        extent_m: (f64, f64, f64, f64),
        metres_per_unit: [f64; 2],
        cell_m: f64,
    ) -> Result<SourceGround, TerrainError> {
        let (x0, y0, x1, y1) = extent_m;
        let mut spacing_m = 2048.0f64.min((x1 - x0).max(y1 - y0).max(1.0));
        let lattice = loop {
            let l = Self::lattice(native, frame, (x0, y0, x1, y1), spacing_m, metres_per_unit)?;
            if l.error_m <= LATTICE_TOLERANCE_M {
                break l;
            }
            if spacing_m < 16.0 {
                return Err(TerrainError::Warp(format!(
                    "the DEM's CRS cannot be followed within {LATTICE_TOLERANCE_M} m \
                     ({:.3} m off at a {spacing_m} m lattice)",
                    l.error_m
                )));
            }
            spacing_m *= 0.5;
        };
        let lowest_m = raster.min_max_m().map(|m| m.0);
        Ok(SourceGround {
            raster,
            lattice,
            cell_m,
            lowest_m,
        })
    }

    fn lattice(
        native: &Wgs84Transform,
        frame: &LocalFrame,
        (x0, y0, x1, y1): (f64, f64, f64, f64),
        spacing_m: f64,
        metres_per_unit: [f64; 2],
    ) -> Result<Lattice, TerrainError> {
        let nx = (((x1 - x0) / spacing_m).ceil() as usize).max(1) + 1;
        let ny = (((y1 - y0) / spacing_m).ceil() as usize).max(1) + 1;
        let mut local = Vec::with_capacity(nx * ny + (nx - 1) * (ny - 1));
        for j in 0..ny {
            for i in 0..nx {
                local.push((x0 + i as f64 * spacing_m, y0 + j as f64 * spacing_m));
            }
        }
        for j in 0..ny - 1 {
            for i in 0..nx - 1 {
                local.push((
                    x0 + (i as f64 + 0.5) * spacing_m,
                    y0 + (j as f64 + 0.5) * spacing_m,
                ));
            }
        }
        let geo = frame.to_wgs84_many(&local)?;
        let mut exact = native.to_crs_many(&geo)?;
        let centres = exact.split_off(nx * ny);
        let mut l = Lattice {
            x0_m: x0,
            y0_m: y0,
            spacing_m,
            nx,
            ny,
            nodes: exact,
            error_m: 0.0,
        };
        for (&(cx, cy), &(ex, ey)) in local[nx * ny..].iter().zip(&centres) {
            let Some((ax, ay)) = l.map(cx, cy) else {
                continue;
            };
            let err = ((ax - ex) * metres_per_unit[0]).hypot((ay - ey) * metres_per_unit[1]);
            // A NaN (a point OSR cannot place) must not pass as small.
            if err.is_nan() {
                l.error_m = f64::INFINITY;
            } else if err > l.error_m {
                l.error_m = err;
            }
        }
        Ok(l)
    }

    /// The largest interpolation error of the position measured when built, metres.
    pub fn lattice_error_m(&self) -> f64 {
        self.lattice.error_m
    }
}

impl Ground for SourceGround {
    #[inline]
    fn elevation_m(&self, x_m: f64, y_m: f64) -> Result<f64, NoHeight> {
        let (u, v) = self.lattice.map(x_m, y_m).ok_or(NoHeight::Outside)?;
        self.raster.bilinear(u, v)
    }

    fn cell_m(&self) -> f64 {
        self.cell_m
    }

    fn lowest_m(&self) -> Option<f64> {
        self.lowest_m
    }

    /// The polygon's corners go through the lattice; its edges are taken straight in
    /// the DEM's CRS, which over a check's few tens of metres bends from the mapped
    /// edge by far less than the lattice's own centimetre.
    fn highest_in_m(&self, poly_m: &[[f64; 2]]) -> Result<f64, NoHeight> {
        crate::scratch::with_scratch(poly_m.len(), (0.0, 0.0), |poly| {
            for (q, p) in poly.iter_mut().zip(poly_m) {
                *q = self.lattice.map(p[0], p[1]).ok_or(NoHeight::Outside)?;
            }
            self.raster.max_in_polygon(poly)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::terrain::ElevationGrid;
    use proptest::prelude::*;

    fn hills() -> ElevationGrid {
        let n = 40;
        let h = (0..n * n)
            .map(|i| {
                let (c, r) = ((i % n) as f32, (i / n) as f32);
                if i == 7 * n + 9 {
                    f32::NAN
                } else {
                    100.0 + 50.0 * (0.3 * c).sin() * (0.2 * r).cos()
                }
            })
            .collect();
        ElevationGrid::new(0.0, 400.0, 10.0, n, n, h)
    }

    proptest! {
        /// The memo answers what the ground it remembers answers, the first time and
        /// again, unknown and outside ground included.
        #[test]
        fn the_memo_answers_as_the_ground_does(
            x in -20.0f64..420.0, y in -20.0f64..420.0, a in 0.0f64..6.3,
            behind in 0.0f64..40.0, ahead in 0.0f64..40.0, margin in 0.0f64..30.0,
        ) {
            let g = hills();
            let memo = MemoGround::new(&g);
            let dir = [a.cos(), a.sin()];
            let poly = [[x, y], [x + 25.0 * dir[0], y + 25.0 * dir[1]], [x + 5.0, y - 12.0]];
            for _ in 0..2 {
                prop_assert_eq!(memo.highest_in_m(&poly), g.highest_in_m(&poly));
                prop_assert_eq!(
                    memo.highest_beside_m(x, y, dir, (behind, ahead), margin),
                    g.highest_beside_m(x, y, dir, (behind, ahead), margin)
                );
                prop_assert_eq!(memo.elevation_m(x, y), g.elevation_m(x, y));
            }
        }

        /// The two short cuts through a corridor answer as its maximum does: with the
        /// centre's height given, and as a yes or no on clearance (a hole or the
        /// raster's edge in the corridor included; the grid has a nodata cell).
        #[test]
        fn corridor_short_cuts_answer_as_the_maximum_does(
            x in -20.0f64..420.0, y in -20.0f64..420.0, a in 0.0f64..6.3,
            margin in 0.0f64..60.0, z in 0.0f64..250.0, clearance in 0.0f64..80.0,
        ) {
            let g = hills();
            let dir = [a.cos(), a.sin()];
            let max = g.corridor_max_m(x, y, dir, margin);
            if let Ok(centre) = g.elevation_m(x, y) {
                prop_assert_eq!(g.corridor_max_around_m(x, y, dir, margin, centre), max);
            }
            prop_assert_eq!(
                g.corridor_clears_m(x, y, dir, margin, z, clearance),
                matches!(max, Ok(h) if z - h >= clearance)
            );
        }
    }
}
