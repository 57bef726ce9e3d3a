//! GeoJSON (RFC 7946) for GIS tools and web maps: a FeatureCollection with the flight
//! path as a LineString with altitudes AMSL, the home as a Point, and every mission
//! item as a Feature whose properties carry the item as the vehicle holds it.
//!
//! RFC 7946 positions are `[longitude, latitude, altitude]`, in that order; they are
//! written through the formats module's `GeoPosition`, which decides that order.
//!
//! - Path: the drawn path when given (`mavplan plan` gives the whole flight as flown:
//!   the take-off line, every loiter-to-altitude helix and loiter circle, the turn
//!   arcs, the landing approach or the way home), else the positional items whose
//!   altitude can be made AMSL without terrain (AMSL as is; relative above the home).
//!   Terrain-frame items (and relative ones without a home) are left out of the path
//!   and their Points are two-dimensional with `"alt_amsl_m": null`.
//! - Items: `seq` (MISSION_ITEM seq; ArduPilot counts home as 0), `command`, `frame`,
//!   `altitude_m` (in the item's frame), `alt_frame`, `alt_amsl_m`, `params` (null for
//!   NaN), `autocontinue`; non-global items have a null geometry and raw `x`/`y`.
//! - The collection's foreign member `"mavplan"` holds firmware, vehicle type and
//!   speeds, so reading what we write gives the same mission back.
//!
//! The GeoJSON object types (`FeatureCollection`, `Feature`, `Geometry`) are
//! shared with the skeleton export (`mavplan skeleton`), so there is one writer.

use serde::Serialize;
use serde_json::{Map, Value};

use super::{
    BadField, ContentError, GeoPosition, ItemFields, f32_for_text, file_frame, firmware_from_name,
    firmware_name, is_global, item_alt_amsl_m, item_from_fields, model_frame, wire_seq,
};
use crate::mission::{AltFrame, Firmware, Home, Mission, MissionItem};

/// A GeoJSON FeatureCollection (RFC 7946 section 3.3) whose features carry
/// properties of type `P`, with an optional foreign member `"mavplan"` of type `M`.
#[derive(Debug, Clone, Serialize)]
#[serde(tag = "type", rename = "FeatureCollection")]
pub(crate) struct FeatureCollection<P, M = ()> {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mavplan: Option<M>,
    pub features: Vec<Feature<P>>,
}

/// A GeoJSON Feature (RFC 7946 section 3.2); a feature without a place has a `null`
/// geometry.
#[derive(Debug, Clone, Serialize)]
#[serde(tag = "type", rename = "Feature")]
pub(crate) struct Feature<P> {
    pub geometry: Option<Geometry>,
    pub properties: P,
}

/// The GeoJSON geometries mavplan writes (RFC 7946 section 3.1).
#[derive(Debug, Clone, Serialize)]
#[serde(tag = "type")]
pub(crate) enum Geometry {
    Point { coordinates: GeoPosition },
    LineString { coordinates: Vec<GeoPosition> },
}

/// GeoJSON text of a collection, pretty-printed and ending in a newline.
pub(crate) fn to_text<P: Serialize, M: Serialize>(
    fc: &FeatureCollection<P, M>,
) -> Result<String, ContentError> {
    let mut s = serde_json::to_string_pretty(fc)
        .map_err(|e| ContentError::new("(document)", e.to_string()))?;
    s.push('\n');
    Ok(s)
}

/// The collection's `"mavplan"` member: what a mission is beyond its items.
#[derive(Debug, Clone, Serialize)]
struct MissionMeta {
    firmware: &'static str,
    vehicle_type: u8,
    cruise_speed_m_s: f64,
    hover_speed_m_s: f64,
}

/// The properties of a mission's features; `role` says which feature it is.
#[derive(Debug, Clone, Serialize)]
#[serde(tag = "role", rename_all = "lowercase")]
enum MissionProps {
    Path { altitude_reference: &'static str },
    Home { alt_amsl_m: f64 },
    Waypoint(ItemProps),
}

#[derive(Debug, Clone, Serialize)]
struct ItemProps {
    seq: usize,
    command: u16,
    frame: u8,
    /// In the item's frame; `null` for NaN.
    altitude_m: Option<f64>,
    alt_frame: Option<&'static str>,
    alt_amsl_m: Option<f64>,
    /// param1..param4; `null` for NaN.
    params: [Option<f64>; 4],
    autocontinue: bool,
    /// Raw x/y of a non-global item (which has no geometry).
    #[serde(skip_serializing_if = "Option::is_none")]
    x: Option<i32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    y: Option<i32>,
}

fn alt_frame_name(f: Option<AltFrame>) -> Option<&'static str> {
    f.map(|f| match f {
        AltFrame::Amsl => "amsl",
        AltFrame::Relative => "relative",
        AltFrame::Terrain => "terrain",
    })
}

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// The path the vehicle flies, with altitudes AMSL: the drawn path if given (as
/// `(lat_deg, lon_deg, alt_amsl_m)`), else the items whose AMSL altitude is known.
pub(crate) fn path_points(
    mission: &Mission,
    route_amsl: Option<&[(f64, f64, f64)]>,
) -> Result<Vec<GeoPosition>, ContentError> {
    match route_amsl {
        Some(r) => r
            .iter()
            .enumerate()
            .map(|(k, &(lat, lon, alt))| {
                GeoPosition::new(lat, lon, Some(alt)).map_err(|m| {
                    ContentError::new(
                        format!("route[{k}]"),
                        format!("not a valid position ({lat}, {lon}, {alt} m): {m}"),
                    )
                })
            })
            .collect(),
        None => Ok(mission
            .items
            .iter()
            // A NaN altitude is refused by the item writers with its item number.
            .filter(|it| it.is_positional() && it.alt_m.is_finite())
            .filter_map(|it| {
                item_alt_amsl_m(it, mission.home.as_ref())
                    .map(|a| GeoPosition::from_e7(it.lat_e7, it.lon_e7, Some(a)))
            })
            .collect()),
    }
}

/// Render a mission as GeoJSON. `route_amsl` is the path to draw (the flight as
/// flown, or any dense route) as `(lat_deg, lon_deg, alt_amsl_m)`; without it the
/// path joins the items.
pub fn write_geojson(
    mission: &Mission,
    route_amsl: Option<&[(f64, f64, f64)]>,
) -> Result<String, ContentError> {
    let mut features = vec![Feature {
        geometry: Some(Geometry::LineString {
            coordinates: path_points(mission, route_amsl)?,
        }),
        properties: MissionProps::Path {
            altitude_reference: "amsl",
        },
    }];
    if let Some(h) = mission.home {
        features.push(Feature {
            geometry: Some(Geometry::Point {
                coordinates: GeoPosition::from_e7(h.lat_e7, h.lon_e7, Some(h.alt_amsl_m)),
            }),
            properties: MissionProps::Home {
                alt_amsl_m: h.alt_amsl_m,
            },
        });
    }
    for (i, it) in mission.items.iter().enumerate() {
        let amsl = item_alt_amsl_m(it, mission.home.as_ref()).map(|a| {
            // Keep the AMSL sum as short as the inputs (584.09 + 40 = 624.09).
            let s = format!("{a:.6}");
            s.parse::<f64>().unwrap_or(a)
        });
        let global = is_global(it.frame);
        if global && !it.alt_m.is_finite() {
            return Err(ContentError::new(
                format!("mission item {i}"),
                "altitude is not a number",
            ));
        }
        let p = |k: usize| finite(f32_for_text(it.params[k]));
        features.push(Feature {
            geometry: global.then(|| Geometry::Point {
                coordinates: GeoPosition::from_e7(it.lat_e7, it.lon_e7, amsl),
            }),
            properties: MissionProps::Waypoint(ItemProps {
                seq: wire_seq(mission, i),
                command: it.command,
                frame: file_frame(it.frame),
                altitude_m: finite(f32_for_text(it.alt_m)),
                alt_frame: alt_frame_name(it.alt_frame()),
                alt_amsl_m: amsl,
                params: [p(0), p(1), p(2), p(3)],
                autocontinue: it.autocontinue,
                x: (!global).then_some(it.lat_e7),
                y: (!global).then_some(it.lon_e7),
            }),
        });
    }
    to_text(&FeatureCollection {
        mavplan: Some(MissionMeta {
            firmware: firmware_name(mission.firmware),
            vehicle_type: mission.vehicle_type,
            cruise_speed_m_s: mission.cruise_speed_m_s,
            hover_speed_m_s: mission.hover_speed_m_s,
        }),
        features,
    })
}

/// Read back the mission items and home of a GeoJSON file as [`write_geojson`] writes
/// it. The path LineString is a drawing and is ignored. `default_firmware` is used if
/// the file has no `"mavplan"` member.
pub fn read_geojson(text: &str, default_firmware: Firmware) -> Result<Mission, ContentError> {
    let doc: Value = serde_json::from_str(text).map_err(|e| {
        ContentError::new(
            format!("line {} column {}", e.line(), e.column()),
            format!("not valid JSON ({e}); is the file truncated?"),
        )
    })?;
    if doc.get("type").and_then(Value::as_str) != Some("FeatureCollection") {
        return Err(ContentError::new(
            "type",
            "expected a GeoJSON FeatureCollection",
        ));
    }
    let meta = doc.get("mavplan");
    let firmware = match meta.and_then(|m| m.get("firmware")).and_then(Value::as_str) {
        Some(name) => firmware_from_name(name).ok_or_else(|| {
            ContentError::new("mavplan.firmware", format!("unknown firmware \"{name}\""))
        })?,
        None => default_firmware,
    };
    let vehicle_type = meta
        .and_then(|m| m.get("vehicle_type"))
        .and_then(Value::as_u64)
        .unwrap_or(0)
        .min(255) as u8;
    let mut mission = Mission::new(firmware, vehicle_type);
    if let Some(v) = meta
        .and_then(|m| m.get("cruise_speed_m_s"))
        .and_then(Value::as_f64)
    {
        mission.cruise_speed_m_s = v;
    }
    if let Some(v) = meta
        .and_then(|m| m.get("hover_speed_m_s"))
        .and_then(Value::as_f64)
    {
        mission.hover_speed_m_s = v;
    }
    let features = doc
        .get("features")
        .and_then(Value::as_array)
        .ok_or_else(|| ContentError::new("features", "expected an array of features"))?;
    let mut items: Vec<(u64, MissionItem)> = Vec::new();
    for (k, f) in features.iter().enumerate() {
        let place = format!("features[{k}]");
        let props = f.get("properties").and_then(Value::as_object);
        let role = props.and_then(|p| p.get("role")).and_then(Value::as_str);
        match (role, props) {
            (Some("home"), _) => mission.home = Some(read_home(f, &place)?),
            (Some("waypoint"), Some(p)) => items.push(read_item(f, p, &place)?),
            _ => {}
        }
    }
    if items.is_empty() && mission.home.is_none() && meta.is_none() {
        return Err(ContentError::new(
            "features",
            "no mission items: mavplan reads only GeoJSON it wrote (Features with \"role\": \"waypoint\")",
        ));
    }
    items.sort_by_key(|(seq, _)| *seq);
    mission.items = items.into_iter().map(|(_, it)| it).collect();
    Ok(mission)
}

/// The position of a Point feature, longitude first as RFC 7946 orders it.
fn point_position(f: &Value, place: &str) -> Result<GeoPosition, ContentError> {
    let g = f.get("geometry");
    let c = g
        .filter(|g| g.get("type").and_then(Value::as_str) == Some("Point"))
        .and_then(|g| g.get("coordinates"))
        .and_then(Value::as_array)
        .ok_or_else(|| ContentError::new(format!("{place}.geometry"), "expected a Point"))?;
    let cplace = format!("{place}.geometry.coordinates");
    let nums: Vec<f64> = c
        .iter()
        .map(Value::as_f64)
        .collect::<Option<_>>()
        .ok_or_else(|| ContentError::new(&cplace, "expected numbers"))?;
    GeoPosition::from_lon_lat_alt(&nums).map_err(|m| ContentError::new(cplace, m))
}

fn read_home(f: &Value, place: &str) -> Result<Home, ContentError> {
    let p = point_position(f, place)?;
    let alt = p.alt_m.ok_or_else(|| {
        ContentError::new(
            format!("{place}.geometry.coordinates"),
            "home needs an altitude AMSL",
        )
    })?;
    Ok(Home::new(p.at.lat_deg, p.at.lon_deg, alt))
}

fn read_item(
    f: &Value,
    p: &Map<String, Value>,
    place: &str,
) -> Result<(u64, MissionItem), ContentError> {
    let pp = format!("{place}.properties");
    let uint = |key: &str, max: u64| -> Result<u64, ContentError> {
        p.get(key)
            .and_then(Value::as_u64)
            .filter(|&n| n <= max)
            .ok_or_else(|| {
                ContentError::new(
                    format!("{pp}.{key}"),
                    format!("expected a whole number 0..={max}"),
                )
            })
    };
    let seq = uint("seq", u64::MAX)?;
    let command = uint("command", 65535)? as u16;
    let file_frame = uint("frame", 255)? as u8;
    let frame_model = model_frame(file_frame);
    let mut params = [f32::NAN; 4];
    let arr = p
        .get("params")
        .and_then(Value::as_array)
        .filter(|a| a.len() == 4)
        .ok_or_else(|| ContentError::new(format!("{pp}.params"), "expected 4 params"))?;
    for (k, v) in arr.iter().enumerate() {
        params[k] = match v {
            Value::Null => f32::NAN,
            v => v.as_f64().ok_or_else(|| {
                ContentError::new(format!("{pp}.params[{k}]"), "expected a number or null")
            })? as f32,
        };
    }
    let alt_m = match p.get("altitude_m") {
        Some(Value::Null) | None => f64::NAN,
        Some(v) => v
            .as_f64()
            .ok_or_else(|| ContentError::new(format!("{pp}.altitude_m"), "expected a number"))?,
    };
    let autocontinue = p
        .get("autocontinue")
        .and_then(Value::as_bool)
        .unwrap_or(true);
    let (x, y) = if is_global(frame_model) {
        let p = point_position(f, place)?;
        (p.at.lat_deg, p.at.lon_deg)
    } else {
        let g = |key: &str| p.get(key).and_then(Value::as_f64).unwrap_or(0.0);
        (g("x"), g("y"))
    };
    let item = item_from_fields(ItemFields {
        command,
        file_frame,
        params,
        x,
        y,
        alt_m,
        autocontinue,
    })
    .map_err(|(field, m)| match field {
        BadField::Altitude => ContentError::new(format!("{pp}.altitude_m"), m),
        BadField::Position => ContentError::new(format!("{place}.geometry"), m),
    })?;
    Ok((seq, item))
}

/// No-fly polygons from a GeoJSON file the operator gives: every Polygon and
/// MultiPolygon in it (a FeatureCollection, a Feature or a bare geometry), as outer
/// rings in WGS84 without the closing vertex. Holes are not read: a zone with a hole
/// is kept out of whole, which is the safe side. Any other geometry is refused by its
/// path, as are rings of fewer than three distinct vertices and positions off the globe.
pub fn read_no_fly(text: &str) -> Result<Vec<Vec<crate::coords::Wgs84>>, ContentError> {
    let v: Value = super::plan::from_json(text)?;
    let mut out = Vec::new();
    no_fly_in(&v, "(top level)", &mut out)?;
    if out.is_empty() {
        return Err(ContentError::new(
            "(top level)",
            "no Polygon or MultiPolygon in the file",
        ));
    }
    Ok(out)
}

fn no_fly_in(
    v: &Value,
    place: &str,
    out: &mut Vec<Vec<crate::coords::Wgs84>>,
) -> Result<(), ContentError> {
    let kind = v.get("type").and_then(Value::as_str).unwrap_or("");
    match kind {
        "FeatureCollection" => {
            let fs = v
                .get("features")
                .and_then(Value::as_array)
                .ok_or_else(|| ContentError::new(place, "a FeatureCollection needs `features`"))?;
            for (i, f) in fs.iter().enumerate() {
                no_fly_in(f, &format!("features[{i}]"), out)?;
            }
            Ok(())
        }
        "Feature" => match v.get("geometry") {
            Some(g) if !g.is_null() => no_fly_in(g, &format!("{place}.geometry"), out),
            _ => Ok(()),
        },
        "Polygon" => {
            let rings = v.get("coordinates").and_then(Value::as_array);
            let outer = rings
                .and_then(|r| r.first())
                .ok_or_else(|| ContentError::new(place, "a Polygon needs `coordinates`"))?;
            out.push(ring(outer, &format!("{place}.coordinates[0]"))?);
            Ok(())
        }
        "MultiPolygon" => {
            let polys = v
                .get("coordinates")
                .and_then(Value::as_array)
                .ok_or_else(|| ContentError::new(place, "a MultiPolygon needs `coordinates`"))?;
            for (i, p) in polys.iter().enumerate() {
                let outer = p.as_array().and_then(|r| r.first()).ok_or_else(|| {
                    ContentError::new(format!("{place}.coordinates[{i}]"), "not a polygon")
                })?;
                out.push(ring(outer, &format!("{place}.coordinates[{i}][0]"))?);
            }
            Ok(())
        }
        "GeometryCollection" => {
            let gs = v
                .get("geometries")
                .and_then(Value::as_array)
                .ok_or_else(|| {
                    ContentError::new(place, "a GeometryCollection needs `geometries`")
                })?;
            for (i, g) in gs.iter().enumerate() {
                no_fly_in(g, &format!("{place}.geometries[{i}]"), out)?;
            }
            Ok(())
        }
        other => Err(ContentError::new(
            place,
            format!("a no-fly zone must be a Polygon or MultiPolygon, not \"{other}\""),
        )),
    }
}

fn ring(v: &Value, place: &str) -> Result<Vec<crate::coords::Wgs84>, ContentError> {
    let pts = v
        .as_array()
        .ok_or_else(|| ContentError::new(place, "a ring is a list of positions"))?;
    let mut out: Vec<crate::coords::Wgs84> = Vec::with_capacity(pts.len());
    for (i, p) in pts.iter().enumerate() {
        let here = format!("{place}[{i}]");
        let (lon, lat) = match p.as_array().map(|a| a.as_slice()) {
            Some([lon, lat, ..]) => (lon.as_f64(), lat.as_f64()),
            _ => (None, None),
        };
        let (Some(lon), Some(lat)) = (lon, lat) else {
            return Err(ContentError::new(
                here,
                "a position is [longitude, latitude]",
            ));
        };
        let w = crate::coords::Wgs84::new(lat, lon)
            .map_err(|e| ContentError::new(&here, e.to_string()))?;
        if out.last() != Some(&w) {
            out.push(w);
        }
    }
    // RFC 7946 closes rings: the last position repeats the first.
    if out.len() > 1 && out.first() == out.last() {
        out.pop();
    }
    if out.len() < 3 {
        return Err(ContentError::new(
            place,
            format!(
                "{} distinct positions is not a polygon (at least 3)",
                out.len()
            ),
        ));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn no_fly_polygons_are_outer_rings_lat_lon_without_the_closing_vertex() {
        // RFC 7946: positions are [lon, lat]; a ring's last position repeats the first.
        let text = json!({"type": "FeatureCollection", "features": [
            {"type": "Feature", "properties": {}, "geometry": {"type": "Polygon", "coordinates": [
                [[-121.8, 46.9], [-121.7, 46.9], [-121.7, 47.0], [-121.8, 46.9]],
                [[-121.76, 46.92], [-121.74, 46.92], [-121.74, 46.94], [-121.76, 46.92]]
            ]}},
            {"type": "Feature", "properties": {}, "geometry": {"type": "MultiPolygon", "coordinates": [
                [[[10.0, 1.0], [11.0, 1.0], [11.0, 2.0], [10.0, 2.0], [10.0, 1.0]]]
            ]}}
        ]})
        .to_string();
        let zones = read_no_fly(&text).unwrap();
        assert_eq!(zones.len(), 2, "the hole is not a zone of its own");
        assert_eq!(zones[0].len(), 3);
        assert_eq!((zones[0][1].lat_deg, zones[0][1].lon_deg), (46.9, -121.7));
        assert_eq!(zones[1].len(), 4);
        let bad = json!({"type": "Feature", "geometry": {"type": "LineString",
            "coordinates": [[0.0, 0.0], [1.0, 1.0]]}})
        .to_string();
        assert_eq!(read_no_fly(&bad).unwrap_err().place, "(top level).geometry");
        let bad =
            json!({"type": "Polygon", "coordinates": [[[0.0, 0.0], [1.0, 95.0], [1.0, 0.0]]]})
                .to_string();
        assert_eq!(
            read_no_fly(&bad).unwrap_err().place,
            "(top level).coordinates[0][1]"
        );
        let bad = json!({"type": "Polygon", "coordinates": [[[0.0, 0.0], [1.0, 1.0], [0.0, 0.0]]]})
            .to_string();
        assert!(
            read_no_fly(&bad)
                .unwrap_err()
                .message
                .contains("at least 3")
        );
    }

    #[test]
    fn path_is_lon_lat_amsl_and_skips_terrain_items() {
        let v: Value = serde_json::from_str(
            &write_geojson(&crate::formats::test_missions::mixed_frames(), None).unwrap(),
        )
        .unwrap();
        let path = &v["features"][0];
        assert_eq!(path["geometry"]["type"], "LineString");
        // Hand-computed: takeoff 1600 + 50 above home; terrain item left out; AMSL 1900.
        assert_eq!(
            path["geometry"]["coordinates"],
            json!([[-121.76, 46.85, 1650.0], [-121.74, 46.87, 1900.0]])
        );
        let terrain = &v["features"][3];
        assert_eq!(terrain["properties"]["seq"], 2);
        assert_eq!(terrain["properties"]["alt_frame"], "terrain");
        assert_eq!(terrain["properties"]["alt_amsl_m"], Value::Null);
        assert_eq!(terrain["geometry"]["coordinates"], json!([-121.75, 46.86]));
    }

    #[test]
    fn route_replaces_the_path() {
        let route = [(46.85, -121.76, 1650.0), (46.851, -121.759, 1655.5)];
        let v: Value = serde_json::from_str(
            &write_geojson(&crate::formats::test_missions::mixed_frames(), Some(&route)).unwrap(),
        )
        .unwrap();
        assert_eq!(
            v["features"][0]["geometry"]["coordinates"][1],
            json!([-121.759, 46.851, 1655.5])
        );
    }

    #[test]
    fn reads_back_what_it_writes() {
        let m = crate::formats::test_missions::mixed_frames();
        let back = read_geojson(&write_geojson(&m, None).unwrap(), Firmware::Px4).unwrap();
        assert_eq!(back.firmware, Firmware::ArduPilot);
        assert_eq!(back.home, m.home);
        assert_eq!(back.items.len(), 4);
        for (a, b) in m.items.iter().zip(&back.items) {
            assert_eq!(
                (a.command, a.frame, a.lat_e7, a.lon_e7, a.alt_m),
                (b.command, b.frame, b.lat_e7, b.lon_e7, b.alt_m)
            );
        }
        assert!(back.items[3].params[3].is_nan());
        assert_eq!(back.items[3].params[1], 20.0);
    }

    #[test]
    fn foreign_geojson_is_refused_clearly() {
        let e = read_geojson(
            r#"{"type":"FeatureCollection","features":[]}"#,
            Firmware::Px4,
        )
        .unwrap_err();
        assert!(e.message.contains("waypoint"), "{e}");
        let e = read_geojson(r#"{"type":"Feature"}"#, Firmware::Px4).unwrap_err();
        assert_eq!(e.place, "type");
    }
}
