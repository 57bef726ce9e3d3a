//! Mission files against hand-written fixtures (tests/fixtures/README.md names their
//! published sources), malformed inputs, and round trips over random missions.
//!
//! Expected values are stated by hand from the fixture text, never captured from
//! mavplan's own output.

use std::path::{Path, PathBuf};

use mavplan::formats::{self, FormatError, geojson, kml, plan, waypoints};
use mavplan::mission::{Firmware, Home, Mission, MissionItem, frame};
use proptest::prelude::*;

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

/// An expected item, as hand-read from a fixture.
#[allow(clippy::too_many_arguments)]
fn item(
    command: u16,
    frame: u8,
    params: [f32; 4],
    lat_e7: i32,
    lon_e7: i32,
    alt_m: f32,
) -> MissionItem {
    MissionItem {
        command,
        frame,
        params,
        lat_e7,
        lon_e7,
        alt_m,
        autocontinue: true,
    }
}

fn params_eq(a: &[f32; 4], b: &[f32; 4]) -> bool {
    a.iter()
        .zip(b)
        .all(|(x, y)| x == y || (x.is_nan() && y.is_nan()))
}

/// Items equal: command, frame, autocontinue and params exactly, lat/lon to 1e-7
/// degree (the model's integers), altitude to 1 mm.
fn assert_items(got: &[MissionItem], want: &[MissionItem]) {
    assert_eq!(
        got.len(),
        want.len(),
        "item count\n got {got:?}\nwant {want:?}"
    );
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert_eq!(
            (g.command, g.frame, g.lat_e7, g.lon_e7, g.autocontinue),
            (w.command, w.frame, w.lat_e7, w.lon_e7, w.autocontinue),
            "item {i}"
        );
        assert!(
            (g.alt_m - w.alt_m).abs() <= 1e-3 || (g.alt_m.is_nan() && w.alt_m.is_nan()),
            "item {i} altitude {} vs {}",
            g.alt_m,
            w.alt_m
        );
        assert!(
            params_eq(&g.params, &w.params),
            "item {i} params {:?} vs {:?}",
            g.params,
            w.params
        );
    }
}

fn assert_home(got: Option<Home>, want: Option<Home>) {
    match (got, want) {
        (None, None) => {}
        (Some(g), Some(w)) => {
            assert_eq!((g.lat_e7, g.lon_e7), (w.lat_e7, w.lon_e7));
            assert!(
                (g.alt_amsl_m - w.alt_amsl_m).abs() <= 1e-3,
                "{g:?} vs {w:?}"
            );
        }
        _ => panic!("home {got:?}, expected {want:?}"),
    }
}

const NAN: f32 = f32::NAN;

#[test]
fn qgc_guide_example_reads_to_its_takeoff() {
    let m = formats::read_mission(&fixture("qgc_guide_takeoff.plan")).unwrap();
    assert_eq!(m.firmware, Firmware::Px4);
    assert_eq!(m.vehicle_type, 2);
    assert_eq!(m.cruise_speed_m_s, 15.0);
    assert_eq!(m.hover_speed_m_s, 5.0);
    assert_home(m.home, Some(Home::new(47.3977419, 8.545594, 487.989)));
    assert_items(
        &m.items,
        &[item(
            22,
            frame::GLOBAL_RELATIVE_ALT_INT,
            [15.0, 0.0, 0.0, NAN],
            473_985_099,
            85_451_002,
            50.0,
        )],
    );
}

#[test]
fn ardupilot_plane_plan_reads_every_frame() {
    let m = formats::read_mission(&fixture("ardupilot_plane.plan")).unwrap();
    assert_eq!(m.firmware, Firmware::ArduPilot);
    assert_eq!(m.vehicle_type, 1);
    assert_eq!(m.cruise_speed_m_s, 18.0);
    assert_home(m.home, Some(Home::new(-35.3632621, 149.1652374, 584.09)));
    assert_items(
        &m.items,
        &[
            item(
                22,
                frame::GLOBAL_RELATIVE_ALT_INT,
                [10.0, 0.0, 0.0, NAN],
                -353_632_621,
                1_491_652_374,
                60.0,
            ),
            item(
                16,
                frame::GLOBAL_TERRAIN_ALT_INT,
                [0.0, 0.0, 0.0, NAN],
                -353_598_000,
                1_491_687_000,
                120.0,
            ),
            item(
                16,
                frame::GLOBAL_INT,
                [0.0, 0.0, 0.0, NAN],
                -353_571_000,
                1_491_612_000,
                700.5,
            ),
            item(178, frame::MISSION, [1.0, 22.0, -1.0, 0.0], 0, 0, 0.0),
            item(20, frame::MISSION, [0.0; 4], 0, 0, 0.0),
        ],
    );
}

#[test]
fn mavlink_io_example_reads_column_nine_as_latitude() {
    let m = formats::read_mission(&fixture("mavlink_io_example.waypoints")).unwrap();
    assert_eq!(
        m.firmware,
        Firmware::ArduPilot,
        "the default for .waypoints"
    );
    // Line 0 is home: latitude 8.548 (column 9), longitude 47.376, 550 m AMSL.
    assert_home(m.home, Some(Home::new(8.548, 47.376, 550.0)));
    let wp = item(
        16,
        frame::GLOBAL_INT,
        [0.15, 0.0, 0.0, 0.0],
        85_480_000,
        473_760_000,
        550.0,
    );
    assert_items(&m.items, &[wp, wp]);
}

fn copter_items() -> Vec<MissionItem> {
    vec![
        item(
            22,
            frame::GLOBAL_RELATIVE_ALT_INT,
            [0.0; 4],
            -353_632_621,
            1_491_652_374,
            20.0,
        ),
        item(
            16,
            frame::GLOBAL_RELATIVE_ALT_INT,
            [5.0, 2.0, 0.0, 0.0],
            -353_615_000,
            1_491_652_000,
            30.5,
        ),
        item(
            16,
            frame::GLOBAL_TERRAIN_ALT_INT,
            [0.0; 4],
            -353_610_000,
            1_491_680_000,
            25.0,
        ),
        item(178, frame::MISSION, [1.0, 3.5, -1.0, 0.0], 0, 0, 0.0),
        item(
            21,
            frame::GLOBAL_RELATIVE_ALT_INT,
            [0.0; 4],
            -353_632_621,
            1_491_652_374,
            0.0,
        ),
    ]
}

#[test]
fn mission_planner_style_waypoints_read_with_tabs_or_spaces() {
    for name in ["ardupilot_copter.waypoints", "spaces.waypoints"] {
        let m = formats::read_mission(&fixture(name)).unwrap();
        assert_home(m.home, Some(Home::new(-35.3632621, 149.1652374, 584.09)));
        assert_items(&m.items, &copter_items());
    }
}

#[test]
fn do_jump_targets_follow_each_files_numbering() {
    // .plan: DO_JUMP to doJumpId 2; PX4 numbers takeoff 0, waypoint 1.
    let m = formats::read_mission(&fixture("px4_do_jump.plan")).unwrap();
    assert_eq!(m.firmware, Firmware::Px4);
    assert_eq!(m.items[2].command, 177);
    assert_eq!(m.items[2].params[..2], [1.0, 3.0]);
    // .waypoints: home is INDEX 0, takeoff 1, waypoint 2, so P1 is 2 again.
    let text = waypoints::write_waypoints(&m).unwrap();
    let jump = text.lines().nth(4).unwrap();
    assert!(jump.starts_with("3\t0\t2\t177\t2\t3\t"), "{jump}");
    let back = waypoints::read_waypoints(&text, Firmware::Px4).unwrap();
    assert_eq!(back.items[2].params[0], 1.0);
    // Read as ArduPilot instead, the same line targets ArduPilot seq 2.
    let ap = waypoints::read_waypoints(&text, Firmware::ArduPilot).unwrap();
    assert_eq!(ap.items[2].params[0], 2.0);
    // And the plan written back names doJumpId 2.
    let v: serde_json::Value = serde_json::from_str(&plan::write_plan(&m).unwrap()).unwrap();
    assert_eq!(v["mission"]["items"][2]["params"][0], 2.0);
}

/// KML as an XML parser reads it: the `kml:` prefix is the KML namespace, CDATA is
/// text (even when it looks like a closing tag), comments and other namespaces'
/// elements are not read. Expected values are the fixture's, by hand.
#[test]
fn kml_with_prefix_cdata_and_comments_reads_as_xml() {
    let m = formats::read_mission(&fixture("prefixed_cdata_comments.kml")).unwrap();
    // The commented-out Data says ardupilot; the CDATA one says px4.
    assert_eq!(m.firmware, Firmware::Px4);
    assert_eq!(m.vehicle_type, 2);
    assert_eq!(m.cruise_speed_m_s, 12.5);
    // The commented-out home at 0,0 comes later and must not replace this one.
    assert_home(m.home, Some(Home::new(46.85, -121.76, 1600.0)));
    assert_items(
        &m.items,
        &[
            item(
                22,
                frame::GLOBAL_RELATIVE_ALT_INT,
                [15.0, 0.0, 0.0, NAN],
                468_510_000,
                -1_217_600_000,
                50.0,
            ),
            item(178, frame::MISSION, [1.0, 12.5, -1.0, 0.0], 0, 0, 0.0),
        ],
    );
}

#[test]
fn waypoints_firmware_is_the_callers_choice() {
    let m =
        formats::read_mission_with(&fixture("ardupilot_copter.waypoints"), Firmware::Px4).unwrap();
    assert_eq!(m.firmware, Firmware::Px4);
    assert_eq!(m.items.len(), 5, "home is still line 0, not an item");
    let m = formats::read_mission_with(&fixture("qgc_guide_takeoff.plan"), Firmware::ArduPilot)
        .unwrap();
    assert_eq!(m.firmware, Firmware::Px4, "a .plan's firmwareType wins");
}

/// Every malformed fixture: the error names the file, the place and the problem.
#[test]
fn malformed_inputs_say_what_and_where() {
    let cases = [
        ("bad/truncated.plan", "line ", "truncated"),
        ("bad/wrong_filetype.plan", "fileType", "GeoFence"),
        ("bad/survey_complex_item.plan", "mission.items[1]", "survey"),
        ("bad/eleven_columns.waypoints", "line 3", "found 11"),
        ("bad/text_in_number.waypoints", "line 3", "\"zero\""),
        ("bad/latitude_95.waypoints", "line 3", "latitude 95"),
        ("bad/nan_longitude.waypoints", "line 4", "longitude NaN"),
    ];
    for (name, place, what) in cases {
        let e = formats::read_mission(&fixture(name)).unwrap_err();
        let text = e.to_string();
        assert!(matches!(e, FormatError::Invalid { .. }), "{name}: {text}");
        assert!(text.contains(name), "{text} should name the file");
        assert!(text.contains(place), "{text} should name {place}");
        assert!(text.contains(what), "{text} should say {what}");
    }
}

#[test]
fn missing_file_and_unknown_extension_are_errors() {
    let e = formats::read_mission(&fixture("no_such.plan")).unwrap_err();
    assert!(matches!(e, FormatError::Io { .. }), "{e}");
    let e = formats::read_mission(&fixture("README.md")).unwrap_err();
    assert!(matches!(e, FormatError::Unsupported { .. }), "{e}");
}

#[test]
fn failed_write_leaves_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let mut m = Mission::new(Firmware::Px4, 2);
    // A home, so that .waypoints refuses the altitude and not the missing home.
    m.home = Some(Home::new(47.0, 8.0, 400.0));
    m.items.push(MissionItem {
        alt_m: f32::NAN,
        ..MissionItem::nav(
            16,
            47.0,
            8.0,
            0.0,
            mavplan::mission::AltFrame::Amsl,
            [0.0; 4],
        )
    });
    for ext in ["plan", "waypoints", "geojson", "kml"] {
        let p = dir.path().join(format!("out.{ext}"));
        let e = formats::write_mission(&p, &m).unwrap_err();
        assert!(e.to_string().contains("altitude"), "{e}");
        assert!(!p.exists());
    }
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}

// ---- round trips over random missions --------------------------------------------

fn arb_param() -> impl Strategy<Value = f32> {
    prop_oneof![
        4 => -1.0e6f32..1.0e6f32,
        1 => Just(0.0f32),
        1 => Just(f32::NAN),
        1 => prop::num::f32::NORMAL,
    ]
}

fn arb_item() -> impl Strategy<Value = MissionItem> {
    let global = (
        prop_oneof![
            Just(frame::GLOBAL_INT),
            Just(frame::GLOBAL_RELATIVE_ALT_INT),
            Just(frame::GLOBAL_TERRAIN_ALT_INT)
        ],
        -900_000_000i32..=900_000_000,
        -1_800_000_000i32..=1_800_000_000,
        -500.0f32..9000.0,
    );
    let other = (
        Just(frame::MISSION),
        any::<i32>(),
        any::<i32>(),
        prop_oneof![-1.0e4f32..1.0e4, Just(f32::NAN)],
    );
    (
        any::<u16>(),
        prop_oneof![global, other],
        [arb_param(), arb_param(), arb_param(), arb_param()],
        any::<bool>(),
    )
        .prop_map(
            |(command, (frame, lat_e7, lon_e7, alt_m), params, autocontinue)| MissionItem {
                command,
                frame,
                params,
                lat_e7,
                lon_e7,
                alt_m,
                autocontinue,
            },
        )
}

fn arb_mission() -> impl Strategy<Value = Mission> {
    (
        prop_oneof![Just(Firmware::Px4), Just(Firmware::ArduPilot)],
        0u8..30,
        prop::option::of((
            -900_000_000i32..=900_000_000,
            -1_800_000_000i32..=1_800_000_000,
            -400.0f64..8000.0,
        )),
        prop::collection::vec(arb_item(), 0..25),
        0.0f64..60.0,
        0.0f64..30.0,
    )
        .prop_map(|(firmware, vehicle_type, home, items, cruise, hover)| {
            let mut m = Mission::new(firmware, vehicle_type);
            // (0, 0) is every format's "no home"; keep random homes off it.
            m.home = home.map(|(lat_e7, lon_e7, alt_amsl_m)| Home {
                lat_e7: if lat_e7 == 0 && lon_e7 == 0 {
                    1
                } else {
                    lat_e7
                },
                lon_e7,
                alt_amsl_m,
            });
            m.items = items;
            m.cruise_speed_m_s = cruise;
            m.hover_speed_m_s = hover;
            m
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    #[test]
    fn plan_round_trip_preserves_every_item(m in arb_mission()) {
        let back = plan::read_plan(&plan::write_plan(&m).unwrap()).unwrap();
        assert_items(&back.items, &m.items);
        assert_home(back.home, m.home);
        prop_assert_eq!(back.firmware, m.firmware);
        prop_assert_eq!(back.vehicle_type, m.vehicle_type);
        prop_assert_eq!(back.cruise_speed_m_s, m.cruise_speed_m_s);
        prop_assert_eq!(back.hover_speed_m_s, m.hover_speed_m_s);
        // And the text itself is a fixed point: file -> model -> file.
        prop_assert_eq!(plan::write_plan(&back).unwrap(), plan::write_plan(&m).unwrap());
    }

    #[test]
    fn waypoints_round_trip_preserves_every_item(m in arb_mission()) {
        // Line 0 is the home: a mission without one is refused, never given 0, 0, 0.
        if m.home.is_none() {
            prop_assert!(waypoints::write_waypoints(&m).is_err());
            return Ok(());
        }
        let text = waypoints::write_waypoints(&m).unwrap();
        let back = waypoints::read_waypoints(&text, m.firmware).unwrap();
        assert_items(&back.items, &m.items);
        assert_home(back.home, m.home);
        prop_assert_eq!(waypoints::write_waypoints(&back).unwrap(), text);
    }

    #[test]
    fn geojson_and_kml_read_back_what_they_write(m in arb_mission()) {
        let back = geojson::read_geojson(&geojson::write_geojson(&m, None).unwrap(), Firmware::Px4).unwrap();
        assert_items(&back.items, &m.items);
        assert_home(back.home, m.home);
        prop_assert_eq!(back.firmware, m.firmware);
        let back = kml::read_kml(&kml::write_kml(&m, None).unwrap(), Firmware::Px4).unwrap();
        assert_items(&back.items, &m.items);
        assert_home(back.home, m.home);
        prop_assert_eq!(back.firmware, m.firmware);
    }
}
