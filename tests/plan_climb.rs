//! A fixed wing whose cheapest curve climbs faster than it can, on the Exploradores DEM
//! (corpus mission exploradores-01, without its skeleton altitude).
//!
//! The cheapest curve, at the highest slice, heads for the goal over ground that rises
//! about 780 m in its first 2.3 km; climbing at 12° from the valley floor, the mission
//! onto it circled a 1.6 km helix and flew 16.75 km. Another curve the swarms ended
//! on, a little longer and costlier at its slice, keeps over lower ground near the
//! start, and its whole flight is the shorter: the mission step flies it
//! (`RouteLocal::alternates`) and says so.

mod common;

use mavplan::mission::VehicleKind;

const EXPLORADORES: &str = "dem/exploradores_aster30m_utm18s.tif";

/// OMPL's shortest way for this mission as a Dubins airplane (x, y, z and heading; the
/// 200 m turn radius, 12° climb and descent limits, taking off on the start -> direction
/// heading; RRT* for 30 s, `benches/corpus/ompl_results_airplane.json`,
/// exploradores-01): an independent estimate from above of what the aircraft can fly.
const OMPL_AIRPLANE_M: f64 = 15532.3;

#[test]
fn a_fixed_wing_flies_the_curve_whose_whole_flight_is_shorter() {
    let points = [
        "-46.618136,-73.213802",
        "-46.615409,-73.213546",
        "-46.499612,-73.302530",
    ];
    let (planned, flown) = common::plan_checked(
        EXPLORADORES,
        points,
        90.0,
        3010.0,
        VehicleKind::FixedWing,
        |r| {
            r.aircraft.turn_radius_m = 200.0;
        },
    );
    // Within 5 % of the airplane's estimate; onto the cheapest curve it was 7.8 % over.
    assert!(
        flown <= 1.05 * OMPL_AIRPLANE_M,
        "{flown:.0} m flown against OMPL's airplane {OMPL_AIRPLANE_M} m"
    );
    // The route handed over is the one flown, and it says it is not the cheapest.
    assert!(
        planned
            .route_local
            .notes
            .iter()
            .any(|n| n.contains("not the cheapest")),
        "{:?}",
        planned.route_local.notes
    );
}
