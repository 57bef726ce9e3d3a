//! The check of a whole mission, ours or one made in QGroundControl or Mission
//! Planner: its flown path (legs, turn arcs, loiter circles) against the terrain.

use serde::Serialize;

use super::aircraft::Aircraft;
use super::build::{BuildError, default_loiter_radius_m};
use super::check::{CheckLimits, CheckReport, Problem, ProblemKind};
use super::flight::{
    Flight, FlightError, FlightPart, FlightSettings, Piece, build_flight, check_flight,
};
use super::model::Mission;
use crate::coords::Wgs84;
use crate::terrain::{Ground, LocalFrame, TerrainError};

#[derive(Debug, thiserror::Error)]
pub enum MissionCheckError {
    #[error(transparent)]
    Mission(#[from] BuildError),
    #[error(transparent)]
    Terrain(#[from] TerrainError),
}

/// One part of the flown path as a person reads it: which items, how close, where.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PartSummary {
    /// "takeoff", "leg", "turn", "loiter", "helix", "descent" or "return".
    pub kind: &'static str,
    /// Mission item indices (0-based in the file's items, home excluded).
    pub from_item: usize,
    pub to_item: usize,
    pub min_clearance_m: Option<f64>,
    pub at: Option<Wgs84>,
    pub ok: bool,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ProblemSummary {
    pub kind: ProblemKind,
    pub message: String,
    pub at: Option<Wgs84>,
}

/// The verdict on a whole mission. Whether it passes is derived from the problems
/// ([`MissionCheck::ok`]), never stored beside them.
#[derive(Debug, Clone, PartialEq)]
pub struct MissionCheck {
    pub clearance_m: f64,
    pub turn_radius_m: f64,
    pub min_clearance_m: Option<f64>,
    pub min_clearance_at: Option<Wgs84>,
    pub max_alt_amsl_m: Option<f64>,
    /// The horizontal length flown (the summary's "route length").
    pub flown_length_m: f64,
    /// The length flown with its climbs and descents ([`Flight::length_3d_m`]): what
    /// the mission variants compete on.
    pub flown_length_3d_m: f64,
    pub parts: Vec<PartSummary>,
    pub problems: Vec<ProblemSummary>,
    pub notes: Vec<String>,
    /// The check in local metres, for callers that work in the grid.
    pub report: CheckReport<FlightPart>,
}

impl MissionCheck {
    /// The mission passes: no requirement failed anywhere along the flown path.
    pub fn ok(&self) -> bool {
        self.problems.is_empty()
    }
}

impl Serialize for MissionCheck {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let mut st = s.serialize_struct("MissionCheck", 12)?;
        st.serialize_field("ok", &self.ok())?;
        st.serialize_field("clearance_m", &self.clearance_m)?;
        st.serialize_field("turn_radius_m", &self.turn_radius_m)?;
        st.serialize_field("min_clearance_m", &self.min_clearance_m)?;
        st.serialize_field("min_clearance_at", &self.min_clearance_at)?;
        st.serialize_field("max_alt_amsl_m", &self.max_alt_amsl_m)?;
        st.serialize_field("flown_length_m", &self.flown_length_m)?;
        st.serialize_field("flown_length_3d_m", &self.flown_length_3d_m)?;
        st.serialize_field("parts", &self.parts)?;
        st.serialize_field("problems", &self.problems)?;
        st.serialize_field("notes", &self.notes)?;
        st.end()
    }
}

/// Waypoints whose acceptance radius (NAV_WAYPOINT param2) the legs beside them
/// cannot hold. The autopilot counts a waypoint reached as soon as it is that close
/// and turns for the next one, so a radius beyond half a leg (or beyond
/// [`MissionRequest::MAX_ACCEPTANCE_RADIUS_M`]) cuts the corner by more than the
/// turn the check models, over ground the check never looked at. The legs are those
/// flown beside the waypoint in the whole flight (to the top of a take-off, or to where
/// a helix is joined, included).
///
/// [`MissionRequest::MAX_ACCEPTANCE_RADIUS_M`]: crate::pipeline::MissionRequest::MAX_ACCEPTANCE_RADIUS_M
fn acceptance_problems(m: &Mission, f: &Flight) -> Vec<Problem<FlightPart>> {
    let max = crate::pipeline::MissionRequest::MAX_ACCEPTANCE_RADIUS_M;
    let leg = |a: usize, b: usize| {
        let (p, q) = (f.points[a], f.points[b]);
        (q.x_m - p.x_m).hypot(q.y_m - p.y_m)
    };
    let mut out = Vec::new();
    for piece in &f.pieces {
        let Piece::Route { first, last } = *piece else {
            continue;
        };
        for i in first..=last {
            let p = f.points[i];
            let it = &m.items[p.item];
            if it.command != super::cmd::NAV_WAYPOINT {
                continue;
            }
            let r = f64::from(it.params[1]);
            if r.is_nan() || r <= 0.0 {
                continue; // 0 or NaN: the autopilot's own default
            }
            let beside = [
                (i > first).then(|| leg(i - 1, i)),
                (i < last).then(|| leg(i, i + 1)),
            ];
            let shortest = beside
                .into_iter()
                .flatten()
                .filter(|l| *l > 0.0)
                .fold(f64::INFINITY, f64::min);
            if r > max || r > 0.5 * shortest {
                out.push(Problem {
                    part: FlightPart::Turn(i),
                    kind: ProblemKind::AcceptanceTooLarge,
                    message: format!(
                        "an acceptance radius of {r:.0} m (param2) is more than {}: the autopilot \
                         counts the waypoint reached that far before it and turns early, off the \
                         path checked",
                        if r > max {
                            format!("the {max:.0} m this tool accepts")
                        } else {
                            format!("half the {shortest:.0} m leg beside it")
                        }
                    ),
                    at_m: Some([p.x_m, p.y_m]),
                });
            }
        }
    }
    out
}

/// Check a mission's whole flight with `turn_radius_m` against the terrain, assuming
/// the aircraft's own climb and descent (or the limits', when given) and no RTL altitude.
pub fn check_mission(
    m: &Mission,
    grid: &dyn Ground,
    frame: &LocalFrame,
    limits: &CheckLimits,
    aircraft: &Aircraft,
    turn_radius_m: f64,
) -> Result<MissionCheck, MissionCheckError> {
    let settings = FlightSettings {
        turn_radius_m,
        climb_deg: limits.max_climb_deg.unwrap_or(aircraft.max_climb_deg),
        descent_deg: limits.max_descent_deg.unwrap_or(aircraft.max_descent_deg),
        rtl_alt_above_home_m: None,
        rtl_loiter_radius_m: default_loiter_radius_m(aircraft),
    };
    check_mission_with(m, grid, frame, limits, aircraft, &settings)
}

/// Check a mission's whole flight, from the take-off to the landing, the last loiter
/// or the return home, against the terrain.
pub fn check_mission_with(
    m: &Mission,
    grid: &dyn Ground,
    frame: &LocalFrame,
    limits: &CheckLimits,
    aircraft: &Aircraft,
    settings: &FlightSettings,
) -> Result<MissionCheck, MissionCheckError> {
    let flight = build_flight(m, aircraft, grid, frame, settings)?;
    check_mission_flight(m, flight, grid, frame, limits, aircraft, settings)
}

impl From<FlightError> for MissionCheckError {
    fn from(e: FlightError) -> Self {
        match e {
            FlightError::Mission(b) => MissionCheckError::Mission(b),
            FlightError::Terrain(t) => MissionCheckError::Terrain(t),
        }
    }
}

/// [`check_mission_with`] on the flight already built from `m` (`build_flight` with
/// the same ground, frame, aircraft and settings).
pub fn check_mission_flight(
    m: &Mission,
    flight: Flight,
    grid: &dyn Ground,
    frame: &LocalFrame,
    limits: &CheckLimits,
    aircraft: &Aircraft,
    settings: &FlightSettings,
) -> Result<MissionCheck, MissionCheckError> {
    let mut report = check_flight(&flight, grid, limits);
    for p in acceptance_problems(m, &flight) {
        if let Some(pr) = report.parts.iter_mut().find(|r| r.part == p.part) {
            pr.ok = false;
        }
        report.problems.push(p);
    }
    let to_geo = |at: Option<[f64; 2]>| -> Result<Option<Wgs84>, TerrainError> {
        at.map(|a| frame.to_wgs84(a[0], a[1])).transpose()
    };
    let n = flight.points.len();
    let item = |i: usize| flight.points[i.min(n.saturating_sub(1))].item;
    let span = |p: FlightPart| -> (&'static str, usize, usize) {
        match p {
            FlightPart::Takeoff(k) => ("takeoff", k, k),
            FlightPart::Leg(i) => ("leg", item(i), item(i + 1)),
            FlightPart::Turn(i) => ("turn", item(i), item(i)),
            FlightPart::Loiter(i) => ("loiter", item(i), item(i)),
            FlightPart::Helix(k) => ("helix", k, k),
            FlightPart::Descent(k) => ("descent", k, k),
            FlightPart::Return(k) => ("return", k, k),
        }
    };
    let mut parts = Vec::new();
    for pr in &report.parts {
        let (kind, a, b) = span(pr.part);
        parts.push(PartSummary {
            kind,
            from_item: a,
            to_item: b,
            min_clearance_m: pr.min_clearance_m,
            at: to_geo(pr.at_m)?,
            ok: pr.ok,
        });
    }
    let mut problems = Vec::new();
    let drawn: Vec<[f64; 3]> = if m.fence.is_empty() && m.rally.is_empty() {
        Vec::new()
    } else {
        flight.drawn_path(grid.cell_m().max(10.0), grid)
    };
    let drawn_xy: Vec<[f64; 2]> = drawn.iter().map(|p| [p[0], p[1]]).collect();
    let fence_rally = fence_rally_problems(
        m,
        &drawn_xy,
        grid,
        frame,
        limits,
        settings.rtl_loiter_radius_m.max(settings.turn_radius_m),
        aircraft,
    )?;
    for p in &report.problems {
        let label = match span(p.part) {
            ("leg", a, b) => format!("leg from item {a} to item {b}"),
            (kind, a, _) => format!("{kind} at item {a}"),
        };
        problems.push(ProblemSummary {
            kind: p.kind,
            message: format!("{label}: {}", p.message),
            at: to_geo(p.at_m)?,
        });
    }
    problems.extend(fence_rally);
    let (flown_length_m, flown_length_3d_m) = flight.lengths_m();
    Ok(MissionCheck {
        clearance_m: limits.clearance_m,
        turn_radius_m: settings.turn_radius_m,
        min_clearance_m: report.min_clearance_m,
        min_clearance_at: to_geo(report.min_clearance_at_m)?,
        max_alt_amsl_m: report.max_alt_amsl_m,
        flown_length_m,
        flown_length_3d_m,
        parts,
        problems,
        notes: flight.notes,
        report,
    })
}

/// A fence or rally point in local metres.
fn local_ring(
    frame: &LocalFrame,
    pts: &[crate::mission::fence::FencePoint],
) -> Result<Vec<[f64; 2]>, TerrainError> {
    // The readers refuse positions off the globe, so these are in range.
    let geo: Vec<Wgs84> = pts
        .iter()
        .map(|p| Wgs84 {
            lat_deg: p.lat_deg(),
            lon_deg: p.lon_deg(),
        })
        .collect();
    Ok(frame
        .to_local_many(&geo)?
        .into_iter()
        .map(|(x, y)| [x, y])
        .collect())
}

/// The fence and rally points of a mission against its flight (`flown_m`, the flight
/// as drawn, a DEM cell apart) and the terrain:
/// - every flown point inside every inclusion polygon and circle ([`ProblemKind::OutsideFence`]);
/// - every flown segment at least the lateral margin clear of every exclusion polygon
///   and circle ([`ProblemKind::InNoFlyZone`]);
/// - every rally point's loiter circle (`loiter_radius_m`, widened by the lateral
///   margin) the clearance above the highest ground under it and under the ceiling
///   ([`ProblemKind::RallyPointUnsafe`]). A rally altitude relative to home needs the
///   mission's home;
/// - a mission that ends in RTL returns home, not to a rally point, by its firmware's
///   rule (`rtl_destination_problem`).
///
/// One problem per fence area or rally point: the first place it fails.
pub fn fence_rally_problems(
    m: &Mission,
    flown_m: &[[f64; 2]],
    grid: &dyn Ground,
    frame: &LocalFrame,
    limits: &CheckLimits,
    loiter_radius_m: f64,
    aircraft: &Aircraft,
) -> Result<Vec<ProblemSummary>, TerrainError> {
    use super::fence_plan::{circle_polygon, inside, segment_near};
    let mut out: Vec<ProblemSummary> = rtl_destination_problem(m, frame, aircraft)?
        .into_iter()
        .collect();
    let geo = |p: [f64; 2]| frame.to_wgs84(p[0], p[1]).ok();
    let margin = limits.lateral_margin_m;
    for (k, poly) in m.fence.polygons.iter().enumerate() {
        let ring = local_ring(frame, &poly.vertices)?;
        if poly.inclusion {
            if let Some(p) = flown_m.iter().find(|p| !inside(&ring, **p)) {
                out.push(ProblemSummary {
                    kind: ProblemKind::OutsideFence,
                    message: format!(
                        "the flight leaves inclusion fence polygon {k}: the fence action \
                         (RTL by default) would cut it short"
                    ),
                    at: geo(*p),
                });
            }
        } else if let Some(w) = flown_m
            .windows(2)
            .find(|w| segment_near(&ring, w[0], w[1], margin))
        {
            out.push(ProblemSummary {
                kind: ProblemKind::InNoFlyZone,
                message: format!(
                    "the flight passes within {margin:.0} m (the lateral margin) of exclusion \
                     polygon {k}, or through it"
                ),
                at: geo(w[0]),
            });
        }
    }
    for (k, c) in m.fence.circles.iter().enumerate() {
        let centre = local_ring(frame, &[c.center])?[0];
        let d = |p: &[f64; 2]| (p[0] - centre[0]).hypot(p[1] - centre[1]);
        let bad = if c.inclusion {
            flown_m.iter().find(|p| d(p) >= c.radius_m)
        } else {
            flown_m.iter().find(|p| d(p) < c.radius_m + margin)
        };
        if let Some(p) = bad {
            out.push(ProblemSummary {
                kind: if c.inclusion {
                    ProblemKind::OutsideFence
                } else {
                    ProblemKind::InNoFlyZone
                },
                message: if c.inclusion {
                    format!("the flight leaves inclusion fence circle {k}")
                } else {
                    format!(
                        "the flight passes within {margin:.0} m (the lateral margin) of \
                         exclusion circle {k}, or through it"
                    )
                },
                at: geo(*p),
            });
        }
    }
    for (k, r) in m.rally.iter().enumerate() {
        let c = local_ring(
            frame,
            &[crate::mission::fence::FencePoint {
                lat_e7: r.lat_e7,
                lon_e7: r.lon_e7,
            }],
        )?[0];
        let at = geo(c);
        let mut fail = |why: String| {
            out.push(ProblemSummary {
                kind: ProblemKind::RallyPointUnsafe,
                message: format!("rally point {k}: {why}"),
                at,
            })
        };
        let highest = match grid.highest_in_m(&circle_polygon(c, loiter_radius_m + margin)) {
            Ok(h) => h,
            Err(why) => {
                fail(format!("its loiter circle is over {why}"));
                continue;
            }
        };
        let alt = f64::from(r.alt_m);
        let amsl = match r.frame {
            super::AltFrame::Amsl => Some(alt),
            super::AltFrame::Relative => m.home.map(|h| h.alt_amsl_m + alt),
            super::AltFrame::Terrain => grid.elevation_m(c[0], c[1]).ok().map(|g| g + alt),
        };
        let Some(amsl) = amsl else {
            fail("its altitude is relative to a home the mission does not have".into());
            continue;
        };
        if amsl - highest < limits.clearance_m {
            fail(format!(
                "its {loiter_radius_m:.0} m loiter circle at {amsl:.1} m AMSL is {:.1} m above \
                 the highest ground within the lateral margin ({highest:.1} m), less than the \
                 {:.0} m clearance",
                amsl - highest,
                limits.clearance_m
            ));
        } else if let Some(ceiling) = limits.ceiling_amsl_m.filter(|c| amsl > *c) {
            fail(format!(
                "its altitude {amsl:.1} m AMSL is above the {ceiling:.0} m ceiling"
            ));
        }
    }
    Ok(out)
}

/// What the closing RTL of a mission chooses between, in local metres: where it
/// begins (after the last positional item before the first NAV_RETURN_TO_LAUNCH,
/// `item`, at `from`, within `slack_m` of it), home, and the rally points.
pub struct RtlChoice {
    pub item: usize,
    pub from: Wgs84,
    pub from_m: [f64; 2],
    pub home_m: [f64; 2],
    pub rally_m: Vec<[f64; 2]>,
    pub slack_m: f64,
}

/// The [`RtlChoice`] of a mission with a home and an RTL after a positional item.
pub fn rtl_choice(
    m: &Mission,
    frame: &LocalFrame,
    aircraft: &Aircraft,
) -> Result<Option<RtlChoice>, TerrainError> {
    let Some(home) = m.home else {
        return Ok(None);
    };
    let Some(k) = m
        .items
        .iter()
        .position(|it| it.command == super::cmd::NAV_RETURN_TO_LAUNCH)
    else {
        return Ok(None);
    };
    let Some((item, it)) = m.items[..k]
        .iter()
        .enumerate()
        .rev()
        .find(|(_, it)| it.is_positional())
    else {
        return Ok(None);
    };
    let from = Wgs84 {
        lat_deg: super::model::e7_to_deg(it.lat_e7),
        lon_deg: super::model::e7_to_deg(it.lon_e7),
    };
    let home = Wgs84 {
        lat_deg: home.lat_deg(),
        lon_deg: home.lon_deg(),
    };
    let rally: Vec<crate::mission::fence::FencePoint> = m
        .rally
        .iter()
        .map(|r| crate::mission::fence::FencePoint {
            lat_e7: r.lat_e7,
            lon_e7: r.lon_e7,
        })
        .collect();
    let ends = frame.to_local_many(&[from, home])?;
    Ok(Some(RtlChoice {
        item,
        from,
        from_m: [ends[0].0, ends[0].1],
        home_m: [ends[1].0, ends[1].1],
        rally_m: local_ring(frame, &rally)?,
        slack_m: rtl_start_slack_m(m, item, aircraft),
    }))
}

/// How far from its last waypoint a vehicle may be when it counts it reached and
/// starts the RTL: the acceptance radius (the item's, or the aircraft's default), and
/// on a fixed wing a turn radius of overshoot.
fn rtl_start_slack_m(m: &Mission, item: usize, aircraft: &Aircraft) -> f64 {
    let given = f64::from(m.items[item].params[1]);
    let accept = if m.items[item].command == super::cmd::NAV_WAYPOINT && given.is_finite() {
        given.max(aircraft.acceptance_radius_m)
    } else {
        aircraft.acceptance_radius_m
    };
    accept
        + match aircraft.kind {
            super::aircraft::VehicleKind::FixedWing => aircraft.turn_radius_m,
            super::aircraft::VehicleKind::Multirotor => 0.0,
        }
}

/// A mission that ends in RTL with rally points: whether its firmware, at its default
/// rally parameters ([`super::fence_plan::rtl_rally_choice`]), would return to one of
/// them from where the return begins. The check models the return as straight home,
/// so such a mission is refused rather than passed on a return it does not fly.
fn rtl_destination_problem(
    m: &Mission,
    frame: &LocalFrame,
    aircraft: &Aircraft,
) -> Result<Option<ProblemSummary>, TerrainError> {
    if m.rally.is_empty() {
        return Ok(None);
    }
    let Some(c) = rtl_choice(m, frame, aircraft)? else {
        return Ok(None);
    };
    let Some(k) = super::fence_plan::rtl_rally_choice(
        m.firmware,
        aircraft.kind,
        c.from_m,
        c.home_m,
        &c.rally_m,
        c.slack_m,
    ) else {
        return Ok(None);
    };
    let d = |p: [f64; 2]| (p[0] - c.from_m[0]).hypot(p[1] - c.from_m[1]) / 1000.0;
    Ok(Some(ProblemSummary {
        kind: ProblemKind::ReturnsToRallyPoint,
        message: format!(
            "the mission ends in RTL after item {}, {:.2} km from home, but rally point \
             {k} is {:.2} km from there (within the {:.0} m where the item counts as \
             reached) and {}: the return would end at the rally point, over ground the \
             check did not model",
            c.item,
            d(c.home_m),
            d(c.rally_m[k]),
            c.slack_m,
            super::fence_plan::rtl_rule(m.firmware, aircraft.kind),
        ),
        at: Some(c.from),
    }))
}
