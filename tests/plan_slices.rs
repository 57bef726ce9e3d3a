//! A short way open only at the upper slices, on the Everest DEM (held-out corpus
//! mission everest-03 of seed 2028, `benches/corpus/missions-heldout-2028/`).
//!
//! A fixed wing with a 500 m turn radius under a 4180 m ceiling. The lowest slice that
//! passes with the shortcut's lateral buffer leaves only a long way round (an 86 km
//! curve, 78.4 km flown). The short way is open at the 3286 and 4096 m slices, but
//! there every candidate shortcut with the buffer turns too tight, and with 7
//! candidates per slice none of them is the one that passes. The mission then flew
//! 1.20-1.23 of OMPL's shortest path. Now each candidate that the buffer leaves
//! infeasible is also shortcut without it, and each slice gets 13 candidates.

use mavplan::mission::{Firmware, VehicleKind};
use mavplan::pipeline::no_progress;
use mavplan::{MissionRequest, Terrain, Wgs84, plan_mission};

const EVEREST: &str = "dem/mt_everest_srtm3_voids_epsg4326.tif";

/// OMPL BIT*'s shortest path for this mission (10 s, straight lines, no turn radius,
/// no climb limit; `benches/corpus/ompl_results_heldout_2028.json`, everest-03): an
/// independent lower estimate. The Dubins airplane from the top of the take-off climb
/// flies 68.12 km (`ompl_results_heldout_2028_airplane_takeoff.json`).
const OMPL_SHORTEST_M: f64 = 63909.3;

fn p(s: &str) -> Wgs84 {
    s.parse().unwrap()
}

#[test]
fn the_short_way_open_only_at_the_upper_slices_is_planned_and_flown() {
    let t = Terrain::open(EVEREST.as_ref()).unwrap();
    let mut r = MissionRequest::new(
        p("27.538954,86.161591"),
        p("27.532064,86.155194"),
        p("27.322924,86.755397"),
        120.0,
        4180.0,
        VehicleKind::FixedWing,
    );
    r.aircraft.turn_radius_m = 500.0;
    r.firmware = Firmware::ArduPilot;
    r.planner.seed = 1;
    let planned = plan_mission(&t, &r, &no_progress).unwrap();
    assert!(planned.check.ok(), "{:?}", planned.check.problems);
    let flown = planned.check.flown_length_3d_m;
    assert!(
        flown <= 1.10 * OMPL_SHORTEST_M,
        "{flown:.0} m flown against OMPL's {OMPL_SHORTEST_M} m"
    );
}
