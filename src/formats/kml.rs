//! KML 2.2 for Google Earth: the flight path (the whole flight as flown, when given:
//! take-off, helices, turns, approach or way home) as a LineString with
//! `<altitudeMode>absolute</altitudeMode>` (metres AMSL), a Placemark for the home and
//! one per mission item, coordinates `lon,lat,alt` as KML orders them (written and
//! read through the formats module's `GeoPosition`, which decides that order).
//!
//! Terrain-frame items are drawn `relativeToGround` (KML's own "above the terrain"),
//! relative items without a home are clamped to the ground; both stay out of the
//! AMSL path. Every item Placemark carries the item in `<ExtendedData>` so that
//! [`read_kml`] can read back what [`write_kml`] wrote.
//!
//! The reader is an XML parser (quick-xml) with namespaces: elements count when they
//! are in the KML 2.2 namespace (or Google's older ones, or in no namespace at all),
//! whatever prefix names it (`<kml:Placemark>`); elements of other namespaces
//! (`gx:`, `atom:`) are skipped with everything inside them. Comments, CDATA and
//! character references are read as XML defines them. KML from other tools (without
//! mavplan's data) is refused with a message saying so: what each placemark means
//! would be a guess.

use std::fmt::Write as _;

use quick_xml::NsReader;
use quick_xml::events::{BytesStart, Event};
use quick_xml::name::ResolveResult;

use super::{
    ContentError, GeoPosition, ItemFields, f32_for_text, file_frame, firmware_from_name,
    firmware_name, is_global, item_alt_amsl_m, item_from_fields, model_frame, wire_seq,
};
use crate::mission::{AltFrame, Firmware, Home, Mission, MissionItem};

/// The namespace of KML 2.2 (OGC 07-147r2); Google Earth also wrote 2.0 and 2.1 under
/// its own.
const KML_NAMESPACE: &[u8] = b"http://www.opengis.net/kml/2.2";
const GOOGLE_KML_NAMESPACE_PREFIX: &[u8] = b"http://earth.google.com/kml/";

fn escape(s: &str) -> std::borrow::Cow<'_, str> {
    quick_xml::escape::escape(s)
}

fn data(out: &mut String, name: &str, value: impl std::fmt::Display) {
    let _ = writeln!(
        out,
        "        <Data name=\"{}\"><value>{}</value></Data>",
        escape(name),
        escape(&value.to_string())
    );
}

fn opt_num(x: f64) -> String {
    if x.is_finite() {
        x.to_string()
    } else {
        "nan".into()
    }
}

/// `lon,lat[,alt]` as `<coordinates>` holds one position.
fn coordinates(p: &GeoPosition) -> String {
    let nums: Vec<String> = p.lon_lat_alt().iter().map(f64::to_string).collect();
    nums.join(",")
}

/// Render a mission as KML. `route_amsl` is the path to draw (the flight as flown,
/// or any dense route) as `(lat_deg, lon_deg, alt_amsl_m)`; without it the path
/// joins the items.
pub fn write_kml(
    mission: &Mission,
    route_amsl: Option<&[(f64, f64, f64)]>,
) -> Result<String, ContentError> {
    let path = super::geojson::path_points(mission, route_amsl)?;
    let mut out = String::new();
    out.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    out.push_str("<kml xmlns=\"http://www.opengis.net/kml/2.2\">\n<Document>\n");
    out.push_str("  <name>mavplan mission</name>\n  <ExtendedData>\n");
    data(&mut out, "firmware", firmware_name(mission.firmware));
    data(&mut out, "vehicle_type", mission.vehicle_type);
    data(&mut out, "cruise_speed_m_s", mission.cruise_speed_m_s);
    data(&mut out, "hover_speed_m_s", mission.hover_speed_m_s);
    out.push_str("  </ExtendedData>\n");
    out.push_str("  <Placemark>\n    <name>Flight path</name>\n    <LineString>\n");
    out.push_str("      <altitudeMode>absolute</altitudeMode>\n      <coordinates>\n");
    for p in &path {
        let _ = writeln!(out, "        {}", coordinates(p));
    }
    out.push_str("      </coordinates>\n    </LineString>\n  </Placemark>\n");
    if let Some(h) = mission.home {
        out.push_str("  <Placemark>\n    <name>Home</name>\n    <ExtendedData>\n");
        data(&mut out, "role", "home");
        out.push_str("    </ExtendedData>\n");
        let _ = writeln!(
            out,
            "    <Point><altitudeMode>absolute</altitudeMode><coordinates>{}</coordinates></Point>",
            coordinates(&GeoPosition::from_e7(
                h.lat_e7,
                h.lon_e7,
                Some(h.alt_amsl_m)
            ))
        );
        out.push_str("  </Placemark>\n");
    }
    for (i, it) in mission.items.iter().enumerate() {
        let seq = wire_seq(mission, i);
        let global = is_global(it.frame);
        if global && !it.alt_m.is_finite() {
            return Err(ContentError::new(
                format!("mission item {i}"),
                "altitude is not a number",
            ));
        }
        let _ = writeln!(
            out,
            "  <Placemark>\n    <name>{seq}: MAV_CMD {}</name>\n    <ExtendedData>",
            it.command
        );
        data(&mut out, "role", "waypoint");
        data(&mut out, "seq", seq);
        data(&mut out, "command", it.command);
        data(&mut out, "frame", file_frame(it.frame));
        data(&mut out, "altitude_m", opt_num(f32_for_text(it.alt_m)));
        for (k, p) in it.params.iter().enumerate() {
            data(
                &mut out,
                &format!("param{}", k + 1),
                opt_num(f32_for_text(*p)),
            );
        }
        data(&mut out, "autocontinue", u8::from(it.autocontinue));
        if !global {
            data(&mut out, "x", it.lat_e7);
            data(&mut out, "y", it.lon_e7);
        }
        out.push_str("    </ExtendedData>\n");
        if global {
            let (mode, alt) = match (it.alt_frame(), item_alt_amsl_m(it, mission.home.as_ref())) {
                (_, Some(a)) => ("absolute", a),
                (Some(AltFrame::Terrain), None) => ("relativeToGround", f32_for_text(it.alt_m)),
                _ => ("clampToGround", 0.0),
            };
            let _ = writeln!(
                out,
                "    <Point><altitudeMode>{mode}</altitudeMode><coordinates>{}</coordinates></Point>",
                coordinates(&GeoPosition::from_e7(it.lat_e7, it.lon_e7, Some(alt)))
            );
        }
        out.push_str("  </Placemark>\n");
    }
    out.push_str("</Document>\n</kml>\n");
    Ok(out)
}

// ---- reading ------------------------------------------------------------------------

/// A KML element as read: its local name (prefix dropped once the namespace is
/// known to be KML's), unprefixed attributes, text (character data, CDATA and
/// references, in order) and KML child elements.
#[derive(Debug, Default)]
struct Element {
    name: String,
    attrs: Vec<(String, String)>,
    text: String,
    children: Vec<Element>,
    line: usize,
}

impl Element {
    fn child(&self, name: &str) -> Option<&Element> {
        self.children.iter().find(|c| c.name == name)
    }

    fn attr(&self, name: &str) -> Option<&str> {
        self.attrs
            .iter()
            .find(|(k, _)| k == name)
            .map(|(_, v)| v.as_str())
    }

    /// Every descendant called `name`, in document order.
    fn descendants<'a>(&'a self, name: &str, out: &mut Vec<&'a Element>) {
        for c in &self.children {
            if c.name == name {
                out.push(c);
            }
            c.descendants(name, out);
        }
    }

    /// `<Data name="k"><value>v</value></Data>` pairs of this element's
    /// `<ExtendedData>`.
    fn data_pairs(&self) -> Vec<(&str, &str)> {
        let Some(ext) = self.child("ExtendedData") else {
            return Vec::new();
        };
        ext.children
            .iter()
            .filter(|d| d.name == "Data")
            .filter_map(|d| Some((d.attr("name")?, d.child("value")?.text.trim())))
            .collect()
    }
}

fn is_kml(ns: &ResolveResult) -> bool {
    match ns {
        // No namespace declared at all: plain `<kml>` as some tools write it.
        ResolveResult::Unbound => true,
        ResolveResult::Bound(n) => {
            n.as_ref() == KML_NAMESPACE || n.as_ref().starts_with(GOOGLE_KML_NAMESPACE_PREFIX)
        }
        ResolveResult::Unknown(_) => false,
    }
}

/// Line numbers of byte offsets, counted forward as the reader moves on.
struct Lines<'a> {
    text: &'a str,
    pos: usize,
    line: usize,
}

impl Lines<'_> {
    fn at(&mut self, pos: usize) -> usize {
        let pos = pos.min(self.text.len());
        if pos >= self.pos {
            self.line += self.text.as_bytes()[self.pos..pos]
                .iter()
                .filter(|&&b| b == b'\n')
                .count();
            self.pos = pos;
        }
        self.line
    }
}

fn element(start: &BytesStart, line: usize) -> Result<Element, String> {
    let name = String::from_utf8_lossy(start.local_name().as_ref()).into_owned();
    let mut attrs = Vec::new();
    for a in start.attributes() {
        let a = a.map_err(|e| e.to_string())?;
        // Prefixed attributes (xmlns:*, xsi:*) are not KML's.
        if a.key.prefix().is_some() {
            continue;
        }
        let value = a
            .normalized_value(quick_xml::XmlVersion::Implicit1_0)
            .map_err(|e| e.to_string())?;
        attrs.push((
            String::from_utf8_lossy(a.key.local_name().as_ref()).into_owned(),
            value.into_owned(),
        ));
    }
    Ok(Element {
        name,
        attrs,
        line,
        ..Element::default()
    })
}

/// Parse XML into its KML elements under a nameless root.
fn parse_kml_tree(text: &str) -> Result<Element, ContentError> {
    let mut reader = NsReader::from_str(text);
    let mut lines = Lines {
        text,
        pos: 0,
        line: 1,
    };
    let mut stack = vec![Element::default()];
    // Depth inside an element of another namespace, whose content is skipped.
    let mut foreign = 0usize;
    loop {
        let start_pos = reader.buffer_position() as usize;
        let (ns, event) = match reader.read_resolved_event() {
            Ok((ns, ev)) => (is_kml(&ns), ev),
            Err(e) => {
                let line = lines.at(reader.error_position() as usize);
                return Err(ContentError::new(
                    format!("line {line}"),
                    format!("not well-formed XML ({e})"),
                ));
            }
        };
        let line = lines.at(start_pos);
        let bad = |m: String| ContentError::new(format!("line {line}"), m);
        let top = stack.len() - 1;
        match event {
            Event::Start(s) => {
                if foreign > 0 || !ns {
                    foreign += 1;
                } else {
                    stack.push(element(&s, line).map_err(bad)?);
                }
            }
            Event::Empty(s) if foreign == 0 && ns => {
                let el = element(&s, line).map_err(bad)?;
                stack[top].children.push(el);
            }
            Event::End(_) => {
                if foreign > 0 {
                    foreign -= 1;
                } else if let Some(el) = stack.pop().filter(|_| top > 0) {
                    stack[top - 1].children.push(el);
                } else {
                    return Err(bad("a closing tag without its opening tag".into()));
                }
            }
            Event::Text(t) if foreign == 0 => {
                stack[top]
                    .text
                    .push_str(&t.xml10_content().map_err(|e| bad(e.to_string()))?);
            }
            Event::CData(t) if foreign == 0 => {
                stack[top]
                    .text
                    .push_str(&t.xml10_content().map_err(|e| bad(e.to_string()))?);
            }
            Event::GeneralRef(r) if foreign == 0 => {
                let ch = if r.is_char_ref() {
                    r.resolve_char_ref()
                        .map_err(|e| bad(e.to_string()))?
                        .map(String::from)
                } else {
                    let name = r.decode().map_err(|e| bad(e.to_string()))?;
                    quick_xml::escape::resolve_predefined_entity(&name).map(String::from)
                };
                let ch = ch.ok_or_else(|| {
                    bad(format!(
                        "unknown entity &{};",
                        String::from_utf8_lossy(r.as_ref())
                    ))
                })?;
                stack[top].text.push_str(&ch);
            }
            Event::Eof => break,
            // Comments, processing instructions, the declaration, a DOCTYPE, and
            // text inside foreign elements.
            _ => {}
        }
    }
    if stack.len() > 1 {
        let open = stack.last().map_or("", |e| e.name.as_str());
        return Err(ContentError::new(
            format!("line {}", lines.at(text.len())),
            format!("the document ends inside <{open}> (is the file truncated?)"),
        ));
    }
    Ok(stack.pop().unwrap_or_default())
}

/// Read back the home and items of a KML file as [`write_kml`] writes it (the
/// `<ExtendedData>` of each Placemark); the path is a drawing and is ignored.
pub fn read_kml(text: &str, default_firmware: Firmware) -> Result<Mission, ContentError> {
    let root = parse_kml_tree(text)?;
    let kml = root
        .child("kml")
        .ok_or_else(|| ContentError::new("(document)", "not a KML document (no <kml> element)"))?;
    // Mission data sits on the Document (KML's container); Placemarks may be in
    // Folders below it.
    let head = kml
        .child("Document")
        .map(Element::data_pairs)
        .unwrap_or_default();
    let hget = |k: &str| head.iter().find(|(n, _)| *n == k).map(|(_, v)| *v);
    let firmware = match hget("firmware") {
        Some(name) => firmware_from_name(name).ok_or_else(|| {
            ContentError::new(
                "Document/ExtendedData firmware",
                format!("unknown firmware \"{name}\""),
            )
        })?,
        None => default_firmware,
    };
    let vehicle_type = hget("vehicle_type")
        .and_then(|v| v.parse::<u8>().ok())
        .unwrap_or(0);
    let mut mission = Mission::new(firmware, vehicle_type);
    if let Some(v) = hget("cruise_speed_m_s").and_then(|v| v.parse().ok()) {
        mission.cruise_speed_m_s = v;
    }
    if let Some(v) = hget("hover_speed_m_s").and_then(|v| v.parse().ok()) {
        mission.hover_speed_m_s = v;
    }
    let mut placemarks = Vec::new();
    kml.descendants("Placemark", &mut placemarks);
    let mut items: Vec<(u64, MissionItem)> = Vec::new();
    for (k, pm) in placemarks.iter().enumerate() {
        let place = format!("Placemark {k} (line {})", pm.line);
        let pairs = pm.data_pairs();
        let get = |key: &str| pairs.iter().find(|(n, _)| *n == key).map(|(_, v)| *v);
        let coords = pm
            .child("Point")
            .and_then(|p| p.child("coordinates"))
            .map(|c| c.text.trim());
        match get("role") {
            Some("home") => {
                let p = parse_point(coords, &place)?;
                let alt = p
                    .alt_m
                    .ok_or_else(|| ContentError::new(&place, "home needs an altitude AMSL"))?;
                mission.home = Some(Home::new(p.at.lat_deg, p.at.lon_deg, alt));
            }
            Some("waypoint") => items.push(read_item(&get, coords, &place)?),
            _ => {}
        }
    }
    if items.is_empty() && mission.home.is_none() && hget("firmware").is_none() {
        return Err(ContentError::new(
            "(document)",
            "no mission items: mavplan reads only KML it wrote (Placemarks with ExtendedData role=waypoint); \
             convert other KML to a .plan in QGroundControl",
        ));
    }
    items.sort_by_key(|(s, _)| *s);
    mission.items = items.into_iter().map(|(_, it)| it).collect();
    Ok(mission)
}

/// One `lon,lat[,alt]` tuple of a Point's `<coordinates>`.
fn parse_point(coords: Option<&str>, place: &str) -> Result<GeoPosition, ContentError> {
    let c = coords.ok_or_else(|| ContentError::new(place, "missing <Point><coordinates>"))?;
    let nums: Vec<f64> = c
        .split(',')
        .map(|s| s.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| {
            ContentError::new(place, format!("<coordinates> \"{c}\" is not lon,lat[,alt]"))
        })?;
    GeoPosition::from_lon_lat_alt(&nums)
        .map_err(|m| ContentError::new(place, format!("<coordinates> \"{c}\": {m}")))
}

fn read_item<'a>(
    get: &dyn Fn(&str) -> Option<&'a str>,
    coords: Option<&str>,
    place: &str,
) -> Result<(u64, MissionItem), ContentError> {
    let num = |key: &str| -> Result<f64, ContentError> {
        let v =
            get(key).ok_or_else(|| ContentError::new(place, format!("missing Data \"{key}\"")))?;
        v.parse::<f64>().map_err(|_| {
            ContentError::new(place, format!("Data \"{key}\": \"{v}\" is not a number"))
        })
    };
    let uint = |key: &str, max: f64| -> Result<f64, ContentError> {
        let v = num(key)?;
        if v.fract() != 0.0 || !(0.0..=max).contains(&v) {
            return Err(ContentError::new(
                place,
                format!("Data \"{key}\": {v} is not a whole number 0..={max}"),
            ));
        }
        Ok(v)
    };
    let seq = uint("seq", u32::MAX as f64)? as u64;
    let command = uint("command", 65535.0)? as u16;
    let file_frame = uint("frame", 255.0)? as u8;
    let frame_model = model_frame(file_frame);
    let alt_m = num("altitude_m")?;
    let mut params = [0f32; 4];
    for (k, p) in params.iter_mut().enumerate() {
        *p = num(&format!("param{}", k + 1))? as f32;
    }
    let autocontinue = uint("autocontinue", 1.0)? == 1.0;
    let (x, y) = if is_global(frame_model) {
        let p = parse_point(coords, place)?;
        (p.at.lat_deg, p.at.lon_deg)
    } else {
        (num("x")?, num("y")?)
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
    .map_err(|(_, m)| ContentError::new(place, m))?;
    Ok((seq, item))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn path_is_absolute_lon_lat_alt() {
        let s = write_kml(&crate::formats::test_missions::mixed_frames(), None).unwrap();
        assert!(s.contains("<altitudeMode>absolute</altitudeMode>"));
        // Hand-computed: home 1600 m AMSL + 50 m relative = 1650 m AMSL.
        assert!(s.contains("        -121.76,46.85,1650\n"), "{s}");
        assert!(s.contains("<altitudeMode>relativeToGround</altitudeMode><coordinates>-121.75,46.86,80</coordinates>"));
    }

    #[test]
    fn reads_back_what_it_writes() {
        // The file's firmware wins over the reader's default.
        let mut m = crate::formats::test_missions::mixed_frames();
        m.firmware = Firmware::Px4;
        let back = read_kml(&write_kml(&m, None).unwrap(), Firmware::ArduPilot).unwrap();
        assert_eq!(back.firmware, Firmware::Px4);
        assert_eq!(back.home, m.home);
        assert_eq!(back.items.len(), m.items.len());
        for (a, b) in m.items.iter().zip(&back.items) {
            assert_eq!(
                (a.command, a.frame, a.lat_e7, a.lon_e7, a.alt_m),
                (b.command, b.frame, b.lat_e7, b.lon_e7, b.alt_m)
            );
        }
        assert!(back.items[3].params[3].is_nan()); // the DO_CHANGE_SPEED item
    }

    #[test]
    fn foreign_kml_is_refused_clearly() {
        let e = read_kml("<kml><Document><Placemark><Point><coordinates>1,2,3</coordinates></Point></Placemark></Document></kml>", Firmware::Px4).unwrap_err();
        assert!(e.message.contains("only KML it wrote"), "{e}");
        assert!(read_kml("hello", Firmware::Px4).is_err());
    }
    /// A one-item mission in the default KML namespace, with `extra` inside the item's
    /// Placemark.
    fn one_item(value_of_firmware: &str, extra: &str) -> String {
        format!(
            r#"<kml xmlns="http://www.opengis.net/kml/2.2" xmlns:o="urn:example:other">
<Document><ExtendedData><Data name="firmware"><value>{value_of_firmware}</value></Data></ExtendedData>
<Placemark>{extra}<ExtendedData>
<Data name="role"><value>waypoint</value></Data><Data name="seq"><value>0</value></Data>
<Data name="command"><value>16</value></Data><Data name="frame"><value>0</value></Data>
<Data name="altitude_m"><value>700</value></Data><Data name="param1"><value>0</value></Data>
<Data name="param2"><value>0</value></Data><Data name="param3"><value>0</value></Data>
<Data name="param4"><value>0</value></Data><Data name="autocontinue"><value>1</value></Data>
</ExtendedData><Point><coordinates>8.5,47.25,700</coordinates></Point></Placemark>
</Document></kml>"#
        )
    }

    #[test]
    fn references_are_resolved_as_xml_defines_them() {
        // &#x70; is "p", &#52; is "4": the firmware reads as px4.
        let m = read_kml(&one_item("&#x70;x&#52;", ""), Firmware::ArduPilot).unwrap();
        assert_eq!(m.firmware, Firmware::Px4);
        assert_eq!(
            (m.items[0].lat_e7, m.items[0].lon_e7),
            (472_500_000, 85_000_000)
        );
        let e = read_kml(&one_item("&bogus;", ""), Firmware::Px4).unwrap_err();
        assert!(e.message.contains("bogus"), "{e}");
    }

    #[test]
    fn other_namespaces_are_skipped_with_their_content() {
        // An element of another namespace, even one called Point, is not KML's.
        let extra = "<o:Point><o:coordinates>0,0,0</o:coordinates></o:Point>";
        let m = read_kml(&one_item("px4", extra), Firmware::ArduPilot).unwrap();
        assert_eq!(m.items[0].lat_e7, 472_500_000);
        let extra = "<o:Placemark><ExtendedData><Data name=\"role\"><value>home</value></Data></ExtendedData></o:Placemark>";
        let m = read_kml(&one_item("px4", extra), Firmware::ArduPilot).unwrap();
        assert_eq!(m.home, None);
    }

    #[test]
    fn broken_xml_is_refused_with_its_line() {
        let text = one_item("px4", "");
        let cut = &text[..text.find("<Point>").unwrap()];
        let e = read_kml(cut, Firmware::Px4).unwrap_err();
        assert!(e.place.starts_with("line "), "{e}");
        let e = read_kml(
            &text.replace("</Data><Data name=\"seq\">", "</Dta><Data name=\"seq\">"),
            Firmware::Px4,
        )
        .unwrap_err();
        assert_eq!(e.place, "line 4", "{e}");
    }

    #[test]
    fn writer_escapes_what_xml_needs() {
        assert_eq!(escape("a<b & \"c\""), "a&lt;b &amp; &quot;c&quot;");
    }
}
