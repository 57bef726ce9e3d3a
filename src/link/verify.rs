//! Compare what was uploaded with what the vehicle reads back.
//!
//! Autopilots do not store items verbatim, so a byte comparison would call every
//! ArduPilot upload a failure. The comparison knows what each autopilot changes on
//! purpose and reports those as *normalized*, not as differences:
//!
//! * frames are compared modulo the _INT variants (6 reads back as 3), and only for
//!   NAV commands (ArduPilot reads DO_ commands back in frame 0);
//! * lat/lon to 1e-7 degree, altitude within 1 cm (ArduPilot stores centimetres),
//!   params within float tolerance;
//! * ArduPilot turns NaN params into 0; Copter drops NAV_WAYPOINT param2/param3, Plane
//!   drops param1;
//! * ArduPilot's item 0 is its own home, which the vehicle overwrites;
//! * PX4 (`format_mavlink_mission_item` in its mavlink_mission.cpp) keeps only the
//!   params it uses for each positional NAV command and reads the others back as 0
//!   (NAV_TAKEOFF keeps none but yaw, so a minimum pitch in param1 reads back 0;
//!   NAV_WAYPOINT drops the pass radius, NAV_LAND the abort altitude, the loiters
//!   param1/param2 or param3 they do not use); it stores yaw in radians wrapped to
//!   [0, 2 pi), so -90 reads back as 270; LOITER_TIME's heading-required and
//!   exit-crosstrack params and LOITER_TO_ALT's are flags read back as 0 or 1.
//!
//! Fence and rally lists ([`compare_list`]) have no home item. Their items use only
//! param1 (vertex count or radius) and the position; ArduPilot reads fence items back
//! in frame 0 with altitude 0, and stores a rally point's altitude in whole metres
//! (an int16: `MissionItemProtocol_Rally`), so 123.7 reads back 123.

use serde::Serialize;

use super::protocol::MissionList;
use crate::mission::model::same_frame;
use crate::mission::{Firmware, MissionItem, cmd, frame, mav_type};

/// One field of one item that the vehicle holds differently.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Difference {
    /// Item number as the vehicle numbers it (ArduPilot: 0 is home).
    pub seq: usize,
    pub field: String,
    pub sent: String,
    pub read_back: String,
}

/// A field the autopilot changed in a known, harmless way.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Normalized {
    pub seq: usize,
    pub field: String,
    pub sent: String,
    pub read_back: String,
    pub why: String,
}

/// The result of comparing an upload with its read-back.
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct VerifyReport {
    pub differences: Vec<Difference>,
    pub normalized: Vec<Normalized>,
}

impl VerifyReport {
    pub fn verified(&self) -> bool {
        self.differences.is_empty()
    }

    /// One line per difference, for the error message.
    pub fn describe(&self) -> String {
        self.differences
            .iter()
            .map(|d| {
                format!(
                    "item {}: {} sent {} read back {}",
                    d.seq, d.field, d.sent, d.read_back
                )
            })
            .collect::<Vec<_>>()
            .join("\n")
    }
}

const ALT_TOLERANCE_M: f32 = 0.0105;

fn params_close(a: f32, b: f32) -> bool {
    (a.is_nan() && b.is_nan()) || (a - b).abs() <= 1e-4 * a.abs().max(1.0)
}

/// What PX4 keeps of one param of a positional NAV command.
#[derive(Clone, Copy, PartialEq)]
enum Px4Param {
    Kept,
    /// Not stored: reads back 0.
    Dropped,
    /// Yaw in degrees, stored in radians wrapped to [0, 2 pi).
    Yaw,
    /// Stored as a flag: reads back 1 when the value sent was positive, else 0.
    Flag,
}

/// PX4's storage of params 1-4 for the positional NAV commands it accepts (its
/// `format_mavlink_mission_item`); None for commands it keeps verbatim (frame
/// MISSION) or does not accept.
fn px4_params(command: u16) -> Option<[Px4Param; 4]> {
    use Px4Param::*;
    Some(match command {
        cmd::NAV_WAYPOINT => [Kept, Kept, Dropped, Yaw],
        cmd::NAV_LOITER_UNLIM => [Dropped, Dropped, Kept, Yaw],
        cmd::NAV_LOITER_TIME => [Kept, Flag, Kept, Flag],
        cmd::NAV_LAND => [Dropped, Kept, Dropped, Yaw],
        cmd::NAV_TAKEOFF => [Dropped, Dropped, Dropped, Yaw],
        cmd::NAV_LOITER_TO_ALT => [Flag, Kept, Dropped, Flag],
        cmd::NAV_VTOL_TAKEOFF | cmd::NAV_VTOL_LAND => [Dropped, Dropped, Dropped, Yaw],
        _ => return None,
    })
}

const PX4_DROPPED: [&str; 4] = [
    "PX4 does not store param1 of this command (reads back 0)",
    "PX4 does not store param2 of this command (reads back 0)",
    "PX4 does not store param3 of this command (reads back 0)",
    "PX4 does not store param4 of this command (reads back 0)",
];

/// Why PX4 may have changed `param` of `sent` to `got`.
fn px4_normalization(sent: &MissionItem, param: usize, got: f32) -> Option<&'static str> {
    if sent.frame == frame::MISSION {
        return None;
    }
    let a = sent.params[param];
    match px4_params(sent.command)?[param] {
        Px4Param::Kept => None,
        Px4Param::Dropped => (got == 0.0).then_some(PX4_DROPPED[param]),
        Px4Param::Yaw => {
            let wrapped = a.rem_euclid(360.0);
            let close = params_close(wrapped, got)
                || params_close(wrapped - 360.0, got)
                || params_close(wrapped + 360.0, got);
            (a.is_finite() && close).then_some("PX4 stores yaw wrapped to [0, 360) degrees")
        }
        Px4Param::Flag => {
            let flag = if a > 0.0 { 1.0 } else { 0.0 };
            (got == flag).then_some("PX4 stores this param as a flag (0 or 1)")
        }
    }
}

/// Why the autopilot may legitimately have changed `param` (0-based) of `sent` to
/// `got`, or None when it may not.
fn known_normalization(
    list: MissionList,
    firmware: Firmware,
    vehicle_type: u8,
    sent: &MissionItem,
    param: usize,
    got: f32,
) -> Option<&'static str> {
    if list != MissionList::Mission {
        // Fence and rally items use param1 only (vertex count or radius).
        return (param > 0 && got == 0.0)
            .then_some("fence and rally items use param1 only; the others are stored as 0");
    }
    if firmware == Firmware::Px4 {
        return px4_normalization(sent, param, got);
    }
    if got != 0.0 {
        return None;
    }
    let plane = vehicle_type == mav_type::FIXED_WING;
    if sent.command == cmd::NAV_WAYPOINT {
        if plane && param == 0 {
            return Some("ArduPlane ignores NAV_WAYPOINT param1 (hold time)");
        }
        if !plane && (param == 1 || param == 2) {
            return Some("ArduCopter ignores NAV_WAYPOINT param2/param3 (acceptance/pass radius)");
        }
    }
    if sent.params[param].is_nan() {
        return Some("ArduPilot stores NaN (unused) params as 0");
    }
    None
}

/// Compare a mission upload with its read-back, both numbered as the vehicle numbers
/// them.
pub fn compare(
    firmware: Firmware,
    vehicle_type: u8,
    sent: &[MissionItem],
    read_back: &[MissionItem],
) -> VerifyReport {
    compare_list(
        MissionList::Mission,
        firmware,
        vehicle_type,
        sent,
        read_back,
    )
}

/// Compare an upload of `list` with its read-back.
pub fn compare_list(
    list: MissionList,
    firmware: Firmware,
    vehicle_type: u8,
    sent: &[MissionItem],
    read_back: &[MissionItem],
) -> VerifyReport {
    let mut r = VerifyReport::default();
    if sent.len() != read_back.len() {
        r.differences.push(Difference {
            seq: sent.len().min(read_back.len()),
            field: "item count".into(),
            sent: sent.len().to_string(),
            read_back: read_back.len().to_string(),
        });
    }
    let mission = list == MissionList::Mission;
    for (seq, (s, g)) in sent.iter().zip(read_back).enumerate() {
        if mission && seq == 0 && firmware.home_is_item_zero() {
            let moved = s.lat_e7 != g.lat_e7
                || s.lon_e7 != g.lon_e7
                || (s.alt_m - g.alt_m).abs() > ALT_TOLERANCE_M;
            if moved {
                r.normalized.push(Normalized {
                    seq,
                    field: "home".into(),
                    sent: format!("{} {} {}", s.lat_e7, s.lon_e7, s.alt_m),
                    read_back: format!("{} {} {}", g.lat_e7, g.lon_e7, g.alt_m),
                    why: "ArduPilot keeps its own home as item 0".into(),
                });
            }
            continue;
        }
        let mut diff = |field: &str, a: String, b: String| {
            r.differences.push(Difference {
                seq,
                field: field.into(),
                sent: a,
                read_back: b,
            })
        };
        if s.command != g.command {
            diff("command", s.command.to_string(), g.command.to_string());
            continue;
        }
        // A fence item's frame and altitude mean nothing (ArduPilot reads them back
        // as 0); a rally point's frame says what its altitude is relative to.
        let frame_matters = match list {
            MissionList::Mission => cmd::is_nav(s.command),
            MissionList::Fence => false,
            MissionList::Rally => true,
        };
        if frame_matters && !same_frame(s.frame, g.frame) {
            diff("frame", s.frame.to_string(), g.frame.to_string());
        }
        if (s.lat_e7 - g.lat_e7).abs() > 1 {
            diff(
                "latitude (1e-7 deg)",
                s.lat_e7.to_string(),
                g.lat_e7.to_string(),
            );
        }
        if (s.lon_e7 - g.lon_e7).abs() > 1 {
            diff(
                "longitude (1e-7 deg)",
                s.lon_e7.to_string(),
                g.lon_e7.to_string(),
            );
        }
        let alt_same =
            (s.alt_m - g.alt_m).abs() <= ALT_TOLERANCE_M || (s.alt_m.is_nan() && g.alt_m.is_nan());
        if list != MissionList::Fence && !alt_same {
            let whole_metres = list == MissionList::Rally
                && firmware == Firmware::ArduPilot
                && s.alt_m.is_finite()
                && g.alt_m == s.alt_m.trunc();
            if whole_metres {
                r.normalized.push(Normalized {
                    seq,
                    field: "altitude (m)".into(),
                    sent: s.alt_m.to_string(),
                    read_back: g.alt_m.to_string(),
                    why: "ArduPilot stores rally altitudes in whole metres".into(),
                });
            } else {
                diff("altitude (m)", s.alt_m.to_string(), g.alt_m.to_string());
            }
        }
        for p in 0..4 {
            let (a, b) = (s.params[p], g.params[p]);
            if params_close(a, b) {
                continue;
            }
            let field = format!("param{}", p + 1);
            match known_normalization(list, firmware, vehicle_type, s, p, b) {
                Some(why) => r.normalized.push(Normalized {
                    seq,
                    field,
                    sent: a.to_string(),
                    read_back: b.to_string(),
                    why: why.into(),
                }),
                None => diff(&field, a.to_string(), b.to_string()),
            }
        }
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mission::{AltFrame, frame};

    fn wp(p: [f32; 4]) -> MissionItem {
        MissionItem::nav(
            cmd::NAV_WAYPOINT,
            46.85,
            -121.76,
            100.0,
            AltFrame::Relative,
            p,
        )
    }

    #[test]
    fn plain_frames_and_centimetre_altitude_verify() {
        let sent = vec![wp([0.0; 4])];
        let mut back = sent.clone();
        back[0].frame = frame::GLOBAL_RELATIVE_ALT;
        back[0].alt_m = 100.004;
        let r = compare(Firmware::Px4, mav_type::QUADROTOR, &sent, &back);
        assert!(r.verified(), "{r:?}");
    }

    #[test]
    fn copter_drops_waypoint_radii_and_nan_yaw_as_normalized() {
        let sent = vec![wp([0.0; 4]), wp([2.0, 5.0, 3.0, f32::NAN])];
        let mut back = sent.clone();
        back[1].params = [2.0, 0.0, 0.0, 0.0];
        let r = compare(Firmware::ArduPilot, mav_type::QUADROTOR, &sent, &back);
        assert!(r.verified(), "{r:?}");
        assert_eq!(r.normalized.len(), 3);
        // PX4 keeps the acceptance radius (param2) and yaw, so losing them is a
        // failure there; its dropping the pass radius (param3) is not.
        let r = compare(Firmware::Px4, mav_type::QUADROTOR, &sent, &back);
        let fields: Vec<_> = r.differences.iter().map(|d| d.field.as_str()).collect();
        assert_eq!(fields, ["param2", "param4"]);
    }

    #[test]
    fn plane_keeps_radii_but_drops_hold_time() {
        let sent = vec![wp([0.0; 4]), wp([2.0, 5.0, 3.0, 0.0])];
        let mut back = sent.clone();
        back[1].params = [0.0, 5.0, 3.0, 0.0];
        assert!(compare(Firmware::ArduPilot, mav_type::FIXED_WING, &sent, &back).verified());
        back[1].params = [0.0, 0.0, 3.0, 0.0];
        let r = compare(Firmware::ArduPilot, mav_type::FIXED_WING, &sent, &back);
        assert_eq!(r.differences.len(), 1);
        assert_eq!(r.differences[0].field, "param2");
    }

    #[test]
    fn moved_item_and_missing_item_are_named() {
        let sent = vec![wp([0.0; 4]), wp([0.0; 4]), wp([0.0; 4])];
        let mut back = sent[..2].to_vec();
        back[1].lat_e7 += 5;
        back[1].alt_m += 0.5;
        let r = compare(Firmware::Px4, mav_type::QUADROTOR, &sent, &back);
        assert!(!r.verified());
        let fields: Vec<_> = r
            .differences
            .iter()
            .map(|d| (d.seq, d.field.as_str()))
            .collect();
        assert!(fields.contains(&(2, "item count")));
        assert!(fields.contains(&(1, "latitude (1e-7 deg)")));
        assert!(fields.contains(&(1, "altitude (m)")));
    }

    #[test]
    fn px4_takeoff_pitch_yaw_wrap_and_loiter_flags_are_normalized() {
        let takeoff = |p| {
            MissionItem::nav(
                cmd::NAV_TAKEOFF,
                46.85,
                -121.76,
                30.0,
                AltFrame::Relative,
                p,
            )
        };
        let loiter = |p| {
            MissionItem::nav(
                cmd::NAV_LOITER_TIME,
                46.85,
                -121.76,
                30.0,
                AltFrame::Relative,
                p,
            )
        };
        // Sent: takeoff with 15 deg minimum pitch and yaw -90; a 30 s loiter with
        // heading required 2 (any positive) and exit crosstrack 0.5.
        let sent = vec![
            takeoff([15.0, 0.0, 0.0, -90.0]),
            loiter([30.0, 2.0, 50.0, 0.5]),
        ];
        // PX4 reads back: pitch 0, yaw 270; heading flag 1, radius kept, xtrack flag 1.
        let mut back = sent.clone();
        back[0].params = [0.0, 0.0, 0.0, 270.0];
        back[1].params = [30.0, 1.0, 50.0, 1.0];
        let r = compare(Firmware::Px4, mav_type::QUADROTOR, &sent, &back);
        assert!(r.verified(), "{}", r.describe());
        assert_eq!(r.normalized.len(), 4);
        // A yaw that is not the same direction, or a loiter radius lost, is a failure.
        back[0].params[3] = 180.0;
        back[1].params[2] = 0.0;
        let r = compare(Firmware::Px4, mav_type::QUADROTOR, &sent, &back);
        let fields: Vec<_> = r
            .differences
            .iter()
            .map(|d| (d.seq, d.field.as_str()))
            .collect();
        assert_eq!(fields, [(0, "param4"), (1, "param3")]);
        // ArduPilot keeps takeoff pitch: the same read-back of item 0 fails there.
        let r = compare(
            Firmware::ArduPilot,
            mav_type::QUADROTOR,
            &[sent[0], sent[0]],
            &[back[0], back[0]],
        );
        assert!(r.differences.iter().any(|d| d.field == "param1"));
    }

    #[test]
    fn fence_and_rally_have_no_home_and_their_own_normalizations() {
        use crate::mission::fence::{FencePoint, FencePolygon, Geofence, RallyPoint};
        let fence = Geofence {
            polygons: vec![FencePolygon {
                inclusion: true,
                vertices: vec![
                    FencePoint::new(46.0, -121.0),
                    FencePoint::new(46.1, -121.0),
                    FencePoint::new(46.1, -121.1),
                ],
            }],
            ..Geofence::default()
        };
        let sent = fence.to_items();
        // ArduPilot reads fence items back in frame 0; item 0 is not home.
        let mut back = sent.clone();
        for b in &mut back {
            b.frame = frame::GLOBAL;
        }
        let r = compare_list(
            MissionList::Fence,
            Firmware::ArduPilot,
            mav_type::QUADROTOR,
            &sent,
            &back,
        );
        assert!(r.verified() && r.normalized.is_empty(), "{r:?}");
        back[0].lat_e7 += 100;
        let r = compare_list(
            MissionList::Fence,
            Firmware::ArduPilot,
            mav_type::QUADROTOR,
            &sent,
            &back,
        );
        assert_eq!(r.differences[0].seq, 0);
        // A rally altitude of 123.7 m relative reads back 123 on ArduPilot (int16
        // metres), in frame 3 for 6; on PX4 the same is a difference.
        let sent = vec![RallyPoint::new(46.0, -121.0, 123.7, AltFrame::Relative).to_item()];
        let mut back = sent.clone();
        back[0].alt_m = 123.0;
        back[0].frame = frame::GLOBAL_RELATIVE_ALT;
        let r = compare_list(
            MissionList::Rally,
            Firmware::ArduPilot,
            mav_type::QUADROTOR,
            &sent,
            &back,
        );
        assert!(r.verified(), "{}", r.describe());
        assert_eq!(r.normalized.len(), 1);
        let r = compare_list(
            MissionList::Rally,
            Firmware::Px4,
            mav_type::QUADROTOR,
            &sent,
            &back,
        );
        assert!(!r.verified());
        // An absolute rally point read back relative is a difference everywhere.
        back[0].alt_m = 123.7;
        back[0].frame = frame::GLOBAL_INT;
        let r = compare_list(
            MissionList::Rally,
            Firmware::Px4,
            mav_type::QUADROTOR,
            &sent,
            &back,
        );
        assert_eq!(r.differences[0].field, "frame");
    }

    #[test]
    fn do_commands_ignore_frame() {
        let sent = vec![MissionItem::command_only(
            cmd::DO_CHANGE_SPEED,
            [1.0, 12.0, -1.0, 0.0],
        )];
        let mut back = sent.clone();
        back[0].frame = frame::GLOBAL;
        assert!(compare(Firmware::Px4, mav_type::QUADROTOR, &sent, &back).verified());
    }
}
