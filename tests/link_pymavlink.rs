//! Against an independent MAVLink implementation (pymavlink): our upload and download
//! against a pymavlink vehicle (`tests/peers/mission_vehicle.py`), and a pymavlink
//! ground station (`tests/peers/mission_gcs.py`) uploading to our `sim-vehicle`.
//! A missing pymavlink is a failure with the fix, never a skip.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use mavplan::link::driver::{Link, LinkOptions};
use mavplan::mission::{AltFrame, Firmware, Home, Mission, MissionItem, cmd, frame, mav_type};
use serde_json::Value;

fn peer(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/peers")
        .join(name)
}

fn require_pymavlink() {
    let ok = Command::new("python3")
        .args(["-c", "import pymavlink"])
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    assert!(ok, "pymavlink is missing: pip install pymavlink");
}

/// Kills the child on drop so a failing test leaves no process behind.
struct Reaped(Child);
impl Drop for Reaped {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// The first line of `r` matching `pick`, within 20 s.
fn line_matching(
    r: impl std::io::Read + Send + 'static,
    pick: fn(&str) -> Option<String>,
) -> String {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        // Keep draining after the match so the peer never writes to a closed pipe.
        for line in BufReader::new(r).lines().map_while(Result::ok) {
            if let Some(v) = pick(&line) {
                let _ = tx.send(v);
            }
        }
    });
    rx.recv_timeout(Duration::from_secs(20))
        .expect("peer announced its port")
}

fn mission(firmware: Firmware) -> Mission {
    let mut m = Mission::new(firmware, mav_type::QUADROTOR);
    m.home = Some(Home::new(47.397_742, 8.545_594, 488.0));
    m.items.push(MissionItem::nav(
        cmd::NAV_TAKEOFF,
        47.397_742,
        8.545_594,
        25.0,
        AltFrame::Relative,
        [0.0; 4],
    ));
    for i in 1..12 {
        m.items.push(MissionItem::nav(
            cmd::NAV_WAYPOINT,
            47.397_742 + i as f64 * 2.1e-4,
            8.545_594 - i as f64 * 1.7e-4,
            25.0 + i as f64 * 1.25,
            AltFrame::Relative,
            [0.0, 2.0, 0.0, f32::NAN],
        ));
    }
    m.items.push(MissionItem::command_only(
        cmd::DO_CHANGE_SPEED,
        [1.0, 9.0, -1.0, 0.0],
    ));
    m.items.push(MissionItem::nav(
        cmd::NAV_RETURN_TO_LAUNCH,
        0.0,
        0.0,
        0.0,
        AltFrame::Relative,
        [0.0; 4],
    ));
    m
}

fn our_gcs_against_pymavlink_vehicle(firmware: Firmware) {
    require_pymavlink();
    let dir = tempfile::tempdir().unwrap();
    let dump = dir.path().join("held.json");
    let fw = match firmware {
        Firmware::Px4 => "px4",
        Firmware::ArduPilot => "ardupilot",
    };
    let mut child = Command::new("python3")
        .arg(peer("mission_vehicle.py"))
        .args(["--firmware", fw, "--seconds", "60", "--dump"])
        .arg(&dump)
        .stdout(Stdio::piped())
        .spawn()
        .expect("python3 runs");
    let stdout = child.stdout.take().unwrap();
    let _reaped = Reaped(child);
    let port = line_matching(stdout, |l| l.strip_prefix("PORT ").map(str::to_string));

    let m = mission(firmware);
    let rt = tokio::runtime::Runtime::new().unwrap();
    let (report, back) = rt.block_on(async {
        tokio::time::timeout(Duration::from_secs(60), async {
            let o = LinkOptions::new(format!("udpout:127.0.0.1:{port}").parse().unwrap());
            let mut link = Link::connect(&o).await.expect("pymavlink vehicle heard");
            assert_eq!(link.vehicle().firmware, firmware);
            let report = link.upload(&m, &mut |_, _| {}).await.expect("upload");
            let back = link.download(&mut |_, _| {}).await.expect("download");
            (report, back)
        })
        .await
        .expect("bounded")
    });
    assert!(report.verify.verified(), "{}", report.verify.describe());
    assert!(
        report.verify.normalized.is_empty(),
        "{:?}",
        report.verify.normalized
    );
    assert_eq!(back.items.len(), m.items.len());
    for (a, b) in m.items.iter().zip(&back.items) {
        assert_eq!(
            (a.command, a.frame, a.lat_e7, a.lon_e7),
            (b.command, b.frame, b.lat_e7, b.lon_e7)
        );
        assert_eq!(a.alt_m, b.alt_m);
    }
    // What pymavlink decoded is what we meant to send.
    let held: Vec<Value> = serde_json::from_str(&std::fs::read_to_string(&dump).unwrap()).unwrap();
    assert_eq!(held.len(), report.sent.len());
    for (h, s) in held.iter().zip(&report.sent) {
        assert_eq!(h["command"].as_u64(), Some(s.command as u64));
        assert_eq!(h["frame"].as_u64(), Some(s.frame as u64));
        assert_eq!(h["x"].as_i64(), Some(s.lat_e7 as i64));
        assert_eq!(h["y"].as_i64(), Some(s.lon_e7 as i64));
        assert!((h["z"].as_f64().unwrap() - s.alt_m as f64).abs() < 1e-4);
        if s.params[3].is_nan() {
            assert!(h["params"][3].is_null());
        }
    }
    if firmware == Firmware::ArduPilot {
        assert_eq!(held[0]["x"].as_i64(), Some(473_977_420), "home at seq 0");
    }
}

#[test]
fn our_upload_and_download_against_a_pymavlink_px4_vehicle() {
    our_gcs_against_pymavlink_vehicle(Firmware::Px4);
}

#[test]
fn our_upload_and_download_against_a_pymavlink_ardupilot_vehicle() {
    our_gcs_against_pymavlink_vehicle(Firmware::ArduPilot);
}

fn pymavlink_gcs_against_our_sim(firmware: &str) {
    require_pymavlink();
    let dir = tempfile::tempdir().unwrap();
    let dump = dir.path().join("sim.json");
    let mut sim = Command::new(env!("CARGO_BIN_EXE_mavplan"))
        .args([
            "sim-vehicle",
            "--listen",
            "udpin:127.0.0.1:0",
            "--firmware",
            firmware,
        ])
        .args(["--seconds", "60", "--dump"])
        .arg(&dump)
        .stderr(Stdio::piped())
        .spawn()
        .expect("mavplan runs");
    let stderr = sim.stderr.take().unwrap();
    let pid = sim.id();
    let mut sim = Reaped(sim);
    let addr = line_matching(stderr, |l| {
        let rest = l.split(" listening on udpin:").nth(1)?;
        Some(rest.split_whitespace().next()?.to_string())
    });
    let port = addr.rsplit(':').next().unwrap().to_string();
    let out = Command::new("python3")
        .arg(peer("mission_gcs.py"))
        .args([
            "--link",
            &format!("udpout:127.0.0.1:{port}"),
            "--items",
            "12",
        ])
        .output()
        .expect("python3 runs");
    match out.status.code() {
        Some(0) => {}
        Some(2) => panic!("pymavlink is missing: pip install pymavlink"),
        _ => panic!(
            "pymavlink gcs failed: {}",
            String::from_utf8_lossy(&out.stderr)
        ),
    }
    let r: Value = serde_json::from_slice(&out.stdout).expect("gcs prints JSON");
    assert_eq!(r["ack"].as_u64(), Some(0), "MAV_MISSION_ACCEPTED");
    let sent = r["sent"].as_array().unwrap();
    let back = r["read_back"].as_array().unwrap();
    assert_eq!(sent.len(), 12);
    assert_eq!(back.len(), 12);
    let (autopilot, request, frame_back) = match firmware {
        "ardupilot" => (3, "MISSION_REQUEST", frame::GLOBAL_RELATIVE_ALT),
        _ => (12, "MISSION_REQUEST_INT", frame::GLOBAL_RELATIVE_ALT_INT),
    };
    assert_eq!(r["autopilot"].as_u64(), Some(autopilot));
    assert_eq!(r["request_types"], serde_json::json!([request]));
    for (s, b) in sent.iter().zip(back) {
        assert_eq!(s["x"], b["x"]);
        assert_eq!(s["y"], b["y"]);
        assert_eq!(s["command"], b["command"]);
        assert_eq!(b["frame"].as_u64(), Some(frame_back as u64));
        assert!((s["z"].as_f64().unwrap() - b["z"].as_f64().unwrap()).abs() <= 0.0105);
    }
    // Stop the sim the way a user does (Ctrl-C) and check what it wrote.
    let _ = Command::new("kill")
        .args(["-INT", &pid.to_string()])
        .status();
    for _ in 0..100 {
        if sim.0.try_wait().unwrap().is_some() {
            break;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    let d: Value =
        serde_json::from_str(&std::fs::read_to_string(&dump).expect("dump written")).unwrap();
    assert_eq!(d["items"].as_array().unwrap().len(), 12);
    assert_eq!(d["firmware"].as_str(), Some(firmware));
}

#[test]
fn pymavlink_gcs_uploads_to_our_ardupilot_sim() {
    pymavlink_gcs_against_our_sim("ardupilot");
}

#[test]
fn pymavlink_gcs_uploads_to_our_px4_sim() {
    pymavlink_gcs_against_our_sim("px4");
}

/// A vehicle that stores item 2 one metre higher: `mavplan upload` names the item and
/// the field and exits 5.
#[test]
fn read_back_that_differs_is_named_and_exit_5() {
    require_pymavlink();
    let dir = tempfile::tempdir().unwrap();
    let dump = dir.path().join("held.json");
    let mut child = Command::new("python3")
        .arg(peer("mission_vehicle.py"))
        .args([
            "--firmware",
            "px4",
            "--seconds",
            "60",
            "--corrupt-seq",
            "2",
            "--dump",
        ])
        .arg(&dump)
        .stdout(Stdio::piped())
        .spawn()
        .expect("python3 runs");
    let stdout = child.stdout.take().unwrap();
    let _reaped = Reaped(child);
    let port = line_matching(stdout, |l| l.strip_prefix("PORT ").map(str::to_string));
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/px4_do_jump.plan");
    let out = Command::new(env!("CARGO_BIN_EXE_mavplan"))
        .arg("upload")
        .arg(&file)
        .args([
            "--link",
            &format!("udpout:127.0.0.1:{port}"),
            "--timeout",
            "20",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(5), "{err}");
    assert!(err.contains("item 2: altitude (m)"), "{err}");
    assert!(err.contains("now holds the mission as read back"), "{err}");
}

/// A fence and rally points uploaded by us, as pymavlink decodes them: the commands,
/// frames and mission types MAVLink defines (named by pymavlink's own definitions),
/// each polygon vertex carrying its polygon's vertex count in param1, a circle its
/// radius, a rally point its position and altitude; read back by us as sent.
#[test]
fn fence_and_rally_lists_reach_a_pymavlink_vehicle_as_mavlink_defines_them() {
    use mavplan::link::MissionList;
    use mavplan::mission::AltFrame;
    use mavplan::mission::fence::{FenceCircle, FencePoint, FencePolygon, Geofence, RallyPoint};
    require_pymavlink();
    let dir = tempfile::tempdir().unwrap();
    let dump = dir.path().join("held.json");
    let mut child = Command::new("python3")
        .arg(peer("mission_vehicle.py"))
        .args(["--firmware", "px4", "--seconds", "60", "--dump"])
        .arg(&dump)
        .stdout(Stdio::piped())
        .spawn()
        .expect("python3 runs");
    let stdout = child.stdout.take().unwrap();
    let _reaped = Reaped(child);
    let port = line_matching(stdout, |l| l.strip_prefix("PORT ").map(str::to_string));

    let mut m = mission(Firmware::Px4);
    m.fence = Geofence {
        polygons: vec![FencePolygon {
            inclusion: true,
            vertices: vec![
                FencePoint::new(47.39, 8.54),
                FencePoint::new(47.40, 8.54),
                FencePoint::new(47.40, 8.55),
                FencePoint::new(47.39, 8.55),
            ],
        }],
        circles: vec![FenceCircle {
            inclusion: false,
            center: FencePoint::new(47.395, 8.545),
            radius_m: 42.5,
        }],
        max_alt_amsl_m: None,
    };
    m.rally = vec![
        RallyPoint::new(47.3981, 8.5462, 35.0, AltFrame::Relative),
        RallyPoint::new(47.3991, 8.5472, 40.5, AltFrame::Relative),
    ];
    let rt = tokio::runtime::Runtime::new().unwrap();
    let report = rt.block_on(async {
        tokio::time::timeout(Duration::from_secs(60), async {
            let o = LinkOptions::new(format!("udpout:127.0.0.1:{port}").parse().unwrap());
            let mut link = Link::connect(&o).await.expect("pymavlink vehicle heard");
            link.upload_lists(&m, &MissionList::ALL, &mut |_| {})
                .await
                .expect("upload")
        })
        .await
        .expect("bounded")
    });
    assert!(report.verified());
    let read = |suffix: &str| -> Vec<Value> {
        let p = format!("{}{suffix}", dump.display());
        serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
    };
    let fence = read(".fence");
    assert_eq!(fence.len(), 5);
    for (i, v) in fence[..4].iter().enumerate() {
        assert_eq!(v["seq"], i, "no home item: the first vertex is seq 0");
        assert_eq!(
            v["command_name"],
            "MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION"
        );
        assert_eq!(v["mission_type_name"], "MAV_MISSION_TYPE_FENCE");
        assert_eq!(v["params"][0], 4.0, "vertex count");
        assert_eq!(
            v["x"].as_i64(),
            Some(m.fence.polygons[0].vertices[i].lat_e7 as i64)
        );
        assert_eq!(
            v["y"].as_i64(),
            Some(m.fence.polygons[0].vertices[i].lon_e7 as i64)
        );
    }
    assert_eq!(
        fence[4]["command_name"],
        "MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION"
    );
    assert_eq!(fence[4]["params"][0], 42.5, "radius in param1");
    assert_eq!(fence[4]["x"].as_i64(), Some(473_950_000));
    let rally = read(".rally");
    assert_eq!(rally.len(), 2);
    for (v, r) in rally.iter().zip(&m.rally) {
        assert_eq!(v["command_name"], "MAV_CMD_NAV_RALLY_POINT");
        assert_eq!(v["frame_name"], "MAV_FRAME_GLOBAL_RELATIVE_ALT_INT");
        assert_eq!(v["mission_type_name"], "MAV_MISSION_TYPE_RALLY");
        assert_eq!(v["x"].as_i64(), Some(r.lat_e7 as i64));
        assert_eq!(v["z"].as_f64(), Some(f64::from(r.alt_m)));
    }
    // The mission list beside them is the mission, not a fence.
    let mission_rows = read("");
    assert_eq!(mission_rows.len(), m.items.len());
    assert!(
        mission_rows
            .iter()
            .all(|v| v["mission_type_name"] == "MAV_MISSION_TYPE_MISSION")
    );
}
