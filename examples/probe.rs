// Scratch probe (not committed): plan a spec-like mission and print stage times.
use mavplan::Wgs84;
use mavplan::plan::{PlanError, PlanRequest, plan_route};
use mavplan::terrain::Dem;
use std::time::Instant;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let p = |s: &str| {
        let (la, lo) = s.split_once(',').unwrap();
        Wgs84::new(la.parse().unwrap(), lo.parse().unwrap()).unwrap()
    };
    let t = Instant::now();
    let dem = Dem::open(std::path::Path::new(&a[1])).unwrap();
    let (grid, frame) = dem.elevation_grid().unwrap();
    let load = t.elapsed().as_secs_f64();
    let pts = frame.to_local_many(&[p(&a[2]), p(&a[3]), p(&a[4])]).unwrap();
    let num = |i: usize| a[i].parse::<f64>().unwrap();
    let pref = if a[5] == "-" { None } else { Some(num(5)) };
    let (clear, ceil, r) = (num(6), num(7), num(8));
    let lo = grid.raster.min_max_m().unwrap().0 + clear;
    let mut req = PlanRequest::new(
        [pts[0].0, pts[0].1],
        [pts[1].0, pts[1].1],
        [pts[2].0, pts[2].1],
        pref,
        clear,
        ceil,
        pref.map_or(lo, |h| lo.min(h)),
        r,
    );
    req.lateral_margin_m = 30.0 + grid.cell_m();
    req.max_climb_deg = Some(12.0);
    req.max_descent_deg = Some(12.0);
    let t = Instant::now();
    let res = plan_route(&grid, &req);
    let total = t.elapsed().as_secs_f64();
    let (route, err) = match res {
        Ok(r) => (r, None),
        Err(PlanError::NoFeasibleRoute { best, .. }) => (*best, Some("infeasible")),
        Err(e) => {
            println!("load {load:.3} plan {total:.3} ERROR {e}");
            return;
        }
    };
    let s = route.times;
    println!(
        "load {load:.3} plan {total:.3} = slices {:.3} free {:.3} thin {:.3} graph {:.3} cand {:.3} pso {:.3}; {:?} slice {:.0} len {:.0} cps {} ncand {} feas {} jres {:.4} minR {:.0}",
        s.slices_s, s.free_s, s.thinning_s, s.graph_s, s.candidates_s, s.pso_s, err,
        route.skeleton_alt_amsl_m, route.cost.length_m, route.control_points_m.len(),
        route.candidates.len(), route.feasible, route.cost.j_res, route.cost.min_radius_m
    );
    for c in &route.candidates {
        let q = c.cost.min_radius_xy_m;
        println!("    minR at dS {:.0} dG {:.0}", (q[0]-pts[0].0).hypot(q[1]-pts[0].1), (q[0]-pts[2].0).hypot(q[1]-pts[2].1));
        println!("  cand alt {:.0} rank {} feas {} jres {:.4} len {:.0} cps {} minR {:.0} minclear {:.0}", c.skeleton_alt_amsl_m, c.rank, c.cost.feasible, c.cost.j_res, c.cost.length_m, c.control_points_m.len(), c.cost.min_radius_m, c.cost.min_clearance_m);
    }
}
