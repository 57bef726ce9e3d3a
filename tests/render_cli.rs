//! `mavplan render` as an operator runs it: a shipped mission file on a shipped DEM
//! gives PNGs of the documented sizes; bad input exits 3 and an unwritable output 6,
//! and neither leaves a file behind.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn helix_fixture() -> PathBuf {
    root().join("tests/fixtures/helix_low_over_a_wall.waypoints")
}

fn exploradores() -> PathBuf {
    root().join("dem/exploradores_aster30m_utm18s.tif")
}

/// `mavplan render MISSION --dem DEM` with the check's settings for the fixture (as
/// tests/check_cli.rs checks it) and `extra`.
fn render(mission: &Path, dem: &Path, extra: &[&std::ffi::OsStr]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mavplan"))
        .arg("render")
        .arg(mission)
        .arg("--dem")
        .arg(dem)
        .args([
            "--clearance",
            "90",
            "--ceiling",
            "1870",
            "--turn-radius",
            "200",
        ])
        .args(extra)
        .output()
        .unwrap()
}

fn os(s: &str) -> &std::ffi::OsStr {
    std::ffi::OsStr::new(s)
}

/// Width and height of a PNG, decoded in full (a truncated file fails here).
fn png_size(path: &Path) -> (u32, u32) {
    let file = std::fs::File::open(path).unwrap();
    let mut r = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .unwrap();
    let mut buf = vec![0; r.output_buffer_size().unwrap()];
    let info = r.next_frame(&mut buf).unwrap();
    (info.width, info.height)
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

fn text(o: &Output) -> String {
    format!(
        "exit {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

#[test]
fn a_shipped_mission_renders_a_map_and_a_profile_of_the_documented_sizes() {
    let dir = tempfile::tempdir().unwrap();
    let (map, profile) = (
        dir.path().join("helix.png"),
        dir.path().join("helix.profile.png"),
    );
    let out = render(
        &helix_fixture(),
        &exploradores(),
        &[
            os("--out"),
            map.as_os_str(),
            os("--profile"),
            profile.as_os_str(),
        ],
    );
    // The fixture fails its check (its helix passes 25 m over the valley wall): the
    // pictures are drawn all the same, and the verdict is printed.
    assert_eq!(out.status.code(), Some(0), "{}", text(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("FAILS the terrain check"), "{}", text(&out));
    // docs/render.md: the map is 1000 x 800 px, the profile 1200 x 450 px.
    assert_eq!(png_size(&map), (1000, 800));
    assert_eq!(png_size(&profile), (1200, 450));
    // Nothing else in the directory: no temporary file left behind.
    assert_eq!(names(dir.path()), ["helix.png", "helix.profile.png"]);
}

#[test]
fn the_shipped_landsat_scene_drapes_a_mission_under_everest() {
    let dir = tempfile::tempdir().unwrap();
    // A hand-written AMSL mission over the Khumbu, inside both the SRTM tile and the
    // Landsat scene (27.92-28.0 N, 86.77-87.0 E).
    let mission = dir.path().join("khumbu.waypoints");
    std::fs::write(
        &mission,
        "QGC WPL 110\n\
         0\t1\t0\t16\t0\t0\t0\t0\t27.9500\t86.8000\t4500\t1\n\
         1\t0\t0\t16\t0\t0\t0\t0\t27.9600\t86.8500\t9000\t1\n\
         2\t0\t0\t16\t0\t0\t0\t0\t27.9880\t86.9250\t9200\t1\n",
    )
    .unwrap();
    let map = dir.path().join("khumbu.png");
    let out = Command::new(env!("CARGO_BIN_EXE_mavplan"))
        .arg("render")
        .arg(&mission)
        .arg("--dem")
        .arg(root().join("dem/mt_everest_srtm3_voids_epsg4326.tif"))
        .args(["--clearance", "100", "--vehicle", "multirotor", "--out"])
        .arg(&map)
        .arg("--imagery")
        .arg(root().join("dem/everest_landsat7_rgb_utm45n.tif"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", text(&out));
    assert_eq!(png_size(&map), (1000, 800));
    assert!(!String::from_utf8_lossy(&out.stderr).contains("does not reach"));
}

#[test]
fn bad_input_exits_3_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let map = dir.path().join("map.png");
    let fixture = helix_fixture();
    let landsat = root().join("dem/everest_landsat7_rgb_utm45n.tif");
    let not_a_mission = root().join("tests/fixtures/bad/truncated.plan");
    let route_json = dir.path().join("rainier.route.json");
    std::fs::write(&route_json, "{}").unwrap();
    let dem_tif = exploradores().into_os_string();
    let jpg = dir.path().join("map.jpg").into_os_string();
    let cases: Vec<(&str, PathBuf, PathBuf, Vec<&std::ffi::OsStr>)> = vec![
        (
            "a truncated mission file",
            not_a_mission,
            exploradores(),
            vec![],
        ),
        ("a route.json", route_json.clone(), exploradores(), vec![]),
        (
            "an image as the DEM",
            fixture.clone(),
            landsat.clone(),
            vec![],
        ),
        (
            "a missing DEM",
            fixture.clone(),
            dir.path().join("none.tif"),
            vec![],
        ),
        (
            "a DEM as the imagery",
            fixture.clone(),
            exploradores(),
            vec![os("--imagery"), &dem_tif],
        ),
        (
            "a missing imagery file",
            fixture.clone(),
            exploradores(),
            vec![os("--imagery"), os("/nonexistent/landsat.tif")],
        ),
        (
            "a map not named .png",
            fixture.clone(),
            exploradores(),
            vec![os("--out"), &jpg],
        ),
    ];
    for (what, mission, dem, extra) in cases {
        let mut args = extra;
        if !args.contains(&os("--out")) {
            args.extend([os("--out"), map.as_os_str()]);
        }
        let out = render(&mission, &dem, &args);
        assert_eq!(out.status.code(), Some(3), "{what}: {}", text(&out));
        assert!(
            String::from_utf8_lossy(&out.stderr).starts_with("error: "),
            "{what}: {}",
            text(&out)
        );
        assert_eq!(names(dir.path()), ["rainier.route.json"], "{what}");
    }
}

#[test]
fn an_unwritable_output_exits_6_and_leaves_no_file() {
    let dir = tempfile::tempdir().unwrap();
    // A directory that does not exist: neither the map nor a temporary file can be
    // made there (whoever runs the tests, root included).
    let map = dir.path().join("no/such/dir/map.png");
    let out = render(
        &helix_fixture(),
        &exploradores(),
        &[os("--out"), map.as_os_str()],
    );
    assert_eq!(out.status.code(), Some(6), "{}", text(&out));
    assert!(String::from_utf8_lossy(&out.stderr).contains("map.png"));
    assert!(names(dir.path()).is_empty());
    // The profile's directory missing after the map was written: the map is whole,
    // the profile absent, exit 6.
    let (map, profile) = (
        dir.path().join("map.png"),
        dir.path().join("gone/profile.png"),
    );
    let out = render(
        &helix_fixture(),
        &exploradores(),
        &[
            os("--out"),
            map.as_os_str(),
            os("--profile"),
            profile.as_os_str(),
        ],
    );
    assert_eq!(out.status.code(), Some(6), "{}", text(&out));
    assert_eq!(png_size(&map), (1000, 800));
    assert_eq!(names(dir.path()), ["map.png"]);
}

#[test]
fn plan_refuses_bad_imagery_before_planning() {
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_mavplan"))
        .arg("plan")
        .arg(root().join("missions/rainier.toml"))
        .arg("--out-dir")
        .arg(dir.path())
        .arg("--imagery")
        .arg(root().join("dem/mt_rainier_srtm3_epsg4326.tif"))
        .arg("--quiet")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(3), "{}", text(&out));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("1 band"),
        "{}",
        text(&out)
    );
    assert!(names(dir.path()).is_empty());
}
