//! The planner's alternate curves ([`RouteLocal::alternates`]) weighed against its
//! cheapest: the mission step flies another curve where the cheapest's mission cannot
//! be made or fails its check, or, for a fixed wing, where the other's whole flight,
//! climb from the take-off included, is the shorter (docs/mission.md, "Alternate
//! curves").

use super::{CheckedMission, MissionError, MissionRequest, Terrain, mission_shorter_than};
use crate::mission::{AltFrame, VehicleKind};
use crate::plan::{Route, RouteLocal};

/// The mission of one of the planner's alternate curves ([`RouteLocal::alternates`])
/// instead of the cheapest curve's, where the cheapest's cannot be made or fails its
/// check and the alternate's passes, or, for a fixed wing, where both pass and the
/// alternate's whole flight is shorter in 3-D. The curve's cost sees the route at its
/// slice and not the climb to it from the take-off, which a fixed wing flies in a
/// helix wherever its way climbs faster than it can: on exploradores-01 the cheapest
/// curve climbs 780 m in its first 2.3 km. A multirotor climbs straight up, so its
/// cheapest curve is kept when its mission passes. The route returned is the one
/// flown, with a note saying why.
pub(super) fn fly_an_alternate(
    t: &Terrain,
    r: &MissionRequest,
    mut route_local: RouteLocal,
    route: Route,
    checked: Result<CheckedMission, MissionError>,
) -> Result<(RouteLocal, Route, CheckedMission), MissionError> {
    let compare = r.aircraft.kind == VehicleKind::FixedWing && r.frame != AltFrame::Terrain;
    let passes = matches!(&checked, Ok(c) if c.check.ok());
    if (passes && !compare) || route_local.alternates.is_empty() {
        return checked.map(|c| (route_local, route, c));
    }
    let mut alternates = std::mem::take(&mut route_local.alternates);
    if let Ok(c) = &checked {
        tracing::debug!(
            "cheapest curve: flies at least {:.0} m, flown {:.0} m",
            least_flight_m(t, r, &route_local.samples_m),
            c.check.flown_length_3d_m
        );
    }
    let mut best: Option<(usize, CheckedMission)> = None;
    for (i, a) in alternates.iter().enumerate() {
        let to_beat = best.as_ref().map(|(_, c)| c).or(checked.as_ref().ok());
        let (ok, len_m) = to_beat.map_or((false, f64::INFINITY), |c| {
            (c.check.ok(), c.check.flown_length_3d_m)
        });
        let least_m = least_flight_m(t, r, &a.samples_m);
        if ok && least_m >= len_m {
            tracing::debug!(
                "alternate curve {i}: flies at least {least_m:.0} m, against {len_m:.0} m"
            );
            continue;
        }
        // An alternate that cannot be made a mission, or fails its check, is passed
        // over: the cheapest curve's mission (or refusal) stands. Held to a flight to
        // beat, a mission comes back only if it passes and flies less.
        let made = mission_shorter_than(t, r, &a.samples_m, ok.then_some(len_m));
        let verdict = match &made {
            Err(e) => format!("its mission cannot be made: {e}"),
            Ok(None) => "no mission flies less".to_string(),
            Ok(Some(c)) if !c.check.ok() => format!(
                "its mission fails: {}",
                c.check
                    .problems
                    .first()
                    .map_or(String::new(), |p| p.message.clone())
            ),
            Ok(Some(c)) => format!(
                "{:.0} m flown in 3-D, against {len_m:.0} m",
                c.check.flown_length_3d_m
            ),
        };
        tracing::debug!(
            "alternate curve {i} (candidate {:?} at {:.0} m, at least {least_m:.0} m): {verdict}",
            a.from_candidate,
            a.skeleton_alt_amsl_m
        );
        if let Ok(Some(c)) = made
            && c.check.ok()
            && (!ok || c.check.flown_length_3d_m < len_m)
        {
            best = Some((i, c));
        }
    }
    let Some((i, c)) = best else {
        route_local.alternates = alternates;
        return checked.map(|c| (route_local, route, c));
    };
    let mut flown = alternates.remove(i);
    flown.alternates = alternates;
    let why = match &checked {
        Ok(k) if k.check.ok() => format!(
            "its whole flight, with the climb from the take-off, is {:.2} km shorter",
            (k.check.flown_length_3d_m - c.check.flown_length_3d_m) / 1000.0
        ),
        Ok(_) => "the cheapest curve's mission fails its check".to_string(),
        Err(e) => format!("the cheapest curve's mission cannot be made ({e})"),
    };
    let note = format!(
        "the mission flies the curve from the {:.0} m slice with J_cost {:.4}, not the \
         cheapest ({:.0} m slice, J_cost {:.4}): {why}",
        flown.skeleton_alt_amsl_m,
        flown.cost.j_cost,
        route_local.skeleton_alt_amsl_m,
        route_local.cost.j_cost
    );
    tracing::info!("mission: {note}");
    flown.candidates = std::mem::take(&mut route_local.candidates);
    flown.notes = std::mem::take(&mut route_local.notes);
    flown.notes.push(note);
    flown.times = route_local.times;
    let route = Route::from_local(&flown, &t.frame)?;
    Ok((flown, route, c))
}

/// About the least a fixed wing flies along `curve_m` (local, start first), for
/// passing over curves whose missions cannot be the shorter without making them
/// ([`crate::plan::climb::least_flight_m`] over the DEM's own ground).
fn least_flight_m(t: &Terrain, r: &MissionRequest, curve_m: &[[f64; 3]]) -> f64 {
    crate::plan::climb::least_flight_m(t.ground(), curve_m, &super::ground_climb(r), r.clearance_m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::coords::Wgs84;
    use crate::pipeline::{mission_from_curve, no_progress, plan_route_on};
    use crate::terrain::{ElevationGrid, LocalFrame};

    /// A 9 km square plain at 500 m (30 m cells) in the UTM frame of (46.9, -121.8),
    /// and a fixed wing's request from its south to 6 km north under a 2500 m ceiling.
    fn plain() -> (Terrain, MissionRequest, [f64; 2]) {
        let (x0, y0, n) = (590_000.0, 5_200_000.0, 300);
        let grid = ElevationGrid::new(x0, y0, 30.0, n, n, vec![500.0; n * n]);
        let frame = LocalFrame::utm_for(Wgs84::new(46.9, -121.8).unwrap()).unwrap();
        let t = Terrain::from_parts(grid, frame);
        let start = [x0 + 4500.0, y0 - 8000.0];
        let at = |dy: f64| t.frame.to_wgs84(start[0], start[1] + dy).unwrap();
        let r = MissionRequest::new(
            at(0.0),
            at(1000.0),
            at(6000.0),
            150.0,
            2500.0,
            VehicleKind::FixedWing,
        );
        (t, r, start)
    }

    #[test]
    fn an_alternate_is_flown_where_the_cheapest_curves_mission_cannot_be_made() {
        let (t, r, _) = plain();
        let (mut local, route) = plan_route_on(&t, &r, &no_progress).unwrap();
        // The same curve stands in for an alternate; the cheapest's mission is refused
        // as the waypoint step refuses one it cannot walk.
        let mut alternate = local.clone();
        alternate.skeleton_alt_amsl_m += 1.0;
        local.alternates = vec![alternate];
        let refused = Err(MissionError::Waypoints {
            source: crate::mission::waypoints::WaypointError::TooShort,
            at: None,
        });
        let (flown, _, checked) = fly_an_alternate(&t, &r, local.clone(), route.clone(), refused)
            .expect("the alternate's mission passes");
        assert!(checked.check.ok(), "{:?}", checked.check.problems);
        assert_eq!(flown.skeleton_alt_amsl_m, local.skeleton_alt_amsl_m + 1.0);
        assert!(
            flown.notes.iter().any(|n| n.contains("cannot be made")),
            "{:?}",
            flown.notes
        );
        assert_eq!(flown.candidates, local.candidates);
        // With no alternate the refusal stands.
        local.alternates.clear();
        let refused = Err(MissionError::Waypoints {
            source: crate::mission::waypoints::WaypointError::TooShort,
            at: None,
        });
        assert!(matches!(
            fly_an_alternate(&t, &r, local, route, refused),
            Err(MissionError::Waypoints { .. })
        ));
    }

    #[test]
    fn a_multirotor_keeps_its_cheapest_curve_when_its_mission_passes() {
        let (t, mut r, _) = plain();
        r.aircraft = crate::mission::Aircraft::defaults(VehicleKind::Multirotor);
        let (mut local, route) = plan_route_on(&t, &r, &no_progress).unwrap();
        let checked = mission_from_curve(&t, &r, &local.samples_m).unwrap();
        assert!(checked.check.ok());
        let mut alternate = local.clone();
        alternate.skeleton_alt_amsl_m += 1.0;
        local.alternates = vec![alternate];
        let (flown, _, _) = fly_an_alternate(&t, &r, local.clone(), route, Ok(checked)).unwrap();
        assert_eq!(flown.skeleton_alt_amsl_m, local.skeleton_alt_amsl_m);
        assert!(flown.notes.is_empty(), "{:?}", flown.notes);
    }

    #[test]
    fn least_flight_is_the_curves_length_over_level_ground_and_more_up_a_slope() {
        let (t, r, start) = plain();
        // 6 km north over the 500 m plain: nothing to climb over, the curve's length.
        let curve: Vec<[f64; 3]> = (0..=60)
            .map(|i| [start[0], start[1] + 100.0 * i as f64, 900.0])
            .collect();
        assert!((least_flight_m(&t, &r, &curve) - 6000.0).abs() < 1e-6);
        // A plateau 1500 m high from 2 km north on. The first sample wholly over it,
        // 2.1 km along, needs its ground, 1000 m above the 500 m start (the clearance
        // counts only beyond 30 + 150 / (0.24 tan 12°) = 2970.4 m): 1000 / tan 12° =
        // 4704.6 m of climb, then the 3900 m left, 8604.6 m. The sample at 3 km needs
        // the clearance too, 1150 / tan 12° + 3000 = 8410.3 m; the edge at 2 km, where
        // the bilinear ground is halfway up, 500 / tan 12° + 4000 = 6352.3 m.
        let (x0, y0, n) = (590_000.0, 5_200_000.0, 300usize);
        let mut h = vec![500f32; n * n];
        for row in 0..n {
            let y = y0 - (row as f64 + 0.5) * 30.0;
            if y >= start[1] + 2000.0 {
                for c in 0..n {
                    h[row * n + c] = 1500.0;
                }
            }
        }
        let grid = ElevationGrid::new(x0, y0, 30.0, n, n, h);
        let t = Terrain::from_parts(grid, t.frame.clone());
        let least = least_flight_m(&t, &r, &curve);
        let expect = 1000.0 / 12f64.to_radians().tan() + 3900.0;
        assert!((least - expect).abs() < 1.0, "{least} against {expect}");
    }
}
