//! Every `.waypoints` file mavplan writes loads in pymavlink's `mavwp.MAVWPLoader`
//! (the independent implementation MAVProxy uses), and the items it sees are ours.
//!
//! The peer is `tests/peers/wp_load.py`. A missing pymavlink is a failure, not a skip.

use std::path::{Path, PathBuf};
use std::process::Command;

use mavplan::formats::{self, file_frame, is_global};
use mavplan::mission::{AltFrame, Firmware, Home, Mission, MissionItem, cmd, frame, mav_type};
use serde_json::Value;

fn peer_load(file: &Path) -> Vec<Value> {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/peers/wp_load.py");
    let out = Command::new("python3")
        .arg(&script)
        .arg(file)
        .output()
        .unwrap_or_else(|e| {
            panic!("cannot run python3 ({e}); install Python 3 and `pip install pymavlink`")
        });
    let stderr = String::from_utf8_lossy(&out.stderr);
    match out.status.code() {
        Some(0) => {}
        Some(2) => panic!("pymavlink is missing: pip install pymavlink ({stderr})"),
        _ => panic!("pymavlink refused {}: {stderr}", file.display()),
    }
    let v: Value = serde_json::from_slice(&out.stdout).expect("peer prints JSON");
    v.as_array().expect("a list of items").clone()
}

fn num(v: &Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

/// The peer's items are our wire items (home at seq 0, then the mission).
fn check(mission: &Mission, dir: &Path, name: &str) {
    let path: PathBuf = dir.join(name);
    formats::write_mission(&path, mission).unwrap();
    let got = peer_load(&path);
    let mut ap = mission.clone();
    formats::set_firmware(&mut ap, Firmware::ArduPilot);
    let want = ap.to_wire_items();
    assert_eq!(got.len(), want.len(), "{name}: item count");
    for (seq, (g, w)) in got.iter().zip(&want).enumerate() {
        let ctx = format!("{name} seq {seq}: {g}");
        assert_eq!(g["seq"], seq, "{ctx}");
        assert_eq!(g["current"], u8::from(seq == 0), "{ctx}");
        assert_eq!(g["frame"], file_frame(w.frame), "{ctx}");
        assert_eq!(g["command"], w.command, "{ctx}");
        assert_eq!(g["autocontinue"], u8::from(w.autocontinue), "{ctx}");
        for k in 0..4 {
            let (gp, wp) = (num(&g["params"][k]), w.params[k] as f64);
            assert!(
                (gp.is_nan() && wp.is_nan()) || (gp - wp).abs() <= wp.abs() * 1e-6,
                "{ctx}: param{} {gp} vs {wp}",
                k + 1
            );
        }
        let (gx, gy) = (num(&g["x"]), num(&g["y"]));
        if is_global(w.frame) {
            assert!(
                (gx - w.lat_e7 as f64 * 1e-7).abs() <= 0.5e-7,
                "{ctx}: latitude"
            );
            assert!(
                (gy - w.lon_e7 as f64 * 1e-7).abs() <= 0.5e-7,
                "{ctx}: longitude"
            );
        } else {
            assert_eq!((gx, gy), (w.lat_e7 as f64, w.lon_e7 as f64), "{ctx}");
        }
        let wz = if seq == 0 {
            mission.home.map_or(0.0, |h| h.alt_amsl_m)
        } else {
            w.alt_m as f64
        };
        let gz = num(&g["z"]);
        assert!(
            (gz - wz).abs() <= 1e-3 || (gz.is_nan() && wz.is_nan()),
            "{ctx}: altitude {gz} vs {wz}"
        );
    }
}

/// A small deterministic generator, so the big mission is the same on every run.
struct XorShift(u64);
impl XorShift {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (self.next() % 1_000_000_007) as f64 / 1_000_000_007.0
    }
}

#[test]
fn pymavlink_loads_what_we_write() {
    let dir = tempfile::tempdir().unwrap();

    // The hand-written fixtures, read and written back.
    for name in [
        "ardupilot_copter.waypoints",
        "ardupilot_plane.plan",
        "qgc_guide_takeoff.plan",
    ] {
        let src = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/fixtures")
            .join(name);
        let m = formats::read_mission(&src).unwrap();
        check(&m, dir.path(), &format!("{name}.waypoints"));
    }

    // A PX4 mission (its items numbered from 0, so DO_JUMP targets move). Without a
    // home it is refused: line 0 would be a home of 0, 0, 0 (issue #12).
    let mut px4 = Mission::new(Firmware::Px4, mav_type::FIXED_WING);
    assert!(formats::write_mission(&dir.path().join("none.waypoints"), &px4).is_err());
    px4.home = Some(Home::new(46.85, -121.76, 500.0));
    px4.items.push(MissionItem::nav(
        cmd::NAV_TAKEOFF,
        46.85,
        -121.76,
        50.0,
        AltFrame::Relative,
        [15.0, 0.0, 0.0, f32::NAN],
    ));
    px4.items.push(MissionItem::nav(
        cmd::NAV_WAYPOINT,
        -89.9999999,
        179.9999999,
        1234.567,
        AltFrame::Amsl,
        [0.0; 4],
    ));
    px4.items.push(MissionItem::command_only(
        cmd::DO_JUMP,
        [1.0, 2.0, 0.0, 0.0],
    ));
    check(&px4, dir.path(), "px4.waypoints");
    // By hand: the DO_JUMP to PX4 item 1 is ArduPilot/file seq 2 (home is line 0).
    let got = peer_load(&dir.path().join("px4.waypoints"));
    assert_eq!(got[3]["command"], 177);
    assert_eq!(got[3]["params"][0], 2.0);

    // Many random items in every frame the tool writes.
    let mut r = XorShift(0x9E37_79B9_7F4A_7C15);
    let mut big = Mission::new(Firmware::ArduPilot, mav_type::QUADROTOR);
    big.home = Some(Home::new(
        r.range(-90.0, 90.0),
        r.range(-180.0, 180.0),
        r.range(-100.0, 5000.0),
    ));
    for _ in 0..300 {
        let frame_kind = r.next() % 4;
        let params = [
            r.range(-1000.0, 1000.0) as f32,
            r.range(0.0, 100.0) as f32,
            if r.next().is_multiple_of(3) {
                f32::NAN
            } else {
                r.range(-1.0, 1.0) as f32
            },
            r.range(-360.0, 360.0) as f32,
        ];
        let it = match frame_kind {
            0 => MissionItem::nav(
                16,
                r.range(-90.0, 90.0),
                r.range(-180.0, 180.0),
                r.range(-400.0, 9000.0),
                AltFrame::Amsl,
                params,
            ),
            1 => MissionItem::nav(
                16,
                r.range(-90.0, 90.0),
                r.range(-180.0, 180.0),
                r.range(0.0, 500.0),
                AltFrame::Relative,
                params,
            ),
            2 => MissionItem::nav(
                31,
                r.range(-90.0, 90.0),
                r.range(-180.0, 180.0),
                r.range(0.0, 500.0),
                AltFrame::Terrain,
                params,
            ),
            _ => MissionItem {
                lat_e7: (r.next() % 2000) as i32 - 1000,
                lon_e7: (r.next() % 2000) as i32 - 1000,
                ..MissionItem::command_only(178 + (r.next() % 20) as u16, params)
            },
        };
        big.items.push(MissionItem {
            autocontinue: !r.next().is_multiple_of(5),
            ..it
        });
    }
    assert!(big.items.iter().any(|i| i.frame == frame::MISSION));
    check(&big, dir.path(), "random.waypoints");
}

/// Mission Planner's fence and rally files (QGC WPL 110, home on line 0, then the
/// MAVLink fence items 5001 with the vertex count in param1, or rally items 5100 at an
/// altitude above home) load in pymavlink as those items, hand-written here.
#[test]
fn pymavlink_loads_the_fence_and_rally_files() {
    use mavplan::mission::fence::{FencePoint, FencePolygon, Geofence, RallyPoint};
    let dir = tempfile::tempdir().unwrap();
    let mut m = Mission::new(Firmware::ArduPilot, mav_type::FIXED_WING);
    m.home = Some(Home::new(46.8, -121.7, 1500.25));
    let square = [
        (46.80, -121.72),
        (46.80, -121.68),
        (46.83, -121.68),
        (46.83, -121.72),
    ];
    m.fence = Geofence {
        polygons: vec![FencePolygon {
            inclusion: true,
            vertices: square.iter().map(|&(a, b)| FencePoint::new(a, b)).collect(),
        }],
        ..Geofence::default()
    };
    m.rally = vec![
        RallyPoint::new(46.81, -121.70, 350.5, AltFrame::Relative),
        RallyPoint::new(46.82, -121.69, 420.0, AltFrame::Relative),
    ];
    let fence_path = dir.path().join("m.fence.waypoints");
    std::fs::write(
        &fence_path,
        formats::waypoints::write_fence_waypoints(&m).unwrap(),
    )
    .unwrap();
    let got = peer_load(&fence_path);
    assert_eq!(got.len(), 1 + 4, "home + 4 vertices");
    assert_eq!(
        (got[0]["command"].clone(), num(&got[0]["z"])),
        (Value::from(16), 1500.25)
    );
    for (k, &(lat, lon)) in square.iter().enumerate() {
        let g = &got[k + 1];
        assert_eq!(g["command"], 5001, "{g}");
        assert_eq!(num(&g["params"][0]), 4.0, "{g}: the polygon's vertex count");
        assert_eq!(g["frame"], 0, "{g}: MAV_FRAME_GLOBAL");
        assert!(
            (num(&g["x"]) - lat).abs() < 1e-9 && (num(&g["y"]) - lon).abs() < 1e-9,
            "{g}"
        );
    }
    let rally_path = dir.path().join("m.rally.waypoints");
    std::fs::write(
        &rally_path,
        formats::waypoints::write_rally_waypoints(&m).unwrap(),
    )
    .unwrap();
    let got = peer_load(&rally_path);
    assert_eq!(got.len(), 1 + 2);
    for (g, (lat, lon, alt)) in got[1..]
        .iter()
        .zip([(46.81, -121.70, 350.5), (46.82, -121.69, 420.0)])
    {
        assert_eq!(g["command"], 5100, "{g}");
        assert_eq!(g["frame"], 3, "{g}: MAV_FRAME_GLOBAL_RELATIVE_ALT");
        assert!(
            (num(&g["x"]) - lat).abs() < 1e-9 && (num(&g["y"]) - lon).abs() < 1e-9,
            "{g}"
        );
        assert_eq!(num(&g["z"]), alt, "{g}");
    }
}
