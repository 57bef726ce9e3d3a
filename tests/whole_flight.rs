//! Every shipped spec planned through `mavplan plan` as a fixed wing (take-off line,
//! then a checked climb to the route) and as a multirotor (vertical take-off), and
//! `end = "land"` / `end = "rtl"` on the Rainier and Tujunga specs. Each plan must pass
//! the built-in check (exit 0); the test then holds the flight the GeoJSON draws
//! against the mission items and against the source DEM itself, read through GDAL at
//! every drawn point and across the lateral margin, independently of the check's own
//! corridor code:
//! - the drawn flight starts on the ground at home; a fixed wing's take-off is a
//!   straight line from home along the start -> direction bearing to its NAV_TAKEOFF
//!   point, climbing no steeper than 12°; a multirotor's climbs vertically over home;
//! - no fixed-wing segment climbs or descends beyond 12°;
//! - each NAV_LOITER_TO_ALT is drawn as a circle of its radius round its centre,
//!   ending at its altitude;
//! - the rule of issue #11: every drawn point is above the ground (the launch and
//!   touch-down fields aside), and from the end of the climb-out to the last point that
//!   has the clearance (or the end, when the flight does not end on the ground) every
//!   point has it. A multirotor's climb-out ends where it first has the clearance; a
//!   fixed wing's is held as departures are designed (docs/mission.md): each point
//!   needs 0.24 x tan 12° of the distance flown beyond the launch field above the
//!   ground, and the climb-out ends where that reaches the clearance.

use std::path::PathBuf;
use std::process::Command;

use mavplan::Wgs84;
use mavplan::formats::{self, Format};
use mavplan::mission::{AltFrame, Mission, cmd};
use mavplan::terrain::{Dem, LocalFrame};

/// How far from home or touch-down the ground may stand above the drawn path: the
/// launch field is as wide as the lateral margin (30 m), or a DEM pixel.
struct Spec {
    name: &'static str,
    dem: &'static str,
    direction: &'static str,
    clearance_m: f64,
    pixel_m: f64,
}

const RAINIER: Spec = Spec {
    name: "rainier",
    dem: "mt_rainier_srtm3_epsg4326.tif",
    direction: "47.000,-121.935",
    clearance_m: 150.0,
    pixel_m: 90.0,
};
const EVEREST: Spec = Spec {
    name: "everest",
    dem: "mt_everest_srtm3_voids_epsg4326.tif",
    direction: "27.210,86.092",
    clearance_m: 150.0,
    pixel_m: 90.0,
};
const EXPLORADORES: Spec = Spec {
    name: "exploradores",
    dem: "exploradores_aster30m_utm18s.tif",
    direction: "-46.6349,-73.1503",
    clearance_m: 100.0,
    pixel_m: 30.0,
};
const CHRISTMAS: Spec = Spec {
    name: "christmas",
    dem: "christmas_island_5m_mga48.tif",
    direction: "-10.503,105.612",
    clearance_m: 30.0,
    pixel_m: 5.0,
};
const TUJUNGA: Spec = Spec {
    name: "tujunga",
    dem: "big_tujunga_srtm30m_utm11n.tif",
    direction: "34.262,-118.312",
    clearance_m: 100.0,
    pixel_m: 30.0,
};

const MARGIN_M: f64 = 30.0;
const FIXED_WING_SLOPE_DEG: f64 = 12.0;
/// The check holds the highest ground over each sample's share of the corridor; a
/// point of the drawn path between two samples may be up to the climb over half a
/// sample step (10 m) lower than the sample's altitude, and GDAL's bilinear read
/// agrees with the check's to well under this.
const TOL_M: f64 = 1.5;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A plan run: the mission read back from its .plan and the GeoJSON's drawn path.
struct Planned {
    mission: Mission,
    path: Vec<[f64; 3]>,
    stdout: String,
    dir: tempfile::TempDir,
}

fn plan(s: &Spec, extra: &[&str]) -> Planned {
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_mavplan"))
        .arg("plan")
        .arg(root().join("missions").join(format!("{}.toml", s.name)))
        .arg("--out-dir")
        .arg(dir.path())
        .args(extra)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{} {extra:?}: {stdout}{}",
        s.name,
        String::from_utf8_lossy(&out.stderr)
    );
    let file = |ext: &str| dir.path().join(format!("{}.{ext}", s.name));
    let mission = formats::read_mission(&file("plan")).unwrap();
    let gj: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(file("geojson")).unwrap()).unwrap();
    let line = gj["features"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f["properties"]["role"] == "path")
        .unwrap();
    assert_eq!(line["geometry"]["type"], "LineString");
    let path = line["geometry"]["coordinates"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            let c = c.as_array().unwrap();
            // RFC 7946: longitude, latitude, altitude.
            [
                c[0].as_f64().unwrap(),
                c[1].as_f64().unwrap(),
                c[2].as_f64().unwrap(),
            ]
        })
        .collect();
    Planned {
        mission,
        path,
        stdout,
        dir,
    }
}

thread_local! {
    /// The UTM frame of the mission under test (set by `verify`): distances between
    /// drawn points in metres, through PROJ, not through the check's own code.
    static FRAME: std::cell::RefCell<Option<LocalFrame>> = const { std::cell::RefCell::new(None) };
}

fn xy(p: [f64; 3]) -> [f64; 2] {
    FRAME.with(|f| {
        let (x, y) = f
            .borrow()
            .as_ref()
            .expect("frame set")
            .to_local(Wgs84::new(p[1], p[0]).unwrap())
            .unwrap();
        [x, y]
    })
}

/// Metres east and north from `o` to `p`.
fn en(o: [f64; 3], p: [f64; 3]) -> [f64; 2] {
    let (a, b) = (xy(o), xy(p));
    [b[0] - a[0], b[1] - a[1]]
}

fn offset(o: [f64; 3], d: [f64; 2]) -> Wgs84 {
    let a = xy(o);
    FRAME.with(|f| {
        f.borrow()
            .as_ref()
            .unwrap()
            .to_wgs84(a[0] + d[0], a[1] + d[1])
            .unwrap()
    })
}

fn item_amsl(m: &Mission, k: usize, dem: &Dem) -> f64 {
    let it = m.items[k];
    let alt = f64::from(it.alt_m);
    match it.alt_frame().unwrap() {
        AltFrame::Amsl => alt,
        AltFrame::Relative => m.home.unwrap().alt_amsl_m + alt,
        AltFrame::Terrain => {
            let w = Wgs84::new(it.lat_deg(), it.lon_deg()).unwrap();
            dem.sample(w).unwrap().unwrap() + alt
        }
    }
}

fn item_pos(m: &Mission, k: usize) -> [f64; 3] {
    let it = m.items[k];
    [it.lon_deg(), it.lat_deg(), 0.0]
}

/// The highest ground GDAL reads at `p` and `MARGIN_M` either side of the direction
/// of travel `dir` (unit, east-north).
fn ground(dem: &Dem, p: [f64; 3], dir: [f64; 2]) -> f64 {
    let n = [-dir[1], dir[0]];
    [-1.0, -0.5, 0.0, 0.5, 1.0]
        .iter()
        .map(|f| {
            let w = offset(p, [n[0] * MARGIN_M * f, n[1] * MARGIN_M * f]);
            dem.sample(w)
                .unwrap()
                .unwrap_or_else(|e| panic!("ground unknown at {w}: {e}"))
        })
        .fold(f64::NEG_INFINITY, f64::max)
}

fn unit(v: [f64; 2]) -> Option<[f64; 2]> {
    let l = v[0].hypot(v[1]);
    (l > 1e-6).then(|| [v[0] / l, v[1] / l])
}

/// The independent checks of the module comment.
fn verify(s: &Spec, p: &Planned, fixed_wing: bool) {
    let (m, path) = (&p.mission, &p.path);
    let home = m.home.expect("a planned mission has its home");
    let utm = LocalFrame::utm_for(Wgs84::new(home.lat_deg(), home.lon_deg()).unwrap()).unwrap();
    FRAME.with(|f| *f.borrow_mut() = Some(utm));
    let dem = Dem::open(&root().join("dem").join(s.dem)).unwrap();
    let h = [home.lon_deg(), home.lat_deg(), home.alt_amsl_m];
    assert!(path.len() > 10);
    let d0 = en(h, path[0]);
    assert!(d0[0].hypot(d0[1]) < 0.5, "path starts {d0:?} from home");
    assert!((path[0][2] - home.alt_amsl_m).abs() < 0.01);
    // The take-off.
    assert_eq!(m.items[0].command, cmd::NAV_TAKEOFF);
    let top = item_pos(m, 0);
    let top_alt = item_amsl(m, 0, &dem);
    let to_top = en(h, top);
    if fixed_wing {
        let d = to_top[0].hypot(to_top[1]);
        assert!(
            top_alt - home.alt_amsl_m <= d * FIXED_WING_SLOPE_DEG.to_radians().tan() + 0.05,
            "take-off climbs {} m over {d} m",
            top_alt - home.alt_amsl_m
        );
        let want: Wgs84 = s.direction.parse().unwrap();
        let to_dir = en(h, [want.lon_deg, want.lat_deg, 0.0]);
        let (a, b) = (unit(to_top).unwrap(), unit(to_dir).unwrap());
        assert!(
            a[0] * b[0] + a[1] * b[1] > 0.9999,
            "take-off heading {a:?}, spec's {b:?}"
        );
        // Drawn as flown: straight from home to the NAV_TAKEOFF point.
        let k = path
            .iter()
            .position(|q| {
                let e = en(top, *q);
                e[0].hypot(e[1]) < 1.0 && (q[2] - top_alt).abs() < 0.5
            })
            .expect("the drawn take-off reaches the NAV_TAKEOFF point");
        for q in &path[1..k] {
            let e = en(h, *q);
            let cross = e[0] * a[1] - e[1] * a[0];
            assert!(cross.abs() < 1.0, "take-off drawn {cross} m off its line");
        }
    } else {
        // Straight up over home to the take-off altitude.
        let up = path
            .iter()
            .take_while(|q| {
                let e = en(h, **q);
                e[0].hypot(e[1]) < 0.5
            })
            .count();
        assert!(
            (path[up - 1][2] - top_alt).abs() < 0.5,
            "vertical climb drawn to {} m, take-off to {top_alt} m",
            path[up - 1][2]
        );
    }
    // Slopes of a fixed wing.
    if fixed_wing {
        let t = FIXED_WING_SLOPE_DEG.to_radians().tan();
        for w in path.windows(2) {
            let e = en(w[0], w[1]);
            let dxy = e[0].hypot(e[1]);
            let dz = w[1][2] - w[0][2];
            assert!(
                dz.abs() <= dxy * t * 1.005 + 0.05,
                "segment at {:?} changes {dz} m over {dxy} m",
                w[0]
            );
        }
    }
    // Helices drawn as circles.
    for (k, it) in m.items.iter().enumerate() {
        if it.command != cmd::NAV_LOITER_TO_ALT {
            continue;
        }
        let c = item_pos(m, k);
        let r = f64::from(it.params[1].abs());
        let on: Vec<&[f64; 3]> = path
            .iter()
            .filter(|q| {
                // Tight: the straight leg leaving the circle stays within a metre of
                // it for its first 10 m (sqrt(r² + 10²) - r).
                let e = en(c, **q);
                (e[0].hypot(e[1]) - r).abs() < 0.25
            })
            .collect();
        assert!(
            on.len() >= 8,
            "helix {k}: {} points on its circle",
            on.len()
        );
        let end = on.last().unwrap()[2];
        assert!(
            (end - item_amsl(m, k, &dem)).abs() < 0.5,
            "helix {k} drawn to {end} m, item at {} m",
            item_amsl(m, k, &dem)
        );
    }
    // The ground rule, against GDAL's reading of the DEM.
    let mut clear: Vec<(f64, [f64; 3])> = Vec::with_capacity(path.len());
    for (i, q) in path.iter().enumerate() {
        let nb = if i + 1 < path.len() {
            en(*q, path[i + 1])
        } else {
            en(path[i - 1], *q)
        };
        let dir = unit(nb).unwrap_or([1.0, 0.0]);
        clear.push((q[2] - ground(&dem, *q, dir), *q));
    }
    let last_item = m.items.last().unwrap().command;
    let on_ground_at_end =
        last_item == cmd::NAV_LAND || (last_item == cmd::NAV_RETURN_TO_LAUNCH && !fixed_wing);
    let touchdown = *path.last().unwrap();
    let field = s.pixel_m.max(MARGIN_M);
    // Horizontal distance flown from home, along the drawn path.
    let mut flown = vec![0.0; path.len()];
    for i in 1..path.len() {
        let e = en(path[i - 1], path[i]);
        flown[i] = flown[i - 1] + e[0].hypot(e[1]);
    }
    // A fixed wing's climb-out is held as departures are designed (docs/mission.md):
    // the height it needs grows at 0.24 of its 12° climb gradient with the distance
    // flown beyond the launch field, and from where that reaches the clearance the
    // clearance holds. A multirotor's climb-out lasts until it first has the clearance.
    let gradient = 0.24 * FIXED_WING_SLOPE_DEG.to_radians().tan();
    let first = if fixed_wing {
        let end_m = field + s.clearance_m / gradient;
        let first = flown
            .iter()
            .position(|&f| f >= end_m)
            .expect("the flight is longer than its climb-out");
        for i in 0..first {
            let (c, q) = clear[i];
            let need = (gradient * (flown[i] - field)).min(s.clearance_m);
            let e = en(h, q);
            assert!(
                e[0].hypot(e[1]) <= field || c >= need - TOL_M,
                "{}: climb-out point {i} at {q:?}, {:.0} m flown, has {c:.1} m, below the \
                 {need:.1} m it needs there",
                s.name,
                flown[i]
            );
        }
        first
    } else {
        clear
            .iter()
            .position(|c| c.0 >= s.clearance_m - TOL_M)
            .expect("the flight reaches the clearance")
    };
    let last = if on_ground_at_end {
        clear
            .iter()
            .rposition(|c| c.0 >= s.clearance_m - TOL_M)
            .unwrap()
    } else {
        clear.len() - 1
    };
    for (i, (c, q)) in clear.iter().enumerate() {
        if (first..=last).contains(&i) {
            assert!(
                *c >= s.clearance_m - TOL_M,
                "{}: point {i} at {q:?} has {c:.1} m, below the {} m clearance",
                s.name,
                s.clearance_m
            );
        } else {
            let near = |o: [f64; 3]| {
                let e = en(o, *q);
                e[0].hypot(e[1]) <= field
            };
            let site = if i < first { near(h) } else { near(touchdown) };
            assert!(
                site || *c >= -TOL_M,
                "{}: point {i} at {q:?} is {:.1} m into the ground",
                s.name,
                -c
            );
        }
    }
}

fn fixed_wing(s: &Spec, extra: &[&str]) -> Planned {
    let mut args = vec!["--vehicle", "fixed-wing"];
    args.extend_from_slice(extra);
    let p = plan(s, &args);
    verify(s, &p, true);
    p
}

fn multirotor(s: &Spec, extra: &[&str]) -> Planned {
    let mut args = vec!["--vehicle", "multirotor"];
    args.extend_from_slice(extra);
    let p = plan(s, &args);
    verify(s, &p, false);
    p
}

#[test]
fn rainier_as_a_fixed_wing() {
    let p = fixed_wing(&RAINIER, &[]);
    // Its valley is wide enough to spiral up over.
    assert!(
        p.mission
            .items
            .iter()
            .any(|i| i.command == cmd::NAV_LOITER_TO_ALT)
    );
}

#[test]
fn everest_as_a_fixed_wing() {
    fixed_wing(&EVEREST, &[]);
}

#[test]
fn exploradores_as_a_fixed_wing() {
    fixed_wing(&EXPLORADORES, &[]);
}

#[test]
fn christmas_as_a_fixed_wing() {
    fixed_wing(&CHRISTMAS, &[]);
}

#[test]
fn tujunga_as_a_fixed_wing() {
    // A fixed wing cannot follow Tujunga's slopes in the terrain frame (the spec's
    // comment): it flies the relative frame.
    fixed_wing(&TUJUNGA, &["--frame", "relative"]);
}

#[test]
fn rainier_as_a_multirotor() {
    multirotor(&RAINIER, &[]);
}

#[test]
fn everest_as_a_multirotor() {
    multirotor(&EVEREST, &[]);
}

#[test]
fn exploradores_as_a_multirotor() {
    multirotor(&EXPLORADORES, &[]);
}

#[test]
fn christmas_as_a_multirotor() {
    multirotor(&CHRISTMAS, &[]);
}

#[test]
fn tujunga_as_a_multirotor() {
    let p = multirotor(&TUJUNGA, &[]);
    // The spec returns to launch: the plan says which parameter to set.
    assert!(p.stdout.contains("RTL_ALT (ArduCopter"), "{}", p.stdout);
}

/// The helix and the approach come back from every format as written.
fn round_trips(m: &Mission) {
    let wanted = [cmd::NAV_LOITER_TO_ALT, cmd::NAV_LAND];
    let picked = |m: &Mission| -> Vec<(u16, i32, i32, f32, [f32; 2])> {
        m.items
            .iter()
            .filter(|i| wanted.contains(&i.command))
            .map(|i| {
                (
                    i.command,
                    i.lat_e7,
                    i.lon_e7,
                    i.alt_m,
                    [i.params[0], i.params[1]],
                )
            })
            .collect()
    };
    let want = picked(m);
    assert!(want.iter().any(|i| i.0 == cmd::NAV_LAND));
    for f in [
        Format::QgcPlan,
        Format::Waypoints,
        Format::GeoJson,
        Format::Kml,
    ] {
        let back = f.parse(&f.render(m).unwrap(), m.firmware).unwrap();
        assert_eq!(picked(&back), want, "{f:?}");
    }
}

#[test]
fn rainier_lands_as_a_fixed_wing() {
    let p = fixed_wing(&RAINIER, &["--end", "land"]);
    let m = &p.mission;
    let n = m.items.len();
    assert_eq!(m.items[n - 1].command, cmd::NAV_LAND);
    assert_eq!(m.items[n - 2].command, cmd::NAV_LOITER_TO_ALT);
    round_trips(m);
    // The drawing ends on the runway: the approach is drawn down to NAV_LAND.
    let dem = Dem::open(&root().join("dem").join(RAINIER.dem)).unwrap();
    let end = *p.path.last().unwrap();
    let land = item_pos(m, n - 1);
    let d = en(land, end);
    assert!(
        d[0].hypot(d[1]) < 1.0,
        "drawn path ends {d:?} from NAV_LAND"
    );
    assert!((end[2] - item_amsl(m, n - 1, &dem)).abs() < 0.5);
    // The KML draws the same flight as the GeoJSON.
    let kml = std::fs::read_to_string(p.dir.path().join("rainier.kml")).unwrap();
    let line = kml.split("<LineString>").nth(1).unwrap();
    let coords = line.split("<coordinates>").nth(1).unwrap();
    let coords = coords.split("</coordinates>").next().unwrap();
    assert_eq!(coords.split_whitespace().count(), p.path.len());
}

#[test]
fn rainier_returns_as_a_fixed_wing() {
    let p = fixed_wing(&RAINIER, &["--end", "rtl"]);
    assert_eq!(
        p.mission.items.last().unwrap().command,
        cmd::NAV_RETURN_TO_LAUNCH
    );
    assert!(p.stdout.contains("RTL_RETURN_ALT (PX4"), "{}", p.stdout);
    // The line home from the Cowlitz side crosses the volcano: it flies the route back.
    assert!(p.stdout.contains("flies the route back"), "{}", p.stdout);
}

#[test]
fn tujunga_lands_as_a_multirotor() {
    let p = multirotor(&TUJUNGA, &["--end", "land"]);
    assert_eq!(p.mission.items.last().unwrap().command, cmd::NAV_LAND);
}

#[test]
fn tujunga_lands_and_returns_as_a_fixed_wing() {
    let p = fixed_wing(&TUJUNGA, &["--frame", "relative", "--end", "land"]);
    round_trips(&p.mission);
    let p = fixed_wing(&TUJUNGA, &["--frame", "relative", "--end", "rtl"]);
    assert!(p.stdout.contains("RTL_ALTITUDE (ArduPlane"), "{}", p.stdout);
}

/// The direction point named in the hint line of `err` that starts with `prefix`.
fn hinted_direction(err: &str, prefix: &str) -> String {
    let hint = err
        .lines()
        .find(|l| l.starts_with(prefix))
        .unwrap_or_else(|| panic!("no hint {prefix:?} in: {err}"));
    hint.split("direction = \"")
        .nth(1)
        .and_then(|s| s.split('"').next())
        .unwrap_or_else(|| panic!("no direction point in: {hint}"))
        .to_string()
}

/// The Rainier start with the heading up the valley toward the volcano (126°, the
/// shipped spec's old one): the ground rises far faster than a 12° climb, so `plan`
/// refuses it, says which headings clear, and the direction point it names plans.
#[test]
fn a_take_off_up_the_slope_is_refused_with_headings_that_clear_and_the_one_named_plans() {
    let dir = tempfile::tempdir().unwrap();
    let run = |direction: &str| {
        Command::new(env!("CARGO_BIN_EXE_mavplan"))
            .arg("plan")
            .arg(root().join("missions/rainier.toml"))
            .args(["--direction", direction, "--no-pictures", "--out-dir"])
            .arg(dir.path())
            .output()
            .unwrap()
    };
    let up = run("46.98,-121.90");
    assert_eq!(up.status.code(), Some(4));
    let err = String::from_utf8_lossy(&up.stderr);
    // Independently of the planner: 300 m up that heading the DEM stands higher than
    // the take-off climbs in 300 m (300 tan 12° = 64 m above the start's ground).
    let dem = Dem::open(&root().join("dem").join(RAINIER.dem)).unwrap();
    let start = Wgs84::new(46.99, -121.92).unwrap();
    let home = dem.sample(start).unwrap().unwrap();
    let (lat0, lon0) = (46.99f64, -121.92f64);
    let (de, dn) = (
        126f64.to_radians().sin() * 300.0,
        126f64.to_radians().cos() * 300.0,
    );
    let ahead = Wgs84::new(
        lat0 + dn / 111_132.0,
        lon0 + de / (111_320.0 * lat0.to_radians().cos()),
    )
    .unwrap();
    assert!(dem.sample(ahead).unwrap().unwrap() > home + 64.0, "{err}");
    let named = hinted_direction(
        &err,
        "hint: the take-off clears the ground from the start on headings",
    );
    let ok = run(&named);
    assert!(
        ok.status.success(),
        "{named}: {}",
        String::from_utf8_lossy(&ok.stderr)
    );
}

/// Held-out corpus mission exploradores-07 (seed 2027), planned with the slice chosen
/// by the planner: a fixed wing launched at 20°, up a valley floor that rises toward
/// a ridge, with a void beside the basin. The take-off itself clears (no take-off
/// hint), but no climb-out from it reaches the route, so `plan` refuses; it then says
/// from which other take-off heading the same route flies, and the direction point it
/// names plans a mission that passes. (Independently: OMPL's Dubins airplane from the
/// ground, under the check's climb-out rule and the 30 m lateral margin, flies this
/// mission in 15.3 km; `benches/corpus`.)
#[test]
fn a_route_no_climb_out_reaches_is_refused_with_a_heading_from_which_it_flies() {
    let dir = tempfile::tempdir().unwrap();
    let run = |direction: &str| {
        Command::new(env!("CARGO_BIN_EXE_mavplan"))
            .arg("plan")
            .arg("--dem")
            .arg(root().join("dem").join(EXPLORADORES.dem))
            .args(["--start", "-46.554736,-73.323903", "--direction", direction])
            .args(["--goal", "-46.610519,-73.210135", "--clearance", "100"])
            .args([
                "--ceiling",
                "4020",
                "--turn-radius",
                "150",
                "--vehicle",
                "fixed-wing",
            ])
            .args([
                "--firmware",
                "px4",
                "--frame",
                "relative",
                "--end",
                "loiter",
            ])
            .args(["--seed", "1", "--no-pictures", "--name", "e07", "--out-dir"])
            .arg(dir.path())
            .output()
            .unwrap()
    };
    let asked = run("-46.548295,-73.320728");
    let err = String::from_utf8_lossy(&asked.stderr);
    assert_eq!(asked.status.code(), Some(4), "{err}");
    assert!(!dir.path().join("e07.plan").exists(), "{err}");
    assert!(
        !err.contains("hint: the take-off clears the ground"),
        "the take-off itself clears: {err}"
    );
    let named = hinted_direction(&err, "hint: the route flies from the take-off heading");
    let ok = run(&named);
    assert!(
        ok.status.success(),
        "{named}: {}",
        String::from_utf8_lossy(&ok.stderr)
    );
    assert!(dir.path().join("e07.plan").exists());
}
