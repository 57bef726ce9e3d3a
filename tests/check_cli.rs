//! `mavplan check` on hand-built terrain: a ridge between two waypoints that are each
//! safe, a hairpin too tight for the turn radius, and the same mission made safe.

use std::path::Path;
use std::process::Command;

use gdal::DriverManager;
use gdal::spatial_ref::SpatialRef;
use mavplan::terrain::LocalFrame;

const X0: f64 = 500_000.0;
const Y0: f64 = 5_200_000.0;

/// UTM 10N, 30 m cells, 200 x 200: flat at 500 m with a north-south ridge rising to
/// 900 m in the column band x = 3000..3090 m from the west edge.
fn ridge_dem(dir: &Path) -> std::path::PathBuf {
    let p = dir.join("ridge.tif");
    let n = 200;
    let drv = DriverManager::get_driver_by_name("GTiff").unwrap();
    let mut ds = drv.create_with_band_type::<f32, _>(&p, n, n, 1).unwrap();
    ds.set_geo_transform(&[X0, 30.0, 0.0, Y0, 0.0, -30.0])
        .unwrap();
    ds.set_spatial_ref(&SpatialRef::from_epsg(32610).unwrap())
        .unwrap();
    let mut h = vec![500f32; n * n];
    for r in 0..n {
        for c in 100..103 {
            h[r * n + c] = 900.0;
        }
    }
    let mut band = ds.rasterband(1).unwrap();
    band.write((0, 0), (n, n), &mut gdal::raster::Buffer::new((n, n), h))
        .unwrap();
    p
}

/// A .waypoints file: home on the ground at the first point, takeoff, then waypoints
/// at the given heights relative to home (local metres from the DEM's corner).
fn mission(dir: &Path, name: &str, pts: &[(f64, f64, f64)]) -> std::path::PathBuf {
    let f = LocalFrame::utm_for(mavplan::Wgs84::new(46.9, -123.0).unwrap()).unwrap();
    assert_eq!(f.epsg(), Some(32610));
    let ll = |x: f64, y: f64| f.to_wgs84(X0 + x, Y0 - y).unwrap();
    let home = ll(pts[0].0, pts[0].1);
    let mut s = String::from("QGC WPL 110\n");
    s += &format!(
        "0\t1\t0\t16\t0\t0\t0\t0\t{:.8}\t{:.8}\t500.0\t1\n",
        home.lat_deg, home.lon_deg
    );
    s += &format!(
        "1\t0\t3\t22\t0\t0\t0\t0\t{:.8}\t{:.8}\t{}\t1\n",
        home.lat_deg, home.lon_deg, pts[0].2
    );
    for (i, (x, y, a)) in pts.iter().enumerate().skip(1) {
        let p = ll(*x, *y);
        s += &format!(
            "{}\t0\t3\t16\t0\t0\t0\t0\t{:.8}\t{:.8}\t{a}\t1\n",
            i + 1,
            p.lat_deg,
            p.lon_deg
        );
    }
    let p = dir.join(name);
    std::fs::write(&p, s).unwrap();
    p
}

fn check(file: &Path, dem: &Path, radius: &str) -> (i32, String, String) {
    // Vertical take-off (and radius 0 allowed): these cases are about the legs and
    // turns after it.
    check_as(file, dem, radius, &["--vehicle", "multirotor"])
}

fn check_as(file: &Path, dem: &Path, radius: &str, vehicle: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_mavplan"))
        .arg("check")
        .arg(file)
        .arg("--dem")
        .arg(dem)
        .args([
            "--clearance",
            "100",
            "--turn-radius",
            radius,
            "--lateral-margin",
            "0",
        ])
        .args(vehicle)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn a_ridge_between_two_safe_waypoints_fails_its_leg() {
    let dir = tempfile::tempdir().unwrap();
    let dem = ridge_dem(dir.path());
    // Both waypoints are 250 m above the plain (750 m AMSL); the ridge between them is
    // 900 m: the leg passes 150 m *into* it.
    let m = mission(
        dir.path(),
        "ridge.waypoints",
        &[(1500.0, 3000.0, 250.0), (4500.0, 3000.0, 250.0)],
    );
    let (code, stdout, stderr) = check(&m, &dem, "0");
    assert_eq!(code, 4, "{stdout}{stderr}");
    assert!(stderr.contains("leg from item 0 to item 1"), "{stderr}");
    assert!(stdout.contains("-150.0 m"), "{stdout}");
    // The same leg at 550 m above home (1050 m AMSL) clears the crest by 150 m.
    let m = mission(
        dir.path(),
        "high.waypoints",
        &[(1500.0, 3000.0, 550.0), (4500.0, 3000.0, 550.0)],
    );
    let (code, stdout, stderr) = check(&m, &dem, "0");
    assert_eq!(code, 0, "{stdout}{stderr}");
    assert!(stdout.contains("150.0 m"), "{stdout}");
}

#[test]
fn a_hairpin_too_tight_for_the_turn_radius_fails_its_turn() {
    let dir = tempfile::tempdir().unwrap();
    let dem = ridge_dem(dir.path());
    // Out 1500 m east, then back west 400 m north of the way out: a 165° turn. At a
    // 300 m radius it needs 300 tan(82.4°) ≈ 2250 m of leg either side: it cannot fit.
    let pts = [
        (500.0, 2000.0, 400.0),
        (2000.0, 2000.0, 400.0),
        (500.0, 1600.0, 400.0),
    ];
    let m = mission(dir.path(), "hairpin.waypoints", &pts);
    // A fixed wing cannot fly it. (Its take-off, at an 89° climb limit, is a 7 m line:
    // the case is about the turn after it. A multirotor would slow down and turn
    // tighter.)
    let fixed_wing = [
        "--vehicle",
        "fixed-wing",
        "--max-climb",
        "89",
        "--max-descent",
        "89",
    ];
    let (code, stdout, stderr) = check_as(&m, &dem, "300", &fixed_wing);
    assert_eq!(code, 4, "{stdout}{stderr}");
    assert!(stderr.contains("turn at item 1"), "{stderr}");
    // A multirotor stopping at the waypoint (radius 0) flies it.
    let (code, stdout, stderr) = check(&m, &dem, "0");
    assert_eq!(code, 0, "{stdout}{stderr}");
}

#[test]
fn a_mission_file_that_is_not_a_mission_is_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let dem = ridge_dem(dir.path());
    let f = dir.path().join("notes.plan");
    std::fs::write(&f, "{ not json").unwrap();
    let (code, _, stderr) = check(&f, &dem, "0");
    assert_eq!(code, 3, "{stderr}");
}

#[test]
fn a_mission_without_home_needs_home_for_relative_altitudes() {
    // As a PX4 download comes back: relative altitudes, no planned home.
    let dir = tempfile::tempdir().unwrap();
    let dem = ridge_dem(dir.path());
    let wp = mission(
        dir.path(),
        "high.waypoints",
        &[(1500.0, 3000.0, 550.0), (4500.0, 3000.0, 550.0)],
    );
    let plan = dir.path().join("high.plan");
    let st = Command::new(env!("CARGO_BIN_EXE_mavplan"))
        .arg("convert")
        .arg(&wp)
        .arg(&plan)
        .args(["--firmware", "px4"])
        .status()
        .unwrap();
    assert!(st.success());
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&plan).unwrap()).unwrap();
    let home = v["mission"]["plannedHomePosition"].clone();
    v["mission"]["plannedHomePosition"] = serde_json::json!([0.0, 0.0, 0.0]);
    std::fs::write(&plan, serde_json::to_string(&v).unwrap()).unwrap();
    let (code, _, stderr) = check(&plan, &dem, "0");
    assert_eq!(code, 3, "{stderr}");
    assert!(stderr.contains("--home"), "{stderr}");
    // Home given back by hand, its altitude taken from the DEM (the plain, 500 m).
    let out = Command::new(env!("CARGO_BIN_EXE_mavplan"))
        .arg("check")
        .arg(&plan)
        .arg("--dem")
        .arg(&dem)
        .args([
            "--clearance",
            "100",
            "--vehicle",
            "multirotor",
            "--turn-radius",
            "0",
            "--lateral-margin",
            "0",
            "--home",
        ])
        .arg(format!("{},{}", home[0], home[1]))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("150.0 m"), "{stdout}");
}

#[test]
fn a_fixed_wing_takeoff_climbing_1600_m_toward_the_ridge_fails_with_place_and_numbers() {
    // As QGC or Mission Planner writes it: NAV_TAKEOFF at home to 1600 m, then a
    // waypoint beyond the ridge. A fixed wing flies the take-off straight ahead toward
    // that waypoint (east) at its 12° climb. It has the 100 m clearance 470 m out
    // (100 / tan 12°); at the ridge, whose 900 m crest begins at the cell centre
    // x = 3015 m (1515 m out), it is 1515 tan 12° = 322.0 m above the 500 m plain:
    // 78.0 m into the crest.
    let dir = tempfile::tempdir().unwrap();
    let dem = ridge_dem(dir.path());
    let m = mission(
        dir.path(),
        "climb.waypoints",
        &[(1500.0, 3000.0, 1600.0), (4500.0, 3000.0, 1600.0)],
    );
    let out = Command::new(env!("CARGO_BIN_EXE_mavplan"))
        .arg("check")
        .arg(&m)
        .arg("--dem")
        .arg(&dem)
        .args([
            "--clearance",
            "100",
            "--vehicle",
            "fixed-wing",
            "--turn-radius",
            "100",
            "--lateral-margin",
            "0",
            "--max-climb",
            "12",
            "--max-descent",
            "12",
        ])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(4), "{stdout}{stderr}");
    assert!(stderr.contains("fails the terrain check"), "{stderr}");
    // (The 7.5 km climb also overshoots the waypoint and leaves the 6 km DEM; those
    // are problems of their own.)
    assert!(stdout.contains("FAIL takeoff at item 0"), "{stdout}");
    // Nothing of the flight is left out of the check.
    assert!(
        !stdout.contains("not checked") && !stdout.contains("unchecked"),
        "{stdout}"
    );
    // The numbers: how far below the crest, and where.
    let json = Command::new(env!("CARGO_BIN_EXE_mavplan"))
        .arg("check")
        .arg(&m)
        .arg("--dem")
        .arg(&dem)
        .args([
            "--clearance",
            "100",
            "--vehicle",
            "fixed-wing",
            "--turn-radius",
            "100",
            "--lateral-margin",
            "0",
            "--max-climb",
            "12",
            "--max-descent",
            "12",
            "--json",
        ])
        .output()
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&json.stdout).unwrap();
    let p = v["problems"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["kind"] == "hits_terrain")
        .unwrap_or_else(|| panic!("{v}"));
    let msg = p["message"].as_str().unwrap();
    assert!(msg.starts_with("takeoff at item 0"), "{msg}");
    let below: f64 = msg
        .split(" passes ")
        .nth(1)
        .and_then(|r| r.split(" m below the ground").next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{msg}"));
    let deepest = 900.0 - (500.0 + 1515.0 * 12f64.to_radians().tan());
    assert!(
        (below - deepest).abs() < 2.0,
        "{below} m below, expected about {deepest:.1}"
    );
    let f = LocalFrame::utm_for(mavplan::Wgs84::new(46.9, -123.0).unwrap()).unwrap();
    let at = mavplan::Wgs84::new(
        p["at"]["lat_deg"].as_f64().unwrap(),
        p["at"]["lon_deg"].as_f64().unwrap(),
    )
    .unwrap();
    let (x, y) = f.to_local(at).unwrap();
    assert!((x - X0 - 3015.0).abs() < 20.0, "at x = {}", x - X0);
    assert!((Y0 - y - 3000.0).abs() < 1.0, "at y = {}", Y0 - y);
}

/// A climb-out helix that passes 25 m over the valley wall on its next turn, about
/// 640 m beyond the launch site, fails: there the climb-out needs 0.24 x 640 tan 12° =
/// 33 m.
/// Found by the corpus's independent check (benches/corpus/check.py), which measured
/// 26 m there after 90 m earlier; the check then started the clearance where the
/// climb first had it, and had measured that only over each probe's along-track
/// rectangle, which on a curve reaches further and said "not yet" until past the wall.
/// `mavplan [before...] check` of the helix fixture on Exploradores with its limits,
/// then `after`.
fn check_helix_over_the_wall(before: &[&str], after: &[&str]) -> std::process::Output {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    Command::new(env!("CARGO_BIN_EXE_mavplan"))
        .args(before)
        .arg("check")
        .arg(root.join("tests/fixtures/helix_low_over_a_wall.waypoints"))
        .arg("--dem")
        .arg(root.join("dem/exploradores_aster30m_utm18s.tif"))
        .args([
            "--clearance",
            "90",
            "--ceiling",
            "1870",
            "--turn-radius",
            "200",
        ])
        .args(after)
        .output()
        .unwrap()
}

#[test]
fn a_helix_that_loses_the_clearance_it_had_over_the_wall_fails() {
    let out = check_helix_over_the_wall(&[], &[]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_ne!(out.status.code(), Some(0), "{stdout}");
    assert!(
        stdout.contains("helix at item 2: the loiter-to-altitude helix passes 25.0 m above"),
        "{stdout}"
    );
    // "... 641 m beyond the launch site, below the 32.7 m the climb-out needs there":
    // the height needed is 0.24 tan 12° of the distance.
    let line = stdout
        .lines()
        .find(|l| l.contains("the climb-out needs there"))
        .unwrap_or_else(|| panic!("{stdout}"));
    let num = |before: &str| -> f64 {
        let head = line.split(before).next().unwrap();
        head.rsplit(' ').next().unwrap().parse().unwrap()
    };
    let (from_m, need_m) = (
        num(" m beyond the launch site"),
        num(" m the climb-out needs"),
    );
    assert!((from_m - 641.0).abs() < 40.0, "{line}");
    let by_hand = 0.24 * 12f64.to_radians().tan() * from_m;
    assert!(
        (need_m - by_hand).abs() < 0.6,
        "{line}: by hand {by_hand:.1}"
    );
}

/// `-v` logs the stages on stderr and leaves stdout (the report, or its JSON) as it is.
#[test]
fn verbose_logs_go_to_stderr_and_leave_the_report_alone() {
    let run = |verbose: bool| {
        let before: &[&str] = if verbose { &["-v"] } else { &[] };
        check_helix_over_the_wall(before, &["--json"])
    };
    let (quiet, loud) = (run(false), run(true));
    assert_eq!(quiet.stdout, loud.stdout);
    assert_eq!(quiet.status.code(), loud.status.code());
    let err = String::from_utf8_lossy(&loud.stderr);
    assert!(
        err.contains("INFO terrain:") && err.contains("cells of"),
        "{err}"
    );
    assert!(!String::from_utf8_lossy(&quiet.stderr).contains("INFO"));
}
