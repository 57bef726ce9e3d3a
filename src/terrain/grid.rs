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
        self.bilinear_px(u, v)
    }

    /// [`Raster::bilinear`] at continuous pixel coordinates (see [`Raster::to_pixel`]).
    pub fn bilinear_px(&self, u: f64, v: f64) -> Result<f64, NoHeight> {
        if !(u >= 0.0 && v >= 0.0 && u <= exact_f64(self.width) && v <= exact_f64(self.height)) {
            return Err(NoHeight::Outside);
        }
        let (c0, tx) = axis_cell(u, self.width);
        let (r0, ty) = axis_cell(v, self.height);
        let c1 = (c0 + 1).min(self.width - 1);
        let r1 = (r0 + 1).min(self.height - 1);
        let corners = [
            (c0, r0, (1.0 - tx) * (1.0 - ty)),
            (c1, r0, tx * (1.0 - ty)),
            (c0, r1, (1.0 - tx) * ty),
            (c1, r1, tx * ty),
        ];
        let h = |(c, r, _): (usize, usize, f64)| f64::from(self.at(c, r));
        // Known ground all round, nearly always: the four at once, in the order and
        // with the result of the loop below (a weight of 0 adds a signed zero). A NaN
        // anywhere makes the sum NaN, and the loop then decides whether it carries
        // weight.
        let fast = corners[0].2 * h(corners[0])
            + corners[1].2 * h(corners[1])
            + corners[2].2 * h(corners[2])
            + corners[3].2 * h(corners[3]);
        if !fast.is_nan() {
            return Ok(fast);
        }
        let mut acc = 0.0f64;
        for (c, r, w) in corners {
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

    /// The highest point of the bilinear surface over a polygon (CRS coordinates,
    /// even-odd rule; a polygon of no area is its edges), exactly, not sampled.
    ///
    /// Inside one interpolation cell the surface is `a + bx + cy + dxy`, whose Hessian
    /// is never negative definite: it has no maximum inside a region, only on the
    /// region's boundary. The boundary of (polygon ∩ cell) is made of polygon edges,
    /// along which the surface is quadratic between the lines through pixel centres,
    /// and of cell edges, along which it is linear, so its maximum there is a pixel
    /// centre inside the polygon or a point of a polygon edge. So the maximum is the
    /// larger of the pixel centres inside and the exact maxima of the quadratic pieces
    /// of every edge. Unknown ground that carries weight anywhere over the polygon
    /// makes the answer unknown.
    pub fn max_in_polygon(&self, poly: &[(f64, f64)]) -> Result<f64, NoHeight> {
        crate::scratch::with_scratch(poly.len(), (0.0, 0.0), |px| {
            for (p, &(x, y)) in px.iter_mut().zip(poly) {
                *p = self.to_pixel(x, y);
            }
            self.max_in_pixel_polygon(px)
        })
    }

    /// [`Raster::max_in_polygon`] with the corners already in pixel coordinates.
    fn max_in_pixel_polygon(&self, px: &[(f64, f64)]) -> Result<f64, NoHeight> {
        let mut hi = f64::NEG_INFINITY;
        for (k, &a) in px.iter().enumerate() {
            let b = px[(k + 1) % px.len()];
            hi = hi.max(self.max_on_segment_px(a, b)?);
        }
        // Pixel centres inside (all vertices are on the raster, so these are too).
        let (mut umin, mut umax, mut vmin, mut vmax) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for &(u, v) in px {
            (umin, umax, vmin, vmax) = (umin.min(u), umax.max(u), vmin.min(v), vmax.max(v));
        }
        let c_lo = (umin - 0.5).ceil().max(0.0);
        let c_hi = (umax - 0.5).floor().min(self.width as f64 - 1.0);
        let r_lo = (vmin - 0.5).ceil().max(0.0);
        let r_hi = (vmax - 0.5).floor().min(self.height as f64 - 1.0);
        if c_lo <= c_hi && r_lo <= r_hi {
            for r in r_lo as usize..=r_hi as usize {
                for c in c_lo as usize..=c_hi as usize {
                    if inside_even_odd(px, exact_f64(c) + 0.5, exact_f64(r) + 0.5) {
                        let h = self.at(c, r);
                        if h.is_nan() {
                            return Err(NoHeight::NoData);
                        }
                        hi = hi.max(h as f64);
                    }
                }
            }
        }
        Ok(hi)
    }

    /// The exact maximum of the surface along the segment between two pixel positions.
    fn max_on_segment_px(&self, a: (f64, f64), b: (f64, f64)) -> Result<f64, NoHeight> {
        let at = |t: f64| self.bilinear_px(a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1));
        // Where the segment crosses a line through pixel centres (u or v at k + 0.5):
        // between two such crossings it lies in one interpolation cell. The crossings
        // of each axis come in order of t, so the two are merged as they come, 0 and
        // 1 at the ends, in the order a sort of them all gives.
        let mut us = crossings(a.0, b.0).peekable();
        let mut vs = crossings(a.1, b.1).peekable();
        let ts = std::iter::once(0.0)
            .chain(std::iter::from_fn(|| match (us.peek(), vs.peek()) {
                (Some(u), Some(v)) if v.total_cmp(u).is_lt() => vs.next(),
                (Some(_), _) => us.next(),
                (None, _) => vs.next(),
            }))
            .chain(std::iter::once(1.0));
        let mut hi = at(0.0)?;
        // Each piece starts where the last one ended: its value there is read once.
        let mut end: Option<(f64, f64)> = None;
        let mut prev: Option<f64> = None;
        for t1 in ts {
            let Some(t0) = prev.replace(t1) else {
                continue;
            };
            if t1 - t0 < 1e-15 {
                continue;
            }
            let tm = 0.5 * (t0 + t1);
            let f0 = match end {
                Some((t, f)) if t == t0 => f,
                _ => at(t0)?,
            };
            let (fm, f1) = (at(tm)?, at(t1)?);
            end = Some((t1, f1));
            hi = hi.max(f0).max(fm).max(f1);
            // The piece is the quadratic through the three values; a concave one may
            // peak between them.
            let c2 = 2.0 * f0 - 4.0 * fm + 2.0 * f1;
            let c1 = -3.0 * f0 + 4.0 * fm - f1;
            if c2 < 0.0 {
                let s = -c1 / (2.0 * c2);
                if s > 0.0 && s < 1.0 {
                    hi = hi.max(at(t0 + s * (t1 - t0))?);
                }
            }
        }
        Ok(hi)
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

/// Whether (u, v) is inside a polygon by the even-odd rule.
fn inside_even_odd(poly: &[(f64, f64)], u: f64, v: f64) -> bool {
    let mut inside = false;
    let n = poly.len();
    for k in 0..n {
        let (a, b) = (poly[k], poly[(k + 1) % n]);
        if (a.1 > v) != (b.1 > v) && u < a.0 + (v - a.1) / (b.1 - a.1) * (b.0 - a.0) {
            inside = !inside;
        }
    }
    inside
}

/// The parameters t in (0, 1), increasing, at which the coordinate running from `p`
/// (t = 0) to `q` (t = 1) crosses a pixel centre line (k + 0.5); none when it hardly
/// moves.
fn crossings(p: f64, q: f64) -> impl Iterator<Item = f64> {
    let (lo, hi) = (p.min(q), p.max(q));
    let first = (lo - 0.5).ceil();
    // The lines k + 0.5 for k = first, first + 1, ... up to hi (k stays an exact
    // integer).
    let count = if hi - lo >= 1e-12 {
        (0..)
            .take_while(|&i| first + exact_f64(i) + 0.5 <= hi)
            .count()
    } else {
        0
    };
    // Increasing t: from the low end when the coordinate rises, the high end when it
    // falls.
    (0..count)
        .map(move |i| {
            let k = if q > p {
                first + exact_f64(i)
            } else {
                first + exact_f64(count - 1 - i)
            };
            (k + 0.5 - p) / (q - p)
        })
        .filter(|&t| t > 0.0 && t < 1.0)
}

/// The lower interpolation index along one axis and the weight of the next one, for
/// a continuous pixel coordinate `u` in `[0, n]` (centres at half-integers).
#[inline]
fn axis_cell(u: f64, n: usize) -> (usize, f64) {
    if n == 1 {
        return (0, 0.0);
    }
    let f = (u - 0.5).clamp(0.0, exact_f64(n - 1));
    // f >= 0, so truncation is the floor (and no call into libm's floor, which the
    // baseline x86-64 target has no instruction for: this is the planner's hot loop).
    // Through i64, which x86-64 converts in one instruction (u64 takes a branchy
    // sequence each way).
    let i = (f as i64 as usize).min(n - 2);
    (i, f - exact_f64(i))
}

/// A raster index or size as f64, exactly (they are far below 2^53), through i64:
/// one instruction on x86-64 where usize -> f64 takes several.
#[inline]
fn exact_f64(n: usize) -> f64 {
    n as i64 as f64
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
    fn polygon_maximum_hand_worked() {
        let g = grid_2x2();
        let r = &g.raster;
        // The square through the four centres holds the highest centre.
        let sq = [(5.0, 15.0), (15.0, 15.0), (15.0, 5.0), (5.0, 5.0)];
        assert_eq!(r.max_in_polygon(&sq), Ok(400.0));
        // A triangle of three centres: its highest corner.
        assert_eq!(
            r.max_in_polygon(&[(5.0, 15.0), (15.0, 15.0), (5.0, 5.0)]),
            Ok(300.0)
        );
        // A polygon of no area is a segment: along y = 10 the surface runs 200 -> 300.
        assert_eq!(r.max_in_polygon(&[(5.0, 10.0), (15.0, 10.0)]), Ok(300.0));
        // Off the raster is outside; a void under the polygon is unknown.
        assert_eq!(
            r.max_in_polygon(&[(5.0, 10.0), (25.0, 10.0)]),
            Err(NoHeight::Outside)
        );
        let v = ElevationGrid::new(0.0, 20.0, 10.0, 2, 2, vec![100.0, f32::NAN, 300.0, 400.0]);
        assert_eq!(
            v.raster
                .max_in_polygon(&[(6.0, 6.0), (9.0, 6.0), (9.0, 9.0)]),
            Err(NoHeight::NoData)
        );
    }

    #[test]
    fn polygon_maximum_between_samples() {
        // Corners NW 0, NE 100, SW 100, SE 0: along the NW-SE diagonal the surface is
        // 200 s (1 - s), 0 at both centres and 50 midway. From the NW centre to three
        // quarters of the way, the ends read 0 and 37.5 and the piece's midpoint 46.875:
        // only the quadratic's own peak gives the 50 that lies between them.
        let g = ElevationGrid::new(0.0, 20.0, 10.0, 2, 2, vec![0.0, 100.0, 100.0, 0.0]);
        let m = g
            .raster
            .max_in_polygon(&[(5.0, 15.0), (12.5, 7.5)])
            .unwrap();
        assert!((m - 50.0).abs() < 1e-9, "{m}");
    }

    proptest::proptest! {
        /// The exact maximum is the supremum that dense brute-force sampling of the
        /// polygon approaches from below.
        #[test]
        fn polygon_maximum_is_the_sampled_supremum(
            heights in proptest::collection::vec(0.0f32..1000.0, 25),
            tri in proptest::collection::vec((0.2f64..4.8, 0.2f64..4.8), 3),
        ) {
            let g = ElevationGrid::new(0.0, 5.0, 1.0, 5, 5, heights);
            let r = &g.raster;
            let poly: Vec<(f64, f64)> = tri.clone();
            let exact = r.max_in_polygon(&poly).unwrap();
            // Barycentric samples of the triangle, 1/200 apart along each weight.
            let n = 200;
            let mut sampled = f64::NEG_INFINITY;
            for i in 0..=n {
                for j in 0..=(n - i) {
                    let (a, b) = (i as f64 / n as f64, j as f64 / n as f64);
                    let c = 1.0 - a - b;
                    let x = a * tri[0].0 + b * tri[1].0 + c * tri[2].0;
                    let y = a * tri[0].1 + b * tri[1].1 + c * tri[2].1;
                    sampled = sampled.max(r.bilinear(x, y).unwrap());
                }
            }
            proptest::prop_assert!(sampled <= exact + 1e-6, "sampled {sampled} above exact {exact}");
            // Slopes are below 1000 per unit and samples under 0.05 apart.
            proptest::prop_assert!(exact - sampled <= 1000.0 * 0.05, "exact {exact} sampled {sampled}");
        }
    }

    #[test]
    fn containing_pixel_matches_gdal_floor_rule() {
        let g = grid_2x2();
        assert_eq!(g.raster.containing_pixel(9.99, 10.01), Some((0, 0)));
        assert_eq!(g.raster.containing_pixel(10.0, 10.0), Some((1, 1)));
        assert_eq!(g.raster.containing_pixel(20.0, 10.0), None);
    }
}
