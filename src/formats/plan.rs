//! QGroundControl `.plan` files (JSON), as QGC's developer guide ("Plan File Format")
//! describes them and QGC writes them, read and written through typed serde structs
//! ([`PlanFile`] and the types it holds).
//!
//! Written as QGC writes: keys in sorted order, four-space indent, `fileType` "Plan",
//! `version` 1, a `mission` of `version` 2 holding only `SimpleItem`s, and always a
//! `geoFence` and `rallyPoints`, empty when the mission has none (MAVSDK's importer
//! refuses a plan without them).
//!
//! Reading rules:
//! - Errors name the JSON path of the bad value (`mission.items[3].params[4]: invalid
//!   type: string "x", expected f64`), or the line and column when the text is not
//!   JSON at all.
//! - `fileType`, `version` and `mission.version` are checked before anything else, so
//!   a file of another kind or version is named as such and not by its first field
//!   that does not fit.
//! - `firmwareType` (MAV_AUTOPILOT): 3 is ArduPilot, 12 is PX4; 0 (generic) or a
//!   missing field is taken as PX4, because QGC's generic firmware, like PX4, does not
//!   keep the home as item 0. Any other number is refused.
//! - `plannedHomePosition` becomes [`Mission::home`]; `[0, 0, alt]` (QGC's "no home")
//!   reads as no home, and a mission without home is written as `[0, 0, 0]`.
//! - Items: `params` (7 entries, `null` = NaN for params 1-4) and `frame` are the
//!   truth; QGC's display fields (`Altitude`, `AltitudeMode`, `AMSLAltAboveTerrain`,
//!   `doJumpId`) are written for QGC's editor but not read.
//! - A `ComplexItem` (survey, corridor scan, structure scan) is refused by name and
//!   index: its waypoints exist only once QGC expands it. Any other `type` is refused.
//! - `geoFence` (version 2: `polygons` of `[lat, lon]` vertices and `circles` of a
//!   `center` and `radius`, each with `inclusion`) becomes [`Mission::fence`];
//!   `rallyPoints` (`points` of `[lat, lon, alt]`, the altitude relative to home, as
//!   QGC writes them) becomes [`Mission::rally`]. A polygon of fewer than three
//!   vertices, a radius that is not a positive distance or a position off the globe
//!   is refused by its path. QGC's `breachReturn` is not read. The fence's altitude
//!   limit is a firmware parameter, not in the file (see [`crate::mission::fence`]).

use serde::{Deserialize, Serialize, Serializer, de::DeserializeOwned};

use super::{
    BadField, ContentError, ItemFields, e7_deg, f32_for_text, file_frame, is_global,
    item_from_fields, item_xy, model_frame,
};
use crate::mission::fence::{self, FencePoint, Geofence, RallyPoint};
use crate::mission::{AltFrame, Firmware, Home, Mission, MissionItem};

/// QGC's `AltitudeMode` enum (QGroundControlQmlGlobal::AltMode).
pub mod qgc_alt_mode {
    /// Plan-wide only: items differ.
    pub const MIXED: u8 = 0;
    pub const RELATIVE: u8 = 1;
    pub const ABSOLUTE: u8 = 2;
    /// AMSL altitudes QGC computed from its terrain data.
    pub const CALC_ABOVE_TERRAIN: u8 = 3;
    /// MAV_FRAME_GLOBAL_TERRAIN_ALT.
    pub const TERRAIN_FRAME: u8 = 4;
    pub const NONE: u8 = 5;
}

/// The plan file version this reader and writer know.
pub const PLAN_VERSION: u64 = 1;
/// The `mission` object version this reader and writer know.
pub const MISSION_VERSION: u64 = 2;
/// The `geoFence` and `rallyPoints` object versions QGC writes today.
pub const FENCE_RALLY_VERSION: u32 = 2;

// Field order in every struct is the sorted order QGC writes keys in (QJsonObject
// sorts them), so our files diff cleanly against QGC's own.

/// A whole `.plan` file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanFile {
    /// Always "Plan".
    #[serde(rename = "fileType")]
    pub file_type: String,
    #[serde(rename = "geoFence", default)]
    pub geo_fence: GeoFence,
    #[serde(
        rename = "groundStation",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub ground_station: Option<String>,
    pub mission: PlanMission,
    #[serde(rename = "rallyPoints", default)]
    pub rally_points: RallyPoints,
    pub version: u64,
}

/// The `mission` object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanMission {
    #[serde(
        rename = "cruiseSpeed",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub cruise_speed_m_s: Option<f64>,
    /// MAV_AUTOPILOT.
    #[serde(
        rename = "firmwareType",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub firmware_type: Option<u8>,
    /// A [`qgc_alt_mode`] for QGC's editor; not read.
    #[serde(
        rename = "globalPlanAltitudeMode",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub global_plan_altitude_mode: Option<u8>,
    #[serde(
        rename = "hoverSpeed",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub hover_speed_m_s: Option<f64>,
    pub items: Vec<PlanItem>,
    /// `[latitude, longitude, altitude AMSL]`.
    #[serde(
        rename = "plannedHomePosition",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub planned_home_position: Option<[f64; 3]>,
    /// MAV_TYPE.
    #[serde(
        rename = "vehicleType",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub vehicle_type: Option<u8>,
    pub version: u64,
}

/// One entry of `mission.items`; its `type` key says which kind.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(try_from = "ItemIn")]
pub enum PlanItem {
    SimpleItem(SimpleItem),
    ComplexItem(ComplexItem),
}

/// A MAVLink mission item as QGC stores it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SimpleItem {
    /// QGC's display of an AMSL altitude; `null` otherwise. Not read.
    #[serde(rename = "AMSLAltAboveTerrain")]
    pub amsl_alt_above_terrain_m: Option<f64>,
    /// QGC's display of param7. Not read.
    #[serde(rename = "Altitude")]
    pub altitude_m: Option<f64>,
    /// A [`qgc_alt_mode`] for QGC's editor. Not read.
    #[serde(rename = "AltitudeMode", skip_serializing_if = "Option::is_none")]
    pub altitude_mode: Option<u8>,
    #[serde(rename = "autoContinue")]
    pub auto_continue: bool,
    /// MAV_CMD.
    pub command: u16,
    /// QGC numbers items from 1 in file order; DO_JUMP targets refer to these. Not
    /// read: the position in `items` is the truth.
    #[serde(rename = "doJumpId", skip_serializing_if = "Option::is_none")]
    pub do_jump_id: Option<u32>,
    /// MAV_FRAME, the plain (not `_INT`) numbers.
    pub frame: u8,
    /// param1..param7 of MISSION_ITEM; `null` is NaN ("unused").
    pub params: [Option<f64>; 7],
}

/// A pattern QGC expands into simple items when it uploads (survey, corridor scan,
/// structure scan). Only its kind is kept, to name it when it is refused.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ComplexItem {
    #[serde(rename = "complexItemType")]
    pub complex_item_type: String,
}

/// The `type` values QGC writes in `mission.items`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
enum ItemKind {
    SimpleItem,
    ComplexItem,
}

/// An item as read, before it is sorted by `type`. Read as a plain struct (serde's
/// tagged enums buffer the item first and lose the path of an error inside it), so
/// a bad value is named by its full path. The display fields are not declared: they
/// are ignored as any unknown key is.
#[derive(Deserialize)]
struct ItemIn {
    #[serde(rename = "type")]
    kind: ItemKind,
    #[serde(rename = "complexItemType")]
    complex_item_type: Option<String>,
    #[serde(rename = "autoContinue")]
    auto_continue: Option<bool>,
    command: Option<u16>,
    frame: Option<u8>,
    params: Option<[Option<f64>; 7]>,
}

impl TryFrom<ItemIn> for PlanItem {
    type Error = String;
    fn try_from(it: ItemIn) -> Result<Self, String> {
        let missing = |key: &str| format!("missing field `{key}`");
        Ok(match it.kind {
            ItemKind::ComplexItem => PlanItem::ComplexItem(ComplexItem {
                complex_item_type: it.complex_item_type.unwrap_or_else(|| "unknown".into()),
            }),
            ItemKind::SimpleItem => PlanItem::SimpleItem(SimpleItem {
                amsl_alt_above_terrain_m: None,
                altitude_m: None,
                altitude_mode: None,
                // QGC always writes it; a hand-written item without it continues.
                auto_continue: it.auto_continue.unwrap_or(true),
                command: it.command.ok_or_else(|| missing("command"))?,
                do_jump_id: None,
                frame: it.frame.ok_or_else(|| missing("frame"))?,
                params: it.params.ok_or_else(|| missing("params"))?,
            }),
        })
    }
}

impl Serialize for PlanItem {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        /// The item's own keys, then `type`: sorted, as QGC writes them.
        #[derive(Serialize)]
        struct Tagged<'a, T> {
            #[serde(flatten)]
            item: &'a T,
            #[serde(rename = "type")]
            kind: ItemKind,
        }
        match self {
            PlanItem::SimpleItem(item) => Tagged {
                item,
                kind: ItemKind::SimpleItem,
            }
            .serialize(s),
            PlanItem::ComplexItem(item) => Tagged {
                item,
                kind: ItemKind::ComplexItem,
            }
            .serialize(s),
        }
    }
}

/// The `geoFence` object (version 2: lists of circles and polygons).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GeoFence {
    #[serde(default)]
    pub circles: Vec<FenceCircle>,
    #[serde(default)]
    pub polygons: Vec<FencePolygon>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub version: Option<u32>,
}

impl Default for GeoFence {
    fn default() -> Self {
        GeoFence {
            circles: Vec::new(),
            polygons: Vec::new(),
            version: Some(FENCE_RALLY_VERSION),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FenceCircle {
    pub circle: FenceCircleShape,
    /// True: the vehicle must stay inside; false: outside.
    pub inclusion: bool,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub version: Option<u32>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FenceCircleShape {
    /// `[latitude, longitude]`.
    pub center: [f64; 2],
    pub radius: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FencePolygon {
    /// True: the vehicle must stay inside; false: outside.
    pub inclusion: bool,
    /// Vertices as `[latitude, longitude]`.
    pub polygon: Vec<[f64; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub version: Option<u32>,
}

/// The `rallyPoints` object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RallyPoints {
    /// `[latitude, longitude, altitude]`.
    #[serde(default)]
    pub points: Vec<[f64; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub version: Option<u32>,
}

impl Default for RallyPoints {
    fn default() -> Self {
        RallyPoints {
            points: Vec::new(),
            version: Some(FENCE_RALLY_VERSION),
        }
    }
}

/// The keys that say what a file is, read before the rest (see the module doc).
#[derive(Deserialize)]
struct PlanHeader {
    #[serde(rename = "fileType")]
    file_type: Option<serde_json::Value>,
    version: Option<u64>,
    mission: Option<MissionHeader>,
}

#[derive(Deserialize)]
struct MissionHeader {
    version: Option<u64>,
}

impl PlanHeader {
    fn check(&self) -> Result<(), ContentError> {
        match &self.file_type {
            Some(serde_json::Value::String(s)) if s == "Plan" => {}
            Some(other) => {
                return Err(ContentError::new(
                    "fileType",
                    format!("expected \"Plan\", found {other} (not a QGroundControl plan file)"),
                ));
            }
            None => {
                return Err(ContentError::new(
                    "fileType",
                    "missing (not a QGroundControl plan file)",
                ));
            }
        }
        if let Some(v) = self.version.filter(|&v| v != PLAN_VERSION) {
            return Err(ContentError::new(
                "version",
                format!("plan file version {v} is not supported (only {PLAN_VERSION})"),
            ));
        }
        if let Some(v) = self
            .mission
            .as_ref()
            .and_then(|m| m.version)
            .filter(|&v| v != MISSION_VERSION)
        {
            return Err(ContentError::new(
                "mission.version",
                format!(
                    "mission version {v} is not supported (only {MISSION_VERSION}; re-save it in a current QGroundControl)"
                ),
            ));
        }
        Ok(())
    }
}

/// Deserialize JSON text, naming the path of a value that does not fit, or the line
/// and column of text that is not JSON.
pub(crate) fn from_json<T: DeserializeOwned>(text: &str) -> Result<T, ContentError> {
    let de = &mut serde_json::Deserializer::from_str(text);
    serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner();
        match inner.classify() {
            serde_json::error::Category::Data => {
                let place = if path == "." {
                    "(top level)".into()
                } else {
                    path
                };
                ContentError::new(place, inner.to_string())
            }
            _ => ContentError::new(
                format!("line {} column {}", inner.line(), inner.column()),
                format!("not valid JSON ({inner}); is the file truncated?"),
            ),
        }
    })
}

fn alt_mode_of(frame: u8) -> Option<u8> {
    AltFrame::from_mav_frame(frame).map(|f| match f {
        AltFrame::Relative => qgc_alt_mode::RELATIVE,
        AltFrame::Amsl => qgc_alt_mode::ABSOLUTE,
        AltFrame::Terrain => qgc_alt_mode::TERRAIN_FRAME,
    })
}

/// A param as the file holds it: `None` (`null`) for NaN, since JSON has no NaN.
fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

impl PlanFile {
    /// The plan QGC would write for this mission.
    pub fn from_mission(mission: &Mission) -> Result<PlanFile, ContentError> {
        // DO_JUMP targets in a plan are QGC's doJumpIds (ArduPilot numbering).
        let mut numbered = mission.clone();
        super::set_firmware(&mut numbered, Firmware::ArduPilot);
        let mut items = Vec::with_capacity(mission.items.len());
        for (i, it) in numbered.items.iter().enumerate() {
            if is_global(it.frame) && !it.alt_m.is_finite() {
                return Err(ContentError::new(
                    format!("mission.items[{i}]"),
                    "altitude is not a number; a .plan cannot carry it",
                ));
            }
            let (x, y) = item_xy(it);
            let alt = f32_for_text(it.alt_m);
            let p = |k: usize| finite(f32_for_text(it.params[k]));
            items.push(PlanItem::SimpleItem(SimpleItem {
                amsl_alt_above_terrain_m: match it.alt_frame() {
                    Some(AltFrame::Amsl) => Some(alt),
                    _ => None,
                },
                altitude_m: finite(alt),
                altitude_mode: Some(alt_mode_of(it.frame).unwrap_or(qgc_alt_mode::RELATIVE)),
                auto_continue: it.autocontinue,
                command: it.command,
                do_jump_id: Some(i as u32 + 1),
                frame: file_frame(it.frame),
                params: [p(0), p(1), p(2), p(3), finite(x), finite(y), finite(alt)],
            }));
        }
        let modes: Vec<u8> = mission
            .items
            .iter()
            .filter_map(|it| alt_mode_of(it.frame))
            .collect();
        let global_mode = match modes.first() {
            Some(&m) if modes.iter().all(|&x| x == m) => m,
            Some(_) => qgc_alt_mode::MIXED,
            None => qgc_alt_mode::RELATIVE,
        };
        let home = match mission.home {
            Some(h) => [e7_deg(h.lat_e7), e7_deg(h.lon_e7), h.alt_amsl_m],
            None => [0.0; 3],
        };
        let rally_points = RallyPoints {
            points: rally_to_file(mission)?,
            ..RallyPoints::default()
        };
        Ok(PlanFile {
            file_type: "Plan".into(),
            geo_fence: fence_to_file(&mission.fence),
            ground_station: Some("mavplan".into()),
            mission: PlanMission {
                cruise_speed_m_s: Some(mission.cruise_speed_m_s),
                firmware_type: Some(mission.firmware.mav_autopilot()),
                global_plan_altitude_mode: Some(global_mode),
                hover_speed_m_s: Some(mission.hover_speed_m_s),
                items,
                planned_home_position: Some(home),
                vehicle_type: Some(mission.vehicle_type),
                version: MISSION_VERSION,
            },
            rally_points,
            version: PLAN_VERSION,
        })
    }

    /// The mission this plan flies. Versions are the caller's to check (see
    /// [`read_plan`]).
    pub fn to_mission(&self) -> Result<Mission, ContentError> {
        let m = &self.mission;
        let firmware = match m.firmware_type {
            None | Some(0) => Firmware::Px4,
            Some(n) => Firmware::from_mav_autopilot(n).ok_or_else(|| {
                ContentError::new(
                    "mission.firmwareType",
                    format!("MAV_AUTOPILOT {n} is not supported (3 ArduPilot, 12 PX4, 0 generic)"),
                )
            })?,
        };
        let mut mission = Mission::new(firmware, m.vehicle_type.unwrap_or(0));
        if let Some(v) = m.cruise_speed_m_s {
            mission.cruise_speed_m_s = v;
        }
        if let Some(v) = m.hover_speed_m_s {
            mission.hover_speed_m_s = v;
        }
        if let Some([lat, lon, alt]) = m.planned_home_position {
            super::check_lat_lon(lat, lon)
                .map_err(|msg| ContentError::new("mission.plannedHomePosition", msg))?;
            if lat != 0.0 || lon != 0.0 {
                mission.home = Some(Home::new(lat, lon, alt));
            }
        }
        for (i, item) in m.items.iter().enumerate() {
            let item = match item {
                PlanItem::SimpleItem(s) => s,
                PlanItem::ComplexItem(c) => {
                    return Err(ContentError::new(
                        format!("mission.items[{i}]"),
                        format!(
                            "complex item \"{}\" is not supported: mavplan reads only SimpleItem; \
                             expand it to waypoints in QGroundControl first (or export .waypoints)",
                            c.complex_item_type
                        ),
                    ));
                }
            };
            mission.items.push(simple_to_model(item, i)?);
        }
        mission.fence = fence_from_file(&self.geo_fence)?;
        mission.rally = rally_from_file(&self.rally_points)?;
        // The file's DO_JUMP targets are doJumpIds; give them the firmware's numbering.
        mission.firmware = Firmware::ArduPilot;
        super::set_firmware(&mut mission, firmware);
        Ok(mission)
    }
}

/// QGC's version of each fence polygon and circle object.
const FENCE_SHAPE_VERSION: u32 = 1;

fn fence_to_file(f: &Geofence) -> GeoFence {
    let ll = |p: &FencePoint| [e7_deg(p.lat_e7), e7_deg(p.lon_e7)];
    GeoFence {
        circles: f
            .circles
            .iter()
            .map(|c| FenceCircle {
                circle: FenceCircleShape {
                    center: ll(&c.center),
                    radius: c.radius_m,
                },
                inclusion: c.inclusion,
                version: Some(FENCE_SHAPE_VERSION),
            })
            .collect(),
        polygons: f
            .polygons
            .iter()
            .map(|p| FencePolygon {
                inclusion: p.inclusion,
                polygon: p.vertices.iter().map(ll).collect(),
                version: Some(FENCE_SHAPE_VERSION),
            })
            .collect(),
        version: Some(FENCE_RALLY_VERSION),
    }
}

/// QGC's rally altitudes are relative to home: an AMSL rally point is written
/// relative to the mission's home, and one that needs the terrain cannot be written.
fn rally_to_file(m: &Mission) -> Result<Vec<[f64; 3]>, ContentError> {
    m.rally
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let alt = f64::from(r.alt_m);
            let rel = match (r.frame, m.home) {
                (AltFrame::Relative, _) => alt,
                (AltFrame::Amsl, Some(h)) => alt - h.alt_amsl_m,
                (AltFrame::Amsl, None) | (AltFrame::Terrain, _) => {
                    return Err(ContentError::new(
                        format!("rallyPoints.points[{i}]"),
                        "a .plan holds rally altitudes relative to home; this one is not \
                         (terrain frame, or AMSL with no home)",
                    ));
                }
            };
            if !rel.is_finite() {
                return Err(ContentError::new(
                    format!("rallyPoints.points[{i}]"),
                    "altitude is not a number",
                ));
            }
            Ok([e7_deg(r.lat_e7), e7_deg(r.lon_e7), f32_for_text(rel as f32)])
        })
        .collect()
}

fn fence_point(lat: f64, lon: f64, place: String) -> Result<FencePoint, ContentError> {
    super::check_lat_lon(lat, lon).map_err(|msg| ContentError::new(place, msg))?;
    Ok(FencePoint::new(lat, lon))
}

fn fence_from_file(g: &GeoFence) -> Result<Geofence, ContentError> {
    let mut out = Geofence::default();
    for (i, p) in g.polygons.iter().enumerate() {
        let place = format!("geoFence.polygons[{i}].polygon");
        if p.polygon.len() < 3 {
            return Err(ContentError::new(
                place,
                format!("{} vertices is not a polygon (at least 3)", p.polygon.len()),
            ));
        }
        let vertices = p
            .polygon
            .iter()
            .enumerate()
            .map(|(k, v)| fence_point(v[0], v[1], format!("{place}[{k}]")))
            .collect::<Result<_, _>>()?;
        out.polygons.push(fence::FencePolygon {
            inclusion: p.inclusion,
            vertices,
        });
    }
    for (i, c) in g.circles.iter().enumerate() {
        let place = format!("geoFence.circles[{i}].circle");
        let r = c.circle.radius;
        if !(r.is_finite() && r > 0.0) {
            return Err(ContentError::new(
                format!("{place}.radius"),
                format!("{r} is not a positive distance"),
            ));
        }
        out.circles.push(fence::FenceCircle {
            inclusion: c.inclusion,
            center: fence_point(
                c.circle.center[0],
                c.circle.center[1],
                format!("{place}.center"),
            )?,
            radius_m: r,
        });
    }
    Ok(out)
}

fn rally_from_file(r: &RallyPoints) -> Result<Vec<RallyPoint>, ContentError> {
    r.points
        .iter()
        .enumerate()
        .map(|(i, &[lat, lon, alt])| {
            let place = format!("rallyPoints.points[{i}]");
            super::check_lat_lon(lat, lon).map_err(|msg| ContentError::new(&place, msg))?;
            if !alt.is_finite() {
                return Err(ContentError::new(place, "altitude is not a number"));
            }
            Ok(RallyPoint::new(lat, lon, alt, AltFrame::Relative))
        })
        .collect()
}

fn simple_to_model(it: &SimpleItem, i: usize) -> Result<MissionItem, ContentError> {
    let pplace = format!("mission.items[{i}].params");
    let num = |k: usize| it.params[k].unwrap_or(f64::NAN);
    let mut p4 = [0f32; 4];
    for (k, p) in p4.iter_mut().enumerate() {
        *p = num(k) as f32;
    }
    let (x, y) = if is_global(model_frame(it.frame)) {
        (num(4), num(5))
    } else {
        // Integers on the wire cannot be NaN: an unused x/y is 0.
        (it.params[4].unwrap_or(0.0), it.params[5].unwrap_or(0.0))
    };
    item_from_fields(ItemFields {
        command: it.command,
        file_frame: it.frame,
        params: p4,
        x,
        y,
        alt_m: num(6),
        autocontinue: it.auto_continue,
    })
    .map_err(|(field, msg)| match field {
        BadField::Altitude => ContentError::new(format!("{pplace}[6]"), msg),
        BadField::Position => ContentError::new(&pplace, msg),
    })
}

/// Render a mission as a QGC `.plan` document.
pub fn write_plan(mission: &Mission) -> Result<String, ContentError> {
    let file = PlanFile::from_mission(mission)?;
    let mut out = Vec::new();
    let fmt = serde_json::ser::PrettyFormatter::with_indent(b"    ");
    let mut ser = serde_json::Serializer::with_formatter(&mut out, fmt);
    file.serialize(&mut ser)
        .map_err(|e| ContentError::new("(document)", e.to_string()))?;
    let mut s =
        String::from_utf8(out).map_err(|e| ContentError::new("(document)", e.to_string()))?;
    s.push('\n');
    Ok(s)
}

/// Parse a QGC `.plan` document.
pub fn read_plan(text: &str) -> Result<Mission, ContentError> {
    from_json::<PlanHeader>(text)?.check()?;
    from_json::<PlanFile>(text)?.to_mission()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mission::{cmd, frame, mav_type};
    use serde_json::{Value, json};

    fn sample() -> Mission {
        let mut m = Mission::new(Firmware::Px4, mav_type::QUADROTOR);
        m.home = Some(Home::new(47.3977419, 8.545594, 487.989));
        m.items.push(MissionItem::nav(
            cmd::NAV_TAKEOFF,
            47.3985099,
            8.5451002,
            50.0,
            AltFrame::Relative,
            [15.0, 0.0, 0.0, f32::NAN],
        ));
        m.items.push(MissionItem::command_only(
            cmd::DO_CHANGE_SPEED,
            [1.0, 12.5, -1.0, 0.0],
        ));
        m.items.push(MissionItem::nav(
            cmd::NAV_WAYPOINT,
            47.4,
            8.55,
            620.5,
            AltFrame::Amsl,
            [0.0; 4],
        ));
        m
    }

    fn same(a: &Mission, b: &Mission) -> bool {
        a.items.len() == b.items.len()
            && a.items.iter().zip(&b.items).all(|(x, y)| {
                x.command == y.command
                    && x.frame == y.frame
                    && x.lat_e7 == y.lat_e7
                    && x.lon_e7 == y.lon_e7
                    && x.alt_m == y.alt_m
                    && x.autocontinue == y.autocontinue
                    && x.params
                        .iter()
                        .zip(&y.params)
                        .all(|(p, q)| p == q || (p.is_nan() && q.is_nan()))
            })
            && a.home == b.home
            && a.firmware == b.firmware
            && a.vehicle_type == b.vehicle_type
    }

    #[test]
    fn writes_the_fields_qgc_and_mavsdk_expect() {
        let s = write_plan(&sample()).unwrap();
        let v: Value = serde_json::from_str(&s).unwrap();
        assert_eq!(v["fileType"], "Plan");
        assert_eq!(v["version"], 1);
        assert_eq!(v["groundStation"], "mavplan");
        assert_eq!(v["geoFence"]["circles"], json!([]));
        assert_eq!(v["geoFence"]["version"], 2);
        assert_eq!(v["rallyPoints"]["points"], json!([]));
        assert_eq!(v["mission"]["version"], 2);
        assert_eq!(v["mission"]["firmwareType"], 12);
        assert_eq!(v["mission"]["vehicleType"], 2);
        assert_eq!(v["mission"]["globalPlanAltitudeMode"], 0);
        let it = &v["mission"]["items"][0];
        assert_eq!(it["type"], "SimpleItem");
        assert_eq!(it["frame"], 3);
        assert_eq!(it["doJumpId"], 1);
        assert_eq!(it["AltitudeMode"], 1);
        assert_eq!(
            it["params"],
            json!([15.0, 0.0, 0.0, null, 47.3985099, 8.5451002, 50.0])
        );
        assert_eq!(v["mission"]["items"][2]["AltitudeMode"], 2);
        assert_eq!(v["mission"]["items"][2]["params"][6], 620.5);
        assert_eq!(v["mission"]["items"][1]["doJumpId"], 2);
        assert_eq!(
            v["mission"]["plannedHomePosition"],
            json!([47.3977419, 8.545594, 487.989])
        );
        assert!(s.contains("\n    \"fileType\""), "four-space indent as QGC");
    }

    #[test]
    fn round_trips_exactly() {
        let m = sample();
        let back = read_plan(&write_plan(&m).unwrap()).unwrap();
        assert!(same(&m, &back), "{m:?}\n{back:?}");
    }

    #[test]
    fn frames_come_back_as_int_variants() {
        let m = read_plan(&write_plan(&sample()).unwrap()).unwrap();
        assert_eq!(m.items[0].frame, frame::GLOBAL_RELATIVE_ALT_INT);
        assert_eq!(m.items[1].frame, frame::MISSION);
    }

    #[test]
    fn complex_item_is_refused_by_name_and_index() {
        let s = write_plan(&sample()).unwrap();
        let mut v: Value = serde_json::from_str(&s).unwrap();
        v["mission"]["items"][1] =
            json!({"type": "ComplexItem", "complexItemType": "survey", "version": 4});
        let e = read_plan(&v.to_string()).unwrap_err();
        assert_eq!(e.place, "mission.items[1]");
        assert!(e.message.contains("survey"), "{e}");
    }

    #[test]
    fn firmware_rule() {
        let s = write_plan(&sample()).unwrap();
        for (n, want) in [
            (3, Some(Firmware::ArduPilot)),
            (12, Some(Firmware::Px4)),
            (0, Some(Firmware::Px4)),
            (8, None),
        ] {
            let mut v: Value = serde_json::from_str(&s).unwrap();
            v["mission"]["firmwareType"] = json!(n);
            let r = read_plan(&v.to_string());
            match want {
                Some(f) => assert_eq!(r.unwrap().firmware, f),
                None => assert_eq!(r.unwrap_err().place, "mission.firmwareType"),
            }
        }
    }

    #[test]
    fn bad_params_name_their_path() {
        let s = write_plan(&sample()).unwrap();
        let mut v: Value = serde_json::from_str(&s).unwrap();
        v["mission"]["items"][2]["params"][4] = json!(95.0);
        let e = read_plan(&v.to_string()).unwrap_err();
        assert_eq!(e.place, "mission.items[2].params");
        assert!(e.message.contains("latitude 95"), "{e}");
        v["mission"]["items"][2]["params"] = json!([0, 0, 0]);
        assert_eq!(
            read_plan(&v.to_string()).unwrap_err().place,
            "mission.items[2].params"
        );
        v["mission"]["items"][2]["params"] = json!([0, 0, "x", 0, 1, 1, 1]);
        assert_eq!(
            read_plan(&v.to_string()).unwrap_err().place,
            "mission.items[2].params[2]"
        );
    }

    #[test]
    fn truncated_and_wrong_type_are_refused() {
        let s = write_plan(&sample()).unwrap();
        let e = read_plan(&s[..s.len() / 2]).unwrap_err();
        assert!(e.place.starts_with("line "), "{e}");
        let e = read_plan(&s.replace("\"Plan\"", "\"GeoFence\"")).unwrap_err();
        assert_eq!(e.place, "fileType");
    }
    #[test]
    fn type_errors_name_the_full_path() {
        let s = write_plan(&sample()).unwrap();
        let mut v: Value = serde_json::from_str(&s).unwrap();
        v["mission"]["items"][1]["params"][4] = json!("north");
        let e = read_plan(&v.to_string()).unwrap_err();
        assert_eq!(e.place, "mission.items[1].params[4]");
        assert!(
            e.message.starts_with("invalid type: string \"north\""),
            "{e}"
        );
        let mut v: Value = serde_json::from_str(&s).unwrap();
        v["mission"]["items"][0]["command"] = json!(70000);
        assert_eq!(
            read_plan(&v.to_string()).unwrap_err().place,
            "mission.items[0].command"
        );
        let mut v: Value = serde_json::from_str(&s).unwrap();
        v["mission"]["cruiseSpeed"] = json!("fast");
        assert_eq!(
            read_plan(&v.to_string()).unwrap_err().place,
            "mission.cruiseSpeed"
        );
    }

    #[test]
    fn unknown_or_missing_item_type_is_refused() {
        let s = write_plan(&sample()).unwrap();
        let mut v: Value = serde_json::from_str(&s).unwrap();
        v["mission"]["items"][2]["type"] = json!("FancyItem");
        let e = read_plan(&v.to_string()).unwrap_err();
        assert_eq!(e.place, "mission.items[2].type");
        assert!(e.message.contains("FancyItem"), "{e}");
        v["mission"]["items"][2]
            .as_object_mut()
            .unwrap()
            .remove("type");
        let e = read_plan(&v.to_string()).unwrap_err();
        assert_eq!(e.place, "mission.items[2]");
        assert!(e.message.contains("`type`"), "{e}");
        let mut v: Value = serde_json::from_str(&s).unwrap();
        v["mission"]["items"][0]
            .as_object_mut()
            .unwrap()
            .remove("frame");
        let e = read_plan(&v.to_string()).unwrap_err();
        assert_eq!(e.place, "mission.items[0]");
        assert!(e.message.contains("`frame`"), "{e}");
    }

    #[test]
    fn display_fields_are_not_read() {
        // QGC's editor fields may hold anything; params and frame are the truth.
        let s = write_plan(&sample()).unwrap();
        let mut v: Value = serde_json::from_str(&s).unwrap();
        v["mission"]["items"][0]["Altitude"] = json!("tall");
        v["mission"]["items"][0]["AltitudeMode"] = json!(null);
        v["mission"]["items"][0]["doJumpId"] = json!(99);
        let back = read_plan(&v.to_string()).unwrap();
        assert!(same(&sample(), &back));
    }

    #[test]
    fn versions_are_checked_first() {
        let s = write_plan(&sample()).unwrap();
        let mut v: Value = serde_json::from_str(&s).unwrap();
        v["version"] = json!(2);
        // Even when the rest does not fit, the version is what is named.
        v["mission"]["items"] = json!("not a list");
        let e = read_plan(&v.to_string()).unwrap_err();
        assert_eq!(e.place, "version");
        let mut v: Value = serde_json::from_str(&s).unwrap();
        v["mission"]["version"] = json!(1);
        assert_eq!(
            read_plan(&v.to_string()).unwrap_err().place,
            "mission.version"
        );
        let e = read_plan(r#"{"type": "FeatureCollection"}"#).unwrap_err();
        assert_eq!(e.place, "fileType");
    }

    #[test]
    fn fence_and_rally_points_are_read_for_shape() {
        // The guide's version-2 fence: circles and polygons of [lat, lon].
        let s = write_plan(&sample()).unwrap();
        let mut v: Value = serde_json::from_str(&s).unwrap();
        v["geoFence"]["circles"] = json!([{
            "circle": {"center": [47.39, 8.54], "radius": 120.5},
            "inclusion": true, "version": 1
        }]);
        v["geoFence"]["polygons"] = json!([{
            "inclusion": false, "polygon": [[47.0, 8.0], [47.1, 8.0], [47.1, 8.1]], "version": 1
        }]);
        v["rallyPoints"]["points"] = json!([[47.4, 8.55, 500.0]]);
        let file: PlanFile = from_json(&v.to_string()).unwrap();
        assert_eq!(file.geo_fence.circles[0].circle.radius, 120.5);
        assert!(!file.geo_fence.polygons[0].inclusion);
        assert_eq!(file.rally_points.points, vec![[47.4, 8.55, 500.0]]);
        // ...and carried into the mission.
        let m = read_plan(&v.to_string()).unwrap();
        let c = m.fence.circles[0];
        assert!(c.inclusion);
        assert_eq!(
            (c.center.lat_e7, c.center.lon_e7, c.radius_m),
            (473_900_000, 85_400_000, 120.5)
        );
        let p = &m.fence.polygons[0];
        assert!(!p.inclusion);
        assert_eq!(
            p.vertices
                .iter()
                .map(|v| (v.lat_e7, v.lon_e7))
                .collect::<Vec<_>>(),
            vec![
                (470_000_000, 80_000_000),
                (471_000_000, 80_000_000),
                (471_000_000, 81_000_000)
            ]
        );
        assert_eq!(
            m.rally,
            vec![RallyPoint::new(47.4, 8.55, 500.0, AltFrame::Relative)]
        );
        let mut bad = v.clone();
        bad["geoFence"]["polygons"][0]["polygon"] = json!([[47.0, 8.0], [47.1, 8.0]]);
        assert_eq!(
            read_plan(&bad.to_string()).unwrap_err().place,
            "geoFence.polygons[0].polygon"
        );
        let mut bad = v.clone();
        bad["geoFence"]["polygons"][0]["polygon"][1] = json!([95.0, 8.0]);
        assert_eq!(
            read_plan(&bad.to_string()).unwrap_err().place,
            "geoFence.polygons[0].polygon[1]"
        );
        let mut bad = v.clone();
        bad["geoFence"]["circles"][0]["circle"]["radius"] = json!(-3.0);
        assert_eq!(
            read_plan(&bad.to_string()).unwrap_err().place,
            "geoFence.circles[0].circle.radius"
        );
        let mut bad = v.clone();
        bad["rallyPoints"]["points"][0] = json!([47.4, 181.0, 500.0]);
        assert_eq!(
            read_plan(&bad.to_string()).unwrap_err().place,
            "rallyPoints.points[0]"
        );
        v["geoFence"]["circles"][0]["circle"]["radius"] = json!("wide");
        assert_eq!(
            read_plan(&v.to_string()).unwrap_err().place,
            "geoFence.circles[0].circle.radius"
        );
    }

    #[test]
    fn fence_and_rally_points_are_written_in_qgcs_layout_and_read_back() {
        // QGC's guide, "Plan File Format": geoFence version 2 holds `polygons` (each
        // `inclusion`, `polygon` of [lat, lon], `version` 1) and `circles` (each
        // `circle` {`center` [lat, lon], `radius`}, `inclusion`, `version` 1);
        // rallyPoints version 2 holds `points` of [lat, lon, alt above home].
        let mut m = sample();
        m.fence = Geofence {
            polygons: vec![fence::FencePolygon {
                inclusion: true,
                vertices: vec![
                    FencePoint::new(47.39, 8.54),
                    FencePoint::new(47.41, 8.54),
                    FencePoint::new(47.41, 8.56),
                ],
            }],
            circles: vec![fence::FenceCircle {
                inclusion: false,
                center: FencePoint::new(47.40, 8.55),
                radius_m: 75.0,
            }],
            max_alt_amsl_m: None,
        };
        m.rally = vec![
            RallyPoint::new(47.4012345, 8.5512345, 120.25, AltFrame::Relative),
            // AMSL is written relative to the home (487.989 m).
            RallyPoint::new(47.402, 8.552, 600.0, AltFrame::Amsl),
        ];
        let s = write_plan(&m).unwrap();
        let v: Value = serde_json::from_str(&s).unwrap();
        assert_eq!(
            v["geoFence"],
            json!({
                "circles": [{"circle": {"center": [47.40, 8.55], "radius": 75.0},
                             "inclusion": false, "version": 1}],
                "polygons": [{"inclusion": true,
                              "polygon": [[47.39, 8.54], [47.41, 8.54], [47.41, 8.56]],
                              "version": 1}],
                "version": 2
            })
        );
        assert_eq!(v["rallyPoints"]["version"], 2);
        assert_eq!(
            v["rallyPoints"]["points"][0],
            json!([47.4012345, 8.5512345, 120.25])
        );
        let rel = v["rallyPoints"]["points"][1][2].as_f64().unwrap();
        assert!((rel - (600.0 - 487.989)).abs() < 1e-3, "{rel}");
        let back = read_plan(&s).unwrap();
        assert_eq!(back.fence, m.fence);
        assert_eq!(back.rally[0], m.rally[0]);
        assert_eq!(back.rally[1].frame, AltFrame::Relative);
        // A terrain-frame rally point has no place in a .plan.
        m.rally[0].frame = AltFrame::Terrain;
        assert_eq!(write_plan(&m).unwrap_err().place, "rallyPoints.points[0]");
    }

    #[test]
    fn items_keep_qgc_key_order() {
        let s = write_plan(&sample()).unwrap();
        let item =
            &s[s.find("\"AMSLAltAboveTerrain\"").unwrap()..s.find("\"SimpleItem\"").unwrap()];
        let keys: Vec<&str> = item
            .lines()
            .filter_map(|l| l.trim().strip_prefix('"'))
            .filter_map(|l| l.split_once("\":").map(|(k, _)| k))
            .collect();
        let mut sorted = keys.clone();
        sorted.sort_unstable();
        assert_eq!(keys, sorted);
        assert_eq!(keys.last(), Some(&"type"));
    }
}
