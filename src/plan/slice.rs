//! Choosing the skeleton altitudes (slices) for a mission.
//!
//! The lowest altitude at which the start can reach a point through free air (terrain +
//! clearance below it, at the DEM's own cells, 8-connected as the free components are)
//! is the *bottleneck* of the best way there: the highest terrain on the way that rises
//! least. A priority flood from the start (the cell with the lowest terrain next, as in
//! Dijkstra's algorithm with "max" in place of "+") finds it exactly, in one pass that
//! stops when every target cell has been reached: the level of the flood when it reaches
//! a cell is that cell's bottleneck. This is the limit that bisection on connectivity
//! converges to, without the repeated floods.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use crate::terrain::ElevationGrid;

/// Order-preserving key of a finite f32 (for the heap).
fn key(h: f32) -> u32 {
    let b = h.to_bits();
    if b & 0x8000_0000 != 0 {
        !b
    } else {
        b | 0x8000_0000
    }
}

/// For each target (col, row), the lowest terrain height `b` such that the target is
/// reached from `start` through cells no higher than `b` (8-connected, nodata cells are
/// walls); `None` when no such way exists (unknown terrain in between) or a cell is
/// nodata itself. The start's own height counts.
pub fn bottlenecks_m(
    grid: &ElevationGrid,
    start: (usize, usize),
    targets: &[(usize, usize)],
) -> Vec<Option<f64>> {
    bottleneck_paths(grid, start, targets).0
}

/// [`bottlenecks_m`], and the bounding box (col0, row0, col1, row1, inclusive) of the
/// ways the flood found to the targets it reached (with the start and the targets).
pub fn bottleneck_paths(
    grid: &ElevationGrid,
    start: (usize, usize),
    targets: &[(usize, usize)],
) -> (Vec<Option<f64>>, [usize; 4]) {
    let r = &grid.raster;
    let (w, h) = (r.width, r.height);
    let idx = |c: usize, rr: usize| rr * w + c;
    let mut out: Vec<Option<f64>> = vec![None; targets.len()];
    let s = idx(start.0, start.1);
    let mut bbox = [start.0, start.1, start.0, start.1];
    for &(c, rr) in targets {
        bbox = [
            bbox[0].min(c),
            bbox[1].min(rr),
            bbox[2].max(c),
            bbox[3].max(rr),
        ];
    }
    if r.heights_m[s].is_nan() {
        return (out, bbox);
    }
    let mut parent = vec![u32::MAX; w * h];
    let mut want: Vec<usize> = targets.iter().map(|&(c, rr)| idx(c, rr)).collect();
    let mut left = want.len();
    let mut seen = vec![false; w * h];
    let mut heap = BinaryHeap::new();
    seen[s] = true;
    // Key and cell packed in one u64 (key in the high half, so the order is the
    // pair's): half the bytes of a (u32, usize) pair, which is what the flood over a
    // whole DEM spends its time on.
    let pack = |h: f32, i: usize| (u64::from(key(h)) << 32) | i as u64;
    heap.push(Reverse(pack(r.heights_m[s], s)));
    let mut level = f32::NEG_INFINITY;
    // Cells no higher than the level already reached are reached at that level
    // whatever order they are taken in, so they go through a plain queue and only the
    // higher rim through the heap (Barnes et al.'s improved priority-flood): the same
    // bottleneck heights at a fraction of the heap's work.
    let mut low: std::collections::VecDeque<usize> = std::collections::VecDeque::new();
    while let Some(i) = low
        .pop_front()
        .or_else(|| heap.pop().map(|Reverse(p)| (p & 0xFFFF_FFFF) as usize))
    {
        level = level.max(r.heights_m[i]);
        for (k, t) in want.iter_mut().enumerate() {
            if *t == i {
                out[k] = Some(level as f64);
                *t = usize::MAX;
                left -= 1;
            }
        }
        if left == 0 {
            break;
        }
        let (c, rr) = ((i % w) as isize, (i / w) as isize);
        for dr in -1..=1isize {
            for dc in -1..=1isize {
                let (cc, nr) = (c + dc, rr + dr);
                if cc < 0 || nr < 0 || cc >= w as isize || nr >= h as isize {
                    continue;
                }
                let j = nr as usize * w + cc as usize;
                if seen[j] {
                    continue;
                }
                seen[j] = true;
                parent[j] = i as u32;
                let hj = r.heights_m[j];
                if hj <= level {
                    low.push_back(j);
                } else if !hj.is_nan() {
                    heap.push(Reverse(pack(hj, j)));
                }
            }
        }
    }
    for (k, &(c, rr)) in targets.iter().enumerate() {
        if out[k].is_none() {
            continue;
        }
        let mut i = idx(c, rr);
        while i != s {
            let (cc, cr) = (i % w, i / w);
            bbox = [
                bbox[0].min(cc),
                bbox[1].min(cr),
                bbox[2].max(cc),
                bbox[3].max(cr),
            ];
            i = parent[i] as usize;
        }
    }
    (out, bbox)
}

/// Slices above the lowest connecting altitude, up to the ceiling.
pub const SLICES: usize = 4;

/// The skeleton altitudes to try, lowest first: `lowest` (the lowest altitude at which
/// the mission's points are connected) raised by a small margin, so that the passage is
/// more than a cell wide, then evenly up to 3 % of the band below the ceiling. The
/// shortest way round a massif often crosses passes that are open only just under the
/// ceiling (on the corpus, a top slice at 15 % below it made routes up to 1.5x longer
/// than OMPL's); the 3 % left is room for the waypoint step to climb where a straight
/// leg needs more clearance than the curve.
pub fn slice_altitudes_m(lowest_m: f64, ceiling_m: f64) -> Vec<f64> {
    let band = ceiling_m - lowest_m;
    if band <= 0.0 {
        return vec![lowest_m.min(ceiling_m)];
    }
    let lo = lowest_m + 0.1 * band;
    let hi = ceiling_m - 0.03 * band;
    (0..SLICES)
        .map(|i| lo + (hi - lo) * i as f64 / (SLICES - 1) as f64)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_flood_finds_the_lowest_pass() {
        // 5 x 3 cells: a wall in column 2 with heights 900 (north), 500 (middle),
        // 700 (south): from west to east the lowest way crosses at 500; the start
        // itself stands at 100.
        #[rustfmt::skip]
        let z = vec![
            100.0, 100.0, 900.0, 100.0, 100.0,
            100.0, 100.0, 500.0, 100.0, 100.0,
            100.0, 100.0, 700.0, 100.0, 300.0,
        ];
        let g = ElevationGrid::new(0.0, 30.0, 10.0, 5, 3, z);
        let b = bottlenecks_m(&g, (0, 0), &[(4, 0), (1, 2), (4, 2)]);
        assert_eq!(b, vec![Some(500.0), Some(100.0), Some(500.0)]);
    }

    #[test]
    fn nodata_is_a_wall() {
        let z = vec![100.0, f32::NAN, 100.0, 100.0, f32::NAN, 100.0];
        let g = ElevationGrid::new(0.0, 20.0, 10.0, 3, 2, z);
        assert_eq!(bottlenecks_m(&g, (0, 0), &[(2, 1)]), vec![None]);
        assert_eq!(bottlenecks_m(&g, (0, 0), &[(0, 1)]), vec![Some(100.0)]);
    }

    #[test]
    fn slices_span_the_band() {
        let s = slice_altitudes_m(1000.0, 2000.0);
        assert_eq!(s.len(), SLICES);
        assert!((s[0] - 1100.0).abs() < 1e-9);
        assert!((s[SLICES - 1] - 1970.0).abs() < 1e-9);
        assert_eq!(slice_altitudes_m(2000.0, 2000.0), vec![2000.0]);
    }
}
