//! QGC WPL 110 `.waypoints` text files, as mavlink.io's "File Formats" page describes
//! them and Mission Planner writes them.
//!
//! ```text
//! QGC WPL 110
//! INDEX CURRENT FRAME COMMAND P1 P2 P3 P4 LATITUDE LONGITUDE ALTITUDE AUTOCONTINUE
//! ```
//!
//! Line 0 is the home position (frame 0, AMSL, CURRENT 1): the file is ArduPilot's
//! wire mission, home at seq 0, so it goes through [`Mission::to_wire_items`] and
//! [`Mission::from_wire_items`] and never re-implements that convention. The file
//! does not say which autopilot it is for; the reader takes the caller's default.
//!
//! Written with tabs and 8 decimals for latitude/longitude (1.1 mm, finer than the
//! model's 1e-7 degrees, so a round trip is exact). Read with tabs or spaces,
//! skipping blank and `#` lines; every bad line is reported with its line number.

use std::fmt::Write as _;

use super::{ContentError, ItemFields, e7_deg, file_frame, is_global, item_from_fields};
use crate::mission::{Firmware, Mission, MissionItem};

/// The header line of the only version read and written.
pub const HEADER: &str = "QGC WPL 110";

/// Render a mission as a QGC WPL 110 file (home on line 0, whatever the firmware).
pub fn write_waypoints(mission: &Mission) -> Result<String, ContentError> {
    // Line 0 is the home; writing 0, 0, 0 for a mission without one (a PX4 download,
    // a .plan without plannedHomePosition) would put home in the Gulf of Guinea.
    if mission.home.is_none() {
        return Err(ContentError::new(
            "home",
            "the mission has no home, and a .waypoints file carries one on line 0 \
             (convert --home LAT,LON,ALT_AMSL gives it one)",
        ));
    }
    // The file is ArduPilot's numbering; take it from the model, not by hand.
    let mut as_ardupilot = mission.clone();
    super::set_firmware(&mut as_ardupilot, Firmware::ArduPilot);
    let wire = as_ardupilot.to_wire_items();
    let mut out = String::with_capacity(64 * (wire.len() + 1));
    out.push_str(HEADER);
    out.push('\n');
    for (seq, it) in wire.iter().enumerate() {
        let global = is_global(it.frame);
        if global && !it.alt_m.is_finite() {
            return Err(ContentError::new(
                format!("mission item {}", seq.saturating_sub(1)),
                "altitude is not a number; a .waypoints file cannot carry it",
            ));
        }
        let current = u8::from(seq == 0);
        let _ = write!(
            out,
            "{seq}\t{current}\t{}\t{}",
            file_frame(it.frame),
            it.command
        );
        for p in it.params {
            let _ = write!(out, "\t{}", number(p));
        }
        if global {
            let _ = write!(out, "\t{:.8}\t{:.8}", e7_deg(it.lat_e7), e7_deg(it.lon_e7));
        } else {
            let _ = write!(out, "\t{}\t{}", it.lat_e7, it.lon_e7);
        }
        // The wire item holds the home altitude as f32; the file takes the home's own
        // f64 so 584.09 m stays 584.09 and not 584.0900268554688.
        let alt = match (seq, mission.home) {
            (0, Some(h)) if h.alt_amsl_m.is_finite() => h.alt_amsl_m.to_string(),
            _ => number(it.alt_m),
        };
        let _ = writeln!(out, "\t{alt}\t{}", u8::from(it.autocontinue));
    }
    Ok(out)
}

/// A mission's geofence as a QGC WPL 110 file: line 0 the mission's home, then the
/// fence items (MAV_CMD 5001-5004, each polygon's vertices in order with the vertex
/// count in param1). This is what Mission Planner's plan screen saves and loads with
/// its list set to Fence, the same file format as a mission (the `.fen` format it
/// also reads is the old FENCE_POINT protocol's, which ArduPilot 4 no longer uses).
pub fn write_fence_waypoints(mission: &Mission) -> Result<String, ContentError> {
    write_list(mission, mission.fence.to_items())
}

/// A mission's rally points as a QGC WPL 110 file: line 0 the home, then one
/// MAV_CMD_NAV_RALLY_POINT (5100) per point, altitude relative to home: what Mission
/// Planner saves and loads with its list set to Rally.
pub fn write_rally_waypoints(mission: &Mission) -> Result<String, ContentError> {
    write_list(mission, mission.rally.iter().map(|r| r.to_item()).collect())
}

fn write_list(mission: &Mission, items: Vec<MissionItem>) -> Result<String, ContentError> {
    let mut list = Mission::new(mission.firmware, mission.vehicle_type);
    list.home = mission.home;
    list.items = items;
    write_waypoints(&list)
}

/// The shortest decimal that reads back as the same f32; `NaN` for NaN, the spelling
/// .NET (Mission Planner), Qt (QGC), Python (pymavlink) and Rust all parse.
fn number(x: f32) -> String {
    if x.is_nan() {
        "NaN".to_string()
    } else {
        x.to_string()
    }
}

/// Parse a QGC WPL 110 file. `firmware` is the autopilot to assume (the file does
/// not say); line 0 becomes [`Mission::home`] either way.
pub fn read_waypoints(text: &str, firmware: Firmware) -> Result<Mission, ContentError> {
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let Some((hline, header)) = lines.next() else {
        return Err(ContentError::new(
            "line 1",
            format!("empty file: expected the header \"{HEADER}\""),
        ));
    };
    let header_words: Vec<&str> = header.split_whitespace().collect();
    if header_words != ["QGC", "WPL", "110"] {
        return Err(ContentError::new(
            format!("line {hline}"),
            format!("expected the header \"{HEADER}\", found \"{header}\""),
        ));
    }
    let mut wire = Vec::new();
    let mut home_alt_amsl_m = None;
    for (n, line) in lines {
        let place = format!("line {n}");
        let (item, z) =
            parse_line(line, wire.len()).map_err(|msg| ContentError::new(&place, msg))?;
        if wire.is_empty() {
            home_alt_amsl_m = Some(z);
        }
        wire.push(item);
    }
    let mut mission = Mission::from_wire_items(Firmware::ArduPilot, 0, &wire);
    super::set_firmware(&mut mission, firmware);
    // The model split home from items through f32; keep the file's full altitude.
    if let (Some(h), Some(z)) = (mission.home.as_mut(), home_alt_amsl_m) {
        h.alt_amsl_m = z;
    }
    Ok(mission)
}

fn parse_line(line: &str, expected_index: usize) -> Result<(MissionItem, f64), String> {
    let cols: Vec<&str> = line.split_whitespace().collect();
    if cols.len() != 12 {
        return Err(format!(
            "expected 12 columns (INDEX CURRENT FRAME COMMAND P1 P2 P3 P4 LAT LON ALT AUTOCONTINUE), found {}",
            cols.len()
        ));
    }
    const NAMES: [&str; 12] = [
        "INDEX",
        "CURRENT",
        "FRAME",
        "COMMAND",
        "P1",
        "P2",
        "P3",
        "P4",
        "LATITUDE",
        "LONGITUDE",
        "ALTITUDE",
        "AUTOCONTINUE",
    ];
    let int = |k: usize, max: u64| -> Result<u64, String> {
        match cols[k].parse::<u64>() {
            Ok(v) if v <= max => Ok(v),
            _ => Err(format!(
                "column {} ({}): expected a whole number 0..={max}, found \"{}\"",
                k + 1,
                NAMES[k],
                cols[k]
            )),
        }
    };
    let float = |k: usize| -> Result<f64, String> {
        cols[k].parse::<f64>().map_err(|_| {
            format!(
                "column {} ({}): expected a number, found \"{}\"",
                k + 1,
                NAMES[k],
                cols[k]
            )
        })
    };
    let index = int(0, u64::MAX)?;
    if index != expected_index as u64 {
        return Err(format!(
            "INDEX is {index}, expected {expected_index} (items must be numbered 0, 1, 2, ... in order)"
        ));
    }
    int(1, 1)?;
    let file_frame = int(2, 255)? as u8;
    let command = int(3, 65535)? as u16;
    let mut params = [0f32; 4];
    for (k, p) in params.iter_mut().enumerate() {
        *p = float(4 + k)? as f32;
    }
    let (x, y, z) = (float(8)?, float(9)?, float(10)?);
    let autocontinue = int(11, 1)? == 1;
    let item = item_from_fields(ItemFields {
        command,
        file_frame,
        params,
        x,
        y,
        alt_m: z,
        autocontinue,
    })
    .map_err(|(_, m)| m)?;
    Ok((item, z))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mission::{AltFrame, Home, cmd, frame, mav_type};

    fn sample() -> Mission {
        let mut m = Mission::new(Firmware::ArduPilot, mav_type::FIXED_WING);
        m.home = Some(Home::new(-35.3632621, 149.1652374, 584.09));
        m.items.push(MissionItem::nav(
            cmd::NAV_TAKEOFF,
            -35.3632621,
            149.1652374,
            40.0,
            AltFrame::Relative,
            [15.0, 0.0, 0.0, f32::NAN],
        ));
        m.items.push(MissionItem::nav(
            cmd::NAV_WAYPOINT,
            -35.36,
            149.17,
            120.25,
            AltFrame::Terrain,
            [0.0; 4],
        ));
        m.items.push(MissionItem::command_only(
            cmd::DO_JUMP,
            [1.0, 3.0, 0.0, 0.0],
        ));
        m
    }

    #[test]
    fn writes_home_line_zero_and_tab_columns() {
        let s = write_waypoints(&sample()).unwrap();
        let lines: Vec<&str> = s.lines().collect();
        assert_eq!(lines[0], "QGC WPL 110");
        assert_eq!(
            lines[1],
            "0\t1\t0\t16\t0\t0\t0\t0\t-35.36326210\t149.16523740\t584.09\t1"
        );
        assert_eq!(
            lines[2],
            "1\t0\t3\t22\t15\t0\t0\tNaN\t-35.36326210\t149.16523740\t40\t1"
        );
        assert_eq!(lines[3].split('\t').nth(2), Some("10"));
        assert_eq!(lines[4], "3\t0\t2\t177\t1\t3\t0\t0\t0\t0\t0\t1");
    }

    #[test]
    fn px4_missions_still_get_a_home_line() {
        let mut m = sample();
        m.firmware = Firmware::Px4;
        let s = write_waypoints(&m).unwrap();
        assert_eq!(s.lines().count(), 1 + 1 + 3);
        let back = read_waypoints(&s, Firmware::Px4).unwrap();
        assert_eq!(back.firmware, Firmware::Px4);
        assert_eq!(back.items.len(), 3);
        assert_eq!(back.home, m.home);
    }

    #[test]
    fn round_trips() {
        let m = sample();
        let back = read_waypoints(&write_waypoints(&m).unwrap(), Firmware::ArduPilot).unwrap();
        assert_eq!(back.home, m.home);
        assert_eq!(back.items.len(), m.items.len());
        for (a, b) in m.items.iter().zip(&back.items) {
            assert_eq!(
                (a.command, a.frame, a.lat_e7, a.lon_e7),
                (b.command, b.frame, b.lat_e7, b.lon_e7)
            );
            assert_eq!(a.alt_m, b.alt_m);
        }
        assert!(back.items[0].params[3].is_nan());
        assert_eq!(back.items[1].frame, frame::GLOBAL_TERRAIN_ALT_INT);
    }

    #[test]
    fn bad_lines_report_their_line_number() {
        let good = write_waypoints(&sample()).unwrap();
        let mut lines: Vec<String> = good.lines().map(str::to_string).collect();
        // Line numbers count the header as line 1, so wire item 2 is on line 4.
        type Edit = Box<dyn Fn(&str) -> String>;
        let cases: Vec<(Edit, &str)> = vec![
            (
                Box::new(|l: &str| l.rsplit_once('\t').unwrap().0.to_string()),
                "found 11",
            ),
            (
                Box::new(|l: &str| l.replacen("\t0\t0\t", "\tabc\t0\t", 1)),
                "\"abc\"",
            ),
            (
                Box::new(|l: &str| l.replace("-35.36000000", "95.00000000")),
                "latitude 95",
            ),
            (
                Box::new(|l: &str| l.replace("149.17000000", "-181")),
                "longitude -181",
            ),
            (
                Box::new(|l: &str| l.replace("-35.36000000", "nan")),
                "latitude NaN",
            ),
            (
                Box::new(|l: &str| l.replace("120.25", "NaN")),
                "altitude NaN",
            ),
        ];
        let original = lines[3].clone();
        for (edit, want) in cases {
            lines[3] = edit(&original);
            let text = lines.join("\n");
            let e = read_waypoints(&text, Firmware::ArduPilot).unwrap_err();
            assert_eq!(e.place, "line 4", "{e} ({})", lines[3]);
            assert!(e.message.contains(want), "{e} should say {want}");
        }
    }

    #[test]
    fn spaces_comments_and_blank_lines_are_accepted() {
        let text = "QGC WPL 110\n# made by hand\n\n0 1 0 16 0 0 0 0 47.1 8.5 500 1\n  1 0 3 16 0 0 0 0 47.2 8.6 50 1  \n";
        let m = read_waypoints(text, Firmware::Px4).unwrap();
        assert_eq!(m.home, Some(Home::new(47.1, 8.5, 500.0)));
        assert_eq!(m.items.len(), 1);
        assert_eq!(m.items[0].lat_e7, 472_000_000);
        assert_eq!(m.firmware, Firmware::Px4);
    }

    #[test]
    fn wrong_header_is_refused() {
        let e = read_waypoints("QGC WPL 100\n", Firmware::ArduPilot).unwrap_err();
        assert_eq!(e.place, "line 1");
        let e = read_waypoints("", Firmware::ArduPilot).unwrap_err();
        assert!(e.message.contains("empty"));
    }
}
