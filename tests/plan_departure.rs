//! A start in a valley too narrow to turn round in at the slice, on the Rainier DEM
//! (held-out corpus mission rainier-03 of seed 2028, `benches/corpus/missions-heldout-2028/`).
//!
//! A fixed wing with a 400 m turn radius under a 1650 m ceiling, launched west-south-west
//! down its valley for a goal 68 km to the south. Every candidate curve turned onto its
//! way at 313-377 m of radius beside the start, against the 440 m the planner holds its
//! curves to, and the mission was refused. But a fixed wing never flies its curve's
//! departure: its climb-out takes off along the heading and reaches one of the route's
//! first waypoints in a lead and a helix of its own, and the mission check judges that.
//! The curve is now not held to the turn radius within three radii of the start.

mod common;

use mavplan::coords::Wgs84;
use mavplan::mission::{VehicleKind, cmd};

const RAINIER: &str = "dem/mt_rainier_srtm3_epsg4326.tif";

/// OMPL BIT*'s shortest path for this mission (10 s, straight lines, no turn radius,
/// no climb limit; `benches/corpus/ompl_results_heldout_2028.json`, rainier-03): an
/// independent lower estimate. The Dubins airplane without the climb from the ground
/// flew 176.8 km.
const OMPL_SHORTEST_M: f64 = 133268.1;

#[test]
fn a_start_too_narrow_to_turn_round_in_is_left_to_the_climb_out() {
    let points = [
        "46.799993,-121.083223",
        "46.797292,-121.090436",
        "46.189560,-121.064994",
    ];
    let (planned, flown) = common::plan_checked(
        RAINIER,
        points,
        130.0,
        1650.0,
        VehicleKind::FixedWing,
        |r| r.aircraft.turn_radius_m = 400.0,
    );
    assert!(
        flown <= 1.10 * OMPL_SHORTEST_M,
        "{flown:.0} m flown against OMPL's {OMPL_SHORTEST_M} m"
    );
    // The climb-out, not the curve, turns the aircraft round: a NAV_LOITER_TO_ALT
    // within a few radii of the start.
    let start: Wgs84 = points[0].parse().unwrap();
    let turned_round = planned.mission.items.iter().any(|i| {
        let at = Wgs84::new(f64::from(i.lat_e7) * 1e-7, f64::from(i.lon_e7) * 1e-7);
        i.command == cmd::NAV_LOITER_TO_ALT
            && at.is_ok_and(|at| start.geodesic_distance_m(&at) < 3.0 * 400.0)
    });
    assert!(turned_round, "{:#?}", planned.mission.items);
}
