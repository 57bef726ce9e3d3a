//! The skeleton on the map: the Zhang–Suen skeleton of the free area at the route's
//! slice, as the planner's candidate step makes it (the free mask at the slice with
//! the clearance, on the planner's skeleton cells, its blocked cells grown by the
//! planner's corridor, then thinned), over the map's view only.

use crate::plan::PlanRequest;
use crate::plan::free::{FreeMask, resample_factor};
use crate::plan::thinning::zhang_suen;
use crate::terrain::{ElevationGrid, Raster};

/// The skeleton at `alt_amsl_m` as segments between neighbouring skeleton cells
/// (local metres), for the part of `grid` under `view_m` (min x, min y, max x, max y).
///
/// The grid is cropped to the view widened by a quarter of its size each way, so the
/// crop's edge (which the mask treats as blocked) bends the skeleton only outside the
/// view; the crop starts on the planner's coarse cells, so the cells are the planner's.
pub fn skeleton_segments(
    grid: &ElevationGrid,
    req: &PlanRequest,
    alt_amsl_m: f64,
    view_m: (f64, f64, f64, f64),
) -> Vec<[[f64; 2]; 2]> {
    let factor = resample_factor(grid, req.cell_m);
    let Some(crop) = crop(grid, view_m, factor) else {
        return Vec::new();
    };
    let mut mask = FreeMask::from_grid(&crop, alt_amsl_m, req.clearance_m, factor);
    // As the planner's slice step: blocked cells grown by the corridor (half a cell
    // more than the margin), the defined points keeping their way into the free area.
    let r = (req.lateral_margin_m / mask.cell_m() + 0.5).ceil() as usize;
    let keep: Vec<(usize, usize)> = [req.start_m, req.direction_m, req.goal_m]
        .iter()
        .filter_map(|p| mask.cell_of(p[0], p[1]))
        .collect();
    mask.dilate_blocked(r, &keep);
    let skel = zhang_suen(&mask.cells, mask.width, mask.height);
    let (w, h) = (mask.width, mask.height);
    let on = |c: usize, r: usize| skel[r * w + c] == 1;
    let mut segments = Vec::new();
    for r in 0..h {
        for c in 0..w {
            if !on(c, r) {
                continue;
            }
            let a = mask.centre_m(c, r);
            // Each 8-neighbour pair once: east, south-west, south, south-east.
            let ahead = [
                (c + 1 < w).then(|| (c + 1, r)),
                (c > 0 && r + 1 < h).then(|| (c - 1, r + 1)),
                (r + 1 < h).then(|| (c, r + 1)),
                (c + 1 < w && r + 1 < h).then(|| (c + 1, r + 1)),
            ];
            for (nc, nr) in ahead.into_iter().flatten() {
                if on(nc, nr) {
                    let b = mask.centre_m(nc, nr);
                    segments.push([[a.0, a.1], [b.0, b.1]]);
                }
            }
        }
    }
    segments
}

/// The cells of `grid` under the view widened by a quarter each way, starting on a
/// multiple of `factor` cells; `None` when the view misses the grid.
fn crop(
    grid: &ElevationGrid,
    view_m: (f64, f64, f64, f64),
    factor: usize,
) -> Option<ElevationGrid> {
    let r = &grid.raster;
    let (x0, y0, x1, y1) = view_m;
    let (pad_x, pad_y) = (0.25 * (x1 - x0), 0.25 * (y1 - y0));
    let col = |x: f64| ((x - r.x0) / r.dx).floor();
    let row = |y: f64| ((r.y0 - y) / r.dy).floor();
    let (c0, c1) = (
        col(x0 - pad_x).max(0.0),
        col(x1 + pad_x).min(r.width as f64 - 1.0),
    );
    let (r0, r1) = (
        row(y1 + pad_y).max(0.0),
        row(y0 - pad_y).min(r.height as f64 - 1.0),
    );
    if !(c0 <= c1 && r0 <= r1) {
        return None;
    }
    let f = factor.max(1);
    let (c0, r0) = ((c0 as usize) / f * f, (r0 as usize) / f * f);
    let (c1, r1) = (c1 as usize, r1 as usize);
    let (cw, ch) = (c1 - c0 + 1, r1 - r0 + 1);
    let mut heights_m = Vec::with_capacity(cw * ch);
    for row in r0..=r1 {
        heights_m.extend_from_slice(&r.heights_m[row * r.width + c0..=row * r.width + c1]);
    }
    Some(ElevationGrid {
        raster: Raster {
            x0: r.x0 + c0 as f64 * r.dx,
            y0: r.y0 - r0 as f64 * r.dy,
            dx: r.dx,
            dy: r.dy,
            width: cw,
            height: ch,
            heights_m,
        },
    })
}
