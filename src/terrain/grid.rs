//! A north-up raster of terrain heights and its bilinear sampler.
//!
//! The same type holds a DEM in its native CRS (degrees or metres) and the
//! [`ElevationGrid`] the planner works on (metres in a local frame). Heights are
//! metres above mean sea level; unknown terrain (nodata) is NaN and is never
//! reported as a height.

/// Why a position has no terrain height.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum NoHeight {
    #[error("outside the DEM")]
    Outside,
    #[error("unknown terrain (nodata)")]
    NoData,
}

/// A north-up raster: pixel (col, row) covers
/// `[x0 + col*dx, x0 + (col+1)*dx] x [y0 - (row+1)*|dy|, y0 - row*|dy|]`.
/// `x0, y0` is the outer corner of the top-left pixel (GDAL's convention).
#[derive(Debug, Clone, PartialEq)]
pub struct Raster {
    pub x0: f64,
    pub y0: f64,
    /// Pixel width (positive), in CRS units.
    pub dx: f64,
    /// Pixel height (positive; rows run southwards), in CRS units.
    pub dy: f64,
    pub width: usize,
    pub height: usize,
    /// Row-major heights in metres AMSL, NaN where unknown.
    pub heights_m: Vec<f32>,
}

impl Raster {
    /// A raster on a north-up GDAL geotransform (rotation terms zero, rows southwards).
    pub fn from_geotransform(
        gt: &[f64; 6],
        width: usize,
        height: usize,
        heights_m: Vec<f32>,
    ) -> Self {
        Raster {
            x0: gt[0],
            y0: gt[3],
            dx: gt[1],
            dy: -gt[5],
            width,
            height,
            heights_m,
        }
    }

    /// The height stored for pixel (col, row), NaN where unknown.
    #[inline]
    pub fn at(&self, col: usize, row: usize) -> f32 {
        self.heights_m[row * self.width + col]
    }

    /// Continuous pixel coordinates of a CRS position: (0, 0) is the top-left corner,
    /// pixel centres are at half-integers.
    #[inline]
    pub fn to_pixel(&self, x: f64, y: f64) -> (f64, f64) {
        ((x - self.x0) / self.dx, (self.y0 - y) / self.dy)
    }

    /// CRS position of the centre of pixel (col, row).
    #[inline]
    pub fn pixel_centre(&self, col: usize, row: usize) -> (f64, f64) {
        (
            self.x0 + (col as f64 + 0.5) * self.dx,
            self.y0 - (row as f64 + 0.5) * self.dy,
        )
    }

    /// The pixel that contains a CRS position (what `gdallocationinfo` reports).
    pub fn containing_pixel(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        let (u, v) = self.to_pixel(x, y);
        if !(u >= 0.0 && v >= 0.0 && u < self.width as f64 && v < self.height as f64) {
            return None;
        }
        Some((u as usize, v as usize))
    }

    /// Bilinear height between the four nearest pixel centres.
    ///
    /// Any position inside the raster's outer edges has a height; in the outer half
    /// pixel the edge value is held. A neighbour that carries weight and is nodata
    /// makes the result [`NoHeight::NoData`]: unknown terrain is never averaged away.
    pub fn bilinear(&self, x: f64, y: f64) -> Result<f64, NoHeight> {
        let (u, v) = self.to_pixel(x, y);
        if !(u >= 0.0 && v >= 0.0 && u <= self.width as f64 && v <= self.height as f64) {
            return Err(NoHeight::Outside);
        }
        let (c0, tx) = axis_cell(u, self.width);
        let (r0, ty) = axis_cell(v, self.height);
        let c1 = (c0 + 1).min(self.width - 1);
        let r1 = (r0 + 1).min(self.height - 1);
        let mut acc = 0.0f64;
        for (c, r, w) in [
            (c0, r0, (1.0 - tx) * (1.0 - ty)),
            (c1, r0, tx * (1.0 - ty)),
            (c0, r1, (1.0 - tx) * ty),
            (c1, r1, tx * ty),
        ] {
            if w == 0.0 {
                continue;
            }
            let h = self.at(c, r);
            if h.is_nan() {
                return Err(NoHeight::NoData);
            }
            acc += w * h as f64;
        }
        Ok(acc)
    }

    /// Smallest and largest known height, or None when every pixel is nodata.
    pub fn min_max_m(&self) -> Option<(f64, f64)> {
        let mut lo = f32::INFINITY;
        let mut hi = f32::NEG_INFINITY;
        for &h in &self.heights_m {
            if !h.is_nan() {
                lo = lo.min(h);
                hi = hi.max(h);
            }
        }
        (lo <= hi).then_some((lo as f64, hi as f64))
    }

    /// Share of pixels that are nodata, in [0, 1].
    pub fn nodata_fraction(&self) -> f64 {
        let n = self.heights_m.iter().filter(|h| h.is_nan()).count();
        n as f64 / self.heights_m.len().max(1) as f64
    }
}

/// The lower interpolation index along one axis and the weight of the next one, for
/// a continuous pixel coordinate `u` in `[0, n]` (centres at half-integers).
#[inline]
fn axis_cell(u: f64, n: usize) -> (usize, f64) {
    if n == 1 {
        return (0, 0.0);
    }
    let f = (u - 0.5).clamp(0.0, (n - 1) as f64);
    let i = (f.floor() as usize).min(n - 2);
    (i, f - i as f64)
}

/// Terrain heights in a local metric frame (metres east and north in the frame's CRS),
/// the planner's view of the ground.
#[derive(Debug, Clone, PartialEq)]
pub struct ElevationGrid {
    pub raster: Raster,
}

impl ElevationGrid {
    /// A grid of `width x height` cells of `cell_m` metres whose top-left corner is at
    /// `(x0_m, y0_m)`, with heights row-major from the north-west (NaN = unknown).
    pub fn new(
        x0_m: f64,
        y0_m: f64,
        cell_m: f64,
        width: usize,
        height: usize,
        heights_m: Vec<f32>,
    ) -> Self {
        assert_eq!(heights_m.len(), width * height, "grid size mismatch");
        ElevationGrid {
            raster: Raster {
                x0: x0_m,
                y0: y0_m,
                dx: cell_m,
                dy: cell_m,
                width,
                height,
                heights_m,
            },
        }
    }

    /// Bilinear terrain height at local metres (x east, y north).
    #[inline]
    pub fn elevation_m(&self, x_m: f64, y_m: f64) -> Result<f64, NoHeight> {
        self.raster.bilinear(x_m, y_m)
    }

    /// Cell size in metres (the mean of the two axes when they differ).
    pub fn cell_m(&self) -> f64 {
        0.5 * (self.raster.dx + self.raster.dy)
    }

    /// The grid's outer extent in local metres: (min_x, min_y, max_x, max_y).
    pub fn extent_m(&self) -> (f64, f64, f64, f64) {
        let r = &self.raster;
        (
            r.x0,
            r.y0 - r.height as f64 * r.dy,
            r.x0 + r.width as f64 * r.dx,
            r.y0,
        )
    }

    pub fn width(&self) -> usize {
        self.raster.width
    }

    pub fn height(&self) -> usize {
        self.raster.height
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid_2x2() -> ElevationGrid {
        // Cells of 10 m; centres at (5, 15), (15, 15) (north row) and (5, 5), (15, 5).
        ElevationGrid::new(0.0, 20.0, 10.0, 2, 2, vec![100.0, 200.0, 300.0, 400.0])
    }

    #[test]
    fn bilinear_hand_worked() {
        let g = grid_2x2();
        // At the pixel centres the stored values come back exactly.
        assert_eq!(g.elevation_m(5.0, 15.0), Ok(100.0));
        assert_eq!(g.elevation_m(15.0, 5.0), Ok(400.0));
        // Midway between the four centres: the mean.
        assert_eq!(g.elevation_m(10.0, 10.0), Ok(250.0));
        // A quarter of the way east from the NW centre along the north row: 100 + 0.25*100.
        assert_eq!(g.elevation_m(7.5, 15.0), Ok(125.0));
        // In the outer half pixel the edge value is held.
        assert_eq!(g.elevation_m(0.0, 20.0), Ok(100.0));
        assert_eq!(g.elevation_m(-0.1, 10.0), Err(NoHeight::Outside));
        assert_eq!(g.elevation_m(10.0, 20.1), Err(NoHeight::Outside));
    }

    #[test]
    fn nodata_is_never_a_height() {
        let g = ElevationGrid::new(0.0, 20.0, 10.0, 2, 2, vec![100.0, f32::NAN, 300.0, 400.0]);
        assert_eq!(g.elevation_m(10.0, 10.0), Err(NoHeight::NoData));
        // Exactly on a valid centre the nodata neighbour carries no weight.
        assert_eq!(g.elevation_m(5.0, 5.0), Ok(300.0));
        assert_eq!(g.raster.nodata_fraction(), 0.25);
        assert_eq!(g.raster.min_max_m(), Some((100.0, 400.0)));
    }

    #[test]
    fn corridor_sees_a_ridge_beside_the_point() {
        use crate::terrain::Ground;
        // 10 m cells, a one-cell ridge of 500 m in column 5 (x 50..60), flat 100 m
        // elsewhere. Heading north at x = 30, the ridge centre is 25 m to the east.
        let n = 10;
        let mut h = vec![100f32; n * n];
        for r in 0..n {
            h[r * n + 5] = 500.0;
        }
        let g = ElevationGrid::new(0.0, 100.0, 10.0, n, n, h);
        assert_eq!(g.corridor_max_m(30.0, 50.0, [0.0, 1.0], 0.0), Ok(100.0));
        assert_eq!(g.corridor_max_m(30.0, 50.0, [0.0, 1.0], 25.0), Ok(500.0));
        // A corridor reaching off the grid is unknown, never flat ground.
        assert_eq!(
            g.corridor_max_m(5.0, 50.0, [0.0, 1.0], 20.0),
            Err(NoHeight::Outside)
        );
    }

    #[test]
    fn containing_pixel_matches_gdal_floor_rule() {
        let g = grid_2x2();
        assert_eq!(g.raster.containing_pixel(9.99, 10.01), Some((0, 0)));
        assert_eq!(g.raster.containing_pixel(10.0, 10.0), Some((1, 1)));
        assert_eq!(g.raster.containing_pixel(20.0, 10.0), None);
    }
}
