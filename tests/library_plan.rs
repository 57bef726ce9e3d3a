//! The main job through the library alone (no CLI types): plan, check, write.

use mavplan::mission::VehicleKind;
use mavplan::pipeline::{
    ErrorKind, MissionError, RequestError, no_progress, plan_route_on, write_mission_files,
};
use mavplan::terrain::Dem;
use mavplan::{MissionRequest, Terrain, Wgs84, plan_mission};

const RAINIER: &str = "dem/mt_rainier_srtm3_epsg4326.tif";

fn p(s: &str) -> Wgs84 {
    s.parse().unwrap()
}

fn rainier() -> MissionRequest {
    let mut r = MissionRequest::new(
        p("46.99,-121.92"),
        p("47.000,-121.935"),
        p("46.62,-121.58"),
        150.0,
        2900.0,
        VehicleKind::FixedWing,
    );
    r.skeleton_alt_amsl_m = Some(2400.0);
    r.aircraft.turn_radius_m = 400.0;
    r.planner.seed = 1;
    r
}

#[test]
fn rainier_plans_through_the_library_and_its_waypoints_clear_the_dem() {
    let t = Terrain::open(RAINIER.as_ref()).unwrap();
    let req = rainier();
    let planned = plan_mission(&t, &req, &no_progress).unwrap();
    assert!(planned.check.ok(), "{:?}", planned.check.problems);
    // Independent of the grid the check used: GDAL's own bilinear sample of the source
    // DEM (geographic, not the warped grid) under every positional item keeps the
    // clearance at the item's altitude, less a DEM cell's worth of interpolation.
    let dem = Dem::open(RAINIER.as_ref()).unwrap();
    let home = planned.mission.home.unwrap();
    let mut seen = 0;
    for it in planned.mission.items.iter().filter(|i| i.is_positional()) {
        let ground = dem
            .sample(Wgs84::new(it.lat_deg(), it.lon_deg()).unwrap())
            .unwrap()
            .unwrap();
        let alt_amsl = home.alt_amsl_m + f64::from(it.alt_m);
        if it.command == mavplan::mission::cmd::NAV_TAKEOFF {
            continue; // climbs from the ground at the start
        }
        assert!(
            alt_amsl - ground >= 150.0 - 1.0,
            "item at {},{}: {alt_amsl} m over ground at {ground} m",
            it.lat_deg(),
            it.lon_deg()
        );
        seen += 1;
    }
    assert!(seen >= 3, "only {seen} positional items checked");
    // The route the planner alone gives for the same request is the one the mission flies.
    let (local, _) = plan_route_on(&t, &req, &no_progress).unwrap();
    assert_eq!(local.samples_m, planned.route_local.samples_m);
}

#[test]
fn the_seven_files_are_written_as_a_set() {
    let t = Terrain::open(RAINIER.as_ref()).unwrap();
    let planned = plan_mission(&t, &rainier(), &no_progress).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let files = write_mission_files(&planned, dir.path(), "r").unwrap();
    let mut names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    names.sort();
    assert_eq!(
        names,
        [
            "r.fence.waypoints",
            "r.geojson",
            "r.kml",
            "r.plan",
            "r.rally.waypoints",
            "r.route.json",
            "r.waypoints"
        ]
    );
    for f in files.all() {
        assert!(std::fs::metadata(f).unwrap().len() > 0);
    }
    // Into a place that cannot be a directory: an error and nothing half-written.
    let blocker = dir.path().join("file");
    std::fs::write(&blocker, b"x").unwrap();
    assert!(write_mission_files(&planned, &blocker.join("sub"), "r").is_err());
    assert!(write_mission_files(&planned, dir.path(), "a/b").is_err());
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 8);
}

#[test]
fn a_bad_request_names_its_key_and_is_bad_input() {
    let t = Terrain::open(RAINIER.as_ref()).unwrap();
    let mut req = rainier();
    req.aircraft.turn_radius_m = 0.0; // a fixed wing cannot turn on the spot
    let e = plan_mission(&t, &req, &no_progress).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::BadInput);
    assert!(
        matches!(
            e,
            MissionError::Request(RequestError::Invalid {
                key: "turn_radius",
                ..
            })
        ),
        "{e}"
    );
    let mut req = rainier();
    req.clearance_m = f64::NAN;
    let e = plan_mission(&t, &req, &no_progress).unwrap_err();
    assert!(e.to_string().contains("clearance"), "{e}");
    let mut req = rainier();
    req.frame = mavplan::mission::AltFrame::Terrain; // PX4 by default
    assert!(matches!(
        plan_mission(&t, &req, &no_progress),
        Err(MissionError::Request(RequestError::TerrainFrameOnPx4))
    ));
}

#[test]
fn a_goal_outside_the_dem_is_named_with_its_position() {
    let t = Terrain::open(RAINIER.as_ref()).unwrap();
    let mut req = rainier();
    req.goal = p("45.0,-121.58");
    let e = plan_mission(&t, &req, &no_progress).unwrap_err();
    match &e {
        MissionError::Point { which, point, .. } => {
            assert_eq!(*which, mavplan::plan::Which::Goal);
            assert_eq!(*point, req.goal);
        }
        other => panic!("{other}"),
    }
    assert!(e.to_string().contains("45"), "{e}");
}
