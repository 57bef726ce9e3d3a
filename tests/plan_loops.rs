//! A way round the far side of a hill, past the junction the start came in by, on the
//! Christmas Island DEM (corpus mission christmas-07, without its skeleton altitude).
//!
//! At every slice the hill stands in a loop of the skeleton, and the direction point
//! projects onto that loop just past the junction the start's branch joins it at.
//! Every way round the loop's far side passes that junction again, so no simple
//! S' -> D' -> G' path took it, and the route went round the near side: 3.11 km
//! against OMPL's 2.82 km. It is now a candidate (`SkeletonGraph::candidate_paths`),
//! and the waypoint step splits legs where a turn's arc cuts into the hill's
//! clearance instead of raising them above the ceiling, which is 12 m above the
//! hill's clearance band there.

mod common;

use mavplan::mission::{Firmware, VehicleKind};

const CHRISTMAS: &str = "dem/christmas_island_5m_mga48.tif";

/// OMPL BIT*'s shortest path for this mission (10 s, straight lines, no turn radius;
/// `benches/corpus/ompl_results.json`, christmas-07): an independent lower estimate.
const OMPL_SHORTEST_M: f64 = 2823.7;

#[test]
fn the_way_round_the_far_side_of_the_hill_is_planned_and_flown() {
    let points = [
        "-10.506253,105.615886",
        "-10.505045,105.618129",
        "-10.489304,105.634449",
    ];
    let (_, flown) = common::plan_checked(
        CHRISTMAS,
        points,
        25.0,
        240.0,
        VehicleKind::Multirotor,
        |r| {
            r.aircraft.turn_radius_m = 30.0;
            r.aircraft.cruise_speed_m_s = 10.0;
            r.firmware = Firmware::ArduPilot;
        },
    );
    assert!(
        flown <= 1.03 * OMPL_SHORTEST_M,
        "{flown:.0} m flown against OMPL's {OMPL_SHORTEST_M} m"
    );
}
