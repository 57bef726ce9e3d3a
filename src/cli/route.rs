//! `mavplan route`: the planner alone. Takes the same spec and flags as `mavplan plan`
//! (through the same conversion, so both plan the same way) and writes the
//! `.route.json`.

use std::path::PathBuf;

use clap::Args;

use super::plan::{failure, pso_bar};
use super::spec::{PlanOptions, job};
use crate::error::{CliResult, Exit, Failure};
use crate::pipeline::plan_route_on;

#[derive(Debug, Args)]
pub struct RouteArgs {
    /// Mission spec (TOML), as for `mavplan plan`; flags override it.
    pub spec: Option<PathBuf>,
    #[command(flatten)]
    pub opts: PlanOptions,
    /// Output route file (.route.json); written only when a feasible route is found.
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
}

pub fn run(a: RouteArgs) -> CliResult {
    let job = job(a.spec.as_deref(), a.opts)?;
    let terrain = super::plan::open_terrain(&job.dem, false)?;
    let bar = pso_bar();
    let result = plan_route_on(&terrain, &job.request, &|done, total| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    });
    bar.finish_and_clear();
    let (local, route) = result.map_err(failure)?;
    crate::io_util::write_atomic(&a.out, route.to_json().as_bytes())
        .map_err(|e| Failure::msg(Exit::Output, format!("{}: {e}", a.out.display())))?;
    let t = local.times;
    errln!(
        "route: slice {:.0} m AMSL, {} control points, order {}, {:.1} km, J_cost {:.4}, min {:.0} m above ground; \
         {} candidates; free {:.3} s, thinning {:.3} s, graph {:.3} s, candidates {:.3} s, PSO {:.3} s",
        local.skeleton_alt_amsl_m,
        local.control_points_m.len(),
        local.order,
        local.cost.length_m / 1000.0,
        local.cost.j_cost,
        local.cost.min_agl_m,
        local.candidates.len(),
        t.free_s,
        t.thinning_s,
        t.graph_s,
        t.candidates_s,
        t.pso_s
    );
    for n in &local.notes {
        errln!("note: {n}");
    }
    outln!("{}", a.out.display())?;
    Ok(())
}
