//! Stage timings of the planner on the Rainier DEM, and Zhang–Suen with the active set
//! against a full scan on a 3601 x 3601 free mask (the size of a 1" SRTM tile).
//!
//! `cargo bench --bench plan` (a plain harness: one timed run per stage, printed).
//! `MAVPLAN_BENCH_ACTIVE_ONLY=1` skips the slow full scan (for profiling the active set).

use std::time::Instant;

use mavplan::pipeline::{no_progress, plan_mission, plan_route_on};
use mavplan::plan::thinning::{
    full_scan_examinations, zhang_suen_full_scan_fast, zhang_suen_with_stats,
};
use mavplan::terrain::ElevationGrid;

mod common;

fn main() {
    let t = Instant::now();
    let terrain = common::rainier_terrain();
    let grid = &terrain.grid;
    println!(
        "load + warp DEM: {:.3} s ({} x {} cells of {:.1} m)",
        t.elapsed().as_secs_f64(),
        grid.width(),
        grid.height(),
        grid.cell_m()
    );

    let req = common::rainier_request();
    let t = Instant::now();
    let (r, _) = plan_route_on(&terrain, &req, &no_progress).expect("Rainier route");
    let total = t.elapsed().as_secs_f64();
    let s = r.times;
    println!(
        "route Rainier: total {total:.3} s = slices {:.4} + free {:.4} + thinning {:.4} + graph {:.4} + candidates {:.4} + PSO {:.4} s (feasible {}, J_cost {:.4})",
        s.slices_s,
        s.free_s,
        s.thinning_s,
        s.graph_s,
        s.candidates_s,
        s.pso_s,
        r.feasible,
        r.cost.j_cost
    );
    let t = Instant::now();
    let m = plan_mission(&terrain, &req, &no_progress).expect("Rainier mission");
    println!(
        "plan_mission Rainier (route, waypoints, check): {:.3} s; waypoints {:.3} s, check {:.3} s",
        t.elapsed().as_secs_f64(),
        m.times.waypoints_s,
        m.times.check_s
    );

    // A 3601 x 3601 mask: the Rainier terrain resampled (bilinear) onto 3601 x 3601
    // points across its extent and sliced at 1500 m.
    let n = 3601;
    let mask = big_mask(grid, n, 1500.0);
    let free = mask.iter().filter(|&&v| v == 1).count();
    println!(
        "mask {n} x {n}: {:.1} % free",
        100.0 * free as f64 / (n * n) as f64
    );
    let t = Instant::now();
    let (a, st) = zhang_suen_with_stats(&mask, n, n);
    let t_active = t.elapsed().as_secs_f64();
    if std::env::var_os("MAVPLAN_BENCH_ACTIVE_ONLY").is_some() {
        println!("active set {t_active:.3} s, {} examined", st.examined);
        return;
    }
    let t = Instant::now();
    let (b, iters) = zhang_suen_full_scan_fast(&mask, n, n);
    let t_full = t.elapsed().as_secs_f64();
    assert_eq!(a, b, "active set and full scan differ");
    assert_eq!(iters, st.iterations);
    let full_ex = full_scan_examinations(n, n, iters);
    println!(
        "thinning {n}^2: active set {t_active:.3} s, full scan {t_full:.3} s: {:.1}x faster; \
         {iters} iterations, {} vs {full_ex} pixel examinations ({:.1}x fewer); same output: yes",
        t_full / t_active,
        st.examined,
        full_ex as f64 / st.examined as f64
    );
}

fn big_mask(grid: &ElevationGrid, n: usize, alt_m: f64) -> Vec<u8> {
    let (x0, y0, x1, y1) = grid.extent_m();
    let mut m = vec![0u8; n * n];
    for r in 0..n {
        let y = y1 - (r as f64 + 0.5) * (y1 - y0) / n as f64;
        for c in 0..n {
            let x = x0 + (c as f64 + 0.5) * (x1 - x0) / n as f64;
            if let Ok(h) = grid.elevation_m(x, y)
                && h < alt_m
            {
                m[r * n + c] = 1;
            }
        }
    }
    m
}
