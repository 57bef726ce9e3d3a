//! The shipped Rainier mission (`missions/rainier.toml`) as the benchmarks plan it:
//! read by the same spec reader as `mavplan plan`, planned through the same library
//! wiring, so a change to the shipped spec is a change to what is measured.

use std::path::{Path, PathBuf};

use mavplan::cli::spec::{PlanOptions, job_from, parse_spec};
use mavplan::{MissionRequest, Terrain};

fn rainier_spec() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("missions/rainier.toml")
}

fn rainier_job() -> mavplan::cli::spec::Job {
    let path = rainier_spec();
    let text = std::fs::read_to_string(&path).expect("missions/rainier.toml");
    let spec = parse_spec(&text, &path).unwrap_or_else(|e| panic!("rainier spec: {e:?}"));
    job_from(spec, PlanOptions::default()).unwrap_or_else(|e| panic!("rainier spec: {e:?}"))
}

pub fn rainier_dem() -> PathBuf {
    rainier_job().dem
}

pub fn rainier_terrain() -> Terrain {
    Terrain::open(&rainier_dem()).expect("Rainier DEM")
}

pub fn rainier_request() -> MissionRequest {
    rainier_job().request
}
