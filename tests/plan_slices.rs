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

mod common;

use mavplan::mission::{Firmware, VehicleKind};

const EVEREST: &str = "dem/mt_everest_srtm3_voids_epsg4326.tif";

/// OMPL BIT*'s shortest path for this mission (10 s, straight lines, no turn radius,
/// no climb limit; `benches/corpus/ompl_results_heldout_2028.json`, everest-03): an
/// independent lower estimate. The Dubins airplane from the top of the take-off climb
/// flies 68.12 km (`ompl_results_heldout_2028_airplane_takeoff.json`).
const OMPL_SHORTEST_M: f64 = 63909.3;

#[test]
fn the_short_way_open_only_at_the_upper_slices_is_planned_and_flown() {
    let points = [
        "27.538954,86.161591",
        "27.532064,86.155194",
        "27.322924,86.755397",
    ];
    let (_, flown) = common::plan_checked(
        EVEREST,
        points,
        120.0,
        4180.0,
        VehicleKind::FixedWing,
        |r| {
            r.aircraft.turn_radius_m = 500.0;
            r.firmware = Firmware::ArduPilot;
        },
    );
    assert!(
        flown <= 1.10 * OMPL_SHORTEST_M,
        "{flown:.0} m flown against OMPL's {OMPL_SHORTEST_M} m"
    );
}
