//! The shipped Rainier mission (`missions/rainier.toml`) as the benchmarks plan it,
//! through the same library wiring as `mavplan plan`.

use std::path::Path;

use mavplan::mission::VehicleKind;
use mavplan::{MissionRequest, Terrain, Wgs84};

pub fn rainier_dem() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("dem/mt_rainier_srtm3_epsg4326.tif")
}

pub fn rainier_terrain() -> Terrain {
    Terrain::open(&rainier_dem()).expect("Rainier DEM")
}

pub fn rainier_request() -> MissionRequest {
    let mut r = MissionRequest::new(
        Wgs84::new(46.99, -121.92).unwrap(),
        Wgs84::new(46.98, -121.90).unwrap(),
        Wgs84::new(46.62, -121.58).unwrap(),
        150.0,
        2900.0,
        VehicleKind::FixedWing,
    );
    r.skeleton_alt_amsl_m = Some(2400.0);
    r.aircraft.turn_radius_m = 400.0;
    r.planner.seed = 1;
    r
}
