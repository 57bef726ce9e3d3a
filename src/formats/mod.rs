//! Mission files: QGC `.plan`, QGC WPL 110 `.waypoints`, GeoJSON and KML.
//!
//! The rest of the tool reads and writes missions only through [`read_mission`] and
//! [`write_mission`], which choose the format by the file's extension. Writers go
//! through [`crate::io_util::write_atomic`], so a failure leaves no partial file.
//!
//! Each format lives in its own module as a pure `&str <-> Mission` pair (no file I/O),
//! so it can be tested on strings and reused by callers that hold text already.
//!
//! Conventions shared by every format (kept here, in one place):
//! - Frames: the model keeps the `_INT` MAV_FRAME variants that MISSION_ITEM_INT
//!   carries (6, 11, 5); the files carry the plain numbers QGroundControl and Mission
//!   Planner write (3, 10, 0). Writers map with [`file_frame`], readers with
//!   [`model_frame`], so model -> file -> model is exact.
//! - Positions: in a global frame x/y are degrees (stored as 1e-7 integers); in any
//!   other frame they are the raw integers param5/param6 of MISSION_ITEM_INT.
//! - Home: ArduPilot's "home is seq 0" convention is applied only through
//!   [`Mission::to_wire_items`] / [`Mission::from_wire_items`] (the `.waypoints` line 0).
//! - DO_JUMP targets: files number items as ArduPilot does; [`set_firmware`] moves
//!   the targets of a PX4 mission on the way in and out.

use std::path::Path;

use crate::coords::Wgs84;
use crate::mission::{AltFrame, Firmware, Home, Mission, MissionItem, frame};

pub mod geojson;
pub mod kml;
pub mod plan;
pub mod waypoints;

/// Why a mission file could not be read or written. Messages name the place
/// (file, line, JSON path) of the problem.
#[derive(Debug, thiserror::Error)]
pub enum FormatError {
    #[error("{path}: unsupported mission file extension (use .plan, .waypoints, .geojson or .kml)")]
    Unsupported { path: String },
    #[error("{path}: {message}")]
    Invalid { path: String, message: String },
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
}

/// What is wrong with a file's content and where (`line 4`, `mission.items[3].params`).
/// The string cores return this; the facade adds the file name.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{place}: {message}")]
pub struct ContentError {
    pub place: String,
    pub message: String,
}

impl ContentError {
    pub fn new(place: impl Into<String>, message: impl Into<String>) -> Self {
        ContentError {
            place: place.into(),
            message: message.into(),
        }
    }
}

/// The mission file kinds, by extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    QgcPlan,
    Waypoints,
    GeoJson,
    Kml,
}

impl Format {
    pub fn from_path(path: &Path) -> Option<Format> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "plan" => Some(Format::QgcPlan),
            "waypoints" | "txt" => Some(Format::Waypoints),
            "geojson" => Some(Format::GeoJson),
            "kml" => Some(Format::Kml),
            _ => None,
        }
    }

    /// Parse text of this format. `default_firmware` is used when the file does not
    /// say which autopilot it is for (.waypoints always; GeoJSON/KML not written by us).
    /// Every number the mission holds is checked ([`check_numbers`]) whatever the
    /// format, so no reader can hand a NaN or an overflowed altitude to the check.
    pub fn parse(self, text: &str, default_firmware: Firmware) -> Result<Mission, ContentError> {
        let m = match self {
            Format::QgcPlan => plan::read_plan(text),
            Format::Waypoints => waypoints::read_waypoints(text, default_firmware),
            Format::GeoJson => geojson::read_geojson(text, default_firmware),
            Format::Kml => kml::read_kml(text, default_firmware),
        }?;
        check_numbers(&m)?;
        Ok(m)
    }

    /// Render a mission as text of this format.
    pub fn render(self, mission: &Mission) -> Result<String, ContentError> {
        match self {
            Format::QgcPlan => plan::write_plan(mission),
            Format::Waypoints => waypoints::write_waypoints(mission),
            Format::GeoJson => geojson::write_geojson(mission, None),
            Format::Kml => kml::write_kml(mission, None),
        }
    }
}

/// The firmware assumed for files that do not record one: a `.waypoints` file comes
/// from Mission Planner's (ArduPilot's) world.
pub const DEFAULT_FIRMWARE: Firmware = Firmware::ArduPilot;

/// Read a mission file of any supported format (by extension). Files that do not
/// record their firmware (.waypoints) are taken as [`DEFAULT_FIRMWARE`].
pub fn read_mission(path: &Path) -> Result<Mission, FormatError> {
    read_mission_with(path, DEFAULT_FIRMWARE)
}

/// Read a mission file, taking `default_firmware` when the file does not say which
/// autopilot it is for. A `.plan`'s `firmwareType` always wins.
pub fn read_mission_with(path: &Path, default_firmware: Firmware) -> Result<Mission, FormatError> {
    let shown = path.display().to_string();
    let format = Format::from_path(path).ok_or_else(|| FormatError::Unsupported {
        path: shown.clone(),
    })?;
    let bytes = std::fs::read(path).map_err(|source| FormatError::Io {
        path: shown.clone(),
        source,
    })?;
    let text = String::from_utf8(bytes).map_err(|e| FormatError::Invalid {
        path: shown.clone(),
        message: format!(
            "byte {}: not UTF-8 text (is this really a mission file?)",
            e.utf8_error().valid_up_to()
        ),
    })?;
    format
        .parse(&text, default_firmware)
        .map_err(|e| FormatError::Invalid {
            path: shown,
            message: e.to_string(),
        })
}

/// Write a mission file of any supported format (by extension), atomically.
pub fn write_mission(path: &Path, mission: &Mission) -> Result<(), FormatError> {
    let shown = path.display().to_string();
    let format = Format::from_path(path).ok_or_else(|| FormatError::Unsupported {
        path: shown.clone(),
    })?;
    let text = format.render(mission).map_err(|e| FormatError::Invalid {
        path: shown.clone(),
        message: e.to_string(),
    })?;
    write_text(path, &text)
}

/// Write GeoJSON with the planner's dense route as the flight path (see
/// [`geojson::write_geojson`]), atomically.
pub fn write_geojson_file(
    path: &Path,
    mission: &Mission,
    route_amsl: Option<&[(f64, f64, f64)]>,
) -> Result<(), FormatError> {
    let text = geojson::write_geojson(mission, route_amsl).map_err(|e| FormatError::Invalid {
        path: path.display().to_string(),
        message: e.to_string(),
    })?;
    write_text(path, &text)
}

/// Write KML with the planner's dense route as the flight path (see
/// [`kml::write_kml`]), atomically.
pub fn write_kml_file(
    path: &Path,
    mission: &Mission,
    route_amsl: Option<&[(f64, f64, f64)]>,
) -> Result<(), FormatError> {
    let text = kml::write_kml(mission, route_amsl).map_err(|e| FormatError::Invalid {
        path: path.display().to_string(),
        message: e.to_string(),
    })?;
    write_text(path, &text)
}

fn write_text(path: &Path, text: &str) -> Result<(), FormatError> {
    crate::io_util::write_atomic(path, text.as_bytes()).map_err(|source| FormatError::Io {
        path: path.display().to_string(),
        source,
    })
}

// ---- conventions shared by the formats -------------------------------------------

/// The frame number a file carries: the plain variant of an `_INT` global frame, as
/// QGroundControl and Mission Planner write them.
pub fn file_frame(f: u8) -> u8 {
    match f {
        frame::GLOBAL_INT => frame::GLOBAL,
        frame::GLOBAL_RELATIVE_ALT_INT => frame::GLOBAL_RELATIVE_ALT,
        frame::GLOBAL_TERRAIN_ALT_INT => frame::GLOBAL_TERRAIN_ALT,
        other => other,
    }
}

/// The frame number the model keeps: the `_INT` variant of a plain global frame, as
/// MISSION_ITEM_INT (and [`MissionItem::nav`]) uses.
pub fn model_frame(f: u8) -> u8 {
    match f {
        frame::GLOBAL => frame::GLOBAL_INT,
        frame::GLOBAL_RELATIVE_ALT => frame::GLOBAL_RELATIVE_ALT_INT,
        frame::GLOBAL_TERRAIN_ALT => frame::GLOBAL_TERRAIN_ALT_INT,
        other => other,
    }
}

/// Whether x/y of an item in this frame are degrees (else raw integers).
pub fn is_global(f: u8) -> bool {
    AltFrame::from_mav_frame(f).is_some()
}

/// Check a latitude/longitude pair in degrees; the message says which is wrong.
pub(crate) fn check_lat_lon(lat_deg: f64, lon_deg: f64) -> Result<(), String> {
    if !lat_deg.is_finite() {
        return Err(format!("latitude {lat_deg} is not a number"));
    }
    if !lon_deg.is_finite() {
        return Err(format!("longitude {lon_deg} is not a number"));
    }
    if !(-90.0..=90.0).contains(&lat_deg) {
        return Err(format!(
            "latitude {lat_deg} is outside -90..90 degrees (are latitude and longitude swapped?)"
        ));
    }
    if !(-180.0..=180.0).contains(&lon_deg) {
        return Err(format!("longitude {lon_deg} is outside -180..180 degrees"));
    }
    Ok(())
}

/// A position as the geographic formats carry it: GeoJSON (RFC 7946 section 3.1.1)
/// and KML (`<coordinates>`) both put longitude first, the reverse of how operators
/// and the rest of mavplan write a position. [`GeoPosition::lon_lat_alt`] and
/// [`GeoPosition::from_lon_lat_alt`] are the one place that order is decided.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct GeoPosition {
    pub at: Wgs84,
    /// Metres; what they are above is the format's business (AMSL in our paths).
    pub alt_m: Option<f64>,
}

impl GeoPosition {
    /// A checked position: latitude within 90 degrees, longitude within 180, the
    /// altitude (if any) a number.
    pub fn new(lat_deg: f64, lon_deg: f64, alt_m: Option<f64>) -> Result<Self, String> {
        check_lat_lon(lat_deg, lon_deg)?;
        if let Some(a) = alt_m.filter(|a| !a.is_finite()) {
            return Err(format!("altitude {a} is not a number"));
        }
        Ok(GeoPosition {
            at: Wgs84 { lat_deg, lon_deg },
            alt_m,
        })
    }

    /// The model's 1e-7 degree integers, shown as their shortest decimals.
    pub fn from_e7(lat_e7: i32, lon_e7: i32, alt_m: Option<f64>) -> Self {
        GeoPosition {
            at: Wgs84 {
                lat_deg: e7_deg(lat_e7),
                lon_deg: e7_deg(lon_e7),
            },
            alt_m,
        }
    }

    /// `[longitude, latitude]` or `[longitude, latitude, altitude]`, as written.
    pub fn lon_lat_alt(&self) -> Vec<f64> {
        let mut v = vec![self.at.lon_deg, self.at.lat_deg];
        v.extend(self.alt_m);
        v
    }

    /// Numbers as a file holds them, longitude first, checked as [`GeoPosition::new`].
    pub fn from_lon_lat_alt(nums: &[f64]) -> Result<Self, String> {
        match *nums {
            [lon, lat] => GeoPosition::new(lat, lon, None),
            [lon, lat, alt] => GeoPosition::new(lat, lon, Some(alt)),
            _ => Err(format!(
                "expected longitude, latitude and an optional altitude, found {} numbers",
                nums.len()
            )),
        }
    }
}

impl serde::Serialize for GeoPosition {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self.lon_lat_alt().serialize(s)
    }
}

/// A raw x/y value (non-global frame) as the i32 MISSION_ITEM_INT carries.
pub(crate) fn raw_int(v: f64, what: &str) -> Result<i32, String> {
    if !v.is_finite() || v.fract() != 0.0 || v < i32::MIN as f64 || v > i32::MAX as f64 {
        return Err(format!(
            "{what} {v} must be a whole number in a non-global frame (MISSION_ITEM_INT carries it as an integer)"
        ));
    }
    Ok(v as i32)
}

/// 1e-7 degree integers as the f64 nearest to their exact value, so text shows
/// -121.76 and not -121.75999999999999 (the division is correctly rounded, the
/// model's multiplication by 1e-7 is not). Reading the text back is exact.
pub(crate) fn e7_deg(e7: i32) -> f64 {
    e7 as f64 / 1e7
}

/// x/y of an item as file numbers: degrees in a global frame, raw integers elsewhere.
pub(crate) fn item_xy(item: &MissionItem) -> (f64, f64) {
    if is_global(item.frame) {
        (e7_deg(item.lat_e7), e7_deg(item.lon_e7))
    } else {
        (item.lat_e7 as f64, item.lon_e7 as f64)
    }
}

/// x/y file numbers back to the model's integers (degrees -> 1e-7 in a global frame).
pub(crate) fn xy_to_model(frame_model: u8, x: f64, y: f64) -> Result<(i32, i32), String> {
    if is_global(frame_model) {
        check_lat_lon(x, y)?;
        Ok((
            crate::mission::model::deg_to_e7(x),
            crate::mission::model::deg_to_e7(y),
        ))
    } else {
        Ok((raw_int(x, "param5 (x)")?, raw_int(y, "param6 (y)")?))
    }
}

/// The numbers every format stores for one item, as the file holds them: the frame
/// in the file's plain numbering, x/y in degrees for a global frame.
pub(crate) struct ItemFields {
    pub command: u16,
    pub file_frame: u8,
    pub params: [f32; 4],
    pub x: f64,
    pub y: f64,
    pub alt_m: f64,
    pub autocontinue: bool,
}

/// A number as a message shows it: plainly when short, in exponent form when it would
/// run to hundreds of digits (1e308).
pub fn show_num(v: f64) -> String {
    if v.is_finite() && v != 0.0 && !(1e-6..1e15).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// Largest altitude magnitude a global-frame item may have, metres: far above any
/// aircraft this tool plans for, and far inside f32 (which MISSION_ITEM_INT carries),
/// so an altitude of 1e308 or 3.5e38 is refused instead of becoming infinity.
pub const MAX_ITEM_ALT_M: f64 = 100_000.0;

/// Largest loiter radius a file may give, metres (either sign: the sign is the
/// direction of the circle).
pub const MAX_LOITER_RADIUS_M: f64 = 10_000.0;

/// Home altitudes a file may give, metres AMSL: a home is on (or near) the ground,
/// and the ground lies between the Dead Sea shore and Everest's summit.
pub const HOME_ALT_RANGE_AMSL_M: (f64, f64) = (-1_000.0, 10_000.0);

/// The one number check every reader's result passes: the home altitude finite and on
/// the Earth's surface; every item's altitude finite and within [`MAX_ITEM_ALT_M`] in a
/// global frame (not infinite elsewhere, where NaN may mean "unused"); no parameter
/// infinite (NaN is MAVLink's "unused / keep current"). Items are counted from 0, as
/// `mavplan check` counts them.
pub fn check_numbers(m: &Mission) -> Result<(), ContentError> {
    if let Some(h) = &m.home {
        let (lo, hi) = HOME_ALT_RANGE_AMSL_M;
        if !(h.alt_amsl_m.is_finite() && (lo..=hi).contains(&h.alt_amsl_m)) {
            return Err(ContentError::new(
                "home",
                format!(
                    "altitude {} must be a number from {lo} to {hi} m AMSL (a home is on the ground)",
                    show_num(h.alt_amsl_m)
                ),
            ));
        }
    }
    for (i, it) in m.items.iter().enumerate() {
        let place = || format!("item {i} (command {})", it.command);
        let alt = it.alt_m as f64;
        if is_global(it.frame) {
            if !(alt.is_finite() && alt.abs() <= MAX_ITEM_ALT_M) {
                return Err(ContentError::new(
                    place(),
                    format!(
                        "altitude {} must be a number within {MAX_ITEM_ALT_M} m in a global frame",
                        show_num(alt)
                    ),
                ));
            }
        } else if alt.is_infinite() {
            return Err(ContentError::new(
                place(),
                format!("param7 (z) {alt} is beyond the f32 range MAVLink carries"),
            ));
        }
        // The check flies (and samples) the circle a loiter names: a radius of 1e9 m
        // is no circle any aircraft flies, and sampling it would take hours.
        use crate::mission::cmd;
        let loiter_param = match it.command {
            cmd::NAV_LOITER_TO_ALT => Some(1),
            cmd::NAV_LOITER_UNLIM | cmd::NAV_LOITER_TURNS | cmd::NAV_LOITER_TIME => Some(2),
            _ => None,
        };
        if let Some(k) = loiter_param
            && (it.params[k] as f64).abs() > MAX_LOITER_RADIUS_M
        {
            return Err(ContentError::new(
                place(),
                format!(
                    "loiter radius (param{}) {} m is beyond {MAX_LOITER_RADIUS_M} m",
                    k + 1,
                    show_num(it.params[k] as f64)
                ),
            ));
        }
        if let Some(k) = it.params.iter().position(|p| p.is_infinite()) {
            return Err(ContentError::new(
                place(),
                format!(
                    "param{} {} is beyond the f32 range MAVLink carries",
                    k + 1,
                    it.params[k]
                ),
            ));
        }
    }
    Ok(())
}

/// Which of an item's fields is wrong, so each reader can name its own place.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum BadField {
    Altitude,
    Position,
}

/// The model's item from the file's numbers, the one rule for every format: the
/// frame to the model's _INT numbering; in a global frame the altitude must be a
/// number and x/y a valid latitude/longitude.
pub(crate) fn item_from_fields(f: ItemFields) -> Result<MissionItem, (BadField, String)> {
    let frame_model = model_frame(f.file_frame);
    if is_global(frame_model) && !(f.alt_m.is_finite() && f.alt_m.abs() <= MAX_ITEM_ALT_M) {
        return Err((
            BadField::Altitude,
            format!(
                "altitude {} must be a number within {MAX_ITEM_ALT_M} m in a global frame",
                show_num(f.alt_m)
            ),
        ));
    }
    if f.alt_m.is_finite() && f.alt_m.abs() > f32::MAX as f64 {
        return Err((
            BadField::Altitude,
            format!(
                "param7 (z) {} is beyond the f32 range MAVLink carries",
                show_num(f.alt_m)
            ),
        ));
    }
    let (lat_e7, lon_e7) =
        xy_to_model(frame_model, f.x, f.y).map_err(|m| (BadField::Position, m))?;
    Ok(MissionItem {
        command: f.command,
        frame: frame_model,
        params: f.params,
        lat_e7,
        lon_e7,
        alt_m: f.alt_m as f32,
        autocontinue: f.autocontinue,
    })
}

/// The shortest decimal that reads back as the same f32, widened to f64 for JSON, so
/// a 50.3 m altitude is written as 50.3 and not 50.29999923706055.
pub(crate) fn f32_for_text(x: f32) -> f64 {
    x.to_string().parse::<f64>().unwrap_or(x as f64)
}

/// An item's altitude above mean sea level, when it can be known without terrain:
/// AMSL frames as they are, relative frames above the home. Terrain frames need a
/// DEM and give None.
pub fn item_alt_amsl_m(item: &MissionItem, home: Option<&Home>) -> Option<f64> {
    match item.alt_frame()? {
        AltFrame::Amsl => Some(item.alt_m as f64),
        AltFrame::Relative => home.map(|h| h.alt_amsl_m + item.alt_m as f64),
        AltFrame::Terrain => None,
    }
}

/// Mission files number DO_JUMP targets as ArduPilot and QGC do, home at 0: QGC's
/// `doJumpId` starts at 1 and QGC itself moves targets down by one when it uploads
/// to PX4; the `.waypoints` INDEX is ArduPilot's seq. Readers and writers change a
/// mission's firmware through [`Mission::set_firmware`], which moves the targets.
pub fn set_firmware(mission: &mut Mission, firmware: Firmware) {
    mission.set_firmware(firmware);
}

/// Lower-case firmware name as the GeoJSON/KML metadata carries it.
pub(crate) fn firmware_name(f: Firmware) -> &'static str {
    match f {
        Firmware::Px4 => "px4",
        Firmware::ArduPilot => "ardupilot",
    }
}

pub(crate) fn firmware_from_name(s: &str) -> Option<Firmware> {
    match s.to_ascii_lowercase().as_str() {
        "px4" => Some(Firmware::Px4),
        "ardupilot" => Some(Firmware::ArduPilot),
        _ => None,
    }
}

/// The sequence number the vehicle gives the i-th mission item (0-based in
/// `Mission::items`): ArduPilot counts home as seq 0, PX4 does not.
pub(crate) fn wire_seq(mission: &Mission, index: usize) -> usize {
    let offset = mission.to_wire_items().len() - mission.items.len();
    index + offset
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mission::cmd;

    #[test]
    fn frames_map_between_file_and_model() {
        assert_eq!(file_frame(frame::GLOBAL_RELATIVE_ALT_INT), 3);
        assert_eq!(file_frame(frame::GLOBAL_TERRAIN_ALT_INT), 10);
        assert_eq!(file_frame(frame::GLOBAL_INT), 0);
        assert_eq!(file_frame(frame::MISSION), 2);
        assert_eq!(model_frame(3), 6);
        assert_eq!(model_frame(10), 11);
        assert_eq!(model_frame(0), 5);
        assert_eq!(model_frame(2), 2);
    }

    #[test]
    fn lat_lon_checks_name_the_bad_value() {
        assert!(
            check_lat_lon(95.0, 0.0)
                .unwrap_err()
                .contains("latitude 95")
        );
        assert!(
            check_lat_lon(0.0, 181.0)
                .unwrap_err()
                .contains("longitude 181")
        );
        assert!(check_lat_lon(f64::NAN, 0.0).is_err());
        assert!(check_lat_lon(-90.0, 180.0).is_ok());
    }

    #[test]
    fn geo_positions_are_longitude_first() {
        // RFC 7946 section 3.1.1: "longitude, latitude[, altitude]".
        let p = GeoPosition::new(46.85, -121.76, Some(1600.0)).unwrap();
        assert_eq!(p.lon_lat_alt(), vec![-121.76, 46.85, 1600.0]);
        assert_eq!(serde_json::to_string(&p).unwrap(), "[-121.76,46.85,1600.0]");
        let q = GeoPosition::from_lon_lat_alt(&[-121.76, 46.85]).unwrap();
        assert_eq!(
            (q.at.lat_deg, q.at.lon_deg, q.alt_m),
            (46.85, -121.76, None)
        );
        // Latitude-first numbers are caught when they cannot be a latitude.
        let e = GeoPosition::from_lon_lat_alt(&[46.85, -121.76]).unwrap_err();
        assert!(e.contains("latitude -121.76"), "{e}");
        assert!(GeoPosition::from_lon_lat_alt(&[1.0]).is_err());
        assert!(GeoPosition::new(1.0, 2.0, Some(f64::NAN)).is_err());
    }

    #[test]
    fn f32_text_is_shortest() {
        assert_eq!(f32_for_text(50.3), 50.3);
        assert_eq!(f32_for_text(0.15), 0.15);
    }

    #[test]
    fn do_jump_targets_follow_the_firmware_numbering() {
        use crate::mission::mav_type;
        let mut m = Mission::new(Firmware::Px4, mav_type::QUADROTOR);
        m.items.push(MissionItem::command_only(
            cmd::DO_JUMP,
            [0.0, 3.0, 0.0, 0.0],
        ));
        m.items.push(MissionItem::command_only(
            cmd::DO_JUMP,
            [-1.0, 3.0, 0.0, 0.0],
        ));
        m.items.push(MissionItem::command_only(
            cmd::DO_CHANGE_SPEED,
            [0.0, 3.0, 0.0, 0.0],
        ));
        // PX4 item 0 is ArduPilot seq 1.
        set_firmware(&mut m, Firmware::ArduPilot);
        assert_eq!(m.firmware, Firmware::ArduPilot);
        assert_eq!(m.items[0].params[0], 1.0);
        assert_eq!(m.items[1].params[0], -1.0);
        assert_eq!(m.items[2].params[0], 0.0, "only DO_JUMP moves");
        set_firmware(&mut m, Firmware::Px4);
        assert_eq!(m.items[0].params[0], 0.0);
        assert_eq!(m.items[1].params[0], -1.0);
    }

    #[test]
    fn unknown_extension_is_unsupported() {
        let e = read_mission(Path::new("x.docx")).unwrap_err();
        assert!(matches!(e, FormatError::Unsupported { .. }));
    }
}

#[cfg(test)]
pub(crate) mod test_missions {
    use crate::mission::{AltFrame, Firmware, Home, Mission, MissionItem, cmd, mav_type};

    /// Home, a relative takeoff, a terrain-frame and an AMSL waypoint, and a DO_
    /// command: one item of each kind the path writers treat differently.
    pub(crate) fn mixed_frames() -> Mission {
        let mut m = Mission::new(Firmware::ArduPilot, mav_type::FIXED_WING);
        m.home = Some(Home::new(46.85, -121.76, 1600.0));
        m.items.push(MissionItem::nav(
            cmd::NAV_TAKEOFF,
            46.85,
            -121.76,
            50.0,
            AltFrame::Relative,
            [0.0; 4],
        ));
        m.items.push(MissionItem::nav(
            cmd::NAV_WAYPOINT,
            46.86,
            -121.75,
            80.0,
            AltFrame::Terrain,
            [0.0; 4],
        ));
        m.items.push(MissionItem::nav(
            cmd::NAV_WAYPOINT,
            46.87,
            -121.74,
            1900.0,
            AltFrame::Amsl,
            [0.0; 4],
        ));
        m.items.push(MissionItem::command_only(
            cmd::DO_CHANGE_SPEED,
            [0.0, 20.0, -1.0, f32::NAN],
        ));
        m
    }
}
