//! Property: whatever route comes in, a mission the library's own wiring
//! (`pipeline::mission_from_curve`, what `mavplan plan` runs after the planner) hands
//! over passes the terrain check when read back from the .waypoints it is written as
//! too (positions rounded to 1e-7 degrees, altitudes to float32, home, takeoff and
//! loiter circle included), for every altitude frame and both firmwares, over terrain
//! with voids. Refusing is allowed; the test counts how many cases reach the safety
//! assertion and fails when most do not, so a step that refused everything fails it.

use std::cell::Cell;

use mavplan::Wgs84;
use mavplan::formats::waypoints;
use mavplan::mission::build::EndAction;
use mavplan::mission::mission_check::check_mission;
use mavplan::mission::{AltFrame, Firmware, VehicleKind};
use mavplan::pipeline::{MissionError, MissionRequest, Terrain, check_limits, mission_from_curve};
use mavplan::terrain::{ElevationGrid, LocalFrame};
use proptest::prelude::*;
use proptest::test_runner::{TestCaseError, TestRunner};

const X0: f64 = 590_000.0;
const Y0: f64 = 5_200_000.0;
const CELL: f64 = 30.0;
const N: usize = 300;

/// Hills on a 500 m plain: (x, y, height, width) in grid metres from the corner, and
/// voids (unknown terrain): (column, row, size) in cells.
fn terrain(hills: &[(f64, f64, f64, f64)], voids: &[(usize, usize, usize)]) -> ElevationGrid {
    let mut h = vec![0f32; N * N];
    for r in 0..N {
        for c in 0..N {
            let x = (c as f64 + 0.5) * CELL;
            let y = (N as f64 - r as f64 - 0.5) * CELL;
            let mut z = 500.0;
            for (hx, hy, hh, hw) in hills {
                z += hh * (-((x - hx).powi(2) + (y - hy).powi(2)) / (2.0 * hw * hw)).exp();
            }
            h[r * N + c] = z as f32;
        }
    }
    for &(c0, r0, n) in voids {
        for r in r0..(r0 + n).min(N) {
            for c in c0..(c0 + n).min(N) {
                h[r * N + c] = f32::NAN;
            }
        }
    }
    ElevationGrid::new(X0, Y0, CELL, N, N, h)
}

fn hill() -> impl Strategy<Value = (f64, f64, f64, f64)> {
    (1000.0..8000.0, 1000.0..8000.0, 100.0..900.0, 300.0..1500.0)
}

type Hill = (f64, f64, f64, f64);
type Case = (
    Vec<Hill>,
    Vec<(usize, usize, usize)>,
    Vec<(f64, f64)>,
    usize,
    bool,
    bool,
);

fn any_case() -> impl Strategy<Value = Case> {
    (
        prop::collection::vec(hill(), 1..5),
        prop::collection::vec((20usize..280, 20usize..280, 1usize..6), 0..4),
        prop::collection::vec((-1500.0f64..1500.0, 0.0f64..400.0), 3),
        0usize..3,
        any::<bool>(),
        any::<bool>(),
    )
}

/// What one case came to.
#[derive(Debug, PartialEq)]
enum Outcome {
    /// A mission was handed over and both its files passed the check.
    Checked,
    /// The wiring refused (no safe waypoints, unknown ground): allowed.
    Refused,
}

fn run_case(case: &Case) -> Result<Outcome, TestCaseError> {
    let (hills, voids, bend, frame_pick, px4, multirotor) = case;
    let grid = terrain(hills, voids);
    let lf = LocalFrame::utm_for(Wgs84::new(46.9, -121.8).unwrap()).unwrap();
    // A wavy curve west -> east across the square, 800 m above the plain plus a
    // random extra height per stretch; the waypoint step must make it safe or refuse.
    let n = 800;
    let curve: Vec<[f64; 3]> = (0..=n)
        .map(|k| {
            let t = k as f64 / n as f64;
            let seg = ((t * 3.0) as usize).min(2);
            let (dy, dz) = bend[seg];
            [
                X0 + 500.0 + t * 8000.0,
                Y0 - 4500.0 + dy * (std::f64::consts::PI * t * 3.0).sin(),
                1300.0 + dz,
            ]
        })
        .collect();
    let frame = [AltFrame::Relative, AltFrame::Amsl, AltFrame::Terrain][*frame_pick];
    let firmware = if *px4 {
        Firmware::Px4
    } else {
        Firmware::ArduPilot
    };
    let kind = if *multirotor {
        VehicleKind::Multirotor
    } else {
        VehicleKind::FixedWing
    };
    let at = |p: &[f64; 3]| lf.to_wgs84(p[0], p[1]).unwrap();
    let mut req = MissionRequest::new(
        at(&curve[0]),
        at(&curve[1]),
        at(&curve[n]),
        120.0,
        3000.0,
        kind,
    );
    req.aircraft.turn_radius_m = if *multirotor { 0.0 } else { 150.0 };
    req.frame = frame;
    req.firmware = firmware;
    // The mission ends in a loiter at the goal (radius 0: a fixed wing circles at its
    // turn radius), which the waypoint step must keep clear too.
    req.end = EndAction::Loiter;
    req.loiter_radius_m = Some(0.0);
    let terrain = Terrain::from_parts(grid, lf);
    let checked = match mission_from_curve(&terrain, &req, &curve) {
        Ok(c) => c,
        // Refusing is always allowed; handing over an unsafe mission never is.
        Err(MissionError::Waypoints { .. } | MissionError::UnknownGround { .. }) => {
            return Ok(Outcome::Refused);
        }
        Err(e) => return Err(TestCaseError::fail(format!("unexpected error: {e}"))),
    };
    // A fixed wing's climb-out can find no way up (a take-off into a hill): the check
    // says so and `plan_mission` refuses the mission, which is allowed.
    if !checked.check.ok() {
        return Ok(Outcome::Refused);
    }
    // The wiring checked the .plan text read back; check the .waypoints text too.
    prop_assert!(checked.check.min_clearance_m.unwrap() >= 120.0 - 1e-6);
    let text = waypoints::write_waypoints(&checked.mission).unwrap();
    let from_wp = waypoints::read_waypoints(&text, firmware).unwrap();
    let a = &req.aircraft;
    let limits = check_limits(&terrain, &req);
    let r = check_mission(
        &from_wp,
        &terrain.grid,
        &terrain.frame,
        &limits,
        a,
        a.turn_radius_m,
    )
    .unwrap();
    prop_assert!(r.ok(), "waypoints: {:?}", r.problems);
    prop_assert!(r.min_clearance_m.unwrap() >= 120.0 - 1e-6);
    Ok(Outcome::Checked)
}

/// Cases that failed once (kept from proptest's regression file when the test moved to
/// an explicit runner): they run first, every time.
fn regressions() -> Vec<Case> {
    vec![
        (
            vec![
                (
                    3121.790882853082,
                    6812.494967880614,
                    399.0157483188076,
                    1357.7773706415417,
                ),
                (
                    4986.563723583505,
                    4194.932387581863,
                    736.5901078992841,
                    1124.928174724731,
                ),
            ],
            vec![],
            vec![
                (605.1940803967273, 0.0),
                (0.0, 93.06400829154727),
                (486.60057233751553, 0.0),
            ],
            0,
            false,
            true,
        ),
        (
            vec![(1000.0, 1000.0, 100.0, 300.0)],
            vec![(274, 147, 3)],
            vec![(0.0, 0.0), (0.0, 0.0), (937.1308058006989, 0.0)],
            0,
            false,
            false,
        ),
    ]
}

#[test]
fn missions_from_the_library_wiring_pass_the_check_from_their_files() {
    for case in regressions() {
        run_case(&case).unwrap();
    }
    let cases = 64;
    let checked = Cell::new(0u32);
    let mut runner = TestRunner::new(ProptestConfig {
        cases,
        ..ProptestConfig::default()
    });
    let result = runner.run(&any_case(), |case| {
        // PX4 does not fly the terrain frame; such a request is refused before any of
        // this, by validation (tested in the library).
        prop_assume!(!(case.4 && case.3 == 2));
        if run_case(&case)? == Outcome::Checked {
            checked.set(checked.get() + 1);
        }
        Ok(())
    });
    if let Err(e) = result {
        panic!("{e}");
    }
    eprintln!(
        "{} of {cases} cases produced a mission to check",
        checked.get()
    );
    // Most cases must reach the safety assertion: a wiring that refused everything
    // would pass the assertions above vacuously.
    assert!(
        checked.get() * 2 > cases,
        "only {} of {cases} cases produced a mission to check",
        checked.get()
    );
}
