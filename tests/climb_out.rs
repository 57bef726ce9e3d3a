//! A fixed wing whose straight take-off would fly into a ridge 2 km ahead: the check
//! refuses a mission that climbs there on NAV_TAKEOFF, and the library turns the same
//! route into a take-off to `takeoff_agl` followed by a loiter-to-altitude climb that
//! passes. Geometry is worked by hand (12° climb, 60 m take-off, ridge 700 m high).

use mavplan::Wgs84;
use mavplan::mission::build::EndAction;
use mavplan::mission::check::ProblemKind;
use mavplan::mission::mission_check::check_mission;
use mavplan::mission::{
    Aircraft, AltFrame, Firmware, Home, Mission, MissionItem, VehicleKind, cmd, mav_type,
};
use mavplan::pipeline::{
    MissionRequest, Terrain, check_limits, mission_from_curve, takeoff_advice, takeoff_headings,
};
use mavplan::terrain::{ElevationGrid, LocalFrame};

const X0: f64 = 590_000.0;
const Y0: f64 = 5_200_000.0;
const CELL: f64 = 30.0;
const N: usize = 300; // 9 km square

/// Start (local metres) near the south edge; the ridge runs east-west 2 km north of it.
const START: [f64; 2] = [X0 + 4500.0, Y0 - 8000.0];
const RIDGE_Y: f64 = Y0 - 6000.0;

/// The 9 km square of heights `h` (rows from the north) with its north-west corner at
/// (X0, Y0), in the UTM frame of (46.9, -121.8).
fn terrain_of(h: Vec<f32>) -> Terrain {
    let grid = ElevationGrid::new(X0, Y0, CELL, N, N, h);
    let frame = LocalFrame::utm_for(Wgs84::new(46.9, -121.8).unwrap()).unwrap();
    Terrain::from_parts(grid, frame)
}

/// A straight curve north from START, `n` steps of `step_m`, at `alt_m` AMSL.
fn north(n: usize, step_m: f64, alt_m: f64) -> Vec<[f64; 3]> {
    (0..=n)
        .map(|i| [START[0], START[1] + step_m * i as f64, alt_m])
        .collect()
}

/// A 500 m plain with an east-west band `height_m` high across it: the rows whose
/// centre's y is `in_band`.
fn plain_with_band(in_band: impl Fn(f64) -> bool, height_m: f32) -> Terrain {
    let mut h = vec![500f32; N * N];
    for r in 0..N {
        let y = Y0 - (r as f64 + 0.5) * CELL;
        if in_band(y) {
            h[r * N..(r + 1) * N].fill(height_m);
        }
    }
    terrain_of(h)
}

/// A 500 m plain with a wall of 1200 m, three cells thick, across it at RIDGE_Y.
fn terrain() -> Terrain {
    plain_with_band(|y| (y - RIDGE_Y).abs() < 1.5 * CELL, 1200.0)
}

fn at(t: &Terrain, x: f64, y: f64) -> Wgs84 {
    t.frame.to_wgs84(x, y).unwrap()
}

fn request(t: &Terrain) -> MissionRequest {
    let mut r = MissionRequest::new(
        at(t, START[0], START[1]),
        at(t, START[0], START[1] + 1000.0),
        at(t, START[0], START[1] + 6000.0),
        150.0,
        2500.0,
        VehicleKind::FixedWing,
    );
    r.firmware = Firmware::Px4;
    r.frame = AltFrame::Relative;
    r
}

#[test]
fn a_takeoff_climbing_into_the_ridge_is_refused_with_the_place_and_numbers() {
    let t = terrain();
    let r = request(&t);
    let s = at(&t, START[0], START[1]);
    let goal = at(&t, START[0], START[1] + 6000.0);
    // As a ground station writes it: NAV_TAKEOFF at home to 1600 m, then the goal.
    let mut m = Mission::new(Firmware::Px4, mav_type::FIXED_WING);
    m.home = Some(Home::new(s.lat_deg, s.lon_deg, 500.0));
    m.items.push(MissionItem::nav(
        cmd::NAV_TAKEOFF,
        s.lat_deg,
        s.lon_deg,
        1600.0,
        AltFrame::Relative,
        [15.0, 0.0, 0.0, f32::NAN],
    ));
    m.items.push(MissionItem::nav(
        cmd::NAV_LOITER_UNLIM,
        goal.lat_deg,
        goal.lon_deg,
        1600.0,
        AltFrame::Relative,
        [0.0, 0.0, 100.0, f32::NAN],
    ));
    let a = Aircraft::defaults(VehicleKind::FixedWing);
    let limits = check_limits(&t, &r);
    let c = check_mission(&m, &t.grid, &t.frame, &limits, &a, a.turn_radius_m).unwrap();
    assert!(!c.ok());
    // At 12° the climb is 2000 tan 12° = 425 m above the plain at the ridge's foot,
    // 275 m below its 700 m crest (less by the 45 m half-thickness beyond it). That
    // is on the climb-out (2 km from the launch, where it needs 0.24 x 1970 tan 12° =
    // 100 m), in the ground.
    let p = c
        .problems
        .iter()
        .find(|p| p.kind == ProblemKind::HitsTerrain)
        .unwrap_or_else(|| panic!("{:?}", c.problems));
    assert!(p.message.starts_with("takeoff at item 0"), "{}", p.message);
    let below: f64 = p
        .message
        .split(" passes ")
        .nth(1)
        .and_then(|m| m.split(" m below").next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("{}", p.message));
    let foot = 1200.0 - 500.0 - (2000.0 - 45.0) * 12f64.to_radians().tan();
    let top = 1200.0 - 500.0 - (2000.0 + 45.0) * 12f64.to_radians().tan();
    assert!(
        below > top - 30.0 && below < foot + 30.0,
        "{below} not in {top}..{foot}"
    );
    let place = t.frame.to_local(p.at.unwrap()).unwrap();
    assert!((place.1 - RIDGE_Y).abs() < 100.0, "{place:?}");
}

#[test]
fn the_library_plans_the_same_route_as_a_take_off_then_a_spiral_that_passes() {
    let t = terrain();
    let r = request(&t);
    // The curve: straight north from the start to the goal at 1500 m, 300 m over the ridge.
    let curve = north(400, 15.0, 1500.0);
    let checked = mission_from_curve(&t, &r, &curve).unwrap();
    assert!(checked.check.ok(), "{:?}", checked.check.problems);
    let m = &checked.mission;
    // NAV_TAKEOFF to 60 m only, 60 / tan 12° = 282.3 m north of home, heading 0°.
    let tk = m.items[0];
    assert_eq!(tk.command, cmd::NAV_TAKEOFF);
    assert_eq!(tk.alt_m, 60.0);
    let top = t
        .frame
        .to_local(Wgs84::new(tk.lat_deg(), tk.lon_deg()).unwrap())
        .unwrap();
    assert!((top.1 - START[1] - 60.0 / 12f64.to_radians().tan()).abs() < 0.05);
    assert!((top.0 - START[0]).abs() < 0.05);
    assert!(
        tk.params[3] == 0.0 || tk.params[3] == 360.0,
        "{}",
        tk.params[3]
    );
    // The climb to the route is a loiter-to-altitude helix, south of the ridge.
    let helix = m
        .items
        .iter()
        .find(|i| i.command == cmd::NAV_LOITER_TO_ALT)
        .expect("a loiter-to-altitude climb");
    let c = t
        .frame
        .to_local(Wgs84::new(helix.lat_deg(), helix.lon_deg()).unwrap())
        .unwrap();
    assert!(c.1 < RIDGE_Y - 150.0, "{c:?}");
    assert!((helix.params[1].abs() as f64 - r.aircraft.turn_radius_m).abs() < 0.01);
    assert!(
        checked
            .check
            .parts
            .iter()
            .any(|p| p.kind == "helix" && p.ok)
    );
}

#[test]
fn the_spiral_mission_reads_back_the_same_flight_from_every_format() {
    use mavplan::formats::Format;
    let t = terrain();
    let r = request(&t);
    let curve = north(400, 15.0, 1500.0);
    let m = mission_from_curve(&t, &r, &curve).unwrap().mission;
    let a = r.aircraft;
    let limits = check_limits(&t, &r);
    for f in [
        Format::QgcPlan,
        Format::Waypoints,
        Format::GeoJson,
        Format::Kml,
    ] {
        let back = f.parse(&f.render(&m).unwrap(), Firmware::Px4).unwrap();
        let helix = |m: &Mission| {
            m.items
                .iter()
                .find(|i| i.command == cmd::NAV_LOITER_TO_ALT)
                .copied()
        };
        let (h0, h1) = (
            helix(&m).unwrap(),
            helix(&back).expect("{f:?} keeps the helix"),
        );
        assert_eq!(
            (h0.lat_e7, h0.lon_e7, h0.alt_m),
            (h1.lat_e7, h1.lon_e7, h1.alt_m)
        );
        assert_eq!(h0.params[..2], h1.params[..2], "{f:?}");
        let c = check_mission(&back, &t.grid, &t.frame, &limits, &a, a.turn_radius_m).unwrap();
        assert!(c.ok(), "{f:?}: {:?}", c.problems);
    }
}

/// A 500 m plain with a 2500 m block (x 3.5..5.5 km, y -8.5..-3.5 km from the corner)
/// between the start and the goal, above the 2000 m ceiling.
fn block_terrain() -> Terrain {
    let mut h = vec![500f32; N * N];
    for r in 0..N {
        let y = -(r as f64 + 0.5) * CELL;
        for c in 0..N {
            let x = (c as f64 + 0.5) * CELL;
            if (3500.0..=5500.0).contains(&x) && (-8500.0..=-3500.0).contains(&y) {
                h[r * N + c] = 2500.0;
            }
        }
    }
    terrain_of(h)
}

#[test]
fn a_return_home_blocked_above_the_ceiling_flies_the_route_back_first() {
    use mavplan::mission::build::EndAction;
    let t = block_terrain();
    let (sx, sy) = (X0 + 1500.0, Y0 - 8000.0);
    let (gx, gy) = (X0 + 7500.0, Y0 - 8000.0);
    let mut r = MissionRequest::new(
        at(&t, sx, sy),
        at(&t, sx, sy + 1000.0),
        at(&t, gx, gy),
        150.0,
        2000.0,
        VehicleKind::FixedWing,
    );
    r.firmware = Firmware::Px4;
    r.frame = AltFrame::Relative;
    r.end = EndAction::Rtl;
    // Round the block at 1500 m: north 6.5 km, east 6 km, south 6.5 km to the goal.
    let mut curve: Vec<[f64; 3]> = Vec::new();
    let corners = [[sx, sy], [sx, Y0 - 1500.0], [gx, Y0 - 1500.0], [gx, gy]];
    for w in corners.windows(2) {
        let l = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
        let n = (l / 15.0).ceil() as usize;
        for j in 0..n {
            let f = j as f64 / n as f64;
            curve.push([
                w[0][0] + f * (w[1][0] - w[0][0]),
                w[0][1] + f * (w[1][1] - w[0][1]),
                1500.0,
            ]);
        }
    }
    curve.push([gx, gy, 1500.0]);
    let checked = mission_from_curve(&t, &r, &curve).unwrap();
    assert!(checked.check.ok(), "{:?}", checked.check.problems);
    // Straight home from the goal would need 2500 + 150 - 500 = 2150 m above home,
    // 2650 m AMSL, over the ceiling. From the north-west of the route the line home
    // runs over the plain: 150 m clearance above a 500 m plain from a 500 m home, and
    // the parameter in whole metres with one to spare: 151 m.
    assert_eq!(checked.rtl_alt_above_home_m, Some(151.0));
    let m = &checked.mission;
    assert_eq!(m.items.last().unwrap().command, cmd::NAV_RETURN_TO_LAUNCH);
    let local = |i: &MissionItem| {
        t.frame
            .to_local(Wgs84::new(i.lat_deg(), i.lon_deg()).unwrap())
            .unwrap()
    };
    // It turns round at the goal on a loiter-to-altitude circle ...
    let goal_at = m
        .items
        .iter()
        .position(|i| {
            let p = local(i);
            i.command == cmd::NAV_WAYPOINT && (p.0 - gx).hypot(p.1 - gy) < 1.0
        })
        .expect("the goal waypoint");
    assert_eq!(m.items[goal_at + 1].command, cmd::NAV_LOITER_TO_ALT);
    // ... and returns from a waypoint whose line home keeps west of the block (its
    // 30 m margin and the 57 m circle at home included).
    let last = m.items[m.items.len() - 2];
    assert_eq!(last.command, cmd::NAV_WAYPOINT);
    let from = local(&last);
    assert!(from.0 < X0 + 3500.0 - 30.0, "returns from {from:?}");
    assert!(
        checked
            .check
            .notes
            .iter()
            .any(|n| n.contains("flies the route back")),
        "{:?}",
        checked.check.notes
    );
}

/// A 500 m plain with a 1200 m wall across it whose first cell centre is 180 m north of
/// the start (the last plain cell centre 150 m): bilinear, the ground passes the 60 m
/// a take-off climbs to about 152.6 m north of the start (150 + 30 * 60 / 700).
fn wall_terrain() -> (Terrain, [f64; 2]) {
    let n = 200;
    let mut h = vec![500f32; n * n];
    // The start is the centre of cell (150, 100); rows count down from Y0.
    let start = [X0 + 100.5 * CELL, Y0 - 150.5 * CELL];
    for r in 0..n {
        let y = Y0 - (r as f64 + 0.5) * CELL;
        if y >= start[1] + 180.0 - 1e-6 {
            for c in 0..n {
                h[r * n + c] = 1200.0;
            }
        }
    }
    let grid = ElevationGrid::new(X0, Y0, CELL, n, n, h);
    let frame = LocalFrame::utm_for(Wgs84::new(46.9, -121.8).unwrap()).unwrap();
    (Terrain::from_parts(grid, frame), start)
}

#[test]
fn a_take_off_heading_into_a_wall_gets_the_headings_that_clear() {
    // By hand: NAV_TAKEOFF runs 60 / tan 12° = 282 m. On heading θ (from grid north)
    // the corridor's northern edge, 30 m to the side, meets the face (y ≈ 152.6 m) at
    // d = (152.6 - 30 |sin θ|) / cos θ: 297 m at θ = 65° (clear), 253 m at 60° (into
    // the wall). Southward the plain runs on for kilometres.
    let (t, s) = wall_terrain();
    let mut r = MissionRequest::new(
        at(&t, s[0], s[1]),
        at(&t, s[0], s[1] + 500.0), // due north, into the wall
        at(&t, s[0] - 3000.0, s[1] - 3000.0),
        150.0,
        2500.0,
        VehicleKind::FixedWing,
    );
    r.firmware = Firmware::Px4;
    let hs = takeoff_headings(&t, &r).unwrap();
    let clear: Vec<i64> = hs.iter().map(|h| h.bearing_deg.round() as i64).collect();
    for b in (65..=295).step_by(5) {
        assert!(clear.contains(&b), "{b}° should clear: {clear:?}");
    }
    for b in (0..=60).step_by(5).chain((300..=355).step_by(5)) {
        assert!(!clear.contains(&b), "{b}° runs into the wall: {clear:?}");
    }
    // Nearest to the heading asked (north) first; its direction point is on it.
    let first = hs[0];
    assert!(
        [65, 295].contains(&(first.bearing_deg.round() as i64)),
        "{first:?}"
    );
    let (x, y) = t.frame.to_local(first.direction).unwrap();
    let bearing = (x - s[0]).atan2(y - s[1]).to_degrees().rem_euclid(360.0);
    assert!((bearing - first.bearing_deg).abs() < 0.01, "{bearing}");
    // The operator is told; a heading that clears gets no advice.
    let advice = takeoff_advice(&t, &r).unwrap().expect("advice");
    assert!(advice.contains("headings 65°–295°"), "{advice}");
    r.direction = at(&t, s[0], s[1] - 500.0);
    assert_eq!(takeoff_advice(&t, &r).unwrap(), None);
    // A multirotor climbs vertically: no heading to advise.
    r.direction = at(&t, s[0], s[1] + 500.0);
    r.aircraft = Aircraft::defaults(VehicleKind::Multirotor);
    assert_eq!(takeoff_advice(&t, &r).unwrap(), None);
}

/// A multirotor climbing vertically beside a bank: the plain at 500 m, and from 21 m
/// north of the start (a cell boundary on this 6 m grid) a bank at 511 m. With the 30 m
/// lateral margin all round, by hand: at a height z above the start the clearance over
/// the margin is z - 11 (the bank is inside it to the north, the plain is 0 to the
/// east); the clearance of 15 m is reached at z = 26 m and held to the 60 m top. The
/// climb passes. Probing the margin as two crossings (east-west first, then north-south)
/// saw 15 m on the first crossing at z = 15 and 4 m on the second at the same height,
/// and failed the take-off for losing a clearance it never had.
#[test]
fn a_vertical_take_off_beside_a_bank_has_the_clearance_once_it_is_above_it_all_round() {
    vertical_take_off_beside_a_bank(false);
    // The same bank to the east: a probe across the track alone (north-south) would
    // not see it, and so must not decide that the climb has the clearance.
    vertical_take_off_beside_a_bank(true);
}

fn vertical_take_off_beside_a_bank(east: bool) {
    let (x0, y0, cell, n) = (X0, Y0, 6.0, 400);
    let start = [x0 + 200.5 * cell, y0 - 200.5 * cell];
    let mut h = vec![500f32; n * n];
    for r in 0..n {
        let y = y0 - (r as f64 + 0.5) * cell;
        for c in 0..n {
            let x = x0 + (c as f64 + 0.5) * cell;
            let beyond = if east {
                x > start[0] + 21.0
            } else {
                y > start[1] + 21.0
            };
            if beyond {
                h[r * n + c] = 511.0;
            }
        }
    }
    let grid = ElevationGrid::new(x0, y0, cell, n, n, h);
    let frame = LocalFrame::utm_for(Wgs84::new(46.9, -121.8).unwrap()).unwrap();
    let t = Terrain::from_parts(grid, frame);
    let s = at(&t, start[0], start[1]);
    // Away from the bank: south-east, or south-west when the bank is east.
    let away = if east {
        at(&t, start[0] - 1000.0, start[1] - 200.0)
    } else {
        at(&t, start[0] + 1000.0, start[1] - 200.0)
    };
    let mut m = Mission::new(Firmware::ArduPilot, mav_type::QUADROTOR);
    m.home = Some(Home::new(s.lat_deg, s.lon_deg, 500.0));
    m.items.push(MissionItem::nav(
        cmd::NAV_TAKEOFF,
        s.lat_deg,
        s.lon_deg,
        60.0,
        AltFrame::Relative,
        [0.0; 4],
    ));
    m.items.push(MissionItem::nav(
        cmd::NAV_LOITER_UNLIM,
        away.lat_deg,
        away.lon_deg,
        60.0,
        AltFrame::Relative,
        [0.0, 0.0, 50.0, f32::NAN],
    ));
    let mut r = MissionRequest::new(s, away, away, 15.0, 2500.0, VehicleKind::Multirotor);
    r.lateral_margin_m = 30.0;
    let a = Aircraft::defaults(VehicleKind::Multirotor);
    let limits = check_limits(&t, &r);
    let c = check_mission(&m, &t.grid, &t.frame, &limits, &a, a.turn_radius_m).unwrap();
    assert!(c.ok(), "{:?}", c.problems);
    // The bank is inside the margin: the take-off's probes see it. At the top the
    // clearance over the margin is 60 - 11 = 49 m, not the 60 m over the start alone.
    let takeoff = &c.parts[0];
    assert!(takeoff.min_clearance_m.unwrap() < 0.0); // on the ground beside the bank
    if !east {
        // The leg leaves south-east with the bank beside its first metres.
        let cl = c.parts[1].min_clearance_m.unwrap();
        assert!((cl - 49.0).abs() < 0.5, "{cl}");
    }
}

/// A 500 m plain with a gully 150 m deep across the take-off line, 90 to 240 m north of
/// the start (five 30 m cells).
fn gully_terrain() -> Terrain {
    plain_with_band(|y| (90.0..=240.0).contains(&(y - START[1])), 350.0)
}

/// A fixed wing's NAV_TAKEOFF from START (ground 500 m) to `takeoff_m` relative, then
/// NAV_LOITER_UNLIM at `far` at `far_m` relative, checked with a 150 m clearance and a
/// 30 m lateral margin.
fn check_takeoff_then_loiter(
    t: &Terrain,
    takeoff_m: f64,
    far: Wgs84,
    far_m: f64,
) -> mavplan::mission::mission_check::MissionCheck {
    let s = at(t, START[0], START[1]);
    let mut m = Mission::new(Firmware::ArduPilot, mav_type::FIXED_WING);
    m.home = Some(Home::new(s.lat_deg, s.lon_deg, 500.0));
    m.items.push(MissionItem::nav(
        cmd::NAV_TAKEOFF,
        s.lat_deg,
        s.lon_deg,
        takeoff_m,
        AltFrame::Relative,
        [15.0, 0.0, 0.0, f32::NAN],
    ));
    m.items.push(MissionItem::nav(
        cmd::NAV_LOITER_UNLIM,
        far.lat_deg,
        far.lon_deg,
        far_m,
        AltFrame::Relative,
        [0.0, 0.0, 0.0, f32::NAN],
    ));
    let mut r = MissionRequest::new(s, far, far, 150.0, 2500.0, VehicleKind::FixedWing);
    r.lateral_margin_m = 30.0;
    let a = Aircraft::defaults(VehicleKind::FixedWing);
    let limits = check_limits(t, &r);
    check_mission(&m, &t.grid, &t.frame, &limits, &a, a.turn_radius_m).unwrap()
}

#[test]
fn a_climb_out_over_a_gully_does_not_start_the_clearance_there() {
    // Found on the corpus (everest-08, everest-12, exploradores-01: refused by 0.4 to
    // 1.4 m): a take-off over falling ground is for a moment the clearance above the
    // ground, and a check that starts the clearance there held the rest of the climb
    // to it. By hand: at 12° the take-off line is at 500 + d tan 12° (60 m at
    // d = 282 m); over the gully's middle (d = 165 m) that is 535 m, 185 m above its
    // 350 m floor (the 150 m clearance); past it, at d = 270 m, 557 m over the plain:
    // 57 m, where the climb-out needs 0.24 x (270 - 30) tan 12° = 12 m (measured from
    // the edge of the 30 m launch site). Then a climb at 11° to a waypoint 3 km on is
    // 583 m above the plain where the clearance starts to hold
    // (30 + 150 / (0.24 tan 12°) = 2971 m from the launch).
    let t = gully_terrain();
    let far = at(&t, START[0], START[1] + 282.0 + 3000.0);
    let top_alt = 60.0 + 3000.0 * 11f64.to_radians().tan();
    let c = check_takeoff_then_loiter(&t, 60.0, far, top_alt);
    assert!(c.ok(), "{:?}", c.problems);
}

/// The plain with a ridge three cells thick across the take-off line, `top_m` high,
/// its middle 1500 m north of the start.
fn ridge_at_1500(top_m: f32) -> Terrain {
    plain_with_band(|y| (y - (START[1] + 1500.0)).abs() < 1.5 * CELL, top_m)
}

#[test]
fn on_the_climb_out_the_height_needed_grows_with_the_distance_from_the_launch() {
    // A take-off at 12° to 600 m, straight north over a ridge 1500 m out. By hand: the
    // climb-out needs 0.24 x tan 12° = 0.051 m per metre flown beyond the 30 m launch
    // site (the 150 m clearance from 2971 m on); at the ridge's near edge (1455 m) the
    // climb is at 500 + 1455 tan 12° = 809 m and needs 73 m, at its far edge (1545 m)
    // 828 m and 77 m. A 700 m ridge leaves 109 m or more: it passes, although that is
    // below the 150 m clearance. A 780 m ridge leaves about 29 to 48 m: refused, by
    // the climb-out rule, with the distance and the height needed.
    let s_xy = START;
    for (top, ok) in [(700f32, true), (780f32, false)] {
        let t = ridge_at_1500(top);
        let far = at(&t, s_xy[0], s_xy[1] + 5000.0);
        let c = check_takeoff_then_loiter(&t, 600.0, far, 600.0);
        assert_eq!(c.ok(), ok, "ridge {top}: {:?}", c.problems);
        if !ok {
            let p = c
                .problems
                .iter()
                .find(|p| p.kind == ProblemKind::BelowClearance)
                .unwrap_or_else(|| panic!("{:?}", c.problems));
            assert!(
                p.message.starts_with("takeoff at item 0") && p.message.contains("climb-out needs"),
                "{}",
                p.message
            );
            let place = t.frame.to_local(p.at.unwrap()).unwrap();
            assert!((place.1 - (s_xy[1] + 1500.0)).abs() < 100.0, "{place:?}");
        }
    }
}

/// Where a canyon's climb-out leads, relative to START: the take-off top (60 m at 12°,
/// 282.3 m north), and the end of a straight canyon from there 15° east of north,
/// 1750 m long.
fn canyon_top() -> [f64; 2] {
    [0.0, 60.0 / 12f64.to_radians().tan()]
}

fn canyon_end() -> [f64; 2] {
    let top = canyon_top();
    let (s, c) = 15f64.to_radians().sin_cos();
    [top[0] + 1750.0 * s, top[1] + 1750.0 * c]
}

/// A plateau at 1500 m cut by a canyon floored at 500 m, 300 m wide: north from 300 m
/// south of START to the take-off top, then 15° east of north to `canyon_end`, which
/// lies in a round basin of 750 m radius.
fn canyon_terrain() -> Terrain {
    let dist_to_segment = |p: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        let (vx, vy) = (b[0] - a[0], b[1] - a[1]);
        let t = (((p[0] - a[0]) * vx + (p[1] - a[1]) * vy) / (vx * vx + vy * vy)).clamp(0.0, 1.0);
        (p[0] - a[0] - t * vx).hypot(p[1] - a[1] - t * vy)
    };
    let (top, end) = (canyon_top(), canyon_end());
    let mut h = vec![1500f32; N * N];
    for r in 0..N {
        for c in 0..N {
            let p = [
                X0 + (c as f64 + 0.5) * CELL - START[0],
                Y0 - (r as f64 + 0.5) * CELL - START[1],
            ];
            let open = dist_to_segment(p, [0.0, -300.0], top) <= 150.0
                || dist_to_segment(p, top, end) <= 150.0
                || (p[0] - end[0]).hypot(p[1] - end[1]) <= 750.0;
            if open {
                h[r * N + c] = 500.0;
            }
        }
    }
    terrain_of(h)
}

#[test]
fn a_climb_out_follows_a_canyon_off_the_take_off_line_to_a_basin_wide_enough_to_circle() {
    // The route flies north at 2000 m over the plateau (clearance 150 m: 1650 m is
    // needed). From the take-off top at 560 m that is 1440 m of climb: 6.8 km straight
    // at 12°, or a helix. The canyon is too narrow for a 300 m circle (300 m wide, 30 m
    // lateral margin) until the basin, 1750 m along it, and it bends 15° off the
    // take-off line at the top: a lead straight north leaves it (1000 m on, the
    // canyon's axis is 268 m east of the take-off line) and so does one turned 30°.
    // By hand, the circles that fit: tangent to the canyon's axis 1500 m or more along
    // it (250 m before its end, the circle's far side is 250² + 300² = 390² m from the
    // basin's centre, 390 + 300 + 30 = 720 m < 750 m); one 1250 m along reaches 883 m.
    let t = canyon_terrain();
    let mut r = request(&t);
    r.aircraft.turn_radius_m = 300.0;
    let curve = north(400, 15.0, 2000.0);
    let checked = mission_from_curve(&t, &r, &curve).unwrap();
    assert!(checked.check.ok(), "{:?}", checked.check.problems);
    let m = &checked.mission;
    let local = |it: &MissionItem| {
        let p = t
            .frame
            .to_local(Wgs84::new(it.lat_deg(), it.lon_deg()).unwrap())
            .unwrap();
        [p.0 - START[0], p.1 - START[1]]
    };
    let helix = m
        .items
        .iter()
        .find(|i| i.command == cmd::NAV_LOITER_TO_ALT)
        .expect("a loiter-to-altitude climb");
    let (c, end) = (local(helix), canyon_end());
    assert!(
        (c[0] - end[0]).hypot(c[1] - end[1]) + 300.0 + 30.0 <= 750.0,
        "the helix round {c:?} does not lie in the basin round {end:?}"
    );
    // The lead to it follows the canyon: its waypoint lies on the canyon's axis.
    let lead = m
        .items
        .iter()
        .take_while(|i| i.command != cmd::NAV_LOITER_TO_ALT)
        .find(|i| i.command == cmd::NAV_WAYPOINT)
        .expect("a lead waypoint before the helix");
    let (p, top) = (local(lead), canyon_top());
    let along = [(end[0] - top[0]) / 1750.0, (end[1] - top[1]) / 1750.0];
    let off = ((p[0] - top[0]) * along[1] - (p[1] - top[1]) * along[0]).abs();
    assert!(
        off < 120.0,
        "the lead waypoint {p:?} is {off} m off the canyon's axis"
    );
}

#[test]
fn a_multirotor_climbs_along_its_first_leg_instead_of_straight_up_to_the_route() {
    // A route straight north at 1200 m AMSL for 5 km, 700 m above the 500 m plain. The
    // multirotor's take-off used to climb straight up to it; now only as high as the
    // first leg needs to climb the rest within the clearance (150 m, plus the
    // centimetre of file rounding) and its 45° limit.
    // By hand, over the bare plain: the clearance itself, 150 m (to the metre the
    // search resolves). Over a ridge band three cells thick 1 km out, 900 m high: the
    // ground rises from 500 m at the cell centre 935 m out to 900 m at 965 m (the DEM
    // is bilinear); the leg from z0 to 1200 m at 5000 m is 150 m above it there when
    // z0 + (1200 - z0) x 965 / 5000 = 1050, z0 = 1014.1 m; the probe before it (its
    // rectangle reaches the crest, 15 m back) needs 1014.8 m.
    for (ridge, lo, hi, land) in [
        (false, 150.0, 151.1, false),
        (true, 513.5, 518.0, false),
        (false, 150.0, 151.1, true),
    ] {
        let t = if ridge {
            plain_with_band(|y| (y - (START[1] + 1000.0)).abs() < 1.5 * CELL, 900.0)
        } else {
            plain_with_band(|_| false, 0.0)
        };
        let mut r = MissionRequest::new(
            at(&t, START[0], START[1]),
            at(&t, START[0], START[1] + 500.0),
            at(&t, START[0], START[1] + 5000.0),
            150.0,
            2500.0,
            VehicleKind::Multirotor,
        );
        r.frame = AltFrame::Relative;
        if land {
            r.end = EndAction::Land;
        }
        let curve = north(500, 10.0, 1200.0);
        let checked = mission_from_curve(&t, &r, &curve).unwrap();
        assert!(checked.check.ok(), "{:?}", checked.check.problems);
        if land {
            // And NAV_LAND comes down from the clearance over the goal, the last leg
            // having descended from the route.
            let items = &checked.mission.items;
            assert_eq!(items.last().unwrap().command, cmd::NAV_LAND);
            let before = items[items.len() - 2];
            let alt = f64::from(before.alt_m);
            assert!(
                (150.0..=151.1).contains(&alt),
                "the last waypoint at {alt} m"
            );
        }
        let tk = checked.mission.items[0];
        assert_eq!(tk.command, cmd::NAV_TAKEOFF);
        let alt = f64::from(tk.alt_m);
        assert!(
            (lo..=hi).contains(&alt),
            "ridge {ridge}: the take-off climbs to {alt} m above home, not {lo}..{hi}"
        );
    }
}

#[test]
fn a_fixed_wing_route_climbs_from_the_start_at_half_its_limit_over_a_ridge() {
    // A route straight north for 7.5 km at 2400 m AMSL over the 500 m plain, and a ridge
    // band 5 km out, 1700 m high (two cells, the ground rising from 500 m at the cell
    // centre 4955 m out to 1700 m at 4985 m). The one leg is split at the crest, 4985 m
    // out (split_at_crests; its first-leg variant is the shorter flight here), and the
    // route is capped by a climb at half the 12° limit (less the 0.1° margin: 5.95°,
    // tan 0.10422) from the clearance over the start (650 m), raised as little as its
    // check allows, plus 5 m (RAMP_SLACK_M): 150 m over the crest's first centre when
    // 650 + h + 0.10422 x 4985 = 1850, h = 680.5 m. Then the descent to the goal at half
    // the limit, from the clearance over the goal (650 m), is raised until the crest
    // waypoint keeps its 1850 m: 650 + h + 0.10422 x (7500 - 4985) = 1850, h = 937.9 m,
    // so the goal stands at 1587.9 m AMSL, 1087.9 m above home, plus the 5 m, the metre
    // of the search and the few metres the probe rectangles after the crest reach
    // back onto it: 1092.9 to 1101 m above home (unsplit, the leg from the start carries
    // the route over the crest and the goal has to stay at 1612 m or more; the route as
    // given is at 1900 m).
    let t = plain_with_band(|y| (y - (START[1] + 5000.0)).abs() < 1.5 * CELL, 1700.0);
    let mut r = request(&t);
    r.goal = at(&t, START[0], START[1] + 7500.0);
    let curve = north(500, 15.0, 2400.0);
    let checked = mission_from_curve(&t, &r, &curve).unwrap();
    assert!(checked.check.ok(), "{:?}", checked.check.problems);
    let goal = checked.mission.items.last().unwrap();
    assert_eq!(goal.command, cmd::NAV_LOITER_UNLIM);
    let alt = f64::from(goal.alt_m);
    assert!(
        (1092.9..=1101.0).contains(&alt),
        "the goal at {alt} m above home"
    );
}

#[test]
fn a_fixed_wing_route_climbs_to_a_ridge_on_a_later_leg_instead_of_over_it_from_the_start() {
    // North 1.5 km from the start, then 20° east of north for 6 km, at 2400 m AMSL,
    // over the 500 m plain and the 1700 m ridge band 5 km north of the start (as in the
    // test above). The ridge lies on the second leg, 5 km - 1.5 km = 3.5 km north of the
    // bend, 3.5 / cos 20° = 3.725 km along it: 62 % of the leg, so the leg is split
    // there (split_at_crests) and the ramp from the start (half the 12° limit, less the
    // 0.1° margin: tan 5.95° = 0.10422, from the 650 m clearance over the start) only
    // has to clear the crest at that point: 150 m over 1700 m, 1850 m, at
    // 1.5 + 3.725 = 5.225 km along the path, h = 1850 - 650 - 0.10422 x 5225 = 655.5 m.
    // A waypoint d metres along the path then stands at 650 + 655.5 + 0.10422 d m AMSL,
    // 805.5 + 0.10422 d above home, plus the metre of the search, the 5 m of slack and
    // the few metres the check's probe rectangles reach towards the crest: at most
    // 10 m more. There is a waypoint over the crest, 1850 m AMSL (1350 m above home)
    // at least; unsplit, the leg over the crest has none, and the goal end carries it
    // over (the descent to the goal cannot lower it).
    let t = plain_with_band(|y| (y - (START[1] + 5000.0)).abs() < 1.5 * CELL, 1700.0);
    let (s20, c20) = 20f64.to_radians().sin_cos();
    let bend = [START[0], START[1] + 1500.0];
    let mut curve: Vec<[f64; 3]> = (0..=100)
        .map(|i| [START[0], START[1] + 15.0 * i as f64, 2400.0])
        .collect();
    curve.extend((1..=400).map(|i| {
        let d = 15.0 * i as f64;
        [bend[0] + s20 * d, bend[1] + c20 * d, 2400.0]
    }));
    let end = *curve.last().unwrap();
    let mut r = request(&t);
    r.goal = at(&t, end[0], end[1]);
    let checked = mission_from_curve(&t, &r, &curve).unwrap();
    assert!(checked.check.ok(), "{:?}", checked.check.problems);
    let m = &checked.mission;
    let local = |it: &mavplan::mission::MissionItem| {
        let p = t
            .frame
            .to_local(Wgs84 {
                lat_deg: it.lat_e7 as f64 * 1e-7,
                lon_deg: it.lon_e7 as f64 * 1e-7,
            })
            .unwrap();
        [p.0, p.1]
    };
    let waypoints: Vec<([f64; 2], f64)> = m
        .items
        .iter()
        .filter(|it| it.command == cmd::NAV_WAYPOINT)
        .map(|it| (local(it), f64::from(it.alt_m)))
        .collect();
    // Every position flown to before the crest after the take-off (the climb-out's
    // lead and helix, which may join the route past the bend, and the waypoints of the
    // route, which cuts the bend, on the second leg) is at most 805.5 + 0.10422 d
    // (+ 10 m) above home: d its distance along the path from the start, or, off the
    // second leg, at least its distance from the start.
    let before_crest: Vec<([f64; 2], f64)> = m
        .items
        .iter()
        .filter(|it| it.is_positional() && it.command != cmd::NAV_TAKEOFF)
        .map(|it| (local(it), f64::from(it.alt_m)))
        .filter(|(p, _)| p[1] < START[1] + 4900.0)
        .collect();
    assert!(!before_crest.is_empty(), "{waypoints:?}");
    for (p, alt) in &before_crest {
        let d = if p[1] > bend[1] {
            1500.0 + (p[0] - bend[0]).hypot(p[1] - bend[1])
        } else {
            (p[0] - START[0]).hypot(p[1] - START[1])
        };
        let most = 805.5 + 0.10422 * d + 10.0;
        assert!(
            *alt <= most,
            "{alt} m above home {d:.0} m along, more than {most:.1}: {waypoints:?}"
        );
    }
    assert!(
        waypoints
            .iter()
            .any(|(p, alt)| (p[1] - (START[1] + 5000.0)).abs() < 2.0 * CELL && *alt >= 1350.0),
        "a waypoint over the crest, 150 m above it: {waypoints:?}"
    );
}

#[test]
fn a_crest_that_needs_a_steep_climb_from_the_start_is_reached_without_a_helix() {
    // North 3 km from the start, then east 4 km, at 2400 m AMSL over the 500 m plain,
    // and a north-south ridge band 1450 m high crossing the east leg 3 km after the
    // bend, 6 km along the path. Keeping 150 m over it, 1600 m, from the clearance over
    // the start (650 m): the ramp at half the 12° limit (less the 0.1° margin: 5.95°,
    // tan 0.10422) must be raised by 1600 - 650 - 0.10422 x 6000 = 325 m, and holds the
    // bend (3 km along) at 650 + 325 + 313 = 1288 m; the ramp at 0.8 of the limit
    // (9.52°, tan 0.1677) clears the crest unraised (650 + 1006 = 1656 m) and holds the
    // bend at 650 + 503 = 1153 m. The climb-out climbs at 12° (tan 0.2126) from the
    // take-off's top, 60 m over the start (560 m): 1198 m after the 3 km to the bend.
    // So at half the limit it has to circle up the last 90 m, and at 0.8 it need not.
    // Since session 12 the climb-out may also join the route past the bend and cut its
    // corner, which needs a short helix to clear the crest sooner: kept only where it
    // flies less than any flight round the bend, which is at least the two legs less
    // what a fillet at the 57.2 m turn radius (18 m/s at 30° of bank) cuts off a right
    // angle, 3000 + 3990 - (2 - π/2) 57.2 = 6965.4 m.
    let round_the_bend_m = 3000.0 + 3990.0 - (2.0 - std::f64::consts::FRAC_PI_2) * 57.2;
    let ridge_x = START[0] + 3000.0;
    let mut h = vec![500f32; N * N];
    for r in 0..N {
        for c in 0..N {
            let x = X0 + (c as f64 + 0.5) * CELL;
            if (x - ridge_x).abs() < 1.5 * CELL {
                h[r * N + c] = 1450.0;
            }
        }
    }
    let t = terrain_of(h);
    let bend = [START[0], START[1] + 3000.0];
    let mut curve: Vec<[f64; 3]> = (0..=200)
        .map(|i| [START[0], START[1] + 15.0 * i as f64, 2400.0])
        .collect();
    curve.extend((1..=266).map(|i| [bend[0] + 15.0 * i as f64, bend[1], 2400.0]));
    let end = *curve.last().unwrap();
    let mut r = request(&t);
    r.goal = at(&t, end[0], end[1]);
    let checked = mission_from_curve(&t, &r, &curve).unwrap();
    assert!(checked.check.ok(), "{:?}", checked.check.problems);
    // No loiter-to-altitude climbs (one may turn the climb-out onto the route at the
    // altitude it has reached), unless the flight cuts the bend.
    let pos: Vec<_> = checked
        .mission
        .items
        .iter()
        .filter(|it| it.is_positional())
        .collect();
    let flown = checked.check.flown_length_3d_m;
    for w in pos.windows(2) {
        assert!(
            w[1].command != cmd::NAV_LOITER_TO_ALT
                || w[1].alt_m <= w[0].alt_m + 1.0
                || flown < round_the_bend_m,
            "a helix climbing from {} to {} m, and {flown:.0} m flown: {:#?}",
            w[0].alt_m,
            w[1].alt_m,
            checked.mission.items
        );
    }
}

/// The climb-out tries whole missions after their climb-out passes its screen, and
/// leaves the ground unread for those whose geometry already fails
/// (`flight::fails_on_geometry`). That holds only if it says "fails" exactly where the
/// check itself finds a turn too tight. Hand-worked: a 90° turn needs R tan 45° = R
/// before and after its waypoint. Its second leg at 0.4 R cannot hold that; at 4 R
/// it can, and the check passes.
#[test]
fn a_turn_its_legs_cannot_hold_fails_on_geometry_before_the_ground_is_read() {
    use mavplan::mission::build::default_loiter_radius_m;
    use mavplan::mission::flight::{FlightSettings, build_flight, fails_on_geometry};
    use mavplan::mission::mission_check::check_mission_with;

    let t = plain_with_band(|_| false, 0.0);
    let r = request(&t);
    let a = Aircraft::defaults(VehicleKind::FixedWing);
    let radius = a.turn_radius_m;
    let limits = check_limits(&t, &r);
    let settings = FlightSettings {
        turn_radius_m: radius,
        climb_deg: a.max_climb_deg,
        descent_deg: a.max_descent_deg,
        rtl_alt_above_home_m: None,
        rtl_loiter_radius_m: default_loiter_radius_m(&a),
    };
    let mission = |second_leg_m: f64| {
        let s = at(&t, START[0], START[1]);
        let mut m = Mission::new(Firmware::Px4, mav_type::FIXED_WING);
        m.home = Some(Home::new(s.lat_deg, s.lon_deg, 500.0));
        let nav = |command, x: f64, y: f64, params| {
            let p = at(&t, x, y);
            MissionItem::nav(
                command,
                p.lat_deg,
                p.lon_deg,
                300.0,
                AltFrame::Relative,
                params,
            )
        };
        let (x, y) = (START[0], START[1]);
        m.items
            .push(nav(cmd::NAV_TAKEOFF, x, y, [15.0, 0.0, 0.0, f32::NAN]));
        // North 3 km, then a 90° turn east onto the short or the long leg, then on
        // east (no turn at its end).
        let corner = y + 3000.0;
        let wp = [0.0, 0.0, 0.0, f32::NAN];
        m.items.push(nav(cmd::NAV_WAYPOINT, x, corner, wp));
        m.items
            .push(nav(cmd::NAV_WAYPOINT, x + second_leg_m, corner, wp));
        let loiter = [0.0, 0.0, 100.0, f32::NAN];
        m.items.push(nav(
            cmd::NAV_LOITER_UNLIM,
            x + second_leg_m + 3000.0,
            corner,
            loiter,
        ));
        m
    };
    for (second_leg_m, fails) in [(0.4 * radius, true), (4.0 * radius, false)] {
        let m = mission(second_leg_m);
        let flight = build_flight(&m, &a, &t.grid, &t.frame, &settings).unwrap();
        assert_eq!(
            fails_on_geometry(&flight, &limits),
            fails,
            "second leg {second_leg_m} m"
        );
        let c = check_mission_with(&m, &t.grid, &t.frame, &limits, &a, &settings).unwrap();
        let tight = c
            .problems
            .iter()
            .any(|p| p.kind == ProblemKind::TurnTooTight);
        assert_eq!(tight, fails, "{:?}", c.problems);
        assert_eq!(c.ok(), !fails, "{:?}", c.problems);
    }
}
