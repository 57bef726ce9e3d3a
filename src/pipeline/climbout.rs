//! The ends of a fixed-wing flight, planned so that the check can pass them: the climb
//! from the take-off to the route, the descent from the goal to the runway, and the
//! RTL altitude of a return home.
//!
//! Climb-out: NAV_TAKEOFF climbs straight ahead along the start -> direction bearing at
//! `max_climb` to `takeoff_agl` only. From there the aircraft reaches the route's first
//! waypoint either straight (climbing at most `max_climb`), or by a NAV_LOITER_TO_ALT
//! helix over a circle tangent to the take-off line (left or right of it) that climbs
//! as much as the leg after it cannot, or all the way. Every variant is built as a
//! mission, read back from its `.plan` text and checked whole; the shortest flight that
//! passes is kept.

use crate::coords::Wgs84;
use crate::formats;
use crate::mission::build::{default_loiter_radius_m, waypoint_params};
use crate::mission::check::{CheckLimits, reach_m, step_of};
use crate::mission::flight::{
    Flight, FlightSettings, HELIX_EXIT_MARGIN_M, HELIX_EXIT_MARGIN_SHARE, build_flight,
    fails_on_geometry, sure_to_fail_on_ground, sweep_to, tangent_angle,
};
use crate::mission::mission_check::{MissionCheck, MissionCheckError, check_mission_flight};
use crate::mission::{Aircraft, AltFrame, Firmware, Home, Mission, MissionItem, VehicleKind, cmd};

use super::{MissionError, Terrain};

/// Margin inside the limits for planned climbs and descents, so that rounding in the
/// files never tips one over (the waypoint step uses the same).
const LIMIT_MARGIN_DEG: f64 = 0.1;

/// The lattice of straight leads before a climb-out helix: lengths `LEAD_STEP_M` apart
/// up to `LEAD_STEPS` of them (5 km), headings `LEAD_TURN_STEP_DEG` apart up to
/// `LEAD_TURNS` of them either side of the take-off line (75°). A quarter of a 1 km
/// circle's diameter and a sixth of a right angle: coarse enough to screen in a
/// fraction of a second, fine enough to find a gap between valley walls.
const LEAD_STEP_M: f64 = 250.0;
const LEAD_STEPS: usize = 20;
const LEAD_TURN_STEP_DEG: f64 = 15.0;
const LEAD_TURNS: i32 = 5;

/// The share of the climb limit at which a climb-out climbs along the leg after a
/// helix that only turns it round (see [`climb_outs_to`]): room for the helix's exit,
/// which the flight model flies with a margin, and for the leg's ends.
const RAMP_SHARE_OF_CLIMB: f64 = 0.9;

/// How many climb-outs that pass the screen are checked whole before the search gives
/// up: the whole missions differ only in their climb-outs, so when the first few fail
/// beyond the climb-out, so do the rest.
const WHOLE_CHECKS: usize = 3;

/// How many of the route's first waypoints a climb-out may join (see [`climb_outs`]).
const JOINS: usize = 4;

/// A mission and its check, as read back from its `.plan` text.
pub(crate) struct Candidate {
    pub mission: Mission,
    pub check: MissionCheck,
}

/// A whole mission tried after its climb-out passed the screen.
enum Whole {
    Checked(Box<Candidate>),
    /// Sure to fail on its geometry ([`fails_on_geometry`]): checked when needed.
    Unchecked(Box<Prepared>),
}

/// A candidate as the vehicle will hold it: acceptance radii fitted, read back from
/// the .plan file, and its flight built.
pub(crate) struct Prepared {
    mission: Mission,
    reread: Mission,
    flight: Flight,
}

/// What the candidates are checked with.
pub(crate) struct Context<'a> {
    pub terrain: &'a Terrain,
    pub limits: CheckLimits,
    pub aircraft: &'a Aircraft,
    pub settings: FlightSettings,
    pub frame: AltFrame,
    pub home: Home,
}

impl Context<'_> {
    pub fn check(&self, m: Mission) -> Result<Candidate, MissionError> {
        self.check_prepared(self.prepare(m)?)
    }

    /// `m` made ready for [`Context::check_prepared`]; its flight can be looked at
    /// before any ground is read.
    pub fn prepare(&self, mut m: Mission) -> Result<Prepared, MissionError> {
        crate::mission::build::fit_acceptance_radii(&mut m);
        let reread = formats::plan::read_plan(&formats::plan::write_plan(&m)?)?;
        let flight = build_flight(
            &reread,
            self.aircraft,
            self.terrain.ground(),
            &self.terrain.frame,
            &self.settings,
        )
        .map_err(MissionCheckError::from)?;
        Ok(Prepared {
            mission: m,
            reread,
            flight,
        })
    }

    /// The whole check of a prepared candidate, against the ground.
    pub fn check_prepared(&self, p: Prepared) -> Result<Candidate, MissionError> {
        let check = check_mission_flight(
            &p.reread,
            p.flight,
            self.terrain.ground(),
            &self.terrain.frame,
            &self.limits,
            self.aircraft,
            &self.settings,
        )?;
        Ok(Candidate {
            mission: p.mission,
            check,
        })
    }

    /// An altitude AMSL at local `xy` in the mission's frame.
    fn in_frame(&self, alt_amsl_m: f64, xy: [f64; 2]) -> Option<f64> {
        Some(match self.frame {
            AltFrame::Amsl => alt_amsl_m,
            AltFrame::Relative => alt_amsl_m - self.home.alt_amsl_m,
            AltFrame::Terrain => {
                alt_amsl_m - self.terrain.ground().elevation_m(xy[0], xy[1]).ok()?
            }
        })
    }

    /// A NAV_WAYPOINT at local `xy`, `alt_amsl_m`, with the aircraft's acceptance
    /// radius; `None` where the frame cannot say its altitude.
    fn waypoint(&self, xy: [f64; 2], alt_amsl_m: f64) -> Result<Option<MissionItem>, MissionError> {
        self.nav(
            cmd::NAV_WAYPOINT,
            xy,
            alt_amsl_m,
            waypoint_params(self.aircraft),
        )
    }

    fn wgs84(&self, xy: [f64; 2]) -> Result<Wgs84, MissionError> {
        Ok(self.terrain.frame.to_wgs84(xy[0], xy[1])?)
    }

    fn nav(
        &self,
        command: u16,
        xy: [f64; 2],
        alt_amsl_m: f64,
        params: [f32; 4],
    ) -> Result<Option<MissionItem>, MissionError> {
        let Some(alt) = self.in_frame(alt_amsl_m, xy) else {
            return Ok(None);
        };
        let p = self.wgs84(xy)?;
        Ok(Some(MissionItem::nav(
            command, p.lat_deg, p.lon_deg, alt, self.frame, params,
        )))
    }
}

/// The best of the candidates: the shortest that passes, else the one with the fewest
/// problems (the shortest of those), so that a failure is reported on the best try.
/// The flights are built (cheap) and measured first, then checked (dear) shortest
/// first: the first that passes is the answer, and only when none does are all of
/// them checked.
pub(crate) fn best_of(ctx: &Context, ms: Vec<Mission>) -> Result<Option<Candidate>, MissionError> {
    let mut keyed: Vec<(f64, Mission)> = ms
        .into_iter()
        .map(|m| (flown_length_3d_m(ctx, &m), m))
        .collect();
    keyed.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut tried = Vec::with_capacity(keyed.len());
    for (len_m, m) in keyed {
        let c = ctx.check(m)?;
        tracing::debug!(
            "candidate of {:.0} m flown ({} items): {}",
            len_m,
            c.mission.items.len(),
            problems_text(&c.check)
        );
        if c.check.ok() {
            return Ok(Some(c));
        }
        tried.push(c);
    }
    Ok(best(tried))
}

/// The best climb-out of `ms`. A variant is screened first on its climb-out alone:
/// the mission cut after the route's two waypoints that follow it (so that the turn at
/// the one it joins is flown), which is short to check. Variants are screened in the
/// order of their whole flight's length, shortest first (they join the route at
/// different waypoints, so their cuts end at different places), and the first that
/// passes the screen and then the whole check is the answer. When none does, the
/// report comes from the best tries: those that passed the screen (their climb-out is
/// sound, the rest of the mission is not), else the screened ones with the fewest
/// problems.
///
/// With `shorter_than_m`, only a mission that flies less than that is wanted: the
/// screening stops at the first variant whose flight is as long, and `None` is the
/// answer unless one before it passed.
pub(crate) fn best_climb_out(
    ctx: &Context,
    ms: Vec<ClimbOut>,
    shorter_than_m: Option<f64>,
) -> Result<Option<Candidate>, MissionError> {
    let mut keyed: Vec<(f64, Mission, Mission)> = ms
        .into_iter()
        .map(|c| {
            let mut cut = c.mission.clone();
            cut.items.truncate(c.screen_items);
            (flown_length_3d_m(ctx, &c.mission), cut, c.mission)
        })
        .collect();
    keyed.sort_by(|a, b| a.0.total_cmp(&b.0));
    let total = keyed.len();
    // Whole missions that fail on their geometry alone are checked against the ground
    // only if none passes (their check is then the report); most climb-outs that pass
    // the screen and fail whole do so on a turn further on that its legs cannot hold.
    let mut whole: Vec<Whole> = Vec::new();
    let mut screened_out: Vec<(usize, f64, Mission)> = Vec::new();
    for (len_m, cut, m) in keyed {
        if let Some(bound) = shorter_than_m
            && len_m >= bound
        {
            tracing::debug!("no climb-out flies less than {bound:.0} m");
            return Ok(None);
        }
        // Most climb-outs that fail the screen do so on their geometry (a turn its legs
        // leave no room for, a climb beyond the limit), which needs no ground, and most
        // of the rest are too low somewhere, which the first probe too low shows without
        // reading the ground under the others. Both rank behind every screened one
        // should none pass.
        let cut = ctx.prepare(cut)?;
        let sure = if fails_on_geometry(&cut.flight, &ctx.limits) {
            Some("on its geometry")
        } else if sure_to_fail_on_ground(&cut.flight, ctx.terrain.ground(), &ctx.limits) {
            Some("over the ground")
        } else {
            None
        };
        if let Some(why) = sure {
            tracing::trace!("climb-out of {len_m:.0} m screened out {why}");
            screened_out.push((usize::MAX, len_m, m));
            continue;
        }
        let screen = ctx.check_prepared(cut)?;
        if !screen.check.ok() {
            tracing::trace!(
                "climb-out of {:.0} m screened out: {}",
                len_m,
                problems_text(&screen.check)
            );
            screened_out.push((screen.check.problems.len(), len_m, m));
            continue;
        }
        let p = ctx.prepare(m)?;
        if fails_on_geometry(&p.flight, &ctx.limits) {
            tracing::debug!(
                "climb-out of {:.0} m passes the screen; the whole mission ({} items) fails on \
                 its geometry",
                len_m,
                p.mission.items.len()
            );
            whole.push(Whole::Unchecked(Box::new(p)));
        } else {
            let c = ctx.check_prepared(p)?;
            tracing::debug!(
                "climb-out of {:.0} m passes the screen; the whole mission ({} items): {}",
                len_m,
                c.mission.items.len(),
                problems_text(&c.check)
            );
            if c.check.ok() {
                tracing::debug!(
                    "climb-out found after screening {} of {} variants",
                    screened_out.len() + whole.len() + 1,
                    total
                );
                return Ok(Some(c));
            }
            whole.push(Whole::Checked(Box::new(c)));
        }
        if whole.len() >= WHOLE_CHECKS {
            break;
        }
    }
    let mut whole = whole
        .into_iter()
        .map(|w| match w {
            Whole::Checked(c) => Ok(*c),
            Whole::Unchecked(p) => ctx.check_prepared(*p),
        })
        .collect::<Result<Vec<Candidate>, MissionError>>()?;
    if whole.is_empty() {
        tracing::debug!("no climb-out of {total} passes the screen");
        screened_out.sort_by(|a, b| {
            (a.0, a.1)
                .partial_cmp(&(b.0, b.1))
                .unwrap_or(std::cmp::Ordering::Equal)
        });
        for (_, _, m) in screened_out.into_iter().take(WHOLE_CHECKS) {
            whole.push(ctx.check(m)?);
        }
    }
    Ok(best(whole))
}

/// The length `m` flies in 3-D, infinite when its flight cannot be built (it sorts
/// last).
fn flown_length_3d_m(ctx: &Context, m: &Mission) -> f64 {
    build_flight(
        m,
        ctx.aircraft,
        ctx.terrain.ground(),
        &ctx.terrain.frame,
        &ctx.settings,
    )
    .map_or(f64::INFINITY, |f| f.length_3d_m())
}

fn problems_text(c: &MissionCheck) -> String {
    if c.ok() {
        "passes".to_string()
    } else {
        c.problems
            .iter()
            .map(|p| p.message.as_str())
            .collect::<Vec<_>>()
            .join("; ")
    }
}

fn best(cands: Vec<Candidate>) -> Option<Candidate> {
    cands.into_iter().min_by(|a, b| {
        (a.check.problems.len(), a.check.flown_length_3d_m)
            .partial_cmp(&(b.check.problems.len(), b.check.flown_length_3d_m))
            .unwrap_or(std::cmp::Ordering::Equal)
    })
}

fn unit(v: [f64; 2]) -> [f64; 2] {
    let l = v[0].hypot(v[1]);
    if l > 1e-9 {
        [v[0] / l, v[1] / l]
    } else {
        [0.0, 1.0]
    }
}

/// The centre of a circle of radius `r` tangent to the heading `u` at `p`, on its left
/// (flown anticlockwise, `sign` +1) or right (clockwise, -1).
fn tangent_centre(p: [f64; 2], u: [f64; 2], r: f64, sign: f64) -> [f64; 2] {
    [p[0] - sign * u[1] * r, p[1] + sign * u[0] * r]
}

/// MAVLink's NAV_LOITER_TO_ALT: param1 1 = leave only when heading for the next
/// waypoint, param2 the radius (positive clockwise), param4 0 = track from the exit.
fn loiter_to_alt_params(r: f64, sign: f64) -> [f32; 4] {
    [1.0, (-sign * r) as f32, 0.0, 0.0]
}

/// A climb-out variant: the whole mission, and how many of its items the screen keeps
/// (the take-off, the speed change, the climb-out's items and the two route waypoints
/// after it, so that the turn at the one it joins is flown).
pub(crate) struct ClimbOut {
    pub mission: Mission,
    pub screen_items: usize,
}

/// The climb-out variants of a fixed-wing mission whose items are NAV_TAKEOFF,
/// DO_CHANGE_SPEED, then the route from its second waypoint; `route` holds the route's
/// waypoints from that second one on (local, AMSL), in the order of the items.
///
/// Each variant joins the route at one of its first `JOINS` waypoints and leaves out
/// those before it. The planner's route leaves the start towards the direction point
/// and turns for the goal within a few hundred metres; a climb-out that has flown its
/// helix is elsewhere, and joining that first waypoint makes it fly back to it (or
/// turn tighter at it than its legs leave room for), where joining the next one flies
/// on. The check holds the straight leg to the later waypoint to the clearance as it
/// holds every other.
pub(crate) fn climb_outs(
    ctx: &Context,
    base: &Mission,
    start: [f64; 2],
    direction: [f64; 2],
    route: &[[f64; 3]],
) -> Result<Vec<ClimbOut>, MissionError> {
    let mut out = Vec::new();
    // The goal's own item (a loiter, a landing's approach) is never left out.
    let joins = JOINS.min(route.len().saturating_sub(1)).max(1);
    for (skipped, &joined_wp) in route.iter().enumerate().take(joins) {
        let mut joined = base.clone();
        joined.items.drain(2..2 + skipped);
        let n = joined.items.len();
        out.extend(
            climb_outs_to(ctx, &joined, start, direction, joined_wp)?
                .into_iter()
                .map(|m| ClimbOut {
                    screen_items: (m.items.len() + 4).saturating_sub(n),
                    mission: m,
                }),
        );
    }
    Ok(out)
}

/// The climb-out variants onto `first_wp`, the route waypoint that `base`'s third item
/// flies to.
fn climb_outs_to(
    ctx: &Context,
    base: &Mission,
    start: [f64; 2],
    direction: [f64; 2],
    first_wp: [f64; 3],
) -> Result<Vec<Mission>, MissionError> {
    let a = ctx.aircraft;
    let u = unit([direction[0] - start[0], direction[1] - start[1]]);
    let climb = (a.max_climb_deg - LIMIT_MARGIN_DEG)
        .max(0.1)
        .to_radians()
        .tan();
    // The climb the flight model flies on a helix.
    let helix_climb = ctx.settings.climb_deg.to_radians().tan();
    let top_alt = ctx.home.alt_amsl_m + a.takeoff_agl_m;
    let r = a.turn_radius_m;
    let d = a.takeoff_agl_m / a.max_climb_deg.to_radians().tan();
    let top = [start[0] + u[0] * d, start[1] + u[1] * d];
    // PX4 flies param4 (yaw, degrees from north) and the line to the take-off point;
    // ArduPlane holds the heading it is launched on (the summary says which).
    let yaw_deg = u[0].atan2(u[1]).to_degrees().rem_euclid(360.0);
    let yaw = if base.firmware == Firmware::Px4 {
        yaw_deg as f32
    } else {
        f32::NAN
    };
    let Some(takeoff) = ctx.nav(cmd::NAV_TAKEOFF, top, top_alt, [15.0, 0.0, 0.0, yaw])? else {
        return Ok(Vec::new());
    };
    let mut straight = base.clone();
    straight.items[0] = takeoff;
    let mut out = vec![straight.clone()];
    let w = [first_wp[0], first_wp[1]];
    // The helix may start at the top of the take-off, or after a straight climb at the
    // limit from there: out of a valley too narrow for the circle, down a valley that
    // bends, or away from a wall that stands within the reach of the circle. The lead
    // is searched on a lattice of lengths and headings off the take-off line; a turn
    // at the top that does not fit on the take-off line at the turn radius is left out
    // (the check would refuse it).
    let fits = |deg: f64| r * (deg.abs().to_radians() / 2.0).tan() <= d;
    let leads = (0..=LEAD_STEPS)
        .map(|k| k as f64 * LEAD_STEP_M)
        .flat_map(|ext_m: f64| {
            let turns: Vec<f64> = if ext_m > 0.0 {
                (-LEAD_TURNS..=LEAD_TURNS)
                    .map(|k| k as f64 * LEAD_TURN_STEP_DEG)
                    .filter(|&deg| fits(deg))
                    .collect()
            } else {
                vec![0.0]
            };
            turns.into_iter().map(move |deg| (ext_m, deg))
        });
    for (ext_m, turn_deg) in leads {
        let (sin, cos) = turn_deg.to_radians().sin_cos();
        let u = [u[0] * cos - u[1] * sin, u[0] * sin + u[1] * cos];
        let p = [top[0] + u[0] * ext_m, top[1] + u[1] * ext_m];
        let p_alt = top_alt + ext_m * climb;
        let mut lead = straight.clone();
        if ext_m > 0.0 {
            let Some(wp) = ctx.waypoint(p, p_alt)? else {
                continue;
            };
            lead.items.insert(2, wp);
            out.push(lead.clone());
        }
        let insert_at = if ext_m > 0.0 { 3 } else { 2 };
        for sign in [1.0, -1.0] {
            let c = tangent_centre(p, u, r, sign);
            let Some(phi) = tangent_angle(c, r, sign, w, true) else {
                continue;
            };
            let exit = [c[0] + r * phi.cos(), c[1] + r * phi.sin()];
            let leg = (w[0] - exit[0]).hypot(w[1] - exit[1]);
            let lowest = (first_wp[2] - leg * climb).max(p_alt);
            // The most the helix climbs before its first exit heading with the flight
            // model's margin (HELIX_EXIT_MARGIN_SHARE), and how much more each further
            // circle climbs: a top between two of these leaves at the same exit.
            let arc_m = sweep_to((p[1] - c[1]).atan2(p[0] - c[0]), phi, sign) * r;
            let per_m = helix_climb / (1.0 + HELIX_EXIT_MARGIN_SHARE);
            let at_exit = p_alt + (arc_m - HELIX_EXIT_MARGIN_M).max(0.0) * per_m;
            let per_circle = std::f64::consts::TAU * r * per_m;
            let top = first_wp[2].max(p_alt);
            let mut alts = vec![top];
            // The second top: the highest that leaves at the first exit from which the
            // leg after it can climb the rest (to `lowest`): as short a helix as the
            // least climb, with the most height.
            let circles = ((lowest - at_exit) / per_circle).ceil().max(0.0);
            let second = at_exit + circles * per_circle;
            if second < top - 1.0 {
                alts.push(second);
            }
            for alt in alts {
                let Some(item) = ctx.nav(
                    cmd::NAV_LOITER_TO_ALT,
                    c,
                    alt,
                    loiter_to_alt_params(r, sign),
                )?
                else {
                    continue;
                };
                let mut m = lead.clone();
                m.items.insert(insert_at, item);
                // A helix that only turns the aircraft round leaves the leg to climb
                // the rest; the autopilot spreads that climb evenly along the leg, and
                // a long leg over ground that rises near its start is then too low
                // there. So also: climb at the ramp's gradient from the exit, then
                // hold the waypoint's altitude (a waypoint where that climb ends).
                let ramp_m = (first_wp[2] - alt) / (RAMP_SHARE_OF_CLIMB * climb);
                if ramp_m > LEAD_STEP_M && ramp_m + LEAD_STEP_M < leg {
                    let k = [
                        exit[0] + (w[0] - exit[0]) * ramp_m / leg,
                        exit[1] + (w[1] - exit[1]) * ramp_m / leg,
                    ];
                    if let Some(wp) = ctx.waypoint(k, first_wp[2])? {
                        let mut ramped = m.clone();
                        ramped.items.insert(insert_at + 1, wp);
                        out.push(ramped);
                    }
                }
                out.push(m);
            }
        }
    }
    Ok(out)
}

/// The landing variants of a fixed-wing mission ending NAV_WAYPOINT at the goal, then
/// NAV_LAND: a NAV_LOITER_TO_ALT helix over a circle tangent to the last leg at the
/// goal descends to `takeoff_agl` above the touch-down point, then a straight approach
/// at `max_descent` lands. The touch-down point is tried in twelve directions.
pub(crate) fn landings(
    ctx: &Context,
    base: &Mission,
    before_goal: [f64; 2],
    goal: [f64; 2],
) -> Result<Vec<Mission>, MissionError> {
    let a = ctx.aircraft;
    let r = a.turn_radius_m;
    let h_app = a.takeoff_agl_m.max(1.0);
    let descent = (a.max_descent_deg - LIMIT_MARGIN_DEG)
        .max(0.1)
        .to_radians()
        .tan();
    let approach = h_app / descent;
    let reach = approach.hypot(r);
    let v = unit([goal[0] - before_goal[0], goal[1] - before_goal[1]]);
    let mut out = Vec::new();
    for sign in [1.0, -1.0] {
        let c = tangent_centre(goal, v, r, sign);
        for k in 0..12 {
            let b = std::f64::consts::TAU * k as f64 / 12.0;
            let land = [c[0] + reach * b.cos(), c[1] + reach * b.sin()];
            let Ok(ground) = ctx.terrain.ground().elevation_m(land[0], land[1]) else {
                continue;
            };
            let (Some(helix), Some(touch)) = (
                ctx.nav(
                    cmd::NAV_LOITER_TO_ALT,
                    c,
                    ground + h_app,
                    loiter_to_alt_params(r, sign),
                )?,
                ctx.nav(cmd::NAV_LAND, land, ground, [0.0, 0.0, 0.0, f32::NAN])?,
            ) else {
                continue;
            };
            let mut m = base.clone();
            m.items.pop();
            m.items.push(helix);
            m.items.push(touch);
            out.push(m);
        }
    }
    Ok(out)
}

/// The lowest RTL altitude, metres above home, at which the straight line home (and,
/// for a fixed wing, the circle it flies there) keeps the clearance; `None` where the
/// ground along it is unknown.
pub(crate) fn rtl_alt_needed(
    ctx: &Context,
    from: [f64; 2],
    home: [f64; 2],
    circle_m: Option<f64>,
) -> Option<f64> {
    let g = ctx.terrain.ground();
    let margin = ctx.limits.lateral_margin_m;
    // As the check holds it: the exact highest ground over the rectangles the samples
    // of the line (and of the circle) sweep.
    let step = step_of(g, &ctx.limits);
    let u = unit([home[0] - from[0], home[1] - from[1]]);
    let len = (home[0] - from[0]).hypot(home[1] - from[1]);
    let n = (len / step).ceil().max(1.0) as usize;
    let reach = reach_m(len / n as f64, margin, None);
    let mut hi = f64::NEG_INFINITY;
    for j in 0..=n {
        let t = len * j as f64 / n as f64;
        hi = hi.max(
            g.highest_beside_m(
                from[0] + u[0] * t,
                from[1] + u[1] * t,
                u,
                (reach, reach),
                margin,
            )
            .ok()?,
        );
    }
    if let Some(r) = circle_m {
        let k = (std::f64::consts::TAU * r / step).ceil().max(8.0) as usize;
        let reach = reach_m(std::f64::consts::TAU * r / k as f64, margin, Some(r));
        for j in 0..k {
            let phi = std::f64::consts::TAU * j as f64 / k as f64;
            let (x, y) = (home[0] + r * phi.cos(), home[1] + r * phi.sin());
            hi = hi.max(
                g.highest_beside_m(x, y, [-phi.sin(), phi.cos()], (reach, reach), margin)
                    .ok()?,
            );
        }
    }
    // Whole metres, rounded up (past float noise of a micrometre), as the parameters
    // are set, and one more for the files' rounding.
    Some((hi + ctx.limits.clearance_m - ctx.home.alt_amsl_m - 1e-6).ceil() + 1.0)
}

/// A return to launch that cannot fly straight home from the goal (unknown ground on
/// the line, or ground that needs an RTL altitude above the ceiling) first flies the
/// route back: it turns round at the goal (a fixed wing on a loiter-to-altitude circle
/// of its turn radius tangent to the last leg, held at the goal's altitude, left when
/// heading back; a multirotor on the spot), flies
/// the route's waypoints in reverse to the first one from which the line home clears
/// the ground under the ceiling (and under `rtl_alt_m`, when the operator set it), and
/// returns from there. The nearest such waypoint to the goal is taken: the shortest
/// detour. The result is the best candidate and the RTL altitude it was checked at.
pub(crate) fn returns_along_route(
    ctx: &mut Context,
    m: &Mission,
    home_xy: [f64; 2],
    ceiling_amsl_m: f64,
    rtl_alt_m: Option<f64>,
) -> Result<Option<(Candidate, f64)>, MissionError> {
    let Some(rtl_idx) = m
        .items
        .iter()
        .rposition(|it| it.command == cmd::NAV_RETURN_TO_LAUNCH)
    else {
        return Ok(None);
    };
    let wps: Vec<usize> = (0..rtl_idx)
        .filter(|&i| m.items[i].command == cmd::NAV_WAYPOINT)
        .collect();
    let Some((&goal_idx, route)) = wps.split_last() else {
        return Ok(None);
    };
    let local = |i: usize| -> Result<[f64; 2], MissionError> {
        let it = &m.items[i];
        let (x, y) = ctx.terrain.frame.to_local(Wgs84 {
            lat_deg: it.lat_deg(),
            lon_deg: it.lon_deg(),
        })?;
        Ok([x, y])
    };
    let goal = local(goal_idx)?;
    let a = ctx.aircraft;
    let circle = (a.kind == VehicleKind::FixedWing).then(|| default_loiter_radius_m(a));
    for j in (0..route.len()).rev() {
        let from = local(route[j])?;
        let Some(need) = rtl_alt_needed(ctx, from, home_xy, circle) else {
            continue;
        };
        if ctx.home.alt_amsl_m + need > ceiling_amsl_m || rtl_alt_m.is_some_and(|h| h < need) {
            continue;
        }
        let rtl = rtl_alt_m.unwrap_or(need);
        let back: Vec<MissionItem> = route[j..].iter().rev().map(|&i| m.items[i]).collect();
        let g = m.items[goal_idx];
        let frame = g.alt_frame().expect("a waypoint has a global frame");
        // A fixed wing turns round on a circle; a multirotor stops at the goal and
        // flies back (it reverses on the spot, and ArduCopter has no loiter-to-altitude).
        let turns: Vec<Option<MissionItem>> = if a.kind == VehicleKind::FixedWing {
            let before = local(*route.last().expect("j indexes route"))?;
            let v = unit([goal[0] - before[0], goal[1] - before[1]]);
            let r = a.turn_radius_m;
            [1.0, -1.0]
                .into_iter()
                .map(|sign| {
                    let c = tangent_centre(goal, v, r, sign);
                    let p = ctx.wgs84(c)?;
                    Ok(Some(MissionItem::nav(
                        cmd::NAV_LOITER_TO_ALT,
                        p.lat_deg,
                        p.lon_deg,
                        f64::from(g.alt_m),
                        frame,
                        loiter_to_alt_params(r, sign),
                    )))
                })
                .collect::<Result<_, MissionError>>()?
        } else {
            vec![None]
        };
        let saved = ctx.settings.rtl_alt_above_home_m;
        ctx.settings.rtl_alt_above_home_m = Some(rtl);
        let mut cands = Vec::new();
        for turn in turns {
            let mut m2 = m.clone();
            let insert: Vec<MissionItem> = turn.into_iter().chain(back.iter().copied()).collect();
            m2.items.splice(rtl_idx..rtl_idx, insert);
            cands.push(m2);
        }
        return Ok(match best_of(ctx, cands)? {
            Some(c) => Some((c, rtl)),
            None => {
                ctx.settings.rtl_alt_above_home_m = saved;
                None
            }
        });
    }
    Ok(None)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mission::build::{BuildSpec, EndAction, GeoWaypoint, build_mission};
    use crate::pipeline::{MissionRequest, check_limits};
    use crate::terrain::{ElevationGrid, LocalFrame};

    const X0: f64 = 590_000.0;
    const Y0: f64 = 5_200_000.0;
    const CELL: f64 = 30.0;
    const COLS: usize = 300;
    const ROWS: usize = 500;

    /// A climb-out that must turn round, then climb 1 km to a waypoint 10 km ahead over
    /// a band of ground 2.5 km out. Worked by hand (12° limit less 0.1°, tan 0.2107;
    /// the take-off's top 60 m over the 500 m plain; the 57.2 m default turn radius):
    /// - a helix that only turns round tops out below 560 + 2π 57.2 x 0.2126 = 636 m,
    ///   and the leg from there spreads the climb to 1600 m over about 10.3 km: at the
    ///   band, 2.8 km along, it is at most 636 + 964 x 2.8 / 10.3 = 898 m, under the
    ///   950 m the band needs (800 m plus the 150 m clearance: past 2.9 km flown from
    ///   the launch the climb-out's growing height, 0.24 x 0.2126 per metre, has
    ///   reached it);
    /// - climbing at 0.9 of the limit from the helix instead (tan 0.1896), it is at
    ///   least 560 + 0.1896 x 2800 = 1091 m there, and holds 1600 m from 5.3 km on;
    /// - helices that climb it all (4.9 km or more of helix) and leads that climb at the
    ///   limit away from the waypoint and come back (from 500 m out: at least
    ///   282 + 2 x 500 + 10 300 m) fly longer than that ramp (282 m of take-off, half a
    ///   circle, about 10.3 km on).
    #[test]
    fn a_climb_out_that_turns_round_climbs_along_the_leg_when_the_ground_near_it_rises() {
        let band_y = Y0 - 10_500.0;
        let mut h = vec![500f32; COLS * ROWS];
        for r in 0..ROWS {
            let y = Y0 - (r as f64 + 0.5) * CELL;
            if (y - band_y).abs() < 1.5 * CELL {
                h[r * COLS..(r + 1) * COLS].fill(800.0);
            }
        }
        let grid = ElevationGrid::new(X0, Y0, CELL, COLS, ROWS, h);
        let frame = LocalFrame::utm_for(Wgs84::new(46.9, -121.8).unwrap()).unwrap();
        let t = Terrain::from_parts(grid, frame);
        let at = |x: f64, y: f64| t.frame.to_wgs84(x, y).unwrap();
        let start = [X0 + 4500.0, Y0 - 13_000.0];
        let direction = [start[0], start[1] - 1000.0];
        let wp = [start[0], start[1] + 10_000.0, 1600.0];
        let goal = [start[0], start[1] + 11_000.0, 1600.0];
        let mut r = MissionRequest::new(
            at(start[0], start[1]),
            at(direction[0], direction[1]),
            at(goal[0], goal[1]),
            150.0,
            2500.0,
            VehicleKind::FixedWing,
        );
        r.firmware = Firmware::Px4;
        r.frame = AltFrame::Relative;
        let a = Aircraft::defaults(VehicleKind::FixedWing);
        let s = at(start[0], start[1]);
        let home = Home::new(s.lat_deg, s.lon_deg, 500.0);
        let geo = |p: [f64; 3]| GeoWaypoint {
            pos: at(p[0], p[1]),
            alt_amsl_m: p[2],
            ground_amsl_m: 500.0,
        };
        let spec = BuildSpec {
            firmware: Firmware::Px4,
            aircraft: a,
            frame: AltFrame::Relative,
            end: EndAction::Loiter,
            loiter_radius_m: default_loiter_radius_m(&a),
        };
        let base = build_mission(
            home,
            &[geo([start[0], start[1], 560.0]), geo(wp), geo(goal)],
            &spec,
        )
        .unwrap();
        let ctx = Context {
            terrain: &t,
            limits: check_limits(&t, &r),
            aircraft: &a,
            settings: FlightSettings {
                turn_radius_m: a.turn_radius_m,
                climb_deg: a.max_climb_deg,
                descent_deg: a.max_descent_deg,
                rtl_alt_above_home_m: None,
                rtl_loiter_radius_m: default_loiter_radius_m(&a),
            },
            frame: AltFrame::Relative,
            home,
        };
        let variants = climb_outs(&ctx, &base, start, direction, &[wp, goal]).unwrap();
        let best = best_climb_out(&ctx, variants, None).unwrap().unwrap();
        assert!(best.check.ok(), "{:?}", best.check.problems);
        let items = &best.mission.items;
        let local = |it: &MissionItem| {
            let p = t
                .frame
                .to_local(Wgs84::new(it.lat_deg(), it.lon_deg()).unwrap())
                .unwrap();
            [p.0, p.1, f64::from(it.alt_m) + 500.0]
        };
        let k = items
            .iter()
            .position(|i| i.command == cmd::NAV_LOITER_TO_ALT)
            .expect("a helix to turn round");
        let helix = local(&items[k]);
        assert!(helix[2] < 636.0, "the helix climbs to {} m", helix[2]);
        // Then a waypoint on the way to `wp` (within a radius of the line from the
        // helix's centre), at its altitude, where the climb at 0.9 of the limit from
        // the helix's exit ends (the exit is a radius from the centre).
        let ramp = local(&items[k + 1]);
        assert_eq!(items[k + 1].command, cmd::NAV_WAYPOINT);
        assert!((ramp[2] - 1600.0).abs() < 0.5, "{ramp:?}");
        let (ux, uy) = (wp[0] - helix[0], wp[1] - helix[1]);
        let n = ux.hypot(uy);
        let off = ((ramp[0] - helix[0]) * uy - (ramp[1] - helix[1]) * ux).abs() / n;
        assert!(
            off < a.turn_radius_m,
            "{ramp:?} is {off} m off the way to {wp:?}"
        );
        let along = ((ramp[0] - helix[0]) * ux + (ramp[1] - helix[1]) * uy) / n;
        let by_hand = (1600.0 - helix[2]) / (0.9 * 11.9f64.to_radians().tan());
        assert!(
            (along - by_hand).abs() < a.turn_radius_m,
            "the climb ends {along} m on, not {by_hand}"
        );
        let next = local(&items[k + 2]);
        assert!((next[0] - wp[0]).hypot(next[1] - wp[1]) < 0.1, "{next:?}");
    }
}
