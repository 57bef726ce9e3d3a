//! The whole flight a mission makes, from the ground to the ground (or to its last
//! loiter): the take-off (straight ahead at the climb limit for a fixed wing,
//! vertical for a multirotor), the legs and turns between waypoints, loiter-to-altitude
//! helices, loiter circles, the landing (a descending approach leg for a fixed wing,
//! vertical for a multirotor) and the return to launch at the RTL altitude.
//!
//! Everything is in local metres (x east, y north). The pieces are kept in the order
//! they are flown, because the check treats the ground phases (the climb-out, and a
//! landing after the clearance is last held) differently from the rest.

use serde::Serialize;

use super::aircraft::{Aircraft, VehicleKind};
use super::build::{BuildError, loiter_radius_flown_m};
use super::check::{
    CLIMB_OUT_CLEARANCE_SHARE, CheckLimits, CheckReport, GroundPhases, PartName, Probe, Problem,
    ProblemKind, check_probes, geometry_problems, path_probes, reach_m, step_of,
};
use super::flight_path::{AltMode, FlightPath, Part, PathPoint};
use super::model::{AltFrame, Firmware, Mission, MissionItem, cmd};
use crate::coords::Wgs84;
use crate::terrain::{Ground, LocalFrame, TerrainError};

/// Where a probe of the whole flight lies. Indices are mission item indices (in
/// `Mission::items`) for the take-off, helices, descents and the return, and flown
/// point indices ([`Flight::points`]) for legs, turns and loiters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case", tag = "on", content = "index")]
pub enum FlightPart {
    Takeoff(usize),
    Leg(usize),
    Turn(usize),
    Loiter(usize),
    /// A NAV_LOITER_TO_ALT helix (and the circling after it until the exit heading).
    Helix(usize),
    /// A vertical landing descent (multirotor, or the end of a return to launch).
    Descent(usize),
    /// The return to launch: the line home, and the loiter or descent there.
    Return(usize),
}

impl PartName for FlightPart {
    fn describe(&self) -> String {
        match self {
            FlightPart::Takeoff(_) => "the take-off climb".into(),
            FlightPart::Leg(_) => "the leg".into(),
            FlightPart::Turn(_) => "the turn arc".into(),
            FlightPart::Loiter(_) => "the loiter circle".into(),
            FlightPart::Helix(_) => "the loiter-to-altitude helix".into(),
            FlightPart::Descent(_) => "the landing descent".into(),
            FlightPart::Return(_) => "the return to launch".into(),
        }
    }
}

/// A flown point: a waypoint, or where the flight joins or leaves a circle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlightPoint {
    pub x_m: f64,
    pub y_m: f64,
    /// Altitude in the flight's [`AltMode`].
    pub alt_m: f64,
    /// The mission item the point comes from.
    pub item: usize,
}

/// A circle flown round `centre_m` from angle `phi0_rad`, `sweep_rad` in all
/// (positive: anticlockwise), the altitude changing linearly over the first
/// `change_len_m` of arc from `alt0_m` to `alt1_m`, then held.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Helix {
    pub centre_m: [f64; 2],
    pub radius_m: f64,
    pub phi0_rad: f64,
    pub sweep_rad: f64,
    pub alt0_m: f64,
    pub alt1_m: f64,
    pub change_len_m: f64,
    /// Whether the altitudes are above the ground (terrain frame) or AMSL.
    pub agl: bool,
}

impl Helix {
    pub fn length_m(&self) -> f64 {
        self.radius_m * self.sweep_rad.abs()
    }

    /// Position, altitude and direction of travel after `s_m` of arc.
    pub fn at(&self, s_m: f64) -> ([f64; 2], f64, [f64; 2]) {
        let sign = self.sweep_rad.signum();
        let phi = self.phi0_rad + sign * s_m / self.radius_m;
        let p = [
            self.centre_m[0] + self.radius_m * phi.cos(),
            self.centre_m[1] + self.radius_m * phi.sin(),
        ];
        let dir = [-sign * phi.sin(), sign * phi.cos()];
        let f = if self.change_len_m > 0.0 {
            (s_m / self.change_len_m).clamp(0.0, 1.0)
        } else {
            1.0
        };
        (p, self.alt0_m + f * (self.alt1_m - self.alt0_m), dir)
    }
}

/// One piece of the flight, in the order flown.
#[derive(Debug, Clone, PartialEq)]
pub enum Piece {
    /// Legs and turns through flown points `first..=last`.
    Route {
        first: usize,
        last: usize,
    },
    /// A straight line with the altitude linear along it (take-off, return home).
    Line {
        a: [f64; 3],
        b: [f64; 3],
        agl: bool,
        part: FlightPart,
    },
    /// A climb or descent at one position.
    Vertical {
        at: [f64; 2],
        alt0_m: f64,
        alt1_m: f64,
        agl: bool,
        part: FlightPart,
    },
    Helix {
        helix: Helix,
        part: FlightPart,
    },
    /// A level circle round flown point `point`.
    Loiter {
        point: usize,
        radius_m: f64,
    },
}

/// What the flight model takes that the mission file does not say.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlightSettings {
    /// Turn radius at waypoints.
    pub turn_radius_m: f64,
    /// The climb a fixed wing flies on take-off and on a loiter-to-altitude helix.
    pub climb_deg: f64,
    /// The descent it flies on a descending helix and on a return home.
    pub descent_deg: f64,
    /// The autopilot's RTL altitude, metres above home (RTL_ALTITUDE, RTL_ALT,
    /// RTL_RETURN_ALT); `None`: unknown, and a return to launch fails the check.
    pub rtl_alt_above_home_m: Option<f64>,
    /// Radius a fixed wing circles at home after the return.
    pub rtl_loiter_radius_m: f64,
}

/// The whole flight of a mission in local metres.
#[derive(Debug, Clone, PartialEq)]
pub struct Flight {
    pub mode: AltMode,
    pub points: Vec<FlightPoint>,
    pub pieces: Vec<Piece>,
    pub turn_radius_m: f64,
    /// Where the flight leaves the ground (home), if it starts with a take-off.
    pub launch_m: Option<[f64; 2]>,
    /// Where it touches down, if it ends on the ground.
    pub touchdown_m: Option<[f64; 2]>,
    /// What the model assumed, for the report.
    pub notes: Vec<String>,
    /// What cannot be checked at all (a return to launch at an unknown altitude).
    pub problems: Vec<Problem<FlightPart>>,
    /// Fixed wing: a vertical climb or descent is a problem, not a manoeuvre.
    pub fixed_wing: bool,
    /// A fixed wing's take-off line: its heading, its length and the flown point at its
    /// top, where the turn onto the route must fit.
    pub takeoff_line: Option<([f64; 2], f64, usize)>,
    /// A fixed wing's climb-out: the rise over run at which the height it needs above
    /// the ground grows from the launch ([`GroundPhases::climb_out_gradient`]).
    pub climb_out_gradient: Option<f64>,
}

fn unit(v: [f64; 2]) -> Option<[f64; 2]> {
    let l = v[0].hypot(v[1]);
    (l > 1e-9).then(|| [v[0] / l, v[1] / l])
}

/// The point where a circle round `c` of radius `r` flown in direction `sign`
/// (+1 anticlockwise) is tangent to a line through `p` (outside the circle), such that
/// flying round the circle at that point heads towards `p` (`towards`) or flying from
/// `p` arrives along the circle's direction (`!towards`). Its angle round the circle.
pub fn tangent_angle(c: [f64; 2], r: f64, sign: f64, p: [f64; 2], towards: bool) -> Option<f64> {
    let d = (p[0] - c[0]).hypot(p[1] - c[1]);
    if d <= r + 1e-9 {
        return None;
    }
    let base = (p[1] - c[1]).atan2(p[0] - c[0]);
    let alpha = (r / d).acos();
    for phi in [base + alpha, base - alpha] {
        let q = [c[0] + r * phi.cos(), c[1] + r * phi.sin()];
        let vel = [-sign * phi.sin(), sign * phi.cos()];
        let to_p = [p[0] - q[0], p[1] - q[1]];
        let dot = vel[0] * to_p[0] + vel[1] * to_p[1];
        if (towards && dot > 0.0) || (!towards && dot < 0.0) {
            return Some(phi);
        }
    }
    None
}

/// How much longer than at the climb (or descent) limit a loiter-to-altitude helix's
/// altitude change may take before the aircraft still leaves at the first exit heading
/// the model gives it: a share of the change's arc, and a few metres for the files'
/// rounding of the positions. The climb-out search ranks thousands of helices by the
/// length flown, and without the margin it picks those whose exit comes just after the
/// climb ends, where an aircraft a few percent slower (or a position a centimetre off
/// the circle) circles once more: 1.26 km on exploradores-16's 200 m circle.
pub const HELIX_EXIT_MARGIN_SHARE: f64 = 0.1;
/// See [`HELIX_EXIT_MARGIN_SHARE`].
pub const HELIX_EXIT_MARGIN_M: f64 = 5.0;

/// The sweep (positive) from `from` to the first angle `to` reached flying in `sign`.
pub fn sweep_to(from: f64, to: f64, sign: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    (sign * (to - from)).rem_euclid(tau)
}

/// The heading a fixed wing takes off on: PX4 flies NAV_TAKEOFF param4 (yaw, degrees
/// from north) when it is set; otherwise the line from home to the take-off position
/// (PX4 tracks it); otherwise (ArduPlane, which holds the heading it is launched on)
/// the direction of the next position in the mission, which the operator is assumed
/// to launch towards.
fn takeoff_heading(
    m: &Mission,
    it: &MissionItem,
    home: [f64; 2],
    at: Option<[f64; 2]>,
    next: Option<[f64; 2]>,
    notes: &mut Vec<String>,
) -> [f64; 2] {
    if m.firmware == Firmware::Px4 && it.params[3].is_finite() {
        let yaw = (it.params[3] as f64).to_radians();
        return [yaw.sin(), yaw.cos()];
    }
    if let Some(u) = at.and_then(|p| unit([p[0] - home[0], p[1] - home[1]]))
        && at.is_some_and(|p| (p[0] - home[0]).hypot(p[1] - home[1]) > 1.0)
    {
        return u;
    }
    if let Some(u) = next.and_then(|p| unit([p[0] - home[0], p[1] - home[1]])) {
        notes.push(
            "the take-off heading is taken as the direction of the first waypoint: launch \
             the aircraft that way"
                .into(),
        );
        return u;
    }
    notes.push("the take-off heading is unknown; north is assumed".into());
    [0.0, 1.0]
}

/// The flight a mission makes, as its autopilot flies it.
pub fn build_flight(
    m: &Mission,
    a: &Aircraft,
    grid: &dyn Ground,
    frame: &LocalFrame,
    s: &FlightSettings,
) -> Result<Flight, FlightError> {
    let positional: Vec<(usize, &MissionItem)> = m
        .items
        .iter()
        .enumerate()
        .filter(|(_, it)| it.is_positional())
        .collect();
    if positional.is_empty() {
        return Err(BuildError::Empty.into());
    }
    let terrain = positional
        .iter()
        .filter(|(_, it)| it.alt_frame() == Some(AltFrame::Terrain))
        .count();
    let mode = if terrain == 0 {
        AltMode::Amsl
    } else if terrain == positional.len() {
        AltMode::Agl
    } else {
        return Err(BuildError::Unreadable(
            "the mission mixes terrain-frame and other altitudes; check them separately".into(),
        )
        .into());
    };
    let agl = mode == AltMode::Agl;
    let home_xy = match m.home {
        Some(h) => Some(frame.to_local(Wgs84 {
            lat_deg: h.lat_deg(),
            lon_deg: h.lon_deg(),
        })?),
        None => None,
    }
    .map(|(x, y)| [x, y]);
    let fixed_wing = a.kind == VehicleKind::FixedWing;
    let mut f = Flight {
        mode,
        points: Vec::new(),
        pieces: Vec::new(),
        turn_radius_m: s.turn_radius_m,
        launch_m: None,
        touchdown_m: None,
        notes: Vec::new(),
        problems: Vec::new(),
        fixed_wing,
        takeoff_line: None,
        climb_out_gradient: None,
    };
    // Positions and altitudes (flight mode) of the positional items, "here" resolved.
    let mut resolved: Vec<(usize, [f64; 2], f64)> = Vec::new();
    for (k, it) in &positional {
        let alt = match it
            .alt_frame()
            .expect("positional items have a global frame")
        {
            AltFrame::Amsl | AltFrame::Terrain => it.alt_m as f64,
            AltFrame::Relative => match m.home {
                Some(h) => h.alt_amsl_m + it.alt_m as f64,
                None => return Err(BuildError::NoHome.into()),
            },
        };
        let xy = if it.lat_e7 == 0 && it.lon_e7 == 0 {
            match resolved.last().map(|r| r.1).or(home_xy) {
                Some(p) => p,
                None => {
                    return Err(BuildError::Unreadable(format!(
                        "item {k} has no position and the mission no home"
                    ))
                    .into());
                }
            }
        } else {
            let (x, y) = frame.to_local(Wgs84 {
                lat_deg: it.lat_deg(),
                lon_deg: it.lon_deg(),
            })?;
            [x, y]
        };
        resolved.push((*k, xy, alt));
    }
    let ground_at = |p: [f64; 2]| grid.elevation_m(p[0], p[1]).ok();
    let mut route_start: Option<usize> = None;
    let push = |f: &mut Flight, xy: [f64; 2], alt: f64, item: usize| {
        f.points.push(FlightPoint {
            x_m: xy[0],
            y_m: xy[1],
            alt_m: alt,
            item,
        });
        f.points.len() - 1
    };
    let flush = |f: &mut Flight, start: &mut Option<usize>| {
        if let Some(first) = start.take() {
            let last = f.points.len() - 1;
            if last > first {
                f.pieces.push(Piece::Route { first, last });
            }
        }
    };
    let (climb_t, descent_t) = (
        s.climb_deg.to_radians().tan(),
        s.descent_deg.to_radians().tan(),
    );
    let mut ended = false;
    for (n, &(k, xy, alt)) in resolved.iter().enumerate() {
        let it = &m.items[k];
        let next_xy = resolved.get(n + 1).map(|r| r.1);
        if n == 0 && (it.command == cmd::NAV_TAKEOFF || it.command == cmd::NAV_VTOL_TAKEOFF) {
            let home = home_xy.unwrap_or(xy);
            // The aircraft starts on the ground at home.
            let start_alt = if agl {
                0.0
            } else {
                match m.home {
                    Some(h) => h.alt_amsl_m,
                    None => ground_at(home).unwrap_or(alt),
                }
            };
            // The launch field is exempt from the ground beside it only for a climb:
            // a take-off to below where the aircraft stands is held to the clearance
            // from its first metre (it would be in the ground).
            if alt >= start_alt {
                f.launch_m = Some(home);
            } else {
                f.notes.push(format!(
                    "item {k}: the take-off altitude is {:.1} m below where the aircraft starts",
                    start_alt - alt
                ));
            }
            if fixed_wing {
                f.climb_out_gradient = Some(CLIMB_OUT_CLEARANCE_SHARE * climb_t);
            }
            let part = FlightPart::Takeoff(k);
            if fixed_wing && it.command == cmd::NAV_TAKEOFF {
                let at = (it.lat_e7 != 0 || it.lon_e7 != 0).then_some(xy);
                let u = takeoff_heading(m, it, home, at, next_xy, &mut f.notes);
                let d = (alt - start_alt).max(0.0) / climb_t;
                let top = [home[0] + u[0] * d, home[1] + u[1] * d];
                f.pieces.push(Piece::Line {
                    a: [home[0], home[1], start_alt],
                    b: [top[0], top[1], alt],
                    agl,
                    part,
                });
                route_start = Some(push(&mut f, top, alt, k));
                f.takeoff_line = Some((u, d, f.points.len() - 1));
            } else {
                f.pieces.push(Piece::Vertical {
                    at: home,
                    alt0_m: start_alt,
                    alt1_m: alt,
                    agl,
                    part,
                });
                route_start = Some(push(&mut f, home, alt, k));
            }
            continue;
        }
        let Some(cur) = f.points.last().copied() else {
            route_start = Some(push(&mut f, xy, alt, k));
            if it.command == cmd::NAV_LOITER_UNLIM {
                ended = true;
            }
            continue;
        };
        let cur_xy = [cur.x_m, cur.y_m];
        match it.command {
            cmd::NAV_LOITER_TO_ALT => {
                let r_param = if it.params[1].is_nan() {
                    0.0
                } else {
                    it.params[1] as f64
                };
                // MAVLink: a positive radius circles clockwise.
                let sign = if r_param < 0.0 { 1.0 } else { -1.0 };
                let part = FlightPart::Helix(k);
                let Some(r) = loiter_radius_flown_m(a, r_param) else {
                    // A multirotor with no radius climbs or descends over the point.
                    push(&mut f, xy, cur.alt_m, k);
                    flush(&mut f, &mut route_start);
                    f.pieces.push(Piece::Vertical {
                        at: xy,
                        alt0_m: cur.alt_m,
                        alt1_m: alt,
                        agl,
                        part,
                    });
                    route_start = Some(push(&mut f, xy, alt, k));
                    continue;
                };
                // Join the circle: on a tangent from outside it, where the flight is
                // already on it, or (from inside) straight out to it.
                let d = (cur_xy[0] - xy[0]).hypot(cur_xy[1] - xy[1]);
                // Already on the circle (to the rounding of the file's positions): the
                // helix starts where the flight is, with no leg to it.
                let on_circle = (d - r).abs() <= 1e-3 * r.max(1.0);
                let phi0 = if on_circle {
                    (cur_xy[1] - xy[1]).atan2(cur_xy[0] - xy[0])
                } else if d > r {
                    tangent_angle(xy, r, sign, cur_xy, false).expect("outside the circle")
                } else {
                    f.notes.push(format!(
                        "item {k}: the flight reaches its loiter-to-altitude circle from inside; \
                         it is modelled as flying straight out to it"
                    ));
                    if d > 1e-9 {
                        (cur_xy[1] - xy[1]).atan2(cur_xy[0] - xy[0])
                    } else {
                        0.0
                    }
                };
                let q = [xy[0] + r * phi0.cos(), xy[1] + r * phi0.sin()];
                if !on_circle && (q[0] - cur_xy[0]).hypot(q[1] - cur_xy[1]) > 1e-6 {
                    push(&mut f, q, cur.alt_m, k);
                }
                flush(&mut f, &mut route_start);
                let dz = alt - cur.alt_m;
                let change_len_m = dz.abs() / if dz >= 0.0 { climb_t } else { descent_t };
                let phi1 = phi0 + sign * change_len_m / r;
                // Leave when heading for the next position (param1 heading required).
                // An exit that comes only just after the modelled end of the climb is
                // missed by an aircraft that climbs a little slower, which then circles
                // once more: the model circles once more there too (see
                // HELIX_EXIT_MARGIN_SHARE).
                let margin_rad = if change_len_m > 0.0 {
                    (HELIX_EXIT_MARGIN_SHARE * change_len_m + HELIX_EXIT_MARGIN_M) / r
                } else {
                    0.0
                };
                let exit = next_xy
                    .and_then(|p| tangent_angle(xy, r, sign, p, true))
                    .map_or(0.0, |pe| {
                        let e = sweep_to(phi1, pe, sign);
                        if e < margin_rad {
                            e + std::f64::consts::TAU
                        } else {
                            e
                        }
                    });
                let sweep = change_len_m / r + exit;
                let helix = Helix {
                    centre_m: xy,
                    radius_m: r,
                    phi0_rad: phi0,
                    sweep_rad: sign * sweep,
                    alt0_m: cur.alt_m,
                    alt1_m: alt,
                    change_len_m,
                    agl,
                };
                let (e, _, _) = helix.at(helix.length_m());
                f.pieces.push(Piece::Helix { helix, part });
                route_start = Some(push(&mut f, e, alt, k));
            }
            cmd::NAV_LAND | cmd::NAV_VTOL_LAND => {
                f.touchdown_m = Some(xy);
                if fixed_wing && it.command == cmd::NAV_LAND {
                    // The approach: from the last point down a straight leg to the
                    // touch-down point (the leg's descent is held to the limit).
                    push(&mut f, xy, alt, k);
                    flush(&mut f, &mut route_start);
                } else {
                    push(&mut f, xy, cur.alt_m, k);
                    flush(&mut f, &mut route_start);
                    f.pieces.push(Piece::Vertical {
                        at: xy,
                        alt0_m: cur.alt_m,
                        alt1_m: alt,
                        agl,
                        part: FlightPart::Descent(k),
                    });
                }
                ended = true;
            }
            _ => {
                let p = push(&mut f, xy, alt, k);
                let radius = match it.command {
                    cmd::NAV_LOITER_UNLIM | cmd::NAV_LOITER_TURNS | cmd::NAV_LOITER_TIME => {
                        let r = it.params[2];
                        loiter_radius_flown_m(a, if r.is_nan() { 0.0 } else { r as f64 })
                    }
                    _ => None,
                };
                if let Some(radius_m) = radius {
                    // Flown to, circled, then left: the route breaks at the circle.
                    flush(&mut f, &mut route_start);
                    f.pieces.push(Piece::Loiter { point: p, radius_m });
                    route_start = Some(p);
                }
                if it.command == cmd::NAV_LOITER_UNLIM {
                    ended = true;
                }
            }
        }
        if ended {
            break;
        }
    }
    flush(&mut f, &mut route_start);
    if !ended
        && let Some(k) = m
            .items
            .iter()
            .position(|it| it.command == cmd::NAV_RETURN_TO_LAUNCH)
    {
        add_return(&mut f, m, a, grid, home_xy, k, s);
    }
    Ok(f)
}

/// The return to launch: from where the mission leaves off, straight home at the RTL
/// altitude. A multirotor (ArduCopter, PX4) first climbs vertically to it if lower and
/// otherwise keeps its altitude, and descends vertically at home. A fixed wing
/// changes altitude along the line at its climb or descent limit (ArduPlane flies to
/// RTL_ALTITUDE either way; PX4 only climbs to RTL_RETURN_ALT), then circles home.
fn add_return(
    f: &mut Flight,
    m: &Mission,
    a: &Aircraft,
    grid: &dyn Ground,
    home_xy: Option<[f64; 2]>,
    k: usize,
    s: &FlightSettings,
) {
    let part = FlightPart::Return(k);
    let (Some(home), Some(h), Some(cur)) = (home_xy, m.home, f.points.last().copied()) else {
        f.problems.push(Problem {
            part,
            kind: ProblemKind::ReturnAltitudeUnknown,
            message: "the return to launch cannot be checked: the mission has no home".into(),
            at_m: None,
        });
        return;
    };
    let Some(rtl) = s.rtl_alt_above_home_m else {
        f.problems.push(Problem {
            part,
            kind: ProblemKind::ReturnAltitudeUnknown,
            message: "the mission returns to launch at an RTL altitude the check is not given \
                      (--rtl-alt, metres above home)"
                .into(),
            at_m: Some([cur.x_m, cur.y_m]),
        });
        return;
    };
    let from = [cur.x_m, cur.y_m];
    // The return is flown on the barometer, above home: AMSL here.
    let cur_amsl = if f.mode == AltMode::Agl {
        match grid.elevation_m(from[0], from[1]) {
            Ok(g) => g + cur.alt_m,
            Err(_) => f64::NAN,
        }
    } else {
        cur.alt_m
    };
    let rtl_amsl = h.alt_amsl_m + rtl;
    let len = (home[0] - from[0]).hypot(home[1] - from[1]);
    if a.kind == VehicleKind::Multirotor {
        let ret = cur_amsl.max(rtl_amsl);
        f.pieces.push(Piece::Vertical {
            at: from,
            alt0_m: cur_amsl,
            alt1_m: ret,
            agl: false,
            part,
        });
        f.pieces.push(Piece::Line {
            a: [from[0], from[1], ret],
            b: [home[0], home[1], ret],
            agl: false,
            part,
        });
        f.pieces.push(Piece::Vertical {
            at: home,
            alt0_m: ret,
            alt1_m: h.alt_amsl_m,
            agl: false,
            part: FlightPart::Descent(k),
        });
        f.touchdown_m = Some(home);
    } else {
        let ret = if m.firmware == Firmware::Px4 {
            cur_amsl.max(rtl_amsl)
        } else {
            rtl_amsl
        };
        let dz = ret - cur_amsl;
        let t = if dz >= 0.0 {
            s.climb_deg.to_radians().tan()
        } else {
            s.descent_deg.to_radians().tan()
        };
        let change = (dz.abs() / t).min(len);
        let u = unit([home[0] - from[0], home[1] - from[1]]).unwrap_or([1.0, 0.0]);
        let mid = [from[0] + u[0] * change, from[1] + u[1] * change];
        // Too short a line for the altitude change: the line's own slope says so.
        f.pieces.push(Piece::Line {
            a: [from[0], from[1], cur_amsl],
            b: [mid[0], mid[1], ret],
            agl: false,
            part,
        });
        f.pieces.push(Piece::Line {
            a: [mid[0], mid[1], ret],
            b: [home[0], home[1], ret],
            agl: false,
            part,
        });
        let r = s.rtl_loiter_radius_m.max(a.turn_radius_m);
        f.pieces.push(Piece::Helix {
            helix: Helix {
                centre_m: home,
                radius_m: r,
                phi0_rad: 0.0,
                sweep_rad: std::f64::consts::TAU,
                alt0_m: ret,
                alt1_m: ret,
                change_len_m: 0.0,
                agl: false,
            },
            part,
        });
    }
    f.notes.push(format!(
        "the return to launch is checked at {rtl:.0} m above home: set {} to that",
        rtl_parameter(m.firmware, a.kind, rtl)
    ));
}

/// The autopilot parameter that holds the RTL altitude, with the value to set.
pub fn rtl_parameter(firmware: Firmware, kind: VehicleKind, above_home_m: f64) -> String {
    match (firmware, kind) {
        (Firmware::ArduPilot, VehicleKind::FixedWing) => {
            format!("RTL_ALTITUDE (ArduPlane, metres) = {above_home_m:.0}")
        }
        (Firmware::ArduPilot, VehicleKind::Multirotor) => {
            format!(
                "RTL_ALT (ArduCopter, centimetres) = {:.0}",
                above_home_m * 100.0
            )
        }
        (Firmware::Px4, _) => format!("RTL_RETURN_ALT (PX4, metres) = {above_home_m:.0}"),
    }
}

#[derive(Debug, thiserror::Error)]
pub enum FlightError {
    #[error(transparent)]
    Mission(#[from] BuildError),
    #[error(transparent)]
    Terrain(#[from] TerrainError),
}

impl Flight {
    /// The en-route path through flown points `first..=last`: a multirotor slows
    /// down for a corner its fillet does not fit and flies it tighter
    /// ([`FlightPath::tightening`]); a fixed wing cannot.
    pub fn route_path(&self, first: usize, last: usize) -> FlightPath {
        let pts: Vec<PathPoint> = self.points[first..=last]
            .iter()
            .map(|p| PathPoint {
                x_m: p.x_m,
                y_m: p.y_m,
                alt_m: p.alt_m,
            })
            .collect();
        if self.fixed_wing {
            FlightPath::new(pts, self.turn_radius_m)
        } else {
            FlightPath::tightening(pts, self.turn_radius_m)
        }
    }

    /// The horizontal length flown (loiter circles at the end not counted).
    pub fn length_m(&self) -> f64 {
        self.lengths_m().0
    }

    /// The length flown in 3-D, with every climb and descent, as an airspeed times a
    /// time measures it (loiter circles at the end not counted).
    pub fn length_3d_m(&self) -> f64 {
        self.lengths_m().1
    }

    /// The horizontal and the 3-D length flown, from one pass over the pieces (each
    /// route piece's path, with its turns fitted, is built once). In the terrain frame,
    /// whose altitudes are above the ground, the 3-D length adds only the vertical
    /// pieces' heights.
    pub fn lengths_m(&self) -> (f64, f64) {
        let amsl = self.mode == AltMode::Amsl;
        self.pieces
            .iter()
            .map(|p| match p {
                Piece::Route { first, last } => {
                    let path = self.route_path(*first, *last);
                    let h = path.flown_length_m();
                    (h, if amsl { path.flown_length_3d_m() } else { h })
                }
                Piece::Line { a, b, agl, .. } => {
                    let h = (b[0] - a[0]).hypot(b[1] - a[1]);
                    (h, if *agl { h } else { h.hypot(b[2] - a[2]) })
                }
                Piece::Helix { helix, .. } => {
                    let l = helix.length_m();
                    // The altitude changes over the first `change_len_m` of arc.
                    let c = helix.change_len_m.min(l);
                    let l3 = if helix.agl {
                        l
                    } else {
                        c.hypot(helix.alt1_m - helix.alt0_m) + (l - c)
                    };
                    (l, l3)
                }
                Piece::Vertical { alt0_m, alt1_m, .. } => (0.0, (alt1_m - alt0_m).abs()),
                Piece::Loiter { .. } => (0.0, 0.0),
            })
            .fold((0.0, 0.0), |(h, l3), (dh, dl3)| (h + dh, l3 + dl3))
    }

    /// The flown path to draw, as `[x, y, altitude AMSL]` about `step_m` apart, in
    /// the order flown: the take-off line or climb, the legs with their turn arcs,
    /// every helix and loiter circle, the approach and the return. Points over
    /// unknown ground in the terrain frame (no AMSL altitude) are left out.
    pub fn drawn_path(&self, step_m: f64, grid: &dyn Ground) -> Vec<[f64; 3]> {
        let mut out: Vec<[f64; 3]> = Vec::new();
        for p in self.probes(step_m, 0.0) {
            let alt = if p.agl {
                match grid.elevation_m(p.x_m, p.y_m) {
                    Ok(g) => g + p.alt_m,
                    Err(_) => continue,
                }
            } else {
                p.alt_m
            };
            let q = [p.x_m, p.y_m, alt];
            // A vertical climb is probed twice per height (two crossings); the
            // drawing needs each point once.
            if out.last() != Some(&q) {
                out.push(q);
            }
        }
        out
    }

    /// The flown path as dense probes at most `step_m` apart, each holding the ground
    /// over its share of the corridor `margin_m` either side of the track: together
    /// they cover the whole swept corridor of every piece.
    pub fn probes(&self, step_m: f64, margin_m: f64) -> Vec<Probe<FlightPart>> {
        let mut out = Vec::new();
        let agl_route = self.mode == AltMode::Agl;
        for piece in &self.pieces {
            match piece {
                Piece::Route { first, last } => {
                    let path = self.route_path(*first, *last);
                    for p in path_probes(&path, self.mode, step_m, margin_m) {
                        out.push(Probe {
                            x_m: p.x_m,
                            y_m: p.y_m,
                            alt_m: p.alt_m,
                            agl: agl_route,
                            dir: p.dir,
                            follows_terrain: agl_route,
                            reach_m: p.reach_m,
                            own_reach_m: (0.0, 0.0),
                            part: match p.part {
                                Part::Leg(i) => FlightPart::Leg(first + i),
                                Part::Turn(i) => FlightPart::Turn(first + i),
                                Part::Loiter(i) => FlightPart::Loiter(first + i),
                            },
                        });
                    }
                }
                Piece::Line { a, b, agl, part } => {
                    let l = (b[0] - a[0]).hypot(b[1] - a[1]);
                    let dir = unit([b[0] - a[0], b[1] - a[1]]).unwrap_or([1.0, 0.0]);
                    let k = (l / step_m).ceil().max(1.0) as usize;
                    // Above the ground (terrain frame) the altitude follows the ground
                    // along the line: only the ground across it counts.
                    let reach = if *agl {
                        0.0
                    } else {
                        reach_m(l / k as f64, margin_m, None)
                    };
                    for j in 0..=k {
                        let t = j as f64 / k as f64;
                        out.push(Probe {
                            x_m: a[0] + t * (b[0] - a[0]),
                            y_m: a[1] + t * (b[1] - a[1]),
                            alt_m: a[2] + t * (b[2] - a[2]),
                            agl: *agl,
                            dir,
                            follows_terrain: false,
                            reach_m: (
                                if j == 0 { 0.0 } else { reach },
                                if j == k { 0.0 } else { reach },
                            ),
                            own_reach_m: (0.0, 0.0),
                            part: *part,
                        });
                    }
                }
                Piece::Vertical {
                    at,
                    alt0_m,
                    alt1_m,
                    agl,
                    part,
                } => {
                    let k = ((alt1_m - alt0_m).abs() / step_m).ceil().max(1.0) as usize;
                    for j in 0..=k {
                        let alt = alt0_m + (alt1_m - alt0_m) * j as f64 / k as f64;
                        // Over one position the margin counts all round: one probe over
                        // the square of the margin either way (it holds the disc). Two
                        // crossings would also miss the diagonals, and at one height
                        // the first could have the clearance and the second not: the
                        // climb would then seem to lose a clearance it never had.
                        if !*agl {
                            out.push(Probe {
                                x_m: at[0],
                                y_m: at[1],
                                alt_m: alt,
                                agl: false,
                                dir: [1.0, 0.0],
                                follows_terrain: false,
                                reach_m: (margin_m, margin_m),
                                own_reach_m: (margin_m, margin_m),
                                part: *part,
                            });
                            continue;
                        }
                        // In the terrain frame the height is over the ground at the
                        // point itself; the margin's crossings are probed as legs are.
                        for dir in [[1.0, 0.0], [0.0, 1.0]] {
                            out.push(Probe {
                                x_m: at[0],
                                y_m: at[1],
                                alt_m: alt,
                                agl: *agl,
                                dir,
                                follows_terrain: false,
                                reach_m: (0.0, 0.0),
                                own_reach_m: (0.0, 0.0),
                                part: *part,
                            });
                        }
                    }
                }
                Piece::Helix { helix, part } => {
                    let l = helix.length_m();
                    let k = (l / step_m).ceil().max(8.0) as usize;
                    let reach = if helix.agl {
                        0.0
                    } else {
                        reach_m(l / k as f64, margin_m, Some(helix.radius_m))
                    };
                    for j in 0..=k {
                        let (p, alt, dir) = helix.at(l * j as f64 / k as f64);
                        out.push(Probe {
                            x_m: p[0],
                            y_m: p[1],
                            alt_m: alt,
                            agl: helix.agl,
                            dir,
                            follows_terrain: helix.agl,
                            reach_m: (
                                if j == 0 { 0.0 } else { reach },
                                if j == k { 0.0 } else { reach },
                            ),
                            own_reach_m: (0.0, 0.0),
                            part: *part,
                        });
                    }
                }
                Piece::Loiter { point, radius_m } => {
                    let c = self.points[*point];
                    let helix = Helix {
                        centre_m: [c.x_m, c.y_m],
                        radius_m: *radius_m,
                        phi0_rad: 0.0,
                        sweep_rad: std::f64::consts::TAU,
                        alt0_m: c.alt_m,
                        alt1_m: c.alt_m,
                        change_len_m: 0.0,
                        agl: agl_route,
                    };
                    let l = helix.length_m();
                    let k = (l / step_m).ceil().max(8.0) as usize;
                    // A closed circle: every probe reaches both ways.
                    let reach = if agl_route {
                        0.0
                    } else {
                        reach_m(l / k as f64, margin_m, Some(*radius_m))
                    };
                    for j in 0..k {
                        let (p, alt, dir) = helix.at(l * j as f64 / k as f64);
                        out.push(Probe {
                            x_m: p[0],
                            y_m: p[1],
                            alt_m: alt,
                            agl: agl_route,
                            dir,
                            follows_terrain: agl_route,
                            reach_m: (reach, reach),
                            own_reach_m: (0.0, 0.0),
                            part: FlightPart::Loiter(*point),
                        });
                    }
                }
            }
        }
        out
    }
}

/// The problems of the route from point `first` to `last` that its geometry alone
/// shows (see [`geometry_problems`]), and a fixed wing's climbs at one position.
fn route_geometry_problems(
    f: &Flight,
    first: usize,
    last: usize,
    limits: &CheckLimits,
) -> Vec<Problem<FlightPart>> {
    let path = f.route_path(first, last);
    let mut problems: Vec<Problem<FlightPart>> = geometry_problems(&path, f.mode, limits)
        .into_iter()
        .map(|p| Problem {
            part: match p.part {
                Part::Leg(i) => FlightPart::Leg(first + i),
                Part::Turn(i) => FlightPart::Turn(first + i),
                Part::Loiter(i) => FlightPart::Loiter(first + i),
            },
            kind: p.kind,
            message: p.message,
            at_m: p.at_m,
        })
        .collect();
    if f.fixed_wing {
        for (i, l) in path.leg_len_m.iter().enumerate() {
            let dz = path.points[i + 1].alt_m - path.points[i].alt_m;
            if *l < 1e-6 && dz.abs() > 1e-3 {
                problems.push(Problem {
                    part: FlightPart::Leg(first + i),
                    kind: ProblemKind::LegTooSteep,
                    message: format!(
                        "the leg {} {:.0} m at one position, which a fixed wing cannot",
                        if dz > 0.0 { "climbs" } else { "descends" },
                        dz.abs()
                    ),
                    at_m: Some([path.points[i].x_m, path.points[i].y_m]),
                });
            }
        }
    }
    problems
}

/// Whether [`check_flight`] is sure to find a problem before reading any ground: one
/// found in building the flight, or in its route's geometry (the same problems the
/// check reports, so the check of such a flight never passes).
pub fn fails_on_geometry(f: &Flight, limits: &CheckLimits) -> bool {
    !f.problems.is_empty()
        || f.pieces.iter().any(|piece| match piece {
            Piece::Route { first, last } => {
                !route_geometry_problems(f, *first, *last, limits).is_empty()
            }
            _ => false,
        })
}

/// Where `f` is on or near the ground, as the check reads it.
fn ground_phases(f: &Flight, grid: &dyn Ground, limits: &CheckLimits) -> GroundPhases {
    GroundPhases {
        climb_out_from: f.launch_m,
        landing_at: f.touchdown_m,
        // The field or runway is as wide as the corridor the check looks across: ground
        // within the lateral margin of the launch or touch-down point is that field.
        site_m: grid.cell_m().max(limits.lateral_margin_m),
        climb_out_gradient: f.climb_out_gradient,
    }
}

/// Whether [`check_flight`] is sure to find `f` too low over the ground, under the
/// ceiling's limit or over unknown ground, decided at the first probe that is
/// ([`sure_to_fail_on_ground`](crate::mission::check::sure_to_fail_on_ground)): a
/// screen that reads only as much ground as it must. `false` says nothing.
pub fn sure_to_fail_on_ground(f: &Flight, grid: &dyn Ground, limits: &CheckLimits) -> bool {
    let probes = f.probes(step_of(grid, limits), limits.lateral_margin_m);
    crate::mission::check::sure_to_fail_on_ground(
        &probes,
        grid,
        limits,
        &ground_phases(f, grid, limits),
    )
}

/// Check the whole flight: the route's turns and leg slopes, the slope of every
/// straight piece, vertical pieces (which a fixed wing cannot fly), and every probe
/// against the ground with the climb-out and landing phases.
pub fn check_flight(
    f: &Flight,
    grid: &dyn Ground,
    limits: &CheckLimits,
) -> CheckReport<FlightPart> {
    let mut problems: Vec<Problem<FlightPart>> = f.problems.clone();
    for piece in &f.pieces {
        match piece {
            Piece::Route { first, last } => {
                problems.extend(route_geometry_problems(f, *first, *last, limits));
            }
            Piece::Line { a, b, agl, part } if !agl => {
                let l = (b[0] - a[0]).hypot(b[1] - a[1]);
                let angle = (b[2] - a[2]).atan2(l).to_degrees();
                let (up, down) = (
                    limits.max_climb_deg.unwrap_or(90.0),
                    limits.max_descent_deg.unwrap_or(90.0),
                );
                if angle > up + 1e-6 || -angle > down + 1e-6 {
                    problems.push(Problem {
                        part: *part,
                        kind: ProblemKind::LegTooSteep,
                        message: format!(
                            "{} {} at {:.1}°, beyond the {:.1}° limit",
                            part.describe(),
                            if angle > 0.0 { "climbs" } else { "descends" },
                            angle.abs(),
                            if angle > 0.0 { up } else { down }
                        ),
                        at_m: Some([a[0], a[1]]),
                    });
                }
            }
            Piece::Vertical {
                at,
                alt0_m,
                alt1_m,
                part,
                ..
            } if f.fixed_wing && (alt1_m - alt0_m).abs() > 1e-3 => {
                problems.push(Problem {
                    part: *part,
                    kind: ProblemKind::LegTooSteep,
                    message: format!(
                        "{} changes altitude by {:.0} m at one position, which a fixed wing cannot",
                        part.describe(),
                        (alt1_m - alt0_m).abs()
                    ),
                    at_m: Some(*at),
                });
            }
            _ => {}
        }
    }
    // The turn from the take-off line onto the route, at the turn radius: it must fit
    // the take-off line and the first leg (a reversal never does).
    if let Some((u, len, top)) = f.takeoff_line
        && let Some(next) = f.points.get(top + 1)
        && f.pieces
            .iter()
            .any(|p| matches!(p, Piece::Route { first, .. } if *first == top))
    {
        let t = f.points[top];
        let leg = (next.x_m - t.x_m).hypot(next.y_m - t.y_m);
        if let Some(v) = unit([next.x_m - t.x_m, next.y_m - t.y_m]) {
            let theta = (u[0] * v[0] + u[1] * v[1]).clamp(-1.0, 1.0).acos();
            let tangent = f.turn_radius_m * (theta / 2.0).tan();
            if theta > std::f64::consts::PI - 1e-6 || tangent > len + 1e-6 || tangent > leg + 1e-6 {
                problems.push(Problem {
                    part: FlightPart::Turn(top),
                    kind: ProblemKind::TurnTooTight,
                    message: format!(
                        "the {:.0}° turn from the take-off onto the route needs {:.0} m of the \
                         take-off line ({len:.0} m) and of the first leg ({leg:.0} m) at a {:.0} m \
                         turn radius",
                        theta.to_degrees(),
                        tangent,
                        f.turn_radius_m
                    ),
                    at_m: Some([t.x_m, t.y_m]),
                });
            }
        }
    }
    let probes = f.probes(step_of(grid, limits), limits.lateral_margin_m);
    let mut r = check_probes(&probes, grid, limits, &ground_phases(f, grid, limits));
    problems.append(&mut r.problems);
    for p in &problems {
        if let Some(pr) = r.parts.iter_mut().find(|q| q.part == p.part) {
            pr.ok = false;
        }
    }
    r.problems = problems;
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tangent_points_hand_worked() {
        // Circle of radius 100 at the origin, point (200, 0): the tangents touch at
        // ±60° (cos α = r/d = 1/2). Flying anticlockwise, at +60° the velocity is
        // (-sin60, cos60), which points away from (200, 0): that is the exit towards
        // the point only when flying clockwise.
        let c = [0.0, 0.0];
        let exit_ccw = tangent_angle(c, 100.0, 1.0, [200.0, 0.0], true).unwrap();
        assert!((exit_ccw.to_degrees() + 60.0).abs() < 1e-9, "{exit_ccw}");
        let entry_ccw = tangent_angle(c, 100.0, 1.0, [200.0, 0.0], false).unwrap();
        assert!((entry_ccw.to_degrees() - 60.0).abs() < 1e-9);
        assert!(tangent_angle(c, 100.0, 1.0, [50.0, 0.0], true).is_none());
        assert!((sweep_to(0.0, -0.5, 1.0) - (std::f64::consts::TAU - 0.5)).abs() < 1e-12);
        assert!((sweep_to(0.0, -0.5, -1.0) - 0.5).abs() < 1e-12);
    }

    /// The sweep of the one loiter-to-altitude helix of a fixed wing's mission over
    /// flat ground at 500 m: take-off north from home (`c` + (200, -1000)) to 60 m, on
    /// north to the circle's east point `c` + (200, 0), then anticlockwise round `c` at
    /// 200 m radius climbing `climb_m`, and west to `c` + (-1000, 200), whose tangent
    /// exit is the circle's north point, a quarter turn on.
    fn helix_sweep_rad(climb_m: f64) -> f64 {
        use crate::coords::Wgs84;
        use crate::mission::{Aircraft, AltFrame, Home, MissionItem, VehicleKind, cmd};
        use crate::terrain::{ElevationGrid, LocalFrame};
        let frame = LocalFrame::utm_for(Wgs84::new(46.9, -121.8).unwrap()).unwrap();
        let (cx, cy) = frame.to_local(Wgs84::new(46.9, -121.8).unwrap()).unwrap();
        let n = 200;
        let grid = ElevationGrid::new(cx - 3000.0, cy + 3000.0, 30.0, n, n, vec![500.0; n * n]);
        let ll = |dx: f64, dy: f64| frame.to_wgs84(cx + dx, cy + dy).unwrap();
        let home = ll(200.0, -1000.0);
        let mut m = Mission::new(Firmware::Px4, 1);
        m.home = Some(Home::new(home.lat_deg, home.lon_deg, 500.0));
        let item = |command, p: Wgs84, alt: f64, params| {
            MissionItem::nav(command, p.lat_deg, p.lon_deg, alt, AltFrame::Amsl, params)
        };
        let nan = f32::NAN;
        m.items = vec![
            item(
                cmd::NAV_TAKEOFF,
                ll(200.0, -700.0),
                560.0,
                [15.0, 0.0, 0.0, 0.0],
            ),
            item(cmd::NAV_WAYPOINT, ll(200.0, 0.0), 560.0, [0.0; 4]),
            item(
                cmd::NAV_LOITER_TO_ALT,
                ll(0.0, 0.0),
                560.0 + climb_m,
                [1.0, -200.0, 0.0, 0.0],
            ),
            item(
                cmd::NAV_WAYPOINT,
                ll(-1000.0, 200.0),
                560.0 + climb_m,
                [0.0, 0.0, 0.0, nan],
            ),
        ];
        let a = Aircraft::defaults(VehicleKind::FixedWing);
        let s = FlightSettings {
            turn_radius_m: a.turn_radius_m,
            climb_deg: 12.0,
            descent_deg: 12.0,
            rtl_alt_above_home_m: None,
            rtl_loiter_radius_m: 200.0,
        };
        let f = build_flight(&m, &a, &grid, &frame, &s).unwrap();
        let helices: Vec<f64> = f
            .pieces
            .iter()
            .filter_map(|p| match p {
                Piece::Helix { helix, .. } => Some(helix.sweep_rad),
                _ => None,
            })
            .collect();
        assert_eq!(helices.len(), 1, "{:?}", f.pieces);
        helices[0]
    }

    #[test]
    fn a_helix_whose_climb_ends_just_before_its_exit_circles_once_more() {
        // The exit is a quarter turn on: 200 π / 2 = 314.16 m of arc. A climb over 250 m
        // of arc (53.14 m at tan 12° = 0.21256) ends 64 m before it, more than the
        // margin (0.1 x 250 + 5 = 30 m): the helix leaves there, a quarter turn.
        let quarter = std::f64::consts::FRAC_PI_2;
        let t = 12f64.to_radians().tan();
        let sweep = helix_sweep_rad(250.0 * t);
        assert!((sweep - quarter).abs() < 1e-3, "{sweep}");
        // Over 300 m of arc it ends 14 m before the exit, within the margin (35 m): an
        // aircraft climbing a tenth slower misses it, and the model circles once more.
        let sweep = helix_sweep_rad(300.0 * t);
        assert!(
            (sweep - (quarter + std::f64::consts::TAU)).abs() < 1e-3,
            "{sweep}"
        );
        // Over 330 m it ends past the exit, and leaves at the next one, as before.
        let sweep = helix_sweep_rad(330.0 * t);
        assert!(
            (sweep - (quarter + std::f64::consts::TAU)).abs() < 1e-3,
            "{sweep}"
        );
    }

    #[test]
    fn helix_altitude_changes_over_its_climb_length() {
        // r = 100 m, climbing 200 m at 10°: the climb takes 200 / tan 10° = 1134.3 m
        // of arc, 1.805 turns; halfway along it the altitude is 100 m up.
        let change = 200.0 / 10f64.to_radians().tan();
        assert!((change - 1134.256).abs() < 1e-3);
        let h = Helix {
            centre_m: [0.0, 0.0],
            radius_m: 100.0,
            phi0_rad: 0.0,
            sweep_rad: change / 100.0 + 1.0,
            alt0_m: 500.0,
            alt1_m: 700.0,
            change_len_m: change,
            agl: false,
        };
        let (p, alt, dir) = h.at(change / 2.0);
        assert!((alt - 600.0).abs() < 1e-9);
        assert!((p[0].hypot(p[1]) - 100.0).abs() < 1e-9);
        // Anticlockwise: the direction is the radius turned left.
        assert!((dir[0] * p[0] + dir[1] * p[1]).abs() < 1e-9);
        assert!(dir[0] * p[1] - dir[1] * p[0] < 0.0);
        assert_eq!(h.at(h.length_m()).1, 700.0);
        assert!((h.length_m() - (change + 100.0)).abs() < 1e-9);
    }
}
