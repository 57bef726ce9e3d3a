//! Hostile input through the built binary (issue #12): every case that once gave a
//! false PASS, a panic, an abort or an exit code by call site, each with the answer
//! the README's exit-code table gives it.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use gdal::DriverManager;
use gdal::spatial_ref::SpatialRef;
use mavplan::terrain::LocalFrame;

const X0: f64 = 500_000.0;
const Y0: f64 = 5_200_000.0;
/// The flat plain of [`flat_dem`], metres AMSL.
const PLAIN_M: f64 = 500.0;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mavplan"))
}

fn run(cmd: &mut Command) -> (i32, String, String) {
    let out = cmd.output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn shipped(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

/// A Float32 GeoTIFF in UTM 10N with 30 m cells, `n` x `n`, heights from `h`.
fn utm_dem(dir: &Path, name: &str, n: usize, h: impl Fn(usize, usize) -> f32) -> PathBuf {
    let p = dir.join(name);
    let drv = DriverManager::get_driver_by_name("GTiff").unwrap();
    let mut ds = drv.create_with_band_type::<f32, _>(&p, n, n, 1).unwrap();
    ds.set_geo_transform(&[X0, 30.0, 0.0, Y0, 0.0, -30.0])
        .unwrap();
    ds.set_spatial_ref(&SpatialRef::from_epsg(32610).unwrap())
        .unwrap();
    let data: Vec<f32> = (0..n * n).map(|i| h(i % n, i / n)).collect();
    let mut band = ds.rasterband(1).unwrap();
    band.write((0, 0), (n, n), &mut gdal::raster::Buffer::new((n, n), data))
        .unwrap();
    p
}

/// 200 x 200 cells flat at [`PLAIN_M`].
fn flat_dem(dir: &Path) -> PathBuf {
    utm_dem(dir, "flat.tif", 200, |_, _| PLAIN_M as f32)
}

/// WGS84 of a point `x`, `y` metres east and south of the DEM's north-west corner.
fn ll(x: f64, y: f64) -> mavplan::Wgs84 {
    let f = LocalFrame::utm_for(mavplan::Wgs84::new(46.9, -123.0).unwrap()).unwrap();
    f.to_wgs84(X0 + x, Y0 - y).unwrap()
}

/// A `.waypoints` text: home at `home_alt` AMSL, a takeoff and two waypoints whose
/// relative altitude text is given as written (so 3.5e38 stays 3.5e38).
fn waypoints(home_alt: &str, wp_alt: &str) -> String {
    let (h, a, b) = (ll(1500.0, 3000.0), ll(2500.0, 3000.0), ll(4000.0, 3000.0));
    let mut s = String::from("QGC WPL 110\n");
    s += &format!(
        "0\t1\t0\t16\t0\t0\t0\t0\t{:.8}\t{:.8}\t{home_alt}\t1\n",
        h.lat_deg, h.lon_deg
    );
    s += &format!(
        "1\t0\t3\t22\t0\t0\t0\t0\t{:.8}\t{:.8}\t200\t1\n",
        h.lat_deg, h.lon_deg
    );
    s += &format!(
        "2\t0\t3\t16\t0\t0\t0\t0\t{:.8}\t{:.8}\t{wp_alt}\t1\n",
        a.lat_deg, a.lon_deg
    );
    s += &format!(
        "3\t0\t3\t16\t0\t0\t0\t0\t{:.8}\t{:.8}\t200\t1\n",
        b.lat_deg, b.lon_deg
    );
    s
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn convert(from: &Path, to: &Path) -> (i32, String, String) {
    run(bin().arg("convert").arg(from).arg(to))
}

/// `check` with a 100 m clearance, no lateral margin, a multirotor (no turn arcs).
fn check(file: &Path, dem: &Path, extra: &[&str]) -> (i32, String, String) {
    run(bin()
        .arg("check")
        .arg(file)
        .arg("--dem")
        .arg(dem)
        .args(["--clearance", "100", "--lateral-margin", "0"])
        .args(["--vehicle", "multirotor"])
        .args(extra))
}

#[test]
fn a_safe_mission_passes_so_the_refusals_below_are_about_the_numbers() {
    let dir = tempfile::tempdir().unwrap();
    let dem = flat_dem(dir.path());
    let m = write(dir.path(), "ok.waypoints", &waypoints("500", "200"));
    let (code, out, err) = check(&m, &dem, &[]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("PASS"), "{out}");
}

#[test]
fn an_altitude_beyond_f32_in_waypoints_is_refused_not_passed() {
    // 3.5e38 is finite as f64 and infinite as the f32 MAVLink carries: it once read
    // "min clearance NaN m ok" on every leg and passed.
    let dir = tempfile::tempdir().unwrap();
    let dem = flat_dem(dir.path());
    let m = write(dir.path(), "big.waypoints", &waypoints("500", "3.5e38"));
    let (code, out, err) = check(&m, &dem, &[]);
    assert_eq!(code, 3, "{out}{err}");
    assert!(err.contains("line 4") && err.contains("altitude"), "{err}");
    assert!(!out.contains("PASS"), "{out}");
}

#[test]
fn an_altitude_of_1e308_in_a_plan_is_refused_naming_the_item() {
    let dir = tempfile::tempdir().unwrap();
    let dem = flat_dem(dir.path());
    let wp = write(dir.path(), "ok.waypoints", &waypoints("500", "200"));
    let plan = dir.path().join("ok.plan");
    assert_eq!(convert(&wp, &plan).0, 0);
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&plan).unwrap()).unwrap();
    v["mission"]["items"][1]["params"][6] = serde_json::json!(1e308);
    std::fs::write(&plan, serde_json::to_string(&v).unwrap()).unwrap();
    let (code, out, err) = check(&plan, &dem, &[]);
    assert_eq!(code, 3, "{out}{err}");
    assert!(err.contains("items[1]") && err.contains("1e308"), "{err}");
    // A home altitude of 1e308 too.
    v["mission"]["items"][1]["params"][6] = serde_json::json!(200.0);
    v["mission"]["plannedHomePosition"][2] = serde_json::json!(1e308);
    std::fs::write(&plan, serde_json::to_string(&v).unwrap()).unwrap();
    let (code, _, err) = check(&plan, &dem, &[]);
    assert_eq!(code, 3, "{err}");
    assert!(err.contains("home"), "{err}");
}

#[test]
fn a_nan_home_altitude_in_kml_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let dem = flat_dem(dir.path());
    let wp = write(dir.path(), "ok.waypoints", &waypoints("500", "200"));
    let kml = dir.path().join("ok.kml");
    assert_eq!(convert(&wp, &kml).0, 0);
    let text = std::fs::read_to_string(&kml).unwrap();
    // The home placemark's coordinates end in its altitude, 500 (AMSL).
    let home = text.find("<value>home</value>").expect("a home placemark");
    let at = home + text[home..].find("<coordinates>").unwrap() + "<coordinates>".len();
    let end = at + text[at..].find("</coordinates>").unwrap();
    let coords = &text[at..end];
    assert!(coords.ends_with(",500"), "{coords}");
    let nan = format!("{},NaN", &coords[..coords.rfind(',').unwrap()]);
    let bad = format!("{}{nan}{}", &text[..at], &text[end..]);
    let kml_bad = write(dir.path(), "nan.kml", &bad);
    let (code, out, err) = check(&kml_bad, &dem, &[]);
    assert_eq!(code, 3, "{out}{err}");
    assert!(err.to_lowercase().contains("nan"), "{err}");
}

#[test]
fn a_home_far_off_the_dem_is_a_warning_and_with_strict_a_failure() {
    let dir = tempfile::tempdir().unwrap();
    let dem = flat_dem(dir.path());
    // Home 1500 m above the 500 m plain: every relative altitude is 1500 m too high
    // in the check's eyes; in the air the aircraft flies 200 m above the plain.
    let m = write(dir.path(), "high.waypoints", &waypoints("2000", "200"));
    let (code, out, err) = check(&m, &dem, &[]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(
        err.contains("warning") && err.contains("1500 m above"),
        "{err}"
    );
    let (code, out, err) = check(&m, &dem, &["--strict"]);
    assert_eq!(code, 4, "{out}{err}");
    assert!(out.contains("FAIL"), "{out}");
    // 50 m off is within the stated 100 m: no word.
    let m = write(dir.path(), "near.waypoints", &waypoints("550", "200"));
    let (code, _, err) = check(&m, &dem, &["--strict"]);
    assert_eq!(code, 0, "{err}");
    assert!(!err.contains("warning"), "{err}");
}

#[test]
fn check_settings_are_held_to_plans_ranges_with_exit_3() {
    let dir = tempfile::tempdir().unwrap();
    let dem = flat_dem(dir.path());
    let m = write(dir.path(), "ok.waypoints", &waypoints("500", "200"));
    for bad in [
        ["--clearance", "100", "--turn-radius=-5"].as_slice(),
        &["--clearance=-1"],
        &["--clearance", "100", "--lateral-margin=-3"],
        &["--clearance", "100", "--ceiling", "inf"],
        &["--clearance", "100", "--max-climb", "95"],
        &["--clearance", "100", "--home", "46.9,-123.0,NaN"],
        &["--clearance", "100", "--home", "95,-123.0"],
    ] {
        let (code, _, err) = run(bin()
            .arg("check")
            .arg(&m)
            .arg("--dem")
            .arg(&dem)
            .args(["--vehicle", "multirotor"])
            .args(bad));
        assert_eq!(code, 3, "{bad:?}: {err}");
    }
    // A fixed wing cannot fly a turn radius of 0.
    let (code, _, err) = run(bin().arg("check").arg(&m).arg("--dem").arg(&dem).args([
        "--clearance",
        "100",
        "--turn-radius",
        "0",
    ]));
    assert_eq!(code, 3, "{err}");
    assert!(err.contains("turn-radius"), "{err}");
}

/// `plan` on the shipped Rainier spec (400 m turn radius) with extra flags.
fn plan(out_dir: &Path, extra: &[&str]) -> (i32, String, String) {
    run(bin()
        .arg("plan")
        .arg(shipped("missions/rainier.toml"))
        .arg("--out-dir")
        .arg(out_dir)
        .args(extra))
}

#[test]
fn plan_settings_the_vehicle_cannot_fly_or_the_machine_cannot_hold_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    for (flags, names) in [
        // A 10 m circle for a 400 m turn radius: only the 10 m one would be checked.
        (["--loiter-radius", "10"].as_slice(), "loiter_radius"),
        (&["--loiter-radius=-10"], "loiter_radius"),
        (&["--acceptance-radius", "1e9"], "acceptance_radius"),
        (&["--turn-radius", "0"], "turn_radius"),
        (&["--floor=-1e12"], "floor"),
        (&["--particles", "1000000000"], "particles"),
        (&["--generations", "1000000000"], "generations"),
        (&["--candidates", "1000000000"], "candidates"),
        (
            &["--particles", "1000", "--generations", "10000"],
            "particles x generations",
        ),
        (&["--q", "2"], "q"),
    ] {
        let (code, _, err) = plan(dir.path(), flags);
        assert_eq!(code, 3, "{flags:?}: {err}");
        assert!(err.contains(names), "{flags:?}: {err}");
    }
    assert!(
        std::fs::read_dir(dir.path()).unwrap().next().is_none(),
        "nothing is written"
    );
}

#[test]
fn a_goal_outside_the_dem_is_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let (code, _, err) = plan(dir.path(), &["--goal", "47.5,-121.6"]);
    assert_eq!(code, 3, "{err}");
    assert!(err.contains("outside the DEM"), "{err}");
    // Said once, not once per error in the chain.
    assert_eq!(err.matches("outside the DEM").count(), 1, "{err}");
}

#[test]
fn usage_is_2_only_for_the_command_line_and_missing_keys() {
    let dir = tempfile::tempdir().unwrap();
    let (code, _, _) = run(bin().args(["plan", "--no-such-flag"]));
    assert_eq!(code, 2);
    let (code, _, err) = run(bin()
        .arg("plan")
        .arg("--out-dir")
        .arg(dir.path())
        .args(["--clearance", "100"]));
    assert_eq!(code, 2, "{err}");
    // A bad coordinate is bad input wherever it is given.
    let (code, _, err) = plan(dir.path(), &["--start", "46.99;-121.92"]);
    assert_eq!(code, 3, "{err}");
    let dem = shipped("dem/mt_rainier_srtm3_epsg4326.tif");
    let (code, _, err) = run(bin().arg("dem").arg("sample").arg(&dem).arg("95,-121.7"));
    assert_eq!(code, 3, "{err}");
}

#[test]
fn dem_sample_takes_json_after_the_points() {
    let dem = shipped("dem/mt_rainier_srtm3_epsg4326.tif");
    let (code, out, err) = run(bin()
        .args(["dem", "sample"])
        .arg(&dem)
        .args(["46.85,-121.76", "--json"]));
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v[0]["lat"], 46.85);
}

#[test]
fn a_failed_write_is_an_output_failure_not_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    // A file where the output directory should be: no directory can be made there.
    let blocker = write(dir.path(), "blocker", "x");
    let (code, _, err) = plan(&blocker.join("out"), &[]);
    assert_eq!(code, 6, "{err}");
    let wp = write(dir.path(), "ok.waypoints", &waypoints("500", "200"));
    let (code, _, err) = convert(&wp, &blocker.join("x.plan"));
    assert_eq!(code, 6, "{err}");
}

#[test]
fn a_plan_without_home_does_not_become_a_waypoints_home_of_0_0_0() {
    let dir = tempfile::tempdir().unwrap();
    let wp = write(dir.path(), "ok.waypoints", &waypoints("500", "200"));
    let plan = dir.path().join("ok.plan");
    assert_eq!(convert(&wp, &plan).0, 0);
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&plan).unwrap()).unwrap();
    v["mission"]
        .as_object_mut()
        .unwrap()
        .remove("plannedHomePosition");
    std::fs::write(&plan, serde_json::to_string(&v).unwrap()).unwrap();
    let out = dir.path().join("back.waypoints");
    let (code, _, err) = convert(&plan, &out);
    assert_eq!(code, 3, "{err}");
    assert!(err.contains("no home"), "{err}");
    assert!(!out.exists());
    // Given one, it is written on line 0.
    let (code, _, err) = run(bin()
        .arg("convert")
        .arg(&plan)
        .arg(&out)
        .args(["--home", "46.9,-123.0,510"]));
    assert_eq!(code, 0, "{err}");
    let line0 = std::fs::read_to_string(&out).unwrap();
    let cols: Vec<&str> = line0.lines().nth(1).unwrap().split('\t').collect();
    assert_eq!(cols[8..11], ["46.90000000", "-123.00000000", "510"]);
}

#[test]
fn uploading_no_items_is_refused_without_allow_empty() {
    let dir = tempfile::tempdir().unwrap();
    let empty = write(dir.path(), "empty.waypoints", &{
        let h = ll(1500.0, 3000.0);
        format!(
            "QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t{:.8}\t{:.8}\t500\t1\n",
            h.lat_deg, h.lon_deg
        )
    });
    // Refused before any connection: nothing listens on this port.
    let (code, _, err) = run(bin().arg("upload").arg(&empty).args([
        "--link",
        "udpout:127.0.0.1:9",
        "--timeout",
        "1",
    ]));
    assert_eq!(code, 3, "{err}");
    assert!(err.contains("--allow-empty"), "{err}");
}

/// Run with stdout a pipe whose reader has gone (as `| head -0` leaves it).
fn with_closed_stdout(cmd: &mut Command) -> (i32, String) {
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    (child.wait().unwrap().code().unwrap_or(-1), err)
}

#[test]
fn a_closed_stdout_ends_every_command_quietly() {
    let dir = tempfile::tempdir().unwrap();
    let rainier = shipped("dem/mt_rainier_srtm3_epsg4326.tif");
    let flat = flat_dem(dir.path());
    let m = write(dir.path(), "ok.waypoints", &waypoints("500", "200"));
    let cases: Vec<Command> = vec![
        {
            let mut c = bin();
            c.args(["dem", "info"]).arg(&rainier);
            c
        },
        {
            let mut c = bin();
            c.args(["dem", "sample"]).arg(&rainier).arg("46.85,-121.76");
            c
        },
        {
            let mut c = bin();
            c.arg("check").arg(&m).arg("--dem").arg(&flat);
            c.args(["--clearance", "100", "--vehicle", "multirotor"]);
            c
        },
        {
            let mut c = bin();
            c.arg("plan").arg(shipped("missions/rainier.toml"));
            c.arg("--out-dir").arg(dir.path().join("out"));
            c
        },
    ];
    for mut c in cases {
        let (code, err) = with_closed_stdout(&mut c);
        assert_eq!(code, 0, "{c:?}: {err}");
        assert!(!err.contains("panicked"), "{c:?}: {err}");
        assert!(err.is_empty(), "{c:?}: {err}");
    }
    // plan wrote its files and said nothing more.
    assert!(dir.path().join("out/rainier.plan").exists());
}

#[test]
fn a_dem_too_large_to_hold_is_refused_before_loading() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("huge.tif");
    // 12 000 x 12 000 pixels, stored sparse (no block written): 144 million pixels.
    let drv = DriverManager::get_driver_by_name("GTiff").unwrap();
    let opts = gdal::raster::RasterCreationOptions::from_iter(["SPARSE_OK=TRUE", "TILED=YES"]);
    let mut ds = drv
        .create_with_band_type_with_options::<f32, _>(&p, 12_000, 12_000, 1, &opts)
        .unwrap();
    ds.set_geo_transform(&[X0, 1.0, 0.0, Y0, 0.0, -1.0])
        .unwrap();
    ds.set_spatial_ref(&SpatialRef::from_epsg(32610).unwrap())
        .unwrap();
    drop(ds);
    let (code, _, err) = run(bin().args(["dem", "info"]).arg(&p));
    assert_eq!(code, 3, "{err}");
    assert!(
        err.contains("144000000 pixels") && err.contains("-projwin"),
        "{err}"
    );
}

#[test]
fn undeclared_fill_values_are_voids_and_named() {
    let dir = tempfile::tempdir().unwrap();
    // A plain at 500 m whose first row holds -3.4e38 with no nodata declared.
    let p = utm_dem(dir.path(), "fill.tif", 50, |_, r| {
        if r == 0 { -3.4e38 } else { 500.0 }
    });
    let (code, out, err) = run(bin().args(["dem", "info", "--json"]).arg(&p));
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["elevation_min_m"], 500.0, "{out}");
    assert_eq!(v["elevation_max_m"], 500.0, "{out}");
    assert_eq!(v["undeclared_fill"]["pixels"], 50, "{out}");
    assert!((v["nodata_fraction"].as_f64().unwrap() - 0.02).abs() < 1e-12);
    let (_, out, _) = run(bin().args(["dem", "info"]).arg(&p));
    assert!(out.contains("undeclared nodata"), "{out}");
}

#[test]
fn a_geographic_dem_reaching_past_the_pole_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("pole.tif");
    let drv = DriverManager::get_driver_by_name("GTiff").unwrap();
    let mut ds = drv.create_with_band_type::<f32, _>(&p, 10, 10, 1).unwrap();
    // North edge at latitude 95.
    ds.set_geo_transform(&[10.0, 0.5, 0.0, 95.0, 0.0, -0.5])
        .unwrap();
    ds.set_spatial_ref(&SpatialRef::from_epsg(4326).unwrap())
        .unwrap();
    ds.rasterband(1)
        .unwrap()
        .write(
            (0, 0),
            (10, 10),
            &mut gdal::raster::Buffer::new((10, 10), vec![100f32; 100]),
        )
        .unwrap();
    drop(ds);
    let (code, out, err) = run(bin().args(["dem", "info"]).arg(&p));
    assert_eq!(code, 3, "{out}{err}");
    assert!(err.contains("beyond the poles"), "{err}");
}

#[test]
fn an_acceptance_radius_the_legs_cannot_hold_fails_the_check() {
    // Item 2 (seq 2) stands 1000 m after the take-off point and 1500 m before item 3:
    // the autopilot turns for item 3 as soon as it is param2 metres from item 2. Half
    // the shorter leg (500 m) and the tool's own 500 m bound are what the check allows.
    let dir = tempfile::tempdir().unwrap();
    let dem = flat_dem(dir.path());
    let with = |r: &str| {
        let text = waypoints("500", "200")
            .replace("2\t0\t3\t16\t0\t0\t", &format!("2\t0\t3\t16\t0\t{r}\t"));
        assert!(text.contains(&format!("\t16\t0\t{r}\t")));
        write(dir.path(), &format!("acc{r}.waypoints"), &text)
    };
    let (code, out, err) = check(&with("450"), &dem, &[]);
    assert_eq!(code, 0, "{out}{err}");
    for r in ["520", "1e9"] {
        let (code, out, err) = check(&with(r), &dem, &[]);
        assert_eq!(code, 4, "param2 {r}: {out}{err}");
        assert!(
            out.contains("acceptance radius") && out.contains("turns early"),
            "{out}"
        );
    }
}
