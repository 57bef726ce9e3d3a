//! Checking a flight path against the terrain: every point of every leg and every
//! turn arc keeps the clearance above the highest ground within the lateral margin
//! (the exact maximum of the DEM's bilinear surface over the swept corridor, not a
//! sample of it), stays below the ceiling, and every leg within the climb and
//! descent limits.
//!
//! The checker is deliberately independent of the planner's cost function: it is
//! the last word on whether a mission is handed over.

use serde::Serialize;

use super::flight_path::{AltMode, FlightPath, Part};
use crate::terrain::Ground;

/// The limits a path is checked against.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CheckLimits {
    /// Required height above the highest ground within the lateral margin, metres.
    pub clearance_m: f64,
    /// Half-width of the corridor whose ground counts, either side of the track.
    pub lateral_margin_m: f64,
    pub ceiling_amsl_m: Option<f64>,
    pub max_climb_deg: Option<f64>,
    pub max_descent_deg: Option<f64>,
    /// Sample spacing along the path; at most half a DEM cell.
    pub step_m: f64,
}

impl CheckLimits {
    /// Default spacing for a grid: half its cell.
    pub fn step_for(grid: &dyn Ground) -> f64 {
        0.5 * grid.cell_m()
    }
}

/// The longest step between two samples of the path, metres.
///
/// The ground a sample is held against is the exact highest point of the DEM's
/// surface over a rectangle that reaches half a step ahead and behind (wider on a
/// curve, see `reach_m`) and the lateral margin either side, so consecutive
/// rectangles cover the whole swept corridor and no crest between samples is missed.
/// The step only decides how far the aircraft's altitude changes across one
/// rectangle, which counts against it: at a 12° climb about a metre at this step.
pub const MAX_STEP_M: f64 = 10.0;

/// The sample spacing used for `limits` on `grid`.
fn sample_step_m(limits: &CheckLimits, grid: &dyn Ground) -> f64 {
    // A NaN step (no limit given) falls to the cap rather than poisoning the rest.
    let cap = (0.5 * grid.cell_m()).min(MAX_STEP_M);
    let step = if limits.step_m.is_nan() {
        cap
    } else {
        limits.step_m.min(cap)
    };
    step.max(1e-3)
}

/// How far ahead and behind a sample its rectangle of ground reaches: half the step,
/// and on a curve of `radius_m` whose ground counts `margin_m` out, the outer edge runs
/// `(radius + margin) / radius` times as far as the track, so the rectangle reaches as
/// much further. A whisker more, so that rounding never leaves a gap.
pub(crate) fn reach_m(step_m: f64, margin_m: f64, radius_m: Option<f64>) -> f64 {
    let widen = radius_m.map_or(1.0, |r| 1.0 + margin_m / r.max(1e-3));
    0.5 * step_m * widen * (1.0 + 1e-9) + 1e-9
}

/// What a failed requirement is about: callers decide by this, never by the message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ProblemKind {
    /// A turn's fillet at the turn radius needs more of its legs than they have.
    TurnTooTight,
    /// A leg climbs or descends beyond the aircraft's limit.
    LegTooSteep,
    /// In the terrain frame, following the ground needs a climb beyond the limit.
    TerrainTooSteep,
    /// The corridor crosses unknown terrain (a DEM void) or leaves the DEM: raising the
    /// path cannot help there.
    UnknownGround,
    /// The path passes closer to the ground than the clearance.
    BelowClearance,
    /// The path rises above the ceiling.
    AboveCeiling,
    /// An altitude along the path is not a finite number (NaN or infinite input).
    NonFiniteAltitude,
    /// Before the climb-out has the clearance (or after a landing approach has left
    /// it), the path runs into the ground within the lateral margin.
    HitsTerrain,
    /// The mission returns to launch but the altitude it returns at is not known.
    ReturnAltitudeUnknown,
    /// The home altitude is far from the DEM's height there, so every relative
    /// altitude is off by as much (`mavplan check --strict`).
    HomeOffTerrain,
    /// A waypoint's acceptance radius is so large that the autopilot turns for the
    /// next one well before it, off the path checked.
    AcceptanceTooLarge,
    /// The flight leaves an inclusion fence of the mission (the autopilot's fence
    /// action, RTL by default, would cut it short).
    OutsideFence,
    /// The flight passes through an exclusion zone (a no-fly polygon or circle), or
    /// closer to one than the lateral margin.
    InNoFlyZone,
    /// A rally point's loiter circle does not keep the clearance over the terrain,
    /// rises above the ceiling, or is over unknown ground.
    RallyPointUnsafe,
    /// The mission ends in RTL, but from where it begins the firmware would return
    /// to a rally point, not home as the check models the return.
    ReturnsToRallyPoint,
}

/// What a part of a path is called in a message ("the leg", "the turn arc", ...).
pub trait PartName: Copy + PartialEq + std::fmt::Debug {
    fn describe(&self) -> String;
}

impl PartName for Part {
    fn describe(&self) -> String {
        describe(*self)
    }
}

/// One failed requirement, with where it happens (local metres).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Problem<P = Part> {
    pub part: P,
    pub kind: ProblemKind,
    pub message: String,
    pub at_m: Option<[f64; 2]>,
}

/// Per leg (straight part) or turn (arc): the lowest clearance and where it is.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PartReport<P = Part> {
    pub part: P,
    /// Lowest clearance above the ground in the lateral corridor (None: no sample or
    /// unknown terrain everywhere).
    pub min_clearance_m: Option<f64>,
    pub at_m: Option<[f64; 2]>,
    pub max_alt_amsl_m: Option<f64>,
    pub ok: bool,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CheckReport<P = Part> {
    pub parts: Vec<PartReport<P>>,
    pub problems: Vec<Problem<P>>,
    pub min_clearance_m: Option<f64>,
    pub min_clearance_at_m: Option<[f64; 2]>,
    pub max_alt_amsl_m: Option<f64>,
}

impl<P> CheckReport<P> {
    /// The path passes when no requirement failed; derived, so it cannot disagree with
    /// the problems listed.
    pub fn ok(&self) -> bool {
        self.problems.is_empty()
    }
}

/// One point of a flown path to test against the terrain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Probe<P> {
    pub x_m: f64,
    pub y_m: f64,
    pub alt_m: f64,
    /// Whether `alt_m` is above the ground under the probe (else AMSL).
    pub agl: bool,
    /// Unit horizontal direction of travel (the lateral margin is across it).
    pub dir: [f64; 2],
    /// Whether the autopilot follows the terrain here (terrain frame legs, turns and
    /// circles), so that the climb the ground needs is limited; a take-off, landing or
    /// return is flown on its own profile.
    pub follows_terrain: bool,
    /// How far behind and ahead along `dir` the ground held against the probe
    /// reaches, so that consecutive probes' rectangles cover the swept corridor (see
    /// [`MAX_STEP_M`]); zero where the altitude follows the ground along the track.
    pub reach_m: (f64, f64),
    /// The reach of the point's own footprint: (0, 0) on a track, where `reach_m` only
    /// covers the corridor swept between probes; the margin either way over a vertical
    /// climb, whose footprint is the margin's square. Whether the climb-out has the
    /// clearance is decided on it as well as on `reach_m`.
    pub own_reach_m: (f64, f64),
    pub part: P,
}

/// Where the flight is on or near the ground, so that the clearance cannot hold yet
/// (climb-out) or any more (landing). On a fixed wing's climb-out a probe needs the
/// height [`GroundPhases::climb_out_gradient`] gives at its distance from the launch;
/// on any other, before the first probe at the clearance above the ground in the
/// lateral corridor, and after the last one when the flight ends on the ground, a
/// probe only has to be above that ground. The launch and touch-down
/// sites themselves (within `site_m` of the launch and touch-down points, a DEM cell
/// or the lateral margin, whichever is more) are the operator's to choose: the DEM
/// cannot resolve a runway or a launch field, and a metre of rough ground beside the
/// first metres of a take-off says nothing about the field there.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GroundPhases {
    pub climb_out_from: Option<[f64; 2]>,
    pub landing_at: Option<[f64; 2]>,
    pub site_m: f64,
    /// A fixed wing's climb-out, as departures are designed: the height it needs above
    /// the ground grows with the horizontal distance flown beyond the launch site (as
    /// a departure's is measured from the end of the runway) at this rise over run,
    /// and the clearance holds once that reaches it (see
    /// [`CLIMB_OUT_CLEARANCE_SHARE`]). `None`: the climb-out lasts until the flight
    /// first has the clearance, and before that it only has to be above the ground
    /// (a multirotor climbs vertically, over the ground it starts on).
    pub climb_out_gradient: Option<f64>,
}

/// The share of a fixed wing's climb gradient by which the clearance it needs grows
/// on its climb-out. Instrument departures are built this way (ICAO PANS-OPS: the
/// obstacle clearance grows at 0.8 % of the distance for a 3.3 % procedure design
/// gradient, about a quarter; FAA TERPS: 48 of 200 ft per NM, 24 %). A rule that
/// instead starts the clearance where the climb first has it is ill-conditioned: over
/// falling ground the climb touches the clearance for a moment, and half a metre of
/// rising ground after that refused the whole climb-out (ten of the first 100 corpus
/// missions, every one of them a climb at the limit over a gully or a valley floor).
pub const CLIMB_OUT_CLEARANCE_SHARE: f64 = 0.24;

/// A probe over known ground, as the clearance rule reads it.
struct Known {
    /// Index into the report's parts.
    part: usize,
    alt_amsl_m: f64,
    /// The highest ground over the probe's share of the corridor.
    ground_m: f64,
    at_m: [f64; 2],
    /// Horizontal distance flown from the first probe.
    flown_m: f64,
    has_clearance: bool,
}

/// Where a climb-out is furthest under the height it needs.
#[derive(Debug, Clone, Copy)]
struct ClimbShort {
    short_m: f64,
    agl_m: f64,
    need_m: f64,
    beyond_site_m: f64,
    at_m: [f64; 2],
}

/// Whether [`check_probes`] is sure to find a problem with `probes`, found as cheaply
/// as may be: the probes are read in their order and the first that breaks a rule the
/// check applies in the same way (unknown ground, no finite altitude, above the
/// ceiling, under the height the climb-out or the clearance needs there) ends the
/// search. It answers `false` ("not sure") wherever the check's rules depend on the
/// probes that follow (a landing, a climb-out that lasts until it first has the
/// clearance), so a `true` is never wrong; a `false` says nothing.
pub fn sure_to_fail_on_ground<P: PartName>(
    probes: &[Probe<P>],
    grid: &dyn Ground,
    limits: &CheckLimits,
    phases: &GroundPhases,
) -> bool {
    if phases.landing_at.is_some() {
        return false;
    }
    // The height the clearance rule needs after `flown_m` of horizontal flight from
    // the first probe, and whether a probe at `at` is exempt (on the launch site while
    // climbing out). The climb-out ends where its growing height reaches the clearance.
    let gradient = phases.climb_out_gradient.filter(|g| *g > 0.0);
    let climb_out_end_m = gradient.map(|g| phases.site_m + limits.clearance_m / g);
    let need_m = |flown_m: f64| -> Option<f64> {
        match (phases.climb_out_from, gradient.zip(climb_out_end_m)) {
            (None, _) => Some(limits.clearance_m),
            (Some(_), Some((_, end_m))) if flown_m >= end_m => Some(limits.clearance_m),
            (Some(_), Some((g, _))) => Some(g * (flown_m - phases.site_m).max(0.0)),
            (Some(_), None) => None,
        }
    };
    let on_site = |flown_m: f64, at: [f64; 2]| {
        phases.climb_out_from.is_some_and(|p| {
            climb_out_end_m.is_some_and(|e| flown_m < e)
                && (p[0] - at[0]).hypot(p[1] - at[1]) <= phases.site_m
        })
    };
    // Horizontal distance flown from the first probe to each.
    let flown_m: Vec<f64> = probes
        .iter()
        .scan((0.0, None::<[f64; 2]>), |(d, prev), s| {
            if let Some(p) = *prev {
                *d += (s.x_m - p[0]).hypot(s.y_m - p[1]);
            }
            *prev = Some([s.x_m, s.y_m]);
            Some(*d)
        })
        .collect();
    let fails = |i: usize| -> bool {
        let s = &probes[i];
        if !s.agl
            && (!s.alt_m.is_finite() || limits.ceiling_amsl_m.is_some_and(|c| s.alt_m > c + 1e-9))
        {
            return true;
        }
        let Ok(ground) =
            grid.highest_beside_m(s.x_m, s.y_m, s.dir, s.reach_m, limits.lateral_margin_m)
        else {
            return true;
        };
        !s.agl
            && need_m(flown_m[i]).is_some_and(|need| s.alt_m - ground < need - 1e-9)
            && !on_site(flown_m[i], [s.x_m, s.y_m])
    };
    // Coarse to fine: every 16th probe first, then the ones halfway between, and so
    // on. A flight too low is usually too low over a stretch (a helix into a hillside,
    // a leg under a crest), which the coarse pass meets after a few reads; the answer
    // is the same in any order.
    let n = probes.len();
    let mut stride = 16;
    if (0..n).step_by(stride).any(&fails) {
        return true;
    }
    while stride > 1 {
        let half = stride / 2;
        if (half..n).step_by(stride).any(&fails) {
            return true;
        }
        stride = half;
    }
    false
}

/// The per-sample requirements over an ordered stream of probes: known ground, finite
/// altitudes, the clearance (or, near the ground, the ground itself), the ceiling, and
/// in the terrain frame the climb that following the ground needs.
pub fn check_probes<P: PartName>(
    probes: &[Probe<P>],
    grid: &dyn Ground,
    limits: &CheckLimits,
    phases: &GroundPhases,
) -> CheckReport<P> {
    let mut problems: Vec<Problem<P>> = Vec::new();
    let mut parts: Vec<PartReport<P>> = Vec::new();
    // Lowest clearance of the probes the clearance rule applies to, per part.
    let mut rule_min: Vec<Option<(f64, [f64; 2])>> = Vec::new();
    let mut ground_hit: Vec<Option<(f64, [f64; 2])>> = Vec::new();
    // In the terrain frame the aircraft climbs and descends with the ground: the climb
    // it needs is the slope of terrain + height above it, measured over a baseline of
    // a few cells so that single-pixel DEM noise (which the autopilot's own terrain
    // filter smooths) does not count. Only climbs are limited: an aircraft that cannot
    // descend as steeply as the ground falls away stays higher above it, which is safe.
    let slope_base_m = 5.0 * grid.cell_m();
    let mut slope_anchor: Option<(f64, f64, f64)> = None;
    let mut slope_flagged: Vec<P> = Vec::new();
    let mut known: Vec<Known> = Vec::new();
    let mut climbed = false;
    // Horizontal distance flown from the first probe.
    let mut flown_m = 0.0;
    let mut prev_xy: Option<[f64; 2]> = None;
    for s in probes {
        if let Some(p) = prev_xy {
            flown_m += (s.x_m - p[0]).hypot(s.y_m - p[1]);
        }
        prev_xy = Some([s.x_m, s.y_m]);
        let idx = match parts.iter().position(|p| p.part == s.part) {
            Some(i) => i,
            None => {
                parts.push(PartReport {
                    part: s.part,
                    min_clearance_m: None,
                    at_m: None,
                    max_alt_amsl_m: None,
                    ok: true,
                });
                rule_min.push(None);
                ground_hit.push(None);
                parts.len() - 1
            }
        };
        let pr = &mut parts[idx];
        let ground =
            match grid.highest_beside_m(s.x_m, s.y_m, s.dir, s.reach_m, limits.lateral_margin_m) {
                Ok(g) => g,
                Err(why) => {
                    if pr.ok {
                        problems.push(Problem {
                            part: s.part,
                            kind: ProblemKind::UnknownGround,
                            message: format!(
                                "ground unknown along {}: the terrain there is {why}",
                                s.part.describe()
                            ),
                            at_m: Some([s.x_m, s.y_m]),
                        });
                    }
                    pr.ok = false;
                    continue;
                }
            };
        let alt_amsl = if s.agl {
            match grid.elevation_m(s.x_m, s.y_m) {
                Ok(h) => h + s.alt_m,
                Err(_) => continue, // reported above through the corridor
            }
        } else {
            s.alt_m
        };
        // A NaN altitude compares false with every limit, so it must be refused here or
        // it would pass them all.
        if !alt_amsl.is_finite() {
            if pr.ok {
                problems.push(Problem {
                    part: s.part,
                    kind: ProblemKind::NonFiniteAltitude,
                    message: format!("{} has no finite altitude ({alt_amsl})", s.part.describe()),
                    at_m: Some([s.x_m, s.y_m]),
                });
            }
            pr.ok = false;
            continue;
        }
        if !s.follows_terrain {
            slope_anchor = None;
        }
        if s.follows_terrain
            && let Some(up) = limits.max_climb_deg
        {
            match slope_anchor {
                Some((ax, ay, az)) => {
                    let d = (s.x_m - ax).hypot(s.y_m - ay);
                    if d >= slope_base_m {
                        let angle = (alt_amsl - az).atan2(d).to_degrees();
                        if angle > up + 1e-9 && !slope_flagged.contains(&s.part) {
                            slope_flagged.push(s.part);
                            problems.push(Problem {
                                part: s.part,
                                kind: ProblemKind::TerrainTooSteep,
                                message: format!(
                                    "following the terrain along {} needs a {angle:.0}° climb, beyond the \
                                     {up:.1}° limit (use the relative or AMSL frame, or a higher max_climb)",
                                    s.part.describe(),
                                ),
                                at_m: Some([s.x_m, s.y_m]),
                            });
                        }
                        slope_anchor = Some((s.x_m, s.y_m, alt_amsl));
                    }
                }
                None => slope_anchor = Some((s.x_m, s.y_m, alt_amsl)),
            }
        }
        let clearance = alt_amsl - ground;
        if pr.min_clearance_m.is_none_or(|c| clearance < c) {
            pr.min_clearance_m = Some(clearance);
            pr.at_m = Some([s.x_m, s.y_m]);
        }
        pr.max_alt_amsl_m = Some(pr.max_alt_amsl_m.map_or(alt_amsl, |m: f64| m.max(alt_amsl)));
        // Whether the climb-out has the clearance here, on the ground of this very point
        // (`own_reach_m`): a probe's rectangle reaches along the track (more on a
        // curve), so it alone would say "not yet" where the aircraft already has it,
        // and a helix that then passes low over a wall on its next turn would still
        // count as climbing out. The clearance holds from the first point that has it
        // on either measure.
        let has_clearance = alt_amsl - ground >= limits.clearance_m - 1e-9
            || (phases.climb_out_from.is_some()
                && !climbed
                && s.own_reach_m != s.reach_m
                && grid
                    .highest_beside_m(s.x_m, s.y_m, s.dir, s.own_reach_m, limits.lateral_margin_m)
                    .is_ok_and(|g| alt_amsl - g >= limits.clearance_m - 1e-9));
        climbed |= has_clearance;
        known.push(Known {
            part: idx,
            alt_amsl_m: alt_amsl,
            ground_m: ground,
            at_m: [s.x_m, s.y_m],
            flown_m,
            has_clearance,
        });
    }

    // Which probes the clearance applies to: all of them, except on the climb-out and
    // after a landing approach last holds it. The climb-out of a fixed wing ends where
    // the clearance it needs has grown to the clearance; any other ends where the
    // flight first has the clearance.
    let climb_out_end_m = phases
        .climb_out_gradient
        .filter(|g| *g > 0.0)
        .map(|g| phases.site_m + limits.clearance_m / g);
    let first = match (phases.climb_out_from, climb_out_end_m) {
        (None, _) => Some(0),
        (Some(_), Some(end_m)) => known.iter().position(|k| k.flown_m >= end_m),
        (Some(_), None) => known.iter().position(|k| k.has_clearance),
    };
    let last = if phases.landing_at.is_some() {
        known.iter().rposition(|k| k.has_clearance)
    } else {
        Some(known.len().saturating_sub(1))
    };
    let near = |site: Option<[f64; 2]>, at: [f64; 2]| {
        site.is_some_and(|p| (p[0] - at[0]).hypot(p[1] - at[1]) <= phases.site_m)
    };
    // Per part, the climb-out's worst shortfall under the height it needs.
    let mut climb_short: Vec<Option<ClimbShort>> = vec![None; parts.len()];
    for (j, k) in known.iter().enumerate() {
        let climbing = first.is_none_or(|f| j < f);
        let landing = last.is_none_or(|l| j > l);
        let agl = k.alt_amsl_m - k.ground_m;
        let on_site = (climbing && near(phases.climb_out_from, k.at_m))
            || (landing && near(phases.landing_at, k.at_m));
        if climbing || landing {
            if agl < -1e-9 && !on_site && ground_hit[k.part].is_none_or(|(c, _)| agl < c) {
                ground_hit[k.part] = Some((agl, k.at_m));
            }
            if climbing
                && !on_site
                && agl >= -1e-9
                && let Some(g) = phases.climb_out_gradient
            {
                let beyond_m = (k.flown_m - phases.site_m).max(0.0);
                let need = g * beyond_m;
                let short = need - agl;
                if short > 1e-9 && climb_short[k.part].is_none_or(|c| short > c.short_m) {
                    climb_short[k.part] = Some(ClimbShort {
                        short_m: short,
                        agl_m: agl,
                        need_m: need,
                        beyond_site_m: beyond_m,
                        at_m: k.at_m,
                    });
                }
            }
        } else if rule_min[k.part].is_none_or(|(c, _)| agl < c) {
            rule_min[k.part] = Some((agl, k.at_m));
        }
    }
    if phases.climb_out_from.is_some() && !known.iter().any(|k| k.has_clearance) {
        // The flight never gets the clearance: its best point says by how much.
        if let Some(best) = known
            .iter()
            .max_by(|a, b| (a.alt_amsl_m - a.ground_m).total_cmp(&(b.alt_amsl_m - b.ground_m)))
        {
            problems.push(Problem {
                part: parts[best.part].part,
                kind: ProblemKind::BelowClearance,
                message: format!(
                    "the flight never reaches the {:.1} m clearance: at best it is {:.1} m above the ground",
                    limits.clearance_m,
                    best.alt_amsl_m - best.ground_m
                ),
                at_m: Some(best.at_m),
            });
        }
    }
    for (k, pr) in parts.iter_mut().enumerate() {
        if let Some(ClimbShort {
            agl_m: agl,
            need_m: need,
            beyond_site_m: from_m,
            at_m: at,
            ..
        }) = climb_short[k]
        {
            pr.ok = false;
            problems.push(Problem {
                part: pr.part,
                kind: ProblemKind::BelowClearance,
                message: format!(
                    "{} passes {agl:.1} m above the ground {from_m:.0} m beyond the launch site, \
                     below the \
                     {need:.1} m the climb-out needs there (a quarter of the climb gradient, \
                     up to the {:.1} m clearance)",
                    pr.part.describe(),
                    limits.clearance_m
                ),
                at_m: Some(at),
            });
        }
    }

    for (k, pr) in parts.iter_mut().enumerate() {
        if let Some((c, at)) = ground_hit[k] {
            pr.ok = false;
            problems.push(Problem {
                part: pr.part,
                kind: ProblemKind::HitsTerrain,
                message: format!(
                    "{} passes {:.1} m below the ground within the lateral margin, before it \
                     has the clearance",
                    pr.part.describe(),
                    -c
                ),
                at_m: Some(at),
            });
        }
        if let Some((c, at)) = rule_min[k]
            && c < limits.clearance_m - 1e-9
        {
            pr.ok = false;
            let how = if c < 0.0 {
                format!("{:.1} m below the ground", -c)
            } else {
                format!("{c:.1} m above the ground")
            };
            problems.push(Problem {
                part: pr.part,
                kind: ProblemKind::BelowClearance,
                message: format!(
                    "{} passes {how}, below the {:.1} m clearance",
                    pr.part.describe(),
                    limits.clearance_m
                ),
                at_m: Some(at),
            });
        }
        if let (Some(ceiling), Some(m)) = (limits.ceiling_amsl_m, pr.max_alt_amsl_m)
            && m > ceiling + 1e-9
        {
            pr.ok = false;
            problems.push(Problem {
                part: pr.part,
                kind: ProblemKind::AboveCeiling,
                message: format!(
                    "{} reaches {m:.1} m AMSL, above the {ceiling:.1} m ceiling",
                    pr.part.describe()
                ),
                at_m: pr.at_m,
            });
        }
    }
    for p in &problems {
        if let Some(pr) = parts.iter_mut().find(|r| r.part == p.part) {
            pr.ok = false;
        }
    }

    // The lowest clearance where the clearance applies (the ground phases of a
    // climb-out or landing are below it by nature; their parts show their own).
    let mut min_clearance_m = None;
    let mut min_clearance_at_m = None;
    for (c, at) in rule_min.iter().flatten() {
        if min_clearance_m.is_none_or(|m| *c < m) {
            min_clearance_m = Some(*c);
            min_clearance_at_m = Some(*at);
        }
    }
    let max_alt_amsl_m = parts
        .iter()
        .filter_map(|p| p.max_alt_amsl_m)
        .fold(None, |a: Option<f64>, b| Some(a.map_or(b, |a| a.max(b))));
    CheckReport {
        parts,
        problems,
        min_clearance_m,
        min_clearance_at_m,
        max_alt_amsl_m,
    }
}

/// The problems of a path's geometry alone: turns that do not fit their legs, and (AMSL
/// frames) legs steeper than the limits. Zero-length legs (a vertical climb or descent
/// at one position) are left to the caller, which knows whether the vehicle can.
pub fn geometry_problems(path: &FlightPath, mode: AltMode, limits: &CheckLimits) -> Vec<Problem> {
    let mut problems = Vec::new();
    for t in &path.turns {
        if !t.fits {
            let p = path.points[t.waypoint];
            problems.push(Problem {
                part: Part::Turn(t.waypoint),
                kind: ProblemKind::TurnTooTight,
                message: format!(
                    "the {:.0}° turn needs {:.0} m before and after its waypoint at a {:.0} m turn radius, \
                     more than its legs leave",
                    t.angle_deg, t.tangent_m, path.turn_radius_m
                ),
                at_m: Some([p.x_m, p.y_m]),
            });
        }
    }
    if let (Some(up), Some(down)) = (limits.max_climb_deg, limits.max_descent_deg)
        && mode == AltMode::Amsl
    {
        for (i, l) in path.leg_len_m.iter().enumerate() {
            if *l < 1e-6 {
                continue;
            }
            let dz = path.points[i + 1].alt_m - path.points[i].alt_m;
            let angle = dz.atan2(*l).to_degrees();
            if angle > up + 1e-9 || -angle > down + 1e-9 {
                let a = path.points[i];
                problems.push(Problem {
                    part: Part::Leg(i),
                    kind: ProblemKind::LegTooSteep,
                    message: format!(
                        "the leg {} at {:.1}°, beyond the {:.1}° limit",
                        if angle > 0.0 { "climbs" } else { "descends" },
                        angle.abs(),
                        if angle > 0.0 { up } else { down }
                    ),
                    at_m: Some([a.x_m, a.y_m]),
                });
            }
        }
        // A turn arc is shorter than the stretch of the two legs it replaces
        // (r θ against 2 r tan(θ/2)) but changes altitude as they do, so it climbs or
        // descends steeper than either leg: by up to 27% at a right angle. A corner
        // flown tighter than the turn radius (a multirotor's) is flown slowing down,
        // climbing as the vehicle can at low speed: only full-radius arcs count.
        for t in &path.turns {
            if !t.fits
                || t.tangent_m <= 0.0
                || t.radius_m <= 0.0
                || t.radius_m < path.turn_radius_m - 1e-9
            {
                continue;
            }
            let theta = t.angle_deg.to_radians();
            if theta < 1e-9 {
                continue;
            }
            let squeeze = 2.0 * t.tangent_m / (t.radius_m * theta);
            let w = t.waypoint;
            for i in [w - 1, w] {
                let l = path.leg_len_m[i];
                if l < 1e-6 {
                    continue;
                }
                let dz = path.points[i + 1].alt_m - path.points[i].alt_m;
                let angle = (squeeze * dz / l).atan().to_degrees();
                if angle > up + 1e-9 || -angle > down + 1e-9 {
                    let p = path.points[w];
                    problems.push(Problem {
                        part: Part::Turn(w),
                        kind: ProblemKind::LegTooSteep,
                        message: format!(
                            "the {:.0}° turn arc {} at {:.1}° (its legs' {:.1}° over the \
                             shorter arc), beyond the {:.1}° limit",
                            t.angle_deg,
                            if angle > 0.0 { "climbs" } else { "descends" },
                            angle.abs(),
                            (dz / l).atan().to_degrees().abs(),
                            if angle > 0.0 { up } else { down }
                        ),
                        at_m: Some([p.x_m, p.y_m]),
                    });
                    break;
                }
            }
        }
    }
    problems
}

/// The probes of a path's samples, `step_m` apart, each holding the ground over its
/// share of the corridor (`margin_m` either side).
pub fn path_probes(
    path: &FlightPath,
    mode: AltMode,
    step_m: f64,
    margin_m: f64,
) -> Vec<Probe<Part>> {
    let samples = path.samples(step_m);
    let last = samples.len().saturating_sub(1);
    samples
        .into_iter()
        .enumerate()
        .map(|(k, s)| {
            let radius = match s.part {
                Part::Leg(_) => None,
                Part::Turn(wp) => Some(
                    path.turns
                        .iter()
                        .find(|t| t.waypoint == wp)
                        .map_or(path.turn_radius_m, |t| t.radius_m),
                ),
                Part::Loiter(_) => Some(path.turn_radius_m),
            };
            // Following the terrain, the aircraft's altitude follows the ground along
            // the track, so only the ground across it (exactly) is held against the
            // sample. Nothing lies behind the path's start or beyond its end.
            let reach = match mode {
                AltMode::Amsl => reach_m(step_m, margin_m, radius),
                AltMode::Agl => 0.0,
            };
            Probe {
                x_m: s.x_m,
                y_m: s.y_m,
                alt_m: s.alt_m,
                agl: mode == AltMode::Agl,
                dir: s.dir,
                follows_terrain: mode == AltMode::Agl,
                reach_m: (
                    if k == 0 { 0.0 } else { reach },
                    if k == last { 0.0 } else { reach },
                ),
                own_reach_m: (0.0, 0.0),
                part: s.part,
            }
        })
        .collect()
}

/// The sample spacing of a check: the limit's, at most half a DEM cell and
/// [`MAX_STEP_M`].
pub fn step_of(grid: &dyn Ground, limits: &CheckLimits) -> f64 {
    sample_step_m(limits, grid)
}

/// Check a flight path. `path` altitudes are in `mode`.
pub fn check_path(
    path: &FlightPath,
    mode: AltMode,
    grid: &dyn Ground,
    limits: &CheckLimits,
) -> CheckReport {
    let geometry = geometry_problems(path, mode, limits);
    let probes = path_probes(path, mode, step_of(grid, limits), limits.lateral_margin_m);
    let mut r = check_probes(&probes, grid, limits, &GroundPhases::default());
    let mut problems = geometry;
    problems.append(&mut r.problems);
    for p in &problems {
        if let Some(pr) = r.parts.iter_mut().find(|q| q.part == p.part) {
            pr.ok = false;
        }
    }
    r.problems = problems;
    r
}

/// Add the loiter circle of `radius_m` around waypoint `wp` of `path` (flown at that
/// waypoint's altitude) to a report: the circle must keep the clearance too.
pub fn check_loiter(
    report: &mut CheckReport,
    path: &FlightPath,
    wp: usize,
    radius_m: f64,
    mode: AltMode,
    grid: &dyn Ground,
    limits: &CheckLimits,
) {
    let c = path.points[wp];
    let step = sample_step_m(limits, grid);
    let k = ((std::f64::consts::TAU * radius_m) / step).ceil().max(8.0) as usize;
    let margin = limits.lateral_margin_m;
    let reach = match mode {
        AltMode::Amsl => reach_m(
            std::f64::consts::TAU * radius_m / k as f64,
            margin,
            Some(radius_m),
        ),
        AltMode::Agl => 0.0,
    };
    let part = Part::Loiter(wp);
    let mut pr = PartReport {
        part,
        min_clearance_m: None,
        at_m: None,
        max_alt_amsl_m: None,
        ok: true,
    };
    for j in 0..k {
        let a = std::f64::consts::TAU * j as f64 / k as f64;
        let (x, y) = (c.x_m + radius_m * a.cos(), c.y_m + radius_m * a.sin());
        let dir = [-a.sin(), a.cos()];
        let ground = match grid.highest_beside_m(x, y, dir, (reach, reach), margin) {
            Ok(g) => g,
            Err(why) => {
                if pr.ok {
                    report.problems.push(Problem {
                        part,
                        kind: ProblemKind::UnknownGround,
                        message: format!(
                            "ground unknown along {}: the terrain there is {why}",
                            describe(part)
                        ),
                        at_m: Some([x, y]),
                    });
                }
                pr.ok = false;
                continue;
            }
        };
        let alt_amsl = match mode {
            AltMode::Amsl => c.alt_m,
            AltMode::Agl => grid.elevation_m(x, y).map_or(f64::NAN, |h| h + c.alt_m),
        };
        if !alt_amsl.is_finite() {
            if pr.ok {
                report.problems.push(Problem {
                    part,
                    kind: ProblemKind::NonFiniteAltitude,
                    message: format!("{} has no finite altitude ({alt_amsl})", describe(part)),
                    at_m: Some([x, y]),
                });
            }
            pr.ok = false;
            continue;
        }
        let clearance = alt_amsl - ground;
        if pr.min_clearance_m.is_none_or(|m| clearance < m) {
            pr.min_clearance_m = Some(clearance);
            pr.at_m = Some([x, y]);
        }
        pr.max_alt_amsl_m = Some(pr.max_alt_amsl_m.map_or(alt_amsl, |m: f64| m.max(alt_amsl)));
    }
    if let Some(cl) = pr.min_clearance_m
        && cl < limits.clearance_m - 1e-9
    {
        pr.ok = false;
        report.problems.push(Problem {
            part,
            kind: ProblemKind::BelowClearance,
            message: format!(
                "{} ({radius_m:.0} m radius) passes {cl:.1} m above the ground, below the {:.1} m clearance",
                describe(part),
                limits.clearance_m
            ),
            at_m: pr.at_m,
        });
    }
    if let Some(cl) = pr.min_clearance_m
        && report.min_clearance_m.is_none_or(|m| cl < m)
    {
        report.min_clearance_m = Some(cl);
        report.min_clearance_at_m = pr.at_m;
    }
    report.parts.push(pr);
}

fn describe(part: Part) -> String {
    match part {
        Part::Leg(_) => "the leg".into(),
        Part::Turn(_) => "the turn arc".into(),
        Part::Loiter(_) => "the loiter circle".into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mission::flight_path::PathPoint;
    use crate::terrain::ElevationGrid;

    /// Flat ground at 100 m with a ridge 1 cell wide rising to `ridge_m` along x = 500 m.
    fn ridge_grid(ridge_m: f32) -> ElevationGrid {
        let n = 100; // 10 m cells, 1 km square
        let mut h = vec![100.0f32; n * n];
        for r in 0..n {
            h[r * n + 50] = ridge_m;
        }
        ElevationGrid::new(0.0, 1000.0, 10.0, n, n, h)
    }

    fn limits(clearance: f64) -> CheckLimits {
        CheckLimits {
            clearance_m: clearance,
            lateral_margin_m: 0.0,
            ceiling_amsl_m: Some(1000.0),
            max_climb_deg: Some(20.0),
            max_descent_deg: Some(20.0),
            step_m: 5.0,
        }
    }

    fn pt(x: f64, y: f64, a: f64) -> PathPoint {
        PathPoint {
            x_m: x,
            y_m: y,
            alt_m: a,
        }
    }

    #[test]
    fn a_climbing_turn_arc_is_steeper_than_its_leg() {
        // 200 m up over a 1000 m leg (11.3°), then a right-angle turn at a 100 m
        // radius onto a level leg. The arc replaces 2 x 100 tan 45° = 200 m of the
        // polyline, of which the last 100 m climb 20 m, by 100 π/2 = 157.1 m of arc,
        // half of it (78.5 m) over that climbing stretch: 20 / 78.5 is a 14.3° climb.
        let path = |climb: f64| {
            FlightPath::new(
                vec![
                    pt(0.0, 0.0, 300.0),
                    pt(1000.0, 0.0, 300.0 + climb),
                    pt(1000.0, 1000.0, 300.0 + climb),
                ],
                100.0,
            )
        };
        let mut l = limits(0.0);
        l.max_climb_deg = Some(12.0);
        let p = geometry_problems(&path(200.0), AltMode::Amsl, &l);
        assert_eq!(p.len(), 1, "{p:?}");
        assert_eq!(
            (p[0].part, p[0].kind),
            (Part::Turn(1), ProblemKind::LegTooSteep)
        );
        let want = (0.2f64 * 200.0 / (100.0 * std::f64::consts::FRAC_PI_2)).atan();
        assert!((want.to_degrees() - 14.29).abs() < 0.01);
        assert!(p[0].message.contains("14.3°"), "{}", p[0].message);
        // 150 m up (8.5° on the leg, 10.8° on the arc) passes.
        assert!(geometry_problems(&path(150.0), AltMode::Amsl, &l).is_empty());
    }

    #[test]
    fn ridge_between_two_safe_waypoints_is_caught() {
        // Both waypoints are 100 m above flat ground, but the ridge between them rises
        // to 300 m: the leg at 200 m AMSL passes 100 m *below* its crest.
        let g = ridge_grid(300.0);
        let fp = FlightPath::new(vec![pt(100.0, 500.0, 200.0), pt(900.0, 500.0, 200.0)], 0.0);
        let r = check_path(&fp, AltMode::Amsl, &g, &limits(50.0));
        assert!(!r.ok());
        assert!(
            (r.min_clearance_m.unwrap() - (200.0 - 300.0)).abs() < 1e-6,
            "{r:?}"
        );
        let at = r.min_clearance_at_m.unwrap();
        assert!((at[0] - 505.0).abs() <= 5.0, "{at:?}");
        // The same leg at 400 m clears the crest by 100 m.
        let fp = FlightPath::new(vec![pt(100.0, 500.0, 400.0), pt(900.0, 500.0, 400.0)], 0.0);
        let r = check_path(&fp, AltMode::Amsl, &g, &limits(50.0));
        assert!(r.ok(), "{:?}", r.problems);
        assert!((r.min_clearance_m.unwrap() - 100.0).abs() < 1e-6);
    }

    #[test]
    fn lateral_margin_sees_a_ridge_beside_the_track() {
        // Track parallel to the ridge, 30 m west of it: no ground above 100 m under the
        // track, but a 40 m margin reaches the ridge.
        let g = ridge_grid(300.0);
        let fp = FlightPath::new(vec![pt(475.0, 100.0, 250.0), pt(475.0, 900.0, 250.0)], 0.0);
        let mut l = limits(50.0);
        assert!(check_path(&fp, AltMode::Amsl, &g, &l).ok());
        l.lateral_margin_m = 40.0;
        assert!(!check_path(&fp, AltMode::Amsl, &g, &l).ok());
    }

    #[test]
    fn a_crest_between_two_samples_is_seen() {
        // The ridge's crest is 300 m at its cell centre x = 505. Samples 5 m apart from
        // x = 102.5 fall at 502.5 and 507.5, where the bilinear surface is 250 m
        // (a quarter of the way down the 200 m flank): a sampled check would see 250.
        let g = ridge_grid(300.0);
        let l = limits(50.0);
        let at = |alt: f64| {
            let fp = FlightPath::new(vec![pt(102.5, 500.0, alt), pt(902.5, 500.0, alt)], 0.0);
            check_path(&fp, AltMode::Amsl, &g, &l)
        };
        let low = at(349.0);
        assert!(!low.ok(), "1 m too low over the crest passed");
        assert!(
            (low.min_clearance_m.unwrap() - 49.0).abs() < 1e-9,
            "{:?}",
            low.min_clearance_m
        );
        let high = at(351.0);
        assert!(high.ok(), "{:?}", high.problems);
        assert!((high.min_clearance_m.unwrap() - 51.0).abs() < 1e-9);
    }

    #[test]
    fn terrain_frame_altitudes_follow_the_ground() {
        // 60 m above terrain all the way: the ridge is cleared by 60 m at its crest
        // (under the track); against a 50 m clearance that passes.
        let g = ridge_grid(300.0);
        let fp = FlightPath::new(vec![pt(100.0, 500.0, 60.0), pt(900.0, 500.0, 60.0)], 0.0);
        // (No climb limit here: following this one-cell spike would need a near-vertical
        // climb, which the next test is about.)
        let mut l = limits(50.0);
        l.max_climb_deg = None;
        l.max_descent_deg = None;
        let r = check_path(&fp, AltMode::Agl, &g, &l);
        assert!(r.ok(), "{:?}", r.problems);
        assert!((r.min_clearance_m.unwrap() - 60.0).abs() < 1e-6);
    }

    #[test]
    fn terrain_following_up_a_steep_slope_is_beyond_the_climb_limit() {
        // Ground rising 1 m per metre (45°) from x = 300 to 700 m, flat either side.
        let n = 100;
        let mut h = vec![0f32; n * n];
        for r in 0..n {
            for c in 0..n {
                let x = (c as f64 + 0.5) * 10.0;
                h[r * n + c] = (100.0 + (x - 300.0).clamp(0.0, 400.0)) as f32;
            }
        }
        let g = ElevationGrid::new(0.0, 1000.0, 10.0, n, n, h);
        let fp = FlightPath::new(vec![pt(100.0, 500.0, 100.0), pt(900.0, 500.0, 100.0)], 0.0);
        let r = check_path(&fp, AltMode::Agl, &g, &limits(50.0));
        assert!(
            r.problems
                .iter()
                .any(|p| p.message.contains("climb, beyond the 20.0° limit")),
            "{:?}",
            r.problems
        );
        // With a 50° limit the same mission passes.
        let mut l = limits(50.0);
        l.max_climb_deg = Some(50.0);
        assert!(check_path(&fp, AltMode::Agl, &g, &l).ok());
    }

    #[test]
    fn ceiling_climb_and_unknown_terrain() {
        let g = ridge_grid(100.0);
        // Climbing 800 m over 800 m is 45°, beyond 20°, and above the 1000 m ceiling? No:
        // 200 -> 1000 reaches exactly the ceiling; 1100 exceeds it.
        let fp = FlightPath::new(vec![pt(100.0, 500.0, 200.0), pt(900.0, 500.0, 1100.0)], 0.0);
        let r = check_path(&fp, AltMode::Amsl, &g, &limits(50.0));
        assert!(
            r.problems
                .iter()
                .any(|p| p.message.contains("climbs at 48.4°")),
            "{:?}",
            r.problems
        );
        assert!(r.problems.iter().any(|p| p.message.contains("ceiling")));
        // A leg leaving the DEM is refused, not treated as flat ground.
        let fp = FlightPath::new(vec![pt(100.0, 500.0, 300.0), pt(1500.0, 500.0, 300.0)], 0.0);
        let r = check_path(&fp, AltMode::Amsl, &g, &limits(50.0));
        assert!(
            r.problems
                .iter()
                .any(|p| p.message.contains("outside the DEM")),
            "{:?}",
            r.problems
        );
    }

    #[test]
    fn turn_arc_into_a_wall_is_caught() {
        // A right-angle corner at (500, 500) flown with R = 200 m cuts inside the corner
        // through (500 - 200 + 200 cos45°, ...) ≈ 59 m from the corner; a block of high
        // ground placed inside the corner, clear of both legs, is hit only by the arc.
        let n = 100;
        let mut h = vec![100.0f32; n * n];
        // Cells covering x 430..460, y 430..460 (rows from the north: y = 1000 - 10 r).
        for r in 54..57 {
            for c in 43..46 {
                h[r * n + c] = 400.0;
            }
        }
        let g = ElevationGrid::new(0.0, 1000.0, 10.0, n, n, h);
        let fp = FlightPath::new(
            vec![
                pt(0.0, 500.0, 300.0),
                pt(500.0, 500.0, 300.0),
                pt(500.0, 0.0, 300.0),
            ],
            200.0,
        );
        let r = check_path(&fp, AltMode::Amsl, &g, &limits(50.0));
        assert!(!r.ok());
        assert!(
            r.problems.iter().all(|p| p.part == Part::Turn(1)),
            "{:?}",
            r.problems
        );
        // With no turn radius (a multirotor stops at the corner) the legs are clear.
        let fp = FlightPath::new(fp.points.clone(), 0.0);
        assert!(check_path(&fp, AltMode::Amsl, &g, &limits(50.0)).ok());
    }

    /// Probes every 5 m along y = 500 from x = 10 to x = 990 (their rectangles inside
    /// the grid), at `alt(x)` AMSL.
    fn probes_along(alt: impl Fn(f64) -> f64) -> Vec<Probe<Part>> {
        (2..=198)
            .map(|k| {
                let x = 5.0 * k as f64;
                Probe {
                    x_m: x,
                    y_m: 500.0,
                    alt_m: alt(x),
                    agl: false,
                    dir: [1.0, 0.0],
                    follows_terrain: false,
                    reach_m: (2.5, 2.5),
                    own_reach_m: (0.0, 0.0),
                    part: Part::Leg(0),
                }
            })
            .collect()
    }

    fn climb_out(gradient: f64) -> GroundPhases {
        GroundPhases {
            climb_out_from: Some([10.0, 500.0]),
            landing_at: None,
            site_m: 10.0,
            climb_out_gradient: Some(gradient),
        }
    }

    #[test]
    fn the_early_ground_screen_agrees_with_the_check_on_a_climb_out() {
        // A level flight at 150 m over ground at 100 m, launched at x = 10 m, a ridge
        // across x = 500-510 m. With a 40 m clearance growing at 0.05 beyond the 10 m
        // launch site, the climb-out needs 0.05 x (490 - 10) = 24 m to 25 m over the
        // ridge, and the whole clearance from x = 10 + 10 + 40 / 0.05 = 820 m on,
        // where the 50 m it has is enough.
        let level = probes_along(|_| 150.0);
        let l = limits(40.0);
        // A 120 m ridge leaves 30 m: enough for the climb-out there. Not sure to fail,
        // and the check passes.
        let g = ridge_grid(120.0);
        assert!(!sure_to_fail_on_ground(&level, &g, &l, &climb_out(0.05)));
        assert!(check_probes(&level, &g, &l, &climb_out(0.05)).ok());
        // A 130 m ridge leaves 20 m, under the 24 m: sure, and the check agrees.
        let g = ridge_grid(130.0);
        assert!(sure_to_fail_on_ground(&level, &g, &l, &climb_out(0.05)));
        assert!(!check_probes(&level, &g, &l, &climb_out(0.05)).ok());
        // The same ridge with no climb-out needs the whole 40 m.
        let none = GroundPhases {
            climb_out_from: None,
            ..climb_out(0.05)
        };
        assert!(sure_to_fail_on_ground(
            &level,
            &ridge_grid(115.0),
            &l,
            &none
        ));
        assert!(!check_probes(&level, &ridge_grid(115.0), &l, &none).ok());
        // Above the 1000 m ceiling, over flat ground: sure without any ground to blame.
        let high = probes_along(|x| if x > 900.0 { 1001.0 } else { 150.0 });
        assert!(sure_to_fail_on_ground(&high, &ridge_grid(100.0), &l, &none));
        // A landing's rules depend on where it last has the clearance: never sure.
        let landing = GroundPhases {
            landing_at: Some([990.0, 500.0]),
            ..climb_out(0.05)
        };
        assert!(!sure_to_fail_on_ground(&level, &g, &l, &landing));
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(300))]
        /// The screen is never wrong: whatever it is sure of, the check finds.
        #[test]
        fn what_the_early_ground_screen_is_sure_of_the_check_finds(
            ridge_m in 80.0f32..400.0,
            alt0_m in 60.0f64..300.0,
            slope in -0.2f64..0.4,
            clearance_m in 1.0f64..120.0,
            gradient in 0.0f64..0.3,
            site_m in 0.0f64..300.0,
            launched in proptest::bool::ANY,
        ) {
            let probes = probes_along(|x| alt0_m + slope * x);
            let g = ridge_grid(ridge_m);
            let l = limits(clearance_m);
            let phases = GroundPhases {
                climb_out_from: launched.then_some([10.0, 500.0]),
                landing_at: None,
                site_m,
                climb_out_gradient: Some(gradient),
            };
            if sure_to_fail_on_ground(&probes, &g, &l, &phases) {
                proptest::prop_assert!(!check_probes(&probes, &g, &l, &phases).ok());
            }
        }
    }
}
