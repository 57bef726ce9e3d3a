//! End-to-end tests of `mavplan route` on every shipped DEM, checked by a feasibility
//! sampler written here, independently of the planner's cost code.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use mavplan::Wgs84;
use mavplan::terrain::{Dem, ElevationGrid, LocalFrame};

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_mavplan")
}

fn dem(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("dem").join(name)
}

/// A mission crossing real relief on one DEM: the points and limits of the shipped
/// missions/*.toml (the fixed wings' direction points are their take-off headings).
struct Mission {
    dem: &'static str,
    start: &'static str,
    direction: &'static str,
    goal: &'static str,
    skeleton_alt_m: f64,
    clearance_m: f64,
    ceiling_m: f64,
    turn_radius_m: f64,
}

const RAINIER: Mission = Mission {
    // Carbon River valley (742 m) round Mt Rainier's west side to the Cowlitz side (1217 m).
    dem: "mt_rainier_srtm3_epsg4326.tif",
    start: "46.99,-121.92",
    // Down the Carbon River valley, the shipped spec's take-off heading.
    direction: "47.000,-121.935",
    goal: "46.62,-121.58",
    // 2400 m: at 2200 m every route crosses one of the small SRTM voids west of the
    // volcano, which count as obstacles.
    skeleton_alt_m: 2400.0,
    clearance_m: 150.0,
    ceiling_m: 2900.0,
    turn_radius_m: 400.0,
};

const OTHERS: [Mission; 4] = [
    Mission {
        // Sun Koshi lowlands (1138 m) north-east across the Mahabharat hills (2070 m).
        dem: "mt_everest_srtm3_voids_epsg4326.tif",
        start: "27.2185,86.1038",
        direction: "27.210,86.092",
        goal: "27.5313,86.6877",
        skeleton_alt_m: 3200.0,
        clearance_m: 150.0,
        ceiling_m: 3800.0,
        turn_radius_m: 500.0,
    },
    Mission {
        // From the San Fernando valley edge (418 m) into the San Gabriel Mountains (1382 m).
        dem: "big_tujunga_srtm30m_utm11n.tif",
        start: "34.2588,-118.3190",
        direction: "34.262,-118.312",
        goal: "34.3805,-118.1094",
        skeleton_alt_m: 1900.0,
        clearance_m: 100.0,
        ceiling_m: 2400.0,
        turn_radius_m: 200.0,
    },
    Mission {
        // Exploradores valley (616 m) north-west across the ridges (southern hemisphere,
        // negative latitude and longitude).
        dem: "exploradores_aster30m_utm18s.tif",
        start: "-46.6351,-73.1633",
        direction: "-46.6349,-73.1503",
        goal: "-46.4984,-73.3119",
        skeleton_alt_m: 2000.0,
        clearance_m: 100.0,
        ceiling_m: 2600.0,
        turn_radius_m: 200.0,
    },
    Mission {
        // Christmas Island: from the low west (128 m) up onto the eastern plateau (220 m).
        dem: "christmas_island_5m_mga48.tif",
        start: "-10.5053,105.6146",
        direction: "-10.503,105.612",
        goal: "-10.4828,105.6544",
        skeleton_alt_m: 270.0,
        clearance_m: 30.0,
        ceiling_m: 330.0,
        turn_radius_m: 50.0,
    },
];

fn run_route(m: &Mission, out: &Path, extra: &[&str]) -> Output {
    run_route_with(m, out, extra, true)
}

/// `with_alt = false` leaves the skeleton altitude to the planner.
fn run_route_with(m: &Mission, out: &Path, extra: &[&str], with_alt: bool) -> Output {
    let alt = m.skeleton_alt_m.to_string();
    let pref: &[&str] = if with_alt {
        &["--skeleton-alt", &alt]
    } else {
        &[]
    };
    let mut c = Command::new(bin());
    c.arg("route")
        .arg("--dem")
        .arg(dem(m.dem))
        .args([
            "--start",
            m.start,
            "--direction",
            m.direction,
            "--goal",
            m.goal,
        ])
        .args(pref)
        .args(["--clearance", &m.clearance_m.to_string()])
        .args(["--ceiling", &m.ceiling_m.to_string()])
        .args(["--turn-radius", &m.turn_radius_m.to_string()])
        .args(extra)
        .arg("--out")
        .arg(out);
    c.output().expect("run mavplan")
}

fn local(frame: &LocalFrame, p: &str) -> [f64; 2] {
    let w: Wgs84 = p.parse().unwrap();
    let (x, y) = frame.to_local(w).unwrap();
    [x, y]
}

fn triple(v: &serde_json::Value) -> [f64; 3] {
    let a = v.as_array().unwrap();
    [
        a[0].as_f64().unwrap(),
        a[1].as_f64().unwrap(),
        a[2].as_f64().unwrap(),
    ]
}

/// Radius of the circle through three points by Heron's formula (R = abc / 4K).
fn circumradius(a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> f64 {
    let d = |p: [f64; 3], q: [f64; 3]| {
        ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
    };
    let (x, y, z) = (d(a, b), d(b, c), d(a, c));
    let s = 0.5 * (x + y + z);
    let k2 = s * (s - x) * (s - y) * (s - z);
    if k2 <= 0.0 {
        return f64::INFINITY;
    }
    x * y * z / (4.0 * k2.sqrt())
}

/// The independent feasibility check of a written route.
fn check_route(m: &Mission, path: &Path, grid: &ElevationGrid, frame: &LocalFrame) {
    let r: serde_json::Value = serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap();
    assert_eq!(r["cost"]["feasible"], true);
    // The slice the route was planned at: S and G are at it, and it is in the band.
    let slice = r["skeleton_alt_amsl_m"].as_f64().unwrap();
    assert!(slice <= m.ceiling_m, "slice {slice}");
    let samples: Vec<[f64; 3]> = r["samples_local"]
        .as_array()
        .unwrap()
        .iter()
        .map(triple)
        .collect();
    assert!(samples.len() > 10);
    let half_cell = 0.5 * grid.raster.dx.min(grid.raster.dy);
    // Ends: the defined start and goal at the skeleton altitude.
    let s = local(frame, m.start);
    let g = local(frame, m.goal);
    let first = samples[0];
    let last = samples[samples.len() - 1];
    assert!((first[0] - s[0]).abs() < 1e-6 && (first[1] - s[1]).abs() < 1e-6);
    assert!((last[0] - g[0]).abs() < 1e-6 && (last[1] - g[1]).abs() < 1e-6);
    assert_eq!(first[2], slice);
    assert_eq!(last[2], slice);
    let (min_h, _) = grid.raster.min_max_m().unwrap();
    let floor = (min_h + m.clearance_m).min(m.skeleton_alt_m);
    for w in samples.windows(2) {
        let (a, b) = (w[0], w[1]);
        let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2) + (b[2] - a[2]).powi(2)).sqrt();
        assert!(
            len <= half_cell + 1e-9,
            "samples {len} m apart > {half_cell}"
        );
        // Terrain under the curve: at each sample the full clearance; between samples
        // (a quarter cell from the nearest sample at most) the ground may rise by the
        // slope times that distance, so allow a few metres there.
        for (u, slack) in [(0.0, 0.0), (0.25, 10.0), (0.5, 10.0), (0.75, 10.0)] {
            let p = [
                a[0] + u * (b[0] - a[0]),
                a[1] + u * (b[1] - a[1]),
                a[2] + u * (b[2] - a[2]),
            ];
            let ground = grid
                .elevation_m(p[0], p[1])
                .unwrap_or_else(|e| panic!("route over {e} at {p:?}"));
            assert!(
                p[2] - ground >= m.clearance_m - slack,
                "{} m above ground at {p:?}",
                p[2] - ground
            );
            assert!(
                p[2] <= m.ceiling_m + 1e-9 && p[2] >= floor - 1e-9,
                "z {} outside band",
                p[2]
            );
        }
    }
    for w in samples.windows(3) {
        let rad = circumradius(w[0], w[1], w[2]);
        assert!(rad >= m.turn_radius_m * (1.0 - 1e-6), "turn radius {rad} m");
    }
    // The WGS84 samples are the local ones converted.
    let geo = r["samples"].as_array().unwrap();
    assert_eq!(geo.len(), samples.len());
    for (gp, lp) in geo.iter().zip(&samples).step_by(37) {
        let w = Wgs84::new(gp["lat"].as_f64().unwrap(), gp["lon"].as_f64().unwrap()).unwrap();
        let (x, y) = frame.to_local(w).unwrap();
        assert!((x - lp[0]).abs() < 0.01 && (y - lp[1]).abs() < 0.01);
        assert_eq!(gp["alt_amsl_m"].as_f64().unwrap(), lp[2]);
    }
    // Structure of the file.
    let k = r["order"].as_u64().unwrap() as usize;
    let ncp = r["control_points"].as_array().unwrap().len();
    assert_eq!(r["knots"].as_array().unwrap().len(), ncp + k);
    assert_eq!(r["control_points_local"].as_array().unwrap().len(), ncp);
    assert!(
        r["local_frame"].as_str().unwrap().contains("PROJCS")
            || r["local_frame"].as_str().unwrap().contains("PROJCRS")
    );
    assert!(!r["convergence"].as_array().unwrap().is_empty());
}

fn grid_of(m: &Mission) -> (ElevationGrid, LocalFrame) {
    Dem::open(&dem(m.dem)).unwrap().elevation_grid().unwrap()
}

#[test]
fn rainier_route_is_feasible_and_the_same_seed_gives_the_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a.route.json");
    let b = dir.path().join("b.route.json");
    let o = run_route(&RAINIER, &a, &["--seed", "7"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = run_route(&RAINIER, &b, &["--seed", "7"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    let (grid, frame) = grid_of(&RAINIER);
    check_route(&RAINIER, &a, &grid, &frame);
}

#[test]
fn every_other_shipped_dem_gets_a_feasible_route() {
    let dir = tempfile::tempdir().unwrap();
    for m in &OTHERS {
        let out = dir.path().join(format!("{}.route.json", m.dem));
        let o = run_route(m, &out, &[]);
        assert!(
            o.status.success(),
            "{}: {}",
            m.dem,
            String::from_utf8_lossy(&o.stderr)
        );
        let (grid, frame) = grid_of(m);
        check_route(m, &out, &grid, &frame);
    }
}

#[test]
fn every_shipped_dem_gets_a_feasible_route_without_a_skeleton_altitude() {
    let dir = tempfile::tempdir().unwrap();
    for m in std::iter::once(&RAINIER).chain(&OTHERS) {
        let out = dir.path().join(format!("{}.route.json", m.dem));
        let o = run_route_with(m, &out, &[], false);
        assert!(
            o.status.success(),
            "{}: {}",
            m.dem,
            String::from_utf8_lossy(&o.stderr)
        );
        let (grid, frame) = grid_of(m);
        check_route(m, &out, &grid, &frame);
    }
}

#[test]
fn baseline_inits_and_a_low_order_also_plan() {
    let dir = tempfile::tempdir().unwrap();
    let m = &OTHERS[1];
    for extra in [
        &["--init", "line", "--generations", "60", "--particles", "20"][..],
        &["--order", "3"][..],
    ] {
        let out = dir.path().join("x.route.json");
        let o = run_route(m, &out, extra);
        assert!(
            o.status.success(),
            "{extra:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let (grid, frame) = grid_of(m);
        check_route(m, &out, &grid, &frame);
    }
}

#[test]
fn a_start_inside_the_mountain_is_refused_with_its_name_and_what_to_change() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.route.json");
    let m = Mission {
        // Mt Rainier's summit, 4371 m on this DEM.
        start: "46.8525,-121.7608",
        ..RAINIER
    };
    let o = run_route(&m, &out, &[]);
    assert_eq!(o.status.code(), Some(4));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("start") && err.contains("46.85"), "{err}");
    // What to change, in the spec's words, not as command-line flags.
    assert!(
        err.contains("raise the ceiling") && err.contains("clearance") && !err.contains("--"),
        "{err}"
    );
    assert!(!out.exists());
}

#[test]
fn a_goal_outside_the_dem_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.route.json");
    let m = Mission {
        goal: "45.5,-121.5",
        ..RAINIER
    };
    let o = run_route(&m, &out, &[]);
    // A point off the DEM is a mistake in the request: bad input (README, exit codes).
    assert_eq!(o.status.code(), Some(3));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("goal") && err.contains("45.5") && err.contains("outside"),
        "{err}"
    );
    assert!(!out.exists());
}

#[test]
fn no_feasible_route_exits_4_with_j_res_and_position_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.route.json");
    // A 10 km turn radius (the largest accepted): no curve round the mountain can be
    // that straight.
    let m = Mission {
        turn_radius_m: 1.0e4,
        ..RAINIER
    };
    let o = run_route(&m, &out, &["--generations", "3"]);
    assert_eq!(o.status.code(), Some(4));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("J_res") && err.contains("lat,lon"), "{err}");
    assert!(!out.exists());
}

#[test]
fn inconsistent_altitudes_are_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.route.json");
    let m = Mission {
        ceiling_m: 2000.0,
        ..RAINIER
    };
    let o = run_route(&m, &out, &[]);
    assert_eq!(
        o.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(!out.exists());
}
