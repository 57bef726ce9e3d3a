//! Step 1 of the method: the free area at the skeleton altitude.
//!
//! By default the mask is at the DEM's own cells: a cell is free when `terrain +
//! clearance < h_s`, so nothing the DEM shows open is closed (coarsening with the
//! maximum of the fine cells closed valleys narrower than a coarse cell). A coarser
//! skeleton cell can still be asked for: the DEM is then resampled *conservatively*, a
//! coarse cell taking the highest of the fine cells it covers, so that a ridge narrower
//! than a coarse cell is never resampled away. A cell that touches a nodata fine cell or
//! reaches past the DEM edge is blocked, because unknown terrain is never assumed low.

use crate::terrain::ElevationGrid;

/// A binary raster aligned with the elevation grid: coarse cell (c, r) covers fine
/// columns `c*factor .. (c+1)*factor` and rows `r*factor .. (r+1)*factor`.
#[derive(Debug, Clone, PartialEq)]
pub struct FreeMask {
    /// Outer corner of the top-left cell, local metres (same origin as the grid).
    pub x0_m: f64,
    pub y0_m: f64,
    /// Coarse cell width and height in metres (`factor` fine cells).
    pub cell_x_m: f64,
    pub cell_y_m: f64,
    /// Fine DEM cells per coarse cell along each axis.
    pub factor: usize,
    pub width: usize,
    pub height: usize,
    /// Row-major from the north-west, 1 = free, 0 = blocked.
    pub cells: Vec<u8>,
}

/// The resampling factor for a requested skeleton cell size: the nearest whole number of
/// DEM cells (at least 1), so coarse cells nest exactly in fine ones. `None` keeps the
/// DEM's own cells (factor 1).
pub fn resample_factor(grid: &ElevationGrid, cell_m: Option<f64>) -> usize {
    match cell_m {
        Some(c) if c.is_finite() && c > 0.0 => ((c / grid.cell_m()).round() as usize).max(1),
        _ => 1,
    }
}

impl FreeMask {
    /// Slice the terrain at `skeleton_alt_amsl_m` with `clearance_m` on a coarse grid of
    /// `factor` x `factor` DEM cells.
    pub fn from_grid(
        grid: &ElevationGrid,
        skeleton_alt_amsl_m: f64,
        clearance_m: f64,
        factor: usize,
    ) -> FreeMask {
        let f = factor.max(1);
        let r = &grid.raster;
        let width = r.width.div_ceil(f);
        let height = r.height.div_ceil(f);
        let mut cells = vec![0u8; width * height];
        for cr in 0..height {
            for cc in 0..width {
                let (c0, r0) = (cc * f, cr * f);
                let (c1, r1) = (c0 + f, r0 + f);
                // A coarse cell reaching past the DEM edge covers unknown ground.
                if c1 > r.width || r1 > r.height {
                    continue;
                }
                let mut hi = f32::NEG_INFINITY;
                let mut unknown = false;
                'scan: for row in r0..r1 {
                    for col in c0..c1 {
                        let h = r.at(col, row);
                        if h.is_nan() {
                            unknown = true;
                            break 'scan;
                        }
                        hi = hi.max(h);
                    }
                }
                if !unknown && (hi as f64) + clearance_m < skeleton_alt_amsl_m {
                    cells[cr * width + cc] = 1;
                }
            }
        }
        FreeMask {
            x0_m: r.x0,
            y0_m: r.y0,
            cell_x_m: r.dx * f as f64,
            cell_y_m: r.dy * f as f64,
            factor: f,
            width,
            height,
            cells,
        }
    }

    /// Block every cell within `r` cells (Chebyshev distance) of a blocked cell or of
    /// the mask's edge: the paper's optional dilation by the "unsafe range". Here it is
    /// the lateral margin: a skeleton pixel then has known ground clear of the slice all
    /// across the corridor the clearance is measured over, so the skeleton's own path
    /// is one the curve can follow. Cells within `r` of a point in `keep` that were free
    /// stay free, so that a point near a valley side keeps its way into the valley.
    pub fn dilate_blocked(&mut self, r: usize, keep: &[(usize, usize)]) {
        if r == 0 {
            return;
        }
        let (w, h) = (self.width, self.height);
        let orig = self.cells.clone();
        // Separable: distance to the nearest blocked cell along rows, then columns
        // (a square structuring element), with the outside counted as blocked.
        let mut rows = vec![0u8; w * h];
        for y in 0..h {
            let line = &orig[y * w..(y + 1) * w];
            let mut last_blocked: isize = -(r as isize) - 1;
            let mut near = vec![false; w];
            for x in 0..w {
                if line[x] == 0 {
                    last_blocked = x as isize;
                }
                near[x] = x as isize - last_blocked <= r as isize || x < r;
            }
            let mut next_blocked: isize = (w + r + 1) as isize;
            for x in (0..w).rev() {
                if line[x] == 0 {
                    next_blocked = x as isize;
                }
                if next_blocked - x as isize <= r as isize || x + r >= w {
                    near[x] = true;
                }
                rows[y * w + x] = (!near[x]) as u8;
            }
        }
        for x in 0..w {
            let mut last_blocked: isize = -(r as isize) - 1;
            let mut near = vec![false; h];
            for y in 0..h {
                if rows[y * w + x] == 0 {
                    last_blocked = y as isize;
                }
                near[y] = y as isize - last_blocked <= r as isize || y < r;
            }
            let mut next_blocked: isize = (h + r + 1) as isize;
            for y in (0..h).rev() {
                if rows[y * w + x] == 0 {
                    next_blocked = y as isize;
                }
                if next_blocked - y as isize <= r as isize || y + r >= h {
                    near[y] = true;
                }
                self.cells[y * w + x] = (!near[y]) as u8;
            }
        }
        for &(c, rr) in keep {
            let (c0, c1) = (c.saturating_sub(r), (c + r).min(w - 1));
            let (r0, r1) = (rr.saturating_sub(r), (rr + r).min(h - 1));
            for y in r0..=r1 {
                for x in c0..=c1 {
                    if orig[y * w + x] == 1 {
                        self.cells[y * w + x] = 1;
                    }
                }
            }
        }
    }

    /// Mean cell size in metres.
    pub fn cell_m(&self) -> f64 {
        0.5 * (self.cell_x_m + self.cell_y_m)
    }

    #[inline]
    pub fn get(&self, col: usize, row: usize) -> u8 {
        self.cells[row * self.width + col]
    }

    /// The cell containing a local position, if inside the mask.
    pub fn cell_of(&self, x_m: f64, y_m: f64) -> Option<(usize, usize)> {
        let u = (x_m - self.x0_m) / self.cell_x_m;
        let v = (self.y0_m - y_m) / self.cell_y_m;
        if !(u >= 0.0 && v >= 0.0 && u < self.width as f64 && v < self.height as f64) {
            return None;
        }
        Some((u as usize, v as usize))
    }

    /// Local metres of a cell centre.
    pub fn centre_m(&self, col: usize, row: usize) -> (f64, f64) {
        (
            self.x0_m + (col as f64 + 0.5) * self.cell_x_m,
            self.y0_m - (row as f64 + 0.5) * self.cell_y_m,
        )
    }

    /// GDAL geotransform of the mask (north-up).
    pub fn geo_transform(&self) -> [f64; 6] {
        [
            self.x0_m,
            self.cell_x_m,
            0.0,
            self.y0_m,
            0.0,
            -self.cell_y_m,
        ]
    }

    /// Number of free cells.
    pub fn free_count(&self) -> usize {
        self.cells.iter().filter(|&&c| c == 1).count()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coarse_cell_takes_max_and_nodata_blocks() {
        // 4 x 4 fine cells of 10 m, factor 2 -> 2 x 2 coarse cells.
        #[rustfmt::skip]
        let h = vec![
            100.0, 100.0, 100.0, 100.0,
            100.0, 180.0, 100.0, 100.0,
            100.0, 100.0, f32::NAN, 100.0,
            100.0, 100.0, 100.0, 100.0,
        ];
        let g = ElevationGrid::new(0.0, 40.0, 10.0, 4, 4, h);
        // h_s = 200, clearance 30: NW coarse cell max 180 + 30 = 210 >= 200 -> blocked.
        let m = FreeMask::from_grid(&g, 200.0, 30.0, 2);
        assert_eq!((m.width, m.height), (2, 2));
        assert_eq!(m.cells, vec![0, 1, 1, 0]);
        assert_eq!(m.cell_x_m, 20.0);
        // Strict inequality: terrain + clearance == h_s is not free.
        let m = FreeMask::from_grid(&g, 130.0, 30.0, 2);
        assert_eq!(m.cells, vec![0, 0, 0, 0]);
    }

    #[test]
    fn dilation_blocks_the_square_around_blocked_cells_and_keeps_the_points() {
        let mut m = FreeMask {
            x0_m: 0.0,
            y0_m: 70.0,
            cell_x_m: 10.0,
            cell_y_m: 10.0,
            factor: 1,
            width: 7,
            height: 7,
            cells: vec![1; 49],
        };
        m.cells[3 * 7 + 3] = 0;
        m.dilate_blocked(1, &[]);
        // The 3 x 3 block around (3, 3) and the one-cell ring at the edge are blocked.
        for y in 0..7 {
            for x in 0..7 {
                let blocked = (2..=4).contains(&x) && (2..=4).contains(&y)
                    || x == 0
                    || y == 0
                    || x == 6
                    || y == 6;
                assert_eq!(m.get(x, y), (!blocked) as u8, "({x}, {y})");
            }
        }
        let mut k = FreeMask {
            cells: vec![1; 49],
            ..m.clone()
        };
        k.cells[3 * 7 + 3] = 0;
        k.dilate_blocked(1, &[(2, 2)]);
        assert_eq!(
            (k.get(2, 2), k.get(1, 1), k.get(3, 3), k.get(4, 4)),
            (1, 1, 0, 0)
        );
    }

    #[test]
    fn partial_edge_cells_are_blocked() {
        let g = ElevationGrid::new(0.0, 30.0, 10.0, 3, 3, vec![0.0; 9]);
        let m = FreeMask::from_grid(&g, 100.0, 10.0, 2);
        assert_eq!((m.width, m.height), (2, 2));
        assert_eq!(m.cells, vec![1, 0, 0, 0]);
        assert_eq!(m.cell_of(5.0, 25.0), Some((0, 0)));
        assert_eq!(m.cell_of(-1.0, 25.0), None);
        assert_eq!(m.centre_m(0, 0), (10.0, 20.0));
    }
}
