//! The mission as the autopilot holds it: items with MAV_CMD, MAV_FRAME, params and
//! position, plus the planned home kept apart from the items.
//!
//! Positions are stored as 1e-7 degree integers, exactly what MISSION_ITEM_INT and the
//! file formats carry, so a round trip through any of them loses nothing.

use serde::{Deserialize, Serialize};

/// MAV_CMD numbers the tool itself understands. Any other command is carried through.
pub mod cmd {
    pub const NAV_WAYPOINT: u16 = 16;
    pub const NAV_LOITER_UNLIM: u16 = 17;
    pub const NAV_LOITER_TURNS: u16 = 18;
    pub const NAV_LOITER_TIME: u16 = 19;
    pub const NAV_RETURN_TO_LAUNCH: u16 = 20;
    pub const NAV_LAND: u16 = 21;
    pub const NAV_TAKEOFF: u16 = 22;
    pub const NAV_LOITER_TO_ALT: u16 = 31;
    pub const NAV_VTOL_TAKEOFF: u16 = 84;
    pub const NAV_VTOL_LAND: u16 = 85;
    pub const DO_JUMP: u16 = 177;
    pub const DO_CHANGE_SPEED: u16 = 178;

    /// NAV commands (below 95 in MAVLink's numbering) move the vehicle; DO_ and
    /// CONDITION_ commands do not.
    pub fn is_nav(command: u16) -> bool {
        command < 95
    }

    /// Whether the command's x/y fields are a position the vehicle flies to.
    pub fn has_position(command: u16) -> bool {
        is_nav(command) && command != NAV_RETURN_TO_LAUNCH
    }
}

/// MAV_FRAME numbers.
pub mod frame {
    pub const GLOBAL: u8 = 0;
    pub const MISSION: u8 = 2;
    pub const GLOBAL_RELATIVE_ALT: u8 = 3;
    pub const GLOBAL_INT: u8 = 5;
    pub const GLOBAL_RELATIVE_ALT_INT: u8 = 6;
    pub const GLOBAL_TERRAIN_ALT: u8 = 10;
    pub const GLOBAL_TERRAIN_ALT_INT: u8 = 11;
}

/// What an item's altitude is measured from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AltFrame {
    /// Metres above mean sea level (`MAV_FRAME_GLOBAL[_INT]`).
    Amsl,
    /// Metres above the home position (`MAV_FRAME_GLOBAL_RELATIVE_ALT[_INT]`).
    Relative,
    /// Metres above the terrain under the vehicle (`MAV_FRAME_GLOBAL_TERRAIN_ALT[_INT]`).
    Terrain,
}

impl AltFrame {
    /// The altitude frame of a MAV_FRAME number; None for frames without a global altitude.
    pub fn from_mav_frame(f: u8) -> Option<AltFrame> {
        match f {
            frame::GLOBAL | frame::GLOBAL_INT => Some(AltFrame::Amsl),
            frame::GLOBAL_RELATIVE_ALT | frame::GLOBAL_RELATIVE_ALT_INT => Some(AltFrame::Relative),
            frame::GLOBAL_TERRAIN_ALT | frame::GLOBAL_TERRAIN_ALT_INT => Some(AltFrame::Terrain),
            _ => None,
        }
    }

    /// The MAV_FRAME the tool writes for this altitude frame (the _INT variant, as
    /// MISSION_ITEM_INT expects).
    pub fn mav_frame_int(self) -> u8 {
        match self {
            AltFrame::Amsl => frame::GLOBAL_INT,
            AltFrame::Relative => frame::GLOBAL_RELATIVE_ALT_INT,
            AltFrame::Terrain => frame::GLOBAL_TERRAIN_ALT_INT,
        }
    }

    /// The plain (non-_INT) MAV_FRAME, as Mission Planner writes in .waypoints files.
    pub fn mav_frame_plain(self) -> u8 {
        match self {
            AltFrame::Amsl => frame::GLOBAL,
            AltFrame::Relative => frame::GLOBAL_RELATIVE_ALT,
            AltFrame::Terrain => frame::GLOBAL_TERRAIN_ALT,
        }
    }
}

/// Frames that mean the same thing on the wire: the _INT variants only say how x/y
/// are encoded. Autopilots read back the plain numbers (6 -> 3, 11 -> 10).
pub fn same_frame(a: u8, b: u8) -> bool {
    fn plain(f: u8) -> u8 {
        match f {
            frame::GLOBAL_INT => frame::GLOBAL,
            frame::GLOBAL_RELATIVE_ALT_INT => frame::GLOBAL_RELATIVE_ALT,
            frame::GLOBAL_TERRAIN_ALT_INT => frame::GLOBAL_TERRAIN_ALT,
            other => other,
        }
    }
    plain(a) == plain(b)
}

/// The autopilot family: their mission conventions differ (home at seq 0 or not).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Firmware {
    Px4,
    #[value(name = "ardupilot")]
    ArduPilot,
}

impl Firmware {
    /// MAV_AUTOPILOT number, as QGC's `firmwareType` and HEARTBEAT.autopilot carry it.
    pub fn mav_autopilot(self) -> u8 {
        match self {
            Firmware::ArduPilot => 3,
            Firmware::Px4 => 12,
        }
    }

    pub fn from_mav_autopilot(n: u8) -> Option<Firmware> {
        match n {
            3 => Some(Firmware::ArduPilot),
            12 => Some(Firmware::Px4),
            _ => None,
        }
    }

    /// Whether the vehicle keeps its home position as mission item 0.
    pub fn home_is_item_zero(self) -> bool {
        matches!(self, Firmware::ArduPilot)
    }
}

/// MAV_TYPE numbers for the vehicles the tool plans for.
pub mod mav_type {
    pub const GENERIC: u8 = 0;
    pub const FIXED_WING: u8 = 1;
    pub const QUADROTOR: u8 = 2;
}

/// One mission item, as MISSION_ITEM_INT carries it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MissionItem {
    /// MAV_CMD.
    pub command: u16,
    /// MAV_FRAME (raw, so frames the tool does not know are carried through).
    pub frame: u8,
    /// param1..param4; NaN means "unused / keep current", as MAVLink defines.
    pub params: [f32; 4],
    /// x: latitude in 1e-7 degrees (or a raw integer for non-positional commands).
    pub lat_e7: i32,
    /// y: longitude in 1e-7 degrees.
    pub lon_e7: i32,
    /// z: altitude in metres in the item's frame (or the command's param7).
    pub alt_m: f32,
    pub autocontinue: bool,
}

impl MissionItem {
    /// A positional NAV command at a WGS84 position and altitude in `alt_frame`.
    pub fn nav(
        command: u16,
        lat_deg: f64,
        lon_deg: f64,
        alt_m: f64,
        alt_frame: AltFrame,
        params: [f32; 4],
    ) -> Self {
        MissionItem {
            command,
            frame: alt_frame.mav_frame_int(),
            params,
            lat_e7: deg_to_e7(lat_deg),
            lon_e7: deg_to_e7(lon_deg),
            alt_m: alt_m as f32,
            autocontinue: true,
        }
    }

    /// A command without a position (DO_/CONDITION_), in MAV_FRAME_MISSION.
    pub fn command_only(command: u16, params: [f32; 4]) -> Self {
        MissionItem {
            command,
            frame: frame::MISSION,
            params,
            lat_e7: 0,
            lon_e7: 0,
            alt_m: 0.0,
            autocontinue: true,
        }
    }

    pub fn lat_deg(&self) -> f64 {
        e7_to_deg(self.lat_e7)
    }

    pub fn lon_deg(&self) -> f64 {
        e7_to_deg(self.lon_e7)
    }

    /// The altitude frame, when the item's frame is a global one.
    pub fn alt_frame(&self) -> Option<AltFrame> {
        AltFrame::from_mav_frame(self.frame)
    }

    /// Whether the item is a position the vehicle flies to (lat/lon meaningful).
    pub fn is_positional(&self) -> bool {
        cmd::has_position(self.command) && self.alt_frame().is_some()
    }
}

/// The planned home position: where the vehicle takes off, with its altitude AMSL.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Home {
    pub lat_e7: i32,
    pub lon_e7: i32,
    pub alt_amsl_m: f64,
}

impl Home {
    pub fn new(lat_deg: f64, lon_deg: f64, alt_amsl_m: f64) -> Self {
        Home {
            lat_e7: deg_to_e7(lat_deg),
            lon_e7: deg_to_e7(lon_deg),
            alt_amsl_m,
        }
    }
    pub fn lat_deg(&self) -> f64 {
        e7_to_deg(self.lat_e7)
    }
    pub fn lon_deg(&self) -> f64 {
        e7_to_deg(self.lon_e7)
    }
}

/// A whole mission: the items to fly (never the home), the planned home, and the
/// vehicle it is for.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Mission {
    pub items: Vec<MissionItem>,
    pub home: Option<Home>,
    pub firmware: Firmware,
    /// MAV_TYPE.
    pub vehicle_type: u8,
    pub cruise_speed_m_s: f64,
    pub hover_speed_m_s: f64,
    /// The geofence the vehicle keeps beside the mission (empty when none).
    #[serde(default)]
    pub fence: crate::mission::fence::Geofence,
    /// Rally points: where RTL goes instead of straight home (none when empty).
    #[serde(default)]
    pub rally: Vec<crate::mission::fence::RallyPoint>,
}

impl Mission {
    pub fn new(firmware: Firmware, vehicle_type: u8) -> Self {
        Mission {
            items: Vec::new(),
            home: None,
            firmware,
            vehicle_type,
            cruise_speed_m_s: 15.0,
            hover_speed_m_s: 5.0,
            fence: Default::default(),
            rally: Vec::new(),
        }
    }

    /// The same mission for `firmware`, DO_JUMP targets renumbered (see
    /// [`Mission::set_firmware`]). Every place where a mission meets a vehicle's
    /// firmware (an upload, a file written for the other autopilot) goes through this.
    pub fn for_firmware(&self, firmware: Firmware) -> Mission {
        let mut m = self.clone();
        m.set_firmware(firmware);
        m
    }

    /// Make this mission `firmware`'s, moving DO_JUMP targets with the numbering.
    ///
    /// The model holds DO_JUMP targets (param1) as the mission's own vehicle numbers
    /// its items: on PX4 the first item is seq 0, on ArduPilot seq 1 (home is seq 0).
    /// So a jump to "the second item" is 1 on PX4 and 2 on ArduPilot, and changing the
    /// firmware without moving the targets would make the vehicle jump to the item
    /// before the one planned. Only targets that name an item move: anything below the
    /// first item's number (negative, or ArduPilot's home) is left as it is, and so are
    /// non-integer targets, which no vehicle accepts anyway.
    pub fn set_firmware(&mut self, firmware: Firmware) {
        let first_seq = |f: Firmware| i32::from(f.home_is_item_zero());
        let from = self.firmware;
        let delta = first_seq(firmware) - first_seq(from);
        self.firmware = firmware;
        if delta == 0 {
            return;
        }
        let first = first_seq(from) as f32;
        for it in &mut self.items {
            let target = it.params[0];
            if it.command == cmd::DO_JUMP && target.fract() == 0.0 && target >= first {
                it.params[0] = target + delta as f32;
            }
        }
    }

    /// The items as the vehicle numbers them: on ArduPilot seq 0 is the home position
    /// (a placeholder the autopilot overwrites with its own home), on PX4 there is none.
    pub fn to_wire_items(&self) -> Vec<MissionItem> {
        let mut out = Vec::with_capacity(self.items.len() + 1);
        if self.firmware.home_is_item_zero() {
            let home = self.home.unwrap_or(Home {
                lat_e7: 0,
                lon_e7: 0,
                alt_amsl_m: 0.0,
            });
            out.push(MissionItem {
                command: cmd::NAV_WAYPOINT,
                frame: frame::GLOBAL_INT,
                params: [0.0; 4],
                lat_e7: home.lat_e7,
                lon_e7: home.lon_e7,
                alt_m: home.alt_amsl_m as f32,
                autocontinue: true,
            });
        }
        out.extend_from_slice(&self.items);
        out
    }

    /// Split items as a vehicle numbers them back into home and items. On ArduPilot
    /// item 0 is home; a home of 0, 0 (no GPS lock yet) is no home.
    pub fn from_wire_items(firmware: Firmware, vehicle_type: u8, wire: &[MissionItem]) -> Self {
        let mut m = Mission::new(firmware, vehicle_type);
        let rest = if firmware.home_is_item_zero() && !wire.is_empty() {
            let h = wire[0];
            if h.lat_e7 != 0 || h.lon_e7 != 0 {
                m.home = Some(Home {
                    lat_e7: h.lat_e7,
                    lon_e7: h.lon_e7,
                    alt_amsl_m: f32_to_f64_shortest(h.alt_m),
                });
            }
            &wire[1..]
        } else {
            wire
        };
        m.items = rest.to_vec();
        m
    }
}

/// The f64 a person means by an f32: the shortest decimal that reads back as the same
/// f32 (584.09, not 584.0900268554688, for a home altitude carried as float32).
pub fn f32_to_f64_shortest(v: f32) -> f64 {
    if !v.is_finite() {
        return v as f64;
    }
    v.to_string().parse().unwrap_or(v as f64)
}

/// Degrees to 1e-7 degree integers, rounded to nearest.
pub fn deg_to_e7(deg: f64) -> i32 {
    (deg * 1e7).round() as i32
}

pub fn e7_to_deg(e7: i32) -> f64 {
    e7 as f64 * 1e-7
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Mission {
        let mut m = Mission::new(Firmware::ArduPilot, mav_type::FIXED_WING);
        m.home = Some(Home::new(46.9, -121.9, 700.0));
        m.items.push(MissionItem::nav(
            cmd::NAV_TAKEOFF,
            46.9,
            -121.9,
            60.0,
            AltFrame::Relative,
            [0.0; 4],
        ));
        m.items.push(MissionItem::nav(
            cmd::NAV_WAYPOINT,
            46.91,
            -121.85,
            300.0,
            AltFrame::Relative,
            [0.0; 4],
        ));
        m
    }

    #[test]
    fn ardupilot_puts_home_at_seq_zero_and_px4_does_not() {
        let m = sample();
        let wire = m.to_wire_items();
        assert_eq!(wire.len(), 3);
        assert_eq!(wire[0].lat_e7, 469_000_000);
        assert_eq!(wire[0].frame, frame::GLOBAL_INT);
        assert_eq!(wire[0].alt_m, 700.0);
        let back = Mission::from_wire_items(Firmware::ArduPilot, mav_type::FIXED_WING, &wire);
        assert_eq!(back.items, m.items);
        assert_eq!(back.home.unwrap().lat_e7, 469_000_000);

        let mut p = m.clone();
        p.firmware = Firmware::Px4;
        let wire = p.to_wire_items();
        assert_eq!(wire.len(), 2);
        assert_eq!(wire[0].command, cmd::NAV_TAKEOFF);
        let back = Mission::from_wire_items(Firmware::Px4, mav_type::FIXED_WING, &wire);
        assert_eq!(back.items, p.items);
        assert_eq!(back.home, None);
    }

    #[test]
    fn do_jump_targets_name_the_same_item_on_either_firmware() {
        // PX4 numbering: takeoff 0, waypoint 1, waypoint 2, DO_JUMP 3 back to the
        // first waypoint (1). ArduPilot puts home at 0, so the same waypoint is 2.
        let mut px4 = sample();
        px4.firmware = Firmware::Px4;
        px4.items.push(MissionItem::nav(
            cmd::NAV_WAYPOINT,
            46.92,
            -121.8,
            300.0,
            AltFrame::Relative,
            [0.0; 4],
        ));
        px4.items.push(MissionItem::command_only(
            cmd::DO_JUMP,
            [1.0, 2.0, 0.0, 0.0],
        ));
        px4.items.push(MissionItem::command_only(
            cmd::DO_JUMP,
            [-1.0, 2.0, 0.0, 0.0],
        ));
        let ap = px4.for_firmware(Firmware::ArduPilot);
        assert_eq!(ap.firmware, Firmware::ArduPilot);
        assert_eq!(ap.items[3].params, [2.0, 2.0, 0.0, 0.0]);
        assert_eq!(ap.items[4].params[0], -1.0, "not an item: left alone");
        // On the wire the jump's target is the seq of the waypoint it names.
        let target = |m: &Mission| m.to_wire_items()[m.items[3].params[0] as usize];
        assert_eq!(target(&ap), target(&px4));
        assert_eq!(target(&ap).lat_e7, 469_100_000);
        // Same firmware: nothing moves; and back again is where it started.
        assert_eq!(ap.for_firmware(Firmware::ArduPilot), ap);
        assert_eq!(ap.for_firmware(Firmware::Px4), px4);
    }

    #[test]
    fn home_before_gps_lock_reads_as_no_home() {
        let mut wire = sample().to_wire_items();
        wire[0].lat_e7 = 0;
        wire[0].lon_e7 = 0;
        let back = Mission::from_wire_items(Firmware::ArduPilot, mav_type::FIXED_WING, &wire);
        assert_eq!(back.home, None);
        assert_eq!(back.items.len(), 2);
    }

    #[test]
    fn frames_compare_modulo_int_variants() {
        assert!(same_frame(
            frame::GLOBAL_RELATIVE_ALT_INT,
            frame::GLOBAL_RELATIVE_ALT
        ));
        assert!(same_frame(
            frame::GLOBAL_TERRAIN_ALT_INT,
            frame::GLOBAL_TERRAIN_ALT
        ));
        assert!(!same_frame(frame::GLOBAL_INT, frame::GLOBAL_RELATIVE_ALT));
    }

    #[test]
    fn float32_altitudes_widen_to_what_was_written() {
        assert_eq!(f32_to_f64_shortest(584.09), 584.09);
        assert_eq!(f32_to_f64_shortest(-0.5), -0.5);
        assert!(f32_to_f64_shortest(f32::NAN).is_nan());
    }

    #[test]
    fn e7_rounding_is_to_nearest() {
        assert_eq!(deg_to_e7(46.85250004), 468_525_000);
        assert_eq!(deg_to_e7(-121.76080006), -1_217_608_001);
    }
}
