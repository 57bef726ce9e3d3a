//! Assembling a Mission from checked waypoints, and reading any Mission back into
//! the flight path its autopilot would fly, so the same check applies to both.

use serde::{Deserialize, Serialize};

use super::aircraft::{Aircraft, VehicleKind};
use super::model::{AltFrame, Firmware, Home, Mission, MissionItem, cmd};
use crate::coords::Wgs84;

/// What the aircraft does at the goal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum EndAction {
    /// Land at the goal (NAV_LAND).
    Land,
    /// Circle the goal at the route's final altitude until told otherwise
    /// (NAV_LOITER_UNLIM).
    Loiter,
    /// Return to launch (NAV_RETURN_TO_LAUNCH); the return leg is the autopilot's
    /// own and is not terrain-checked here.
    Rtl,
}

/// A waypoint ready for the mission: position, altitude AMSL, and the terrain under it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeoWaypoint {
    pub pos: Wgs84,
    pub alt_amsl_m: f64,
    pub ground_amsl_m: f64,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BuildError {
    #[error(
        "PX4 does not fly the terrain altitude frame (it rejects it with \
         MAV_MISSION_UNSUPPORTED_FRAME): use the relative or AMSL frame, or ArduPilot"
    )]
    TerrainFrameOnPx4,
    #[error("the mission has no waypoints")]
    Empty,
    #[error("{0}")]
    Unreadable(String),
    #[error(
        "the mission uses relative altitudes but has no home position (a PX4 download holds \
         none): give the home position, or set the planned home in QGroundControl or Mission \
         Planner"
    )]
    NoHome,
}

/// How a mission's items are laid out, for building and for reading back.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BuildSpec {
    pub firmware: Firmware,
    pub aircraft: Aircraft,
    pub frame: AltFrame,
    pub end: EndAction,
    /// Radius of the loiter circle at the goal (positive: clockwise).
    pub loiter_radius_m: f64,
}

/// NAV_WAYPOINT's params: no hold, the aircraft's acceptance radius, pass through the
/// waypoint (no orbit), the autopilot's own yaw.
pub(crate) fn waypoint_params(a: &Aircraft) -> [f32; 4] {
    [0.0, a.acceptance_radius_m as f32, 0.0, f32::NAN]
}

/// Default loiter radius: a fixed wing circles at 1.5 times its turn radius (at
/// least 50 m), a multirotor holds position.
pub fn default_loiter_radius_m(a: &Aircraft) -> f64 {
    match a.kind {
        VehicleKind::FixedWing => (1.5 * a.turn_radius_m).max(50.0),
        VehicleKind::Multirotor => 0.0,
    }
}

/// The mission: home at the start, a takeoff straight up to the first waypoint's
/// altitude, a speed change to cruise, the waypoints after the first, and the end
/// action at the last. `wps[0]` is the top of the takeoff climb above home.
pub fn build_mission(
    home: Home,
    wps: &[GeoWaypoint],
    spec: &BuildSpec,
) -> Result<Mission, BuildError> {
    if spec.frame == AltFrame::Terrain && spec.firmware == Firmware::Px4 {
        return Err(BuildError::TerrainFrameOnPx4);
    }
    let Some((first, rest)) = wps.split_first() else {
        return Err(BuildError::Empty);
    };
    if rest.is_empty() {
        return Err(BuildError::Empty);
    }
    let alt_in_frame = |w: &GeoWaypoint| match spec.frame {
        AltFrame::Amsl => w.alt_amsl_m,
        AltFrame::Relative => w.alt_amsl_m - home.alt_amsl_m,
        AltFrame::Terrain => w.alt_amsl_m - w.ground_amsl_m,
    };
    let a = &spec.aircraft;
    let mut m = Mission::new(spec.firmware, a.kind.mav_type());
    m.home = Some(home);
    m.cruise_speed_m_s = a.cruise_speed_m_s;
    m.hover_speed_m_s = match a.kind {
        VehicleKind::Multirotor => a.cruise_speed_m_s,
        VehicleKind::FixedWing => 5.0,
    };
    // NAV_TAKEOFF: param1 is the minimum pitch for fixed wings; yaw (param4) unset.
    let pitch = if a.kind == VehicleKind::FixedWing {
        15.0
    } else {
        0.0
    };
    m.items.push(MissionItem::nav(
        cmd::NAV_TAKEOFF,
        first.pos.lat_deg,
        first.pos.lon_deg,
        alt_in_frame(first),
        spec.frame,
        [pitch, 0.0, 0.0, f32::NAN],
    ));
    // DO_CHANGE_SPEED: param1 speed type (0 airspeed, 1 ground speed), param2 m/s,
    // param3 throttle (-1 = no change).
    let speed_type = if a.kind == VehicleKind::FixedWing {
        0.0
    } else {
        1.0
    };
    m.items.push(MissionItem::command_only(
        cmd::DO_CHANGE_SPEED,
        [speed_type, a.cruise_speed_m_s as f32, -1.0, 0.0],
    ));
    let (last, middle) = rest.split_last().expect("rest is not empty");
    for w in middle {
        m.items.push(MissionItem::nav(
            cmd::NAV_WAYPOINT,
            w.pos.lat_deg,
            w.pos.lon_deg,
            alt_in_frame(w),
            spec.frame,
            waypoint_params(a),
        ));
    }
    let wp = |c: u16, params: [f32; 4]| {
        MissionItem::nav(
            c,
            last.pos.lat_deg,
            last.pos.lon_deg,
            alt_in_frame(last),
            spec.frame,
            params,
        )
    };
    match spec.end {
        EndAction::Loiter => {
            m.items.push(wp(
                cmd::NAV_LOITER_UNLIM,
                [0.0, 0.0, spec.loiter_radius_m as f32, f32::NAN],
            ));
        }
        EndAction::Land => {
            m.items.push(wp(cmd::NAV_WAYPOINT, waypoint_params(a)));
            let mut land = wp(cmd::NAV_LAND, [0.0, 0.0, 0.0, f32::NAN]);
            land.alt_m = match spec.frame {
                AltFrame::Amsl => last.ground_amsl_m as f32,
                AltFrame::Relative => (last.ground_amsl_m - home.alt_amsl_m) as f32,
                AltFrame::Terrain => 0.0,
            };
            m.items.push(land);
        }
        EndAction::Rtl => {
            m.items.push(wp(cmd::NAV_WAYPOINT, waypoint_params(a)));
            m.items.push(MissionItem::command_only(
                cmd::NAV_RETURN_TO_LAUNCH,
                [0.0; 4],
            ));
            m.items.last_mut().expect("just pushed").frame = super::frame::GLOBAL_RELATIVE_ALT_INT;
        }
    }
    Ok(m)
}

/// Shrink each NAV_WAYPOINT's acceptance radius (param2) to under half the shorter
/// leg beside it, as the mission check requires: the autopilot counts a waypoint
/// reached that far before it, and a short leg (a take-off line, a leg between two
/// close waypoints) would otherwise be cut off the path checked. Neighbours are the
/// positional items before and after; an item at 0,0 (a take-off at home) has no leg.
pub fn fit_acceptance_radii(m: &mut Mission) {
    let pos: Vec<Option<crate::coords::Wgs84>> = m
        .items
        .iter()
        .map(|it| {
            (it.is_positional() && (it.lat_e7 != 0 || it.lon_e7 != 0))
                .then(|| crate::coords::Wgs84::new(it.lat_deg(), it.lon_deg()).ok())
                .flatten()
        })
        .collect();
    for k in 0..m.items.len() {
        let it = &m.items[k];
        let r = f64::from(it.params[1]);
        if it.command != cmd::NAV_WAYPOINT || r.is_nan() || r <= 0.0 {
            continue;
        }
        let Some(here) = pos[k] else { continue };
        let prev = pos[..k].iter().rev().flatten().next();
        let next = pos[k + 1..].iter().flatten().next();
        let shortest = [prev, next]
            .into_iter()
            .flatten()
            .map(|p| here.geodesic_distance_m(p))
            .filter(|d| *d > 0.0)
            .fold(f64::INFINITY, f64::min);
        // 0.45, not 0.5: the check measures legs in the local metric frame, whose
        // scale differs from the geodesic by a fraction of a percent.
        let fit = 0.45 * shortest;
        if r > fit {
            m.items[k].params[1] = fit as f32;
        }
    }
}

/// The circle an aircraft flies for a loiter item of radius `param_radius_m` (sign is
/// the direction): a fixed wing cannot hold still, so with no radius it circles at
/// least at its own turn radius; a multirotor with radius 0 holds position (None).
pub fn loiter_radius_flown_m(a: &Aircraft, param_radius_m: f64) -> Option<f64> {
    let r = param_radius_m.abs();
    let r = if a.kind == VehicleKind::FixedWing {
        r.max(a.turn_radius_m)
    } else {
        r
    };
    (r > 0.0).then_some(r)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mission::frame;

    #[test]
    fn acceptance_radii_fit_under_half_the_shorter_leg() {
        // Three waypoints on a meridian, 0.001° (about 111 m) then 0.01° apart, each
        // asking 200 m: the middle one's shorter leg is the first, so it gets 0.45 of
        // that leg's length; the last has only that 0.01° leg; a radius of 0 (the
        // autopilot's default) stays.
        let mut m = Mission::new(
            crate::mission::Firmware::Px4,
            crate::mission::mav_type::QUADROTOR,
        );
        for (lat, r) in [
            (46.0, 200.0),
            (46.001, 200.0),
            (46.011, 200.0),
            (46.012, 0.0),
        ] {
            m.items.push(MissionItem::nav(
                cmd::NAV_WAYPOINT,
                lat,
                -121.0,
                100.0,
                AltFrame::Relative,
                [0.0, r, 0.0, f32::NAN],
            ));
        }
        fit_acceptance_radii(&mut m);
        let p = |lat: f64| crate::coords::Wgs84::new(lat, -121.0).unwrap();
        let short = p(46.0).geodesic_distance_m(&p(46.001));
        assert!((f64::from(m.items[0].params[1]) - 0.45 * short).abs() < 0.01);
        assert!((f64::from(m.items[1].params[1]) - 0.45 * short).abs() < 0.01);
        let last = p(46.011).geodesic_distance_m(&p(46.012));
        assert!((f64::from(m.items[2].params[1]) - 0.45 * last).abs() < 0.01);
        assert_eq!(m.items[3].params[1], 0.0);
    }

    fn wp(lat: f64, lon: f64, alt: f64, ground: f64) -> GeoWaypoint {
        GeoWaypoint {
            pos: Wgs84::new(lat, lon).unwrap(),
            alt_amsl_m: alt,
            ground_amsl_m: ground,
        }
    }

    fn spec(fw: Firmware, fr: AltFrame, end: EndAction) -> BuildSpec {
        let a = Aircraft::defaults(VehicleKind::FixedWing);
        BuildSpec {
            firmware: fw,
            aircraft: a,
            frame: fr,
            end,
            loiter_radius_m: 80.0,
        }
    }

    #[test]
    fn px4_refuses_the_terrain_frame() {
        let home = Home::new(46.9, -121.9, 700.0);
        let w = [
            wp(46.9, -121.9, 800.0, 700.0),
            wp(46.95, -121.8, 1500.0, 900.0),
        ];
        assert_eq!(
            build_mission(
                home,
                &w,
                &spec(Firmware::Px4, AltFrame::Terrain, EndAction::Loiter)
            ),
            Err(BuildError::TerrainFrameOnPx4)
        );
        assert!(
            build_mission(
                home,
                &w,
                &spec(Firmware::ArduPilot, AltFrame::Terrain, EndAction::Loiter)
            )
            .is_ok()
        );
    }

    #[test]
    fn altitudes_in_each_frame_and_the_layout() {
        let home = Home::new(46.9, -121.9, 700.0);
        let w = [
            wp(46.9, -121.9, 800.0, 700.0),
            wp(46.92, -121.85, 1200.0, 1000.0),
            wp(46.95, -121.8, 1500.0, 900.0),
        ];
        let m = build_mission(
            home,
            &w,
            &spec(Firmware::Px4, AltFrame::Relative, EndAction::Loiter),
        )
        .unwrap();
        let cmds: Vec<u16> = m.items.iter().map(|i| i.command).collect();
        assert_eq!(
            cmds,
            [
                cmd::NAV_TAKEOFF,
                cmd::DO_CHANGE_SPEED,
                cmd::NAV_WAYPOINT,
                cmd::NAV_LOITER_UNLIM
            ]
        );
        assert_eq!(m.items[0].alt_m, 100.0); // 800 AMSL over a 700 m home
        assert_eq!(m.items[2].alt_m, 500.0);
        assert_eq!(m.items[3].alt_m, 800.0);
        assert_eq!(m.items[3].params[2], 80.0);
        assert_eq!(m.items[2].frame, frame::GLOBAL_RELATIVE_ALT_INT);
        let m = build_mission(
            home,
            &w,
            &spec(Firmware::ArduPilot, AltFrame::Terrain, EndAction::Land),
        )
        .unwrap();
        assert_eq!(m.items[2].alt_m, 200.0); // 1200 over 1000 m ground
        assert_eq!(m.items.last().unwrap().command, cmd::NAV_LAND);
        let m = build_mission(
            home,
            &w,
            &spec(Firmware::ArduPilot, AltFrame::Amsl, EndAction::Rtl),
        )
        .unwrap();
        assert_eq!(m.items[2].alt_m, 1200.0);
        assert_eq!(m.items.last().unwrap().command, cmd::NAV_RETURN_TO_LAUNCH);
    }
}
