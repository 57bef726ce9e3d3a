//! The fence and rally points `plan` writes, against hand-worked geometry on
//! synthetic terrain:
//! - a straight route over a plain: the inclusion fence holds every flown point at
//!   the lateral margin plus the fence margin, within the 64 items both autopilots
//!   store, with the ceiling as its altitude limit;
//! - a rally point at a goal whose loiter circle covers the apex of a cone: the
//!   altitude is the apex plus the clearance (plus the 1 cm file rounding), relative
//!   to home, up to the whole metre; the check passes it and refuses it 1.5 m lower;
//! - a no-fly square across the straight line: the planned route goes round it (the
//!   check finds no problem), and the check fails a flight straight through it.

use mavplan::Wgs84;
use mavplan::mission::check::ProblemKind;
use mavplan::mission::fence::{FencePoint, FencePolygon, RallyPoint};
use mavplan::mission::fence_plan::{MAX_FENCE_ITEMS, distance_to_edges, inside};
use mavplan::mission::mission_check::check_mission;
use mavplan::mission::{
    Aircraft, AltFrame, Firmware, Home, Mission, MissionItem, VehicleKind, cmd, mav_type,
};
use mavplan::pipeline::{
    MissionRequest, Terrain, check_limits, mission_from_curve, no_progress, plan_mission,
};
use mavplan::terrain::{ElevationGrid, LocalFrame};

const X0: f64 = 590_000.0;
const Y0: f64 = 5_200_000.0;
const CELL: f64 = 30.0;
const N: usize = 300; // 9 km square
const PLAIN_M: f32 = 500.0;

/// A 500 m plain, with `extra(x, y)` metres on top.
fn terrain(extra: impl Fn(f64, f64) -> f64) -> Terrain {
    let mut h = vec![PLAIN_M; N * N];
    for r in 0..N {
        for c in 0..N {
            let (x, y) = (X0 + (c as f64 + 0.5) * CELL, Y0 - (r as f64 + 0.5) * CELL);
            h[r * N + c] += extra(x, y) as f32;
        }
    }
    let grid = ElevationGrid::new(X0, Y0, CELL, N, N, h);
    let frame = LocalFrame::utm_for(Wgs84::new(46.9, -121.8).unwrap()).unwrap();
    Terrain::from_parts(grid, frame)
}

fn at(t: &Terrain, x: f64, y: f64) -> Wgs84 {
    t.frame.to_wgs84(x, y).unwrap()
}

fn local(t: &Terrain, lat: f64, lon: f64) -> [f64; 2] {
    let (x, y) = t
        .frame
        .to_local(Wgs84 {
            lat_deg: lat,
            lon_deg: lon,
        })
        .unwrap();
    [x, y]
}

fn ring(t: &Terrain, p: &FencePolygon) -> Vec<[f64; 2]> {
    p.vertices
        .iter()
        .map(|v| local(t, v.lat_deg(), v.lon_deg()))
        .collect()
}

/// A multirotor request from `s` to `g` (local metres) with its defaults.
fn request(t: &Terrain, s: [f64; 2], g: [f64; 2]) -> MissionRequest {
    let mut r = MissionRequest::new(
        at(t, s[0], s[1]),
        at(t, s[0], s[1] + 500.0),
        at(t, g[0], g[1]),
        150.0,
        1500.0,
        VehicleKind::Multirotor,
    );
    r.firmware = Firmware::ArduPilot;
    r.frame = AltFrame::Relative;
    r
}

#[test]
fn the_fence_holds_every_flown_point_at_the_margin() {
    let t = terrain(|_, _| 0.0);
    // Straight north 6 km, at 800 m: the flight lies in the rectangle x = 4500 m from
    // the west edge, y from 1000 to 7000 m from the south edge.
    let s = [X0 + 4500.0, Y0 - 8000.0];
    let g = [X0 + 4500.0, Y0 - 2000.0];
    let r = request(&t, s, g);
    let curve: Vec<[f64; 3]> = (0..=600)
        .map(|i| [s[0], s[1] + 10.0 * i as f64, 800.0])
        .collect();
    let c = mission_from_curve(&t, &r, &curve).unwrap();
    assert!(c.check.ok(), "{:?}", c.check.problems);
    let fence = &c.mission.fence;
    assert_eq!(fence.max_alt_amsl_m, Some(1500.0), "the ceiling");
    assert_eq!(fence.polygons.len(), 1);
    let poly = &fence.polygons[0];
    assert!(poly.inclusion);
    assert!(poly.vertices.len() >= 3 && poly.vertices.len() <= MAX_FENCE_ITEMS);
    let ring = ring(&t, poly);
    let want = r.lateral_margin_m + r.fence_margin_m; // 30 + 50 m
    let mut seen = 0;
    for &(lat, lon, _) in &c.flown_path_amsl {
        let p = local(&t, lat, lon);
        assert!(inside(&ring, p), "{p:?} outside the fence");
        // The vertices are held to 1e-7 degrees (about a centimetre).
        assert!(distance_to_edges(&ring, p) >= want - 0.05, "{p:?}");
        seen += 1;
    }
    assert!(seen > 100, "{seen}");
    // The ends of the route are the flight's ends: the fence reaches 80 m beyond
    // them and (a convex polygon cut from 16-gons) not a kilometre further.
    let ys: Vec<f64> = ring.iter().map(|p| p[1]).collect();
    let (lo, hi) = ys
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), y| (a.min(*y), b.max(*y)));
    assert!(lo <= s[1] - want && lo > s[1] - want - 1000.0, "{lo}");
    assert!(
        hi >= g[1] - 0.05 + want && hi < g[1] + want + 1000.0,
        "{hi}"
    );

    // The check holds the flight to the fence the file carries: a fence that ends
    // 1 km short of the goal fails it, where the flight crosses it.
    let mut short = c.mission.clone();
    short.fence.polygons[0].vertices = [
        [-300.0, -300.0],
        [300.0, -300.0],
        [300.0, 5000.0],
        [-300.0, 5000.0],
    ]
    .iter()
    .map(|d| {
        let p = at(&t, s[0] + d[0], s[1] + d[1]);
        FencePoint::new(p.lat_deg, p.lon_deg)
    })
    .collect();
    let a = Aircraft::defaults(VehicleKind::Multirotor);
    let limits = check_limits(&t, &r);
    let bad = check_mission(&short, &t.grid, &t.frame, &limits, &a, 0.0).unwrap();
    let outside: Vec<_> = bad
        .problems
        .iter()
        .filter(|p| p.kind == ProblemKind::OutsideFence)
        .collect();
    assert_eq!(outside.len(), 1, "{:?}", bad.problems);
    let y = t.frame.to_local(outside[0].at.unwrap()).unwrap().1;
    assert!((y - (s[1] + 5000.0)).abs() < 20.0, "{y}: where it leaves");
}

#[test]
fn plan_refuses_a_no_fly_file_that_is_not_polygons() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("zones.geojson");
    std::fs::write(&f, r#"{"type": "Point", "coordinates": [-121.8, 46.9]}"#).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_mavplan"))
        .arg("plan")
        .arg(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/missions/rainier.toml"
        ))
        .arg("--no-fly")
        .arg(&f)
        .arg("--out-dir")
        .arg(dir.path())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(3), "bad input");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("Polygon or MultiPolygon") && err.contains("zones.geojson"),
        "{err}"
    );
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        1,
        "no file written"
    );
}

#[test]
fn a_rally_point_over_a_cone_takes_the_apex_plus_the_clearance() {
    // A cone 400 m high and 1 km in radius, its apex on a cell centre (the highest
    // ground any polygon holding it can read is then the apex itself, 900 m).
    let apex = [X0 + (150.0 + 0.5) * CELL, Y0 - (100.0 + 0.5) * CELL];
    let t = terrain(|x, y| {
        let d = (x - apex[0]).hypot(y - apex[1]);
        (400.0 * (1.0 - d / 1000.0)).max(0.0)
    });
    // The goal 20 m east of the apex: a multirotor's loiter circle there is the lateral
    // margin (30 m), so it holds the apex.
    let g = [apex[0] + 20.0, apex[1]];
    let s = [g[0], g[1] - 5000.0];
    let mut r = request(&t, s, g);
    r.rally_spacing_m = 100_000.0; // only the goal's
    let curve: Vec<[f64; 3]> = (0..=500)
        .map(|i| [s[0], s[1] + 10.0 * i as f64, 1200.0])
        .collect();
    let c = mission_from_curve(&t, &r, &curve).unwrap();
    assert!(c.check.ok(), "{:?}", c.check.problems);
    let m = &c.mission;
    assert_eq!(m.rally.len(), 1, "{:?}", m.rally);
    let rp = m.rally[0];
    assert_eq!(rp.frame, AltFrame::Relative);
    let p = local(&t, rp.lat_deg(), rp.lon_deg());
    assert!(
        (p[0] - g[0]).abs() < 0.05 && (p[1] - g[1]).abs() < 0.05,
        "{p:?}"
    );
    // 900 m apex + 150 m clearance + 0.01 m rounding - 500 m home = 550.01 m, up to
    // the whole metre ArduPilot stores: 551 m.
    assert_eq!(rp.alt_m, 551.0);

    // The check, on the mission as written: passes; 1.5 m lower, the rally point fails.
    let a = Aircraft::defaults(VehicleKind::Multirotor);
    let limits = check_limits(&t, &r);
    let ok = check_mission(m, &t.grid, &t.frame, &limits, &a, a.turn_radius_m).unwrap();
    assert!(ok.ok(), "{:?}", ok.problems);
    let mut low = m.clone();
    low.rally[0].alt_m -= 1.5;
    let bad = check_mission(&low, &t.grid, &t.frame, &limits, &a, a.turn_radius_m).unwrap();
    let kinds: Vec<ProblemKind> = bad.problems.iter().map(|p| p.kind).collect();
    assert_eq!(kinds, vec![ProblemKind::RallyPointUnsafe]);
    assert!(
        bad.problems[0].message.contains("149.5 m above"),
        "{}",
        bad.problems[0].message
    );
}

/// The square 1 km wide centred on the straight line, halfway.
fn no_fly_square(t: &Terrain, c: [f64; 2]) -> Vec<Wgs84> {
    [
        [-500.0, -500.0],
        [500.0, -500.0],
        [500.0, 500.0],
        [-500.0, 500.0],
    ]
    .iter()
    .map(|d| at(t, c[0] + d[0], c[1] + d[1]))
    .collect()
}

#[test]
fn a_no_fly_square_across_the_line_is_flown_round_and_a_flight_into_it_fails() {
    let t = terrain(|_, _| 0.0);
    let s = [X0 + 4500.0, Y0 - 8000.0];
    let g = [X0 + 4500.0, Y0 - 2000.0];
    let mid = [X0 + 4500.0, Y0 - 5000.0];
    let mut r = request(&t, s, g);
    r.no_fly = vec![no_fly_square(&t, mid)];
    let planned = plan_mission(&t, &r, &no_progress).unwrap();
    assert!(planned.check.ok(), "{:?}", planned.check.problems);
    let sq: Vec<[f64; 2]> = r.no_fly[0]
        .iter()
        .map(|p| local(&t, p.lat_deg, p.lon_deg))
        .collect();
    for &(lat, lon, _) in &planned.flown_path_amsl {
        let p = local(&t, lat, lon);
        assert!(
            !inside(&sq, p) && distance_to_edges(&sq, p) >= r.lateral_margin_m,
            "{p:?} in or near the no-fly square"
        );
    }
    let m = &planned.mission;
    assert_eq!(
        m.fence.polygons.iter().filter(|p| !p.inclusion).count(),
        1,
        "the square is in the fence as an exclusion polygon"
    );

    // Straight through it, as a ground station would write it: the check fails it.
    let home = at(&t, s[0], s[1]);
    let goal = at(&t, g[0], g[1]);
    let mut m = Mission::new(Firmware::ArduPilot, mav_type::QUADROTOR);
    m.home = Some(Home::new(home.lat_deg, home.lon_deg, 500.0));
    m.items.push(MissionItem::nav(
        cmd::NAV_TAKEOFF,
        home.lat_deg,
        home.lon_deg,
        300.0,
        AltFrame::Relative,
        [0.0, 0.0, 0.0, f32::NAN],
    ));
    m.items.push(MissionItem::nav(
        cmd::NAV_WAYPOINT,
        goal.lat_deg,
        goal.lon_deg,
        300.0,
        AltFrame::Relative,
        [0.0; 4],
    ));
    m.fence.polygons.push(FencePolygon {
        inclusion: false,
        vertices: r.no_fly[0]
            .iter()
            .map(|p| FencePoint::new(p.lat_deg, p.lon_deg))
            .collect(),
    });
    let a = Aircraft::defaults(VehicleKind::Multirotor);
    let limits = check_limits(&t, &r);
    let c = check_mission(&m, &t.grid, &t.frame, &limits, &a, 0.0).unwrap();
    let kinds: Vec<ProblemKind> = c.problems.iter().map(|p| p.kind).collect();
    assert_eq!(kinds, vec![ProblemKind::InNoFlyZone], "{:?}", c.problems);
    let at_m = t.frame.to_local(c.problems[0].at.unwrap()).unwrap();
    assert!(
        (at_m.1 - (mid[1] - 500.0)).abs() < 100.0,
        "{at_m:?}: where it enters"
    );
}

#[test]
fn rally_points_on_a_cliff_edge_keep_the_clearance_where_the_file_puts_them() {
    // Found on the corpus (exploradores-02): a rally point along a leg whose loiter
    // circle's edge lay on a cliff was refused by the check by a hair. Its altitude was
    // worked out at the exact position; the file holds it rounded to 1e-7° (up to 4 mm
    // here), and on a cliff rising 100 m per metre that moves the highest ground under
    // the circle by decimetres, more than the centimetre of file rounding.
    // The cliff: the cells east of the route rise from the plain to 3500 m between two
    // cell centres 30 m apart, and the route runs north 29.8 m west of the lower
    // centre. A multirotor's circle is its 30 m lateral margin, read over the 24-gon
    // circumscribed about it (a vertex due east, at 30 / cos 7.5° = 30.258 m): it
    // reaches 0.458 m up the cliff, 45.8 m above the plain.
    let c_low = 150usize;
    let x_low = X0 + (c_low as f64 + 0.5) * CELL;
    let t = terrain(|x, _| if x > x_low + 1.0 { 3000.0 } else { 0.0 });
    // The route north is nearly a meridian, so every point on it rounds by about the same
    // fraction of 1e-7° of longitude (7.6 mm here): eight routes 1 mm apart take every
    // rounding, some of them towards the cliff by more than the 0.1 mm the centimetre
    // covers there.
    for k in 0..8 {
        let s = [x_low - 29.8 + 0.001 * k as f64, Y0 - 8000.0];
        let g = [s[0], s[1] + 7000.0];
        let mut r = request(&t, s, g);
        r.rally_spacing_m = 1000.0; // seven along the leg, one at the goal
        let curve: Vec<[f64; 3]> = (0..=700)
            .map(|i| [s[0], s[1] + 10.0 * i as f64, 1200.0])
            .collect();
        let c = mission_from_curve(&t, &r, &curve).unwrap();
        assert!(c.check.ok(), "route {k}: {:?}", c.check.problems);
        let m = &c.mission;
        assert!(m.rally.len() >= 7, "{:?}", m.rally);
        // Each is 150 m above the highest ground its circle reaches as written, by the
        // cliff's 100 m/m, and less than the whole metre it is rounded up to above it.
        for rp in &m.rally {
            let p = local(&t, rp.lat_deg(), rp.lon_deg());
            let reach = p[0] + 30.0 / (std::f64::consts::PI / 24.0).cos() - x_low;
            assert!((0.45..0.47).contains(&reach), "{p:?}");
            let high = 100.0 * reach;
            let above_plain = f64::from(rp.alt_m) - 150.0;
            assert!(
                above_plain >= high && above_plain < high + 1.0,
                "route {k}, rally point at {p:?}: {above_plain} m above the plain for {high} m \
                 of cliff"
            );
        }
    }
}

#[test]
fn a_mission_that_ends_in_rtl_keeps_only_the_rally_points_its_return_does_not_pick() {
    // Straight north 6 km over a plain, then RTL, a rally point every 2 km along the
    // route (at 2 and 4 km) and one at the goal. The return begins at the goal, 6 km
    // from home; the rally points are 4 km, 2 km and 0 m from it.
    use mavplan::mission::build::EndAction;
    let t = terrain(|_, _| 0.0);
    let s = [X0 + 4500.0, Y0 - 8000.0];
    let g = [X0 + 4500.0, Y0 - 2000.0];
    let curve: Vec<[f64; 3]> = (0..=600)
        .map(|i| [s[0], s[1] + 10.0 * i as f64, 800.0])
        .collect();
    let plan = |firmware: Firmware| {
        let mut r = request(&t, s, g);
        r.firmware = firmware;
        r.end = EndAction::Rtl;
        r.rally_spacing_m = 2000.0;
        let c = mission_from_curve(&t, &r, &curve).unwrap();
        assert!(c.check.ok(), "{:?}", c.check.problems);
        (r, c)
    };
    // ArduCopter: only the goal's is within RALLY_LIMIT_KM's 0.3 km of the return's
    // start; the two along the route stay.
    let (r, c) = plan(Firmware::ArduPilot);
    let north: Vec<f64> = c
        .mission
        .rally
        .iter()
        .map(|p| local(&t, p.lat_deg(), p.lon_deg())[1] - s[1])
        .collect();
    assert_eq!(north.len(), 2, "{north:?}");
    assert!((north[0] - 2000.0).abs() < 1.0 && (north[1] - 4000.0).abs() < 1.0);
    assert!(
        c.check
            .notes
            .iter()
            .any(|n| n.contains("1 rally point(s) left out")),
        "{:?}",
        c.check.notes
    );
    // The check refuses the same mission with a rally point at the goal: ArduCopter's
    // return would stop there.
    let mut at_goal = c.mission.clone();
    let gp = at(&t, g[0], g[1]);
    let alt = at_goal.rally[0].alt_m;
    at_goal.rally.push(RallyPoint::new(
        gp.lat_deg,
        gp.lon_deg,
        f64::from(alt),
        AltFrame::Relative,
    ));
    let a = Aircraft::defaults(VehicleKind::Multirotor);
    let limits = check_limits(&t, &r);
    let settings = mavplan::mission::flight::FlightSettings {
        turn_radius_m: 0.0,
        climb_deg: a.max_climb_deg,
        descent_deg: a.max_descent_deg,
        rtl_alt_above_home_m: c.rtl_alt_above_home_m,
        rtl_loiter_radius_m: 0.0,
    };
    let check = |m: &Mission, s: &mavplan::mission::flight::FlightSettings| {
        mavplan::mission::mission_check::check_mission_with(m, &t.grid, &t.frame, &limits, &a, s)
            .unwrap()
    };
    assert!(check(&c.mission, &settings).ok());
    let bad = check(&at_goal, &settings);
    let kinds: Vec<ProblemKind> = bad.problems.iter().map(|p| p.kind).collect();
    assert_eq!(
        kinds,
        vec![ProblemKind::ReturnsToRallyPoint],
        "{:?}",
        bad.problems
    );
    assert!(
        bad.problems[0].message.contains("rally point 2 is 0.00 km"),
        "{}",
        bad.problems[0].message
    );

    // PX4 returns to the closest of home and the rally points: every point of a straight
    // route is nearer its end than home is, so none is kept.
    let (_, c) = plan(Firmware::Px4);
    assert!(c.mission.rally.is_empty(), "{:?}", c.mission.rally);
}
