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

use mavplan::mission::{Firmware, VehicleKind};
use mavplan::pipeline::no_progress;
use mavplan::{MissionRequest, Terrain, Wgs84, plan_mission};

const CHRISTMAS: &str = "dem/christmas_island_5m_mga48.tif";

/// OMPL BIT*'s shortest path for this mission (10 s, straight lines, no turn radius;
/// `benches/corpus/ompl_results.json`, christmas-07): an independent lower estimate.
const OMPL_SHORTEST_M: f64 = 2823.7;

fn p(s: &str) -> Wgs84 {
    s.parse().unwrap()
}

#[test]
fn the_way_round_the_far_side_of_the_hill_is_planned_and_flown() {
    let t = Terrain::open(CHRISTMAS.as_ref()).unwrap();
    let mut r = MissionRequest::new(
        p("-10.506253,105.615886"),
        p("-10.505045,105.618129"),
        p("-10.489304,105.634449"),
        25.0,
        240.0,
        VehicleKind::Multirotor,
    );
    r.aircraft.turn_radius_m = 30.0;
    r.aircraft.cruise_speed_m_s = 10.0;
    r.firmware = Firmware::ArduPilot;
    r.planner.seed = 1;
    let planned = plan_mission(&t, &r, &no_progress).unwrap();
    assert!(planned.check.ok(), "{:?}", planned.check.problems);
    let flown = planned.check.flown_length_3d_m;
    assert!(
        flown <= 1.03 * OMPL_SHORTEST_M,
        "{flown:.0} m flown against OMPL's {OMPL_SHORTEST_M} m"
    );
}
