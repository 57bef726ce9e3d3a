//! Which take-off headings a fixed wing could launch on from the start: what the
//! operator is told when the heading they gave runs the take-off into the ground, or
//! when the take-off clears but no climb-out from it reaches the route
//! ([`route_heading_advice`]: the route re-made and checked whole from other headings).
//!
//! The rule is the check's own for a climb-out (`mission::check::GroundPhases`): on the
//! launch site (within a DEM cell or the lateral margin of the start) the climb only
//! has to be above the ground under it; beyond it, above the highest ground across the
//! lateral margin by the height the climb-out needs there (a quarter of the climb
//! gradient times the distance beyond the site, [`CLIMB_OUT_CLEARANCE_SHARE`]). The climb is the
//! NAV_TAKEOFF's, straight ahead at the aircraft's climb limit to `takeoff_agl`.

use crate::coords::Wgs84;
use crate::mission::check::CLIMB_OUT_CLEARANCE_SHARE;
use crate::mission::mission_check::PartSummary;
use crate::terrain::Ground;

use super::{MissionError, MissionRequest, PlannedMission, Terrain};

/// Headings are tried this far apart.
const STEP_DEG: f64 = 5.0;
/// How far a climb at the limit is followed to rank the headings (the climb-out may
/// go on straight after the take-off before it turns).
const HORIZON_M: f64 = 3000.0;

/// One heading the take-off clears.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TakeoffHeading {
    /// Degrees clockwise from north.
    pub bearing_deg: f64,
    /// How far a straight climb at the aircraft's limit stays above the ground
    /// (at least the take-off's own run, at most 3 km).
    pub clear_run_m: f64,
    /// A direction point on the heading, as far out as the request's one (but no
    /// further than the clear run).
    pub direction: Wgs84,
}

/// The launch as the take-off sees it: the start, its ground, and how the climb
/// from it is held against the terrain.
struct Launch<'a> {
    g: &'a dyn Ground,
    start: [f64; 2],
    home_m: f64,
    /// Rise over run of the climb at the aircraft's limit.
    climb: f64,
    /// The NAV_TAKEOFF's own run to `takeoff_agl`.
    run_m: f64,
    step_m: f64,
    site_m: f64,
    margin_m: f64,
    /// The heading asked (unit, local) and how far out the direction point is.
    asked: [f64; 2],
    asked_m: f64,
}

impl<'a> Launch<'a> {
    /// None when the start's ground is unknown or the direction point is the start.
    fn of(t: &'a Terrain, r: &MissionRequest) -> Result<Option<Launch<'a>>, MissionError> {
        let g = t.ground();
        let (sx, sy) = t.frame.to_local(r.start)?;
        let (dx, dy) = t.frame.to_local(r.direction)?;
        let asked_m = (dx - sx).hypot(dy - sy);
        let Ok(home_m) = g.elevation_m(sx, sy) else {
            return Ok(None);
        };
        if asked_m <= 0.0 {
            return Ok(None);
        }
        let climb = r.aircraft.max_climb_deg.to_radians().tan();
        Ok(Some(Launch {
            g,
            start: [sx, sy],
            home_m,
            climb,
            run_m: r.aircraft.takeoff_agl_m / climb,
            step_m: (0.5 * g.cell_m()).clamp(1.0, 10.0),
            site_m: g.cell_m().max(r.lateral_margin_m),
            margin_m: r.lateral_margin_m,
            asked: [(dx - sx) / asked_m, (dy - sy) / asked_m],
            asked_m,
        }))
    }

    /// How far along `dir` a climb from the start at the limit keeps the height the
    /// climb-out needs above the ground, probed `step_m` apart, up to [`HORIZON_M`].
    fn clear_run_m(&self, dir: [f64; 2]) -> f64 {
        let mut d = self.step_m;
        while d <= HORIZON_M {
            let (x, y) = (self.start[0] + dir[0] * d, self.start[1] + dir[1] * d);
            let ground = if d <= self.site_m {
                self.g.elevation_m(x, y)
            } else {
                self.g
                    .highest_beside_m(x, y, dir, (self.step_m, 0.0), self.margin_m)
                    .map(|h| h + CLIMB_OUT_CLEARANCE_SHARE * self.climb * (d - self.site_m))
            };
            match ground {
                Ok(h) if h <= self.home_m + d * self.climb => d += self.step_m,
                _ => return d - self.step_m,
            }
        }
        HORIZON_M
    }
}

/// The headings, 5 degrees apart, on which the take-off climb clears the ground,
/// nearest the request's own heading first. Empty when none does (the start itself is
/// in a hollow too steep to climb out of at this aircraft's limit).
pub fn takeoff_headings(
    t: &Terrain,
    r: &MissionRequest,
) -> Result<Vec<TakeoffHeading>, MissionError> {
    match Launch::of(t, r)? {
        Some(l) => headings_from(t, &l),
        None => Ok(Vec::new()),
    }
}

fn headings_from(t: &Terrain, l: &Launch) -> Result<Vec<TakeoffHeading>, MissionError> {
    let asked_deg = l.asked[0].atan2(l.asked[1]).to_degrees().rem_euclid(360.0);
    let mut out = Vec::new();
    for k in 0..(360.0 / STEP_DEG) as usize {
        let bearing_deg = k as f64 * STEP_DEG;
        let dir = [
            bearing_deg.to_radians().sin(),
            bearing_deg.to_radians().cos(),
        ];
        let clear_m = l.clear_run_m(dir);
        if clear_m < l.run_m {
            continue;
        }
        // As far out as the one asked, but not past the clear run: the ground is known
        // (and the point valid) all the way there.
        let d = l.asked_m.min(clear_m);
        let direction = t
            .frame
            .to_wgs84(l.start[0] + dir[0] * d, l.start[1] + dir[1] * d)?;
        out.push(TakeoffHeading {
            bearing_deg,
            clear_run_m: clear_m,
            direction,
        });
    }
    let off = |h: &TakeoffHeading| {
        let d = (h.bearing_deg - asked_deg).rem_euclid(360.0);
        d.min(360.0 - d)
    };
    out.sort_by(|p, q| off(p).total_cmp(&off(q)));
    Ok(out)
}

/// What to tell an operator whose fixed-wing take-off heading runs into the ground:
/// None when the aircraft takes off vertically or the heading asked clears (the
/// trouble is then elsewhere, and the check says where).
pub fn takeoff_advice(t: &Terrain, r: &MissionRequest) -> Result<Option<String>, MissionError> {
    match fixed_wing_launch(t, r)? {
        Some(l) if l.clear_run_m(l.asked) < l.run_m => blocked_takeoff_advice(t, r, &l).map(Some),
        _ => Ok(None),
    }
}

/// What to tell an operator whose mission was refused: which take-off headings clear
/// the ground, where the one asked does not ([`takeoff_advice`]), or else, where the
/// mission failed on its climb-out, from which heading the same route flies
/// (`route_heading_advice`). None when neither applies (a multirotor, a mission
/// refused further on, no heading that flies).
pub fn refusal_advice(
    t: &Terrain,
    r: &MissionRequest,
    refused: &PlannedMission,
) -> Result<Option<String>, MissionError> {
    let Some(l) = fixed_wing_launch(t, r)? else {
        return Ok(None);
    };
    if l.clear_run_m(l.asked) < l.run_m {
        return blocked_takeoff_advice(t, r, &l).map(Some);
    }
    route_heading_advice(t, r, &l, refused)
}

/// The launch of a fixed wing; None for a multirotor (it takes off vertically) or
/// where the launch cannot be read (see [`Launch::of`]).
fn fixed_wing_launch<'a>(
    t: &'a Terrain,
    r: &MissionRequest,
) -> Result<Option<Launch<'a>>, MissionError> {
    if r.aircraft.kind != crate::mission::VehicleKind::FixedWing {
        return Ok(None);
    }
    Launch::of(t, r)
}

/// The headings that clear, for a take-off whose asked heading does not.
fn blocked_takeoff_advice(
    t: &Terrain,
    r: &MissionRequest,
    l: &Launch,
) -> Result<String, MissionError> {
    let hs = headings_from(t, l)?;
    Ok(describe_headings(&hs).unwrap_or_else(|| {
        format!(
            "no take-off heading clears the ground from the start at a {:.0}° climb: move \
             the start to open, level ground",
            r.aircraft.max_climb_deg
        )
    }))
}

/// The headings as an operator reads them: contiguous runs of headings as ranges,
/// nearest the asked heading first, with the best direction point to write.
pub fn describe_headings(hs: &[TakeoffHeading]) -> Option<String> {
    let first = hs.first()?;
    let mut bearings: Vec<i64> = hs.iter().map(|h| h.bearing_deg.round() as i64).collect();
    bearings.sort_unstable();
    let step = STEP_DEG as i64;
    let mut ranges: Vec<(i64, i64)> = Vec::new();
    for b in bearings {
        match ranges.last_mut() {
            Some((_, hi)) if b - *hi == step => *hi = b,
            _ => ranges.push((b, b)),
        }
    }
    // A range through north wraps: 350..355 and 0..10 are one range.
    if ranges.len() > 1 && ranges[0].0 == 0 && ranges.last().is_some_and(|r| r.1 == 360 - step) {
        let (lo, _) = ranges.pop().expect("checked above");
        ranges[0].0 = lo - 360;
    }
    let text: Vec<String> = ranges
        .iter()
        .map(|&(lo, hi)| {
            if lo == hi {
                format!("{}°", lo.rem_euclid(360))
            } else {
                format!("{}°–{}°", lo.rem_euclid(360), hi.rem_euclid(360))
            }
        })
        .collect();
    Some(format!(
        "the take-off clears the ground from the start on headings {}; the nearest to the \
         one asked is {:.0}° (direction = \"{:.5},{:.5}\", a climb at the limit stays clear \
         for {:.1} km that way)",
        text.join(", "),
        first.bearing_deg,
        first.direction.lat_deg,
        first.direction.lon_deg,
        first.clear_run_m / 1000.0
    ))
}

/// Headings tried by [`route_heading_advice`] are at least this far from the one asked
/// and from each other, and at most this many are tried.
const ROUTE_TRY_STEP_DEG: f64 = 20.0;
const ROUTE_TRIES: usize = 12;
/// The last item a climb-out's parts start at: NAV_TAKEOFF (0), DO_CHANGE_SPEED (1), a
/// lead's waypoint (2) and a helix (3).
const CLIMB_OUT_LAST_ITEM: usize = 3;

/// Whether a checked flight fails on its climb-out: a failing part that starts at the
/// take-off (item 0) or at one of the climb-out's own items after it (the speed change,
/// a lead, a helix: by the fourth item). A mission refused further on is not the
/// heading's doing.
fn fails_on_climb_out(parts: &[PartSummary]) -> bool {
    parts
        .iter()
        .any(|p| !p.ok && p.from_item <= CLIMB_OUT_LAST_ITEM)
}

/// A fixed-wing mission refused on its climb-out with a take-off that clears the
/// ground (`l`, checked by [`refusal_advice`]), made again on other take-off headings
/// with the same route: the nearest heading to the one asked (of those the take-off
/// clears, 20° apart, at most twelve) from which the whole mission passes its check,
/// and what it flies. None when no such heading was found or the mission fails further
/// on. The direction point is the
/// operator's (a runway, the wind, a launch lane), so it is told, never changed: a
/// heading up a valley floor that rises can leave no way to climb to the route, while
/// the route flies from a heading beside it (exploradores-07 of the held-out corpus:
/// refused from 20°, 15.17 km flown from 40°).
fn route_heading_advice(
    t: &Terrain,
    r: &MissionRequest,
    l: &Launch,
    refused: &PlannedMission,
) -> Result<Option<String>, MissionError> {
    if !fails_on_climb_out(&refused.check.parts) {
        return Ok(None);
    }
    let curve_m = &refused.route_local.samples_m;
    let asked_deg = l.asked[0].atan2(l.asked[1]).to_degrees().rem_euclid(360.0);
    let apart = |a: f64, b: f64| {
        let d = (a - b).rem_euclid(360.0);
        d.min(360.0 - d)
    };
    let mut tried = vec![asked_deg];
    for h in headings_from(t, l)? {
        if tried.len() > ROUTE_TRIES {
            break;
        }
        if tried
            .iter()
            .any(|&b| apart(b, h.bearing_deg) < ROUTE_TRY_STEP_DEG - 1e-9)
        {
            continue;
        }
        tried.push(h.bearing_deg);
        let mut other = r.clone();
        other.direction = h.direction;
        // A heading whose mission cannot be made (no safe waypoints onto it) is one
        // that does not fly; the others are still tried.
        let Ok(c) = super::mission_from_curve(t, &other, curve_m) else {
            continue;
        };
        tracing::debug!(
            "take-off heading {:.0}°: {}",
            h.bearing_deg,
            if c.check.ok() { "passes" } else { "fails" }
        );
        if c.check.ok() {
            return Ok(Some(format!(
                "the route flies from the take-off heading {:.0}° (direction = \"{:.5},{:.5}\"): \
                 {:.2} km flown, checked whole; no climb-out from the {:.0}° asked reaches it",
                h.bearing_deg,
                h.direction.lat_deg,
                h.direction.lon_deg,
                c.check.flown_length_m / 1000.0,
                asked_deg
            )));
        }
    }
    Ok(None)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn h(bearing_deg: f64) -> TakeoffHeading {
        TakeoffHeading {
            bearing_deg,
            clear_run_m: 1500.0,
            direction: Wgs84 {
                lat_deg: 1.0,
                lon_deg: 2.0,
            },
        }
    }

    fn part(kind: &'static str, from_item: usize, to_item: usize, ok: bool) -> PartSummary {
        PartSummary {
            kind,
            from_item,
            to_item,
            min_clearance_m: None,
            at: None,
            ok,
        }
    }

    #[test]
    fn only_a_flight_failing_on_its_climb_out_asks_for_other_headings() {
        // exploradores-07's refusal: the leg from the take-off to the route's waypoint.
        assert!(fails_on_climb_out(&[
            part("takeoff", 0, 0, true),
            part("leg", 0, 2, false),
            part("leg", 4, 5, true),
        ]));
        // A helix (item 3) whose leg onto the route fails.
        assert!(fails_on_climb_out(&[part("leg", 3, 4, false)]));
        // A turn at the goal, the loiter there: not the heading's doing.
        assert!(!fails_on_climb_out(&[
            part("leg", 0, 2, true),
            part("turn", 7, 7, false),
            part("loiter", 9, 9, false),
        ]));
        // Nothing fails on a part (the fence or the rally points do).
        assert!(!fails_on_climb_out(&[part("leg", 0, 2, true)]));
    }

    #[test]
    fn headings_are_told_as_ranges_and_a_range_through_north_is_one() {
        let hs = [
            h(10.0),
            h(355.0),
            h(0.0),
            h(5.0),
            h(90.0),
            h(95.0),
            h(200.0),
        ];
        let s = describe_headings(&hs).unwrap();
        assert!(s.contains("headings 355°–10°, 90°–95°, 200°;"), "{s}");
        assert!(s.contains("nearest to the one asked is 10°"), "{s}");
        assert!(describe_headings(&[]).is_none());
    }
}
