//! The paper's comparisons (Sun et al. 2011, section 5; docs/method.md §8) on the
//! shipped Rainier mission instead of the paper's simulated terrain:
//!
//! - Methods I (skeleton-initialized swarm), II (random swarm, 4 control points) and
//!   III (swarm on the straight line S -> G): feasible runs, mean and spread of J_cost
//!   over the feasible runs, and generations to converge (the first generation whose
//!   best fitness is within 1e-9 of the run's final best), over `PAPER_RUNS` seeds.
//! - The disturbance probability q (0, 0.1, 0.2, 0.3) with Method I (the paper's
//!   Table 1).
//!
//! Our costs are normalized differently from the paper's, so compare the ratios
//! (I against II and III), the spreads and the feasible rates, not the numbers.
//! `cargo bench --bench paper`; `PAPER_RUNS=N` (default 10), `PAPER_PARTICLES`,
//! `PAPER_GENERATIONS` (default the planning defaults 10 and 30; the paper's
//! comparison setting is 30 and 120).

use std::time::Instant;

use mavplan::pipeline::planner_request;
use mavplan::plan::{Init, PlanRequest, plan_route};

mod common;

fn env_usize(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

struct Stats {
    feasible: usize,
    runs: usize,
    mean: f64,
    std: f64,
    converge_gen: f64,
    seconds: f64,
}

fn run(base: &PlanRequest, grid: &mavplan::terrain::ElevationGrid, runs: usize) -> Stats {
    let mut costs = Vec::new();
    let mut gens = Vec::new();
    let t = Instant::now();
    for seed in 0..runs as u64 {
        let mut req = base.clone();
        req.seed = seed;
        let Ok(r) = plan_route(grid, &req) else {
            continue;
        };
        if !r.feasible {
            continue;
        }
        costs.push(r.cost.j_cost);
        let last = *r.convergence.last().unwrap_or(&f64::NAN);
        let g = r
            .convergence
            .iter()
            .position(|&f| (f - last).abs() <= 1e-9)
            .unwrap_or(0);
        gens.push(g as f64);
    }
    let n = costs.len().max(1) as f64;
    let mean = costs.iter().sum::<f64>() / n;
    let std = (costs.iter().map(|c| (c - mean).powi(2)).sum::<f64>() / n).sqrt();
    Stats {
        feasible: costs.len(),
        runs,
        mean,
        std,
        converge_gen: gens.iter().sum::<f64>() / n,
        seconds: t.elapsed().as_secs_f64(),
    }
}

fn main() {
    let runs = env_usize("PAPER_RUNS", 10);
    let terrain = common::rainier_terrain();
    let grid = &terrain.grid;
    let mut base = planner_request(&terrain, &common::rainier_request()).expect("Rainier request");
    base.particles = env_usize("PAPER_PARTICLES", base.particles);
    base.generations = env_usize("PAPER_GENERATIONS", base.generations);
    // The paper runs every generation; so does its comparison.
    base.patience = None;
    println!(
        "Rainier mission, {runs} seeds, {} particles, {} generations",
        base.particles, base.generations
    );
    println!(
        "{:<28} {:>9} {:>10} {:>9} {:>12} {:>8}",
        "method", "feasible", "mean J", "std J", "converge gen", "time"
    );
    let mut means = Vec::new();
    for (name, init) in [
        ("I   skeleton swarm", Init::Skeleton),
        ("II  random swarm", Init::Random),
        ("III straight-line swarm", Init::Line),
    ] {
        let mut req = base.clone();
        req.init = init;
        let s = run(&req, grid, runs);
        println!(
            "{name:<28} {:>4}/{:<4} {:>10.4} {:>9.4} {:>12.1} {:>7.1}s",
            s.feasible, s.runs, s.mean, s.std, s.converge_gen, s.seconds
        );
        means.push((s.feasible, s.mean));
    }
    if means[0].0 > 0 {
        for (k, name) in [(1, "II"), (2, "III")] {
            if means[k].0 > 0 {
                println!(
                    "mean J_cost ratio I / {name}: {:.3}",
                    means[0].1 / means[k].1
                );
            } else {
                println!("mean J_cost ratio I / {name}: {name} found no feasible route");
            }
        }
    }
    println!("\nMethod I by disturbance probability q (paper Table 1)");
    for q in [0.0, 0.1, 0.2, 0.3] {
        let mut req = base.clone();
        req.q = q;
        let s = run(&req, grid, runs);
        println!(
            "q = {q:.1}: {:>3}/{} feasible, mean J_cost {:.4} (std {:.4}), converged at generation {:.1}",
            s.feasible, s.runs, s.mean, s.std, s.converge_gen
        );
    }
}
