//! The `upload`, `download`, `clear` and `sim-vehicle` commands end to end: exit codes
//! for bad input, and the whole flow against the `sim-vehicle` binary over UDP.

use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

mod common;
use common::{sim, sim_with};

fn mavplan() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mavplan"))
}

fn fixture(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
        .display()
        .to_string()
}

/// Run with a wall-clock bound (so a hang fails instead of blocking CI).
fn run(cmd: &mut Command) -> Output {
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("mavplan runs");
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > Duration::from_secs(90) {
            let _ = child.kill();
            panic!("mavplan did not finish");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

fn code(o: &Output) -> i32 {
    o.status.code().unwrap_or(-1)
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A UDP port nothing listens on (bound, then released).
fn dead_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

#[test]
fn address_that_does_not_parse_is_exit_2() {
    for bad in [
        "localhost:14550",
        "udpin:14550",
        "udpout:127.0.0.1:http",
        "serial:/dev/ttyUSB0",
    ] {
        let o = run(mavplan().args(["clear", "--link", bad]));
        assert_eq!(code(&o), 2, "{bad}: {}", stderr(&o));
        assert!(stderr(&o).contains("bad link address"), "{}", stderr(&o));
    }
}

#[test]
fn serial_device_that_does_not_exist_is_exit_5_and_named() {
    let o = run(mavplan().args([
        "upload",
        &fixture("qgc_guide_takeoff.plan"),
        "--link",
        "serial:/dev/ttyMAVPLAN_NONE:57600",
    ]));
    assert_eq!(code(&o), 5, "{}", stderr(&o));
    assert!(
        stderr(&o).contains("/dev/ttyMAVPLAN_NONE"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn no_heartbeat_is_exit_5_within_the_timeout() {
    let addr = format!("udpout:127.0.0.1:{}", dead_port());
    let o = run(mavplan().args([
        "upload",
        &fixture("qgc_guide_takeoff.plan"),
        "--link",
        &addr,
        "--timeout",
        "1",
    ]));
    assert_eq!(code(&o), 5, "{}", stderr(&o));
    assert!(stderr(&o).contains("no heartbeat"), "{}", stderr(&o));
    assert!(stderr(&o).contains(&addr), "{}", stderr(&o));
    let o = run(mavplan().args([
        "download",
        "--link",
        &addr,
        "--timeout",
        "0.5",
        "--out",
        "/tmp/never.plan",
    ]));
    assert_eq!(code(&o), 5, "{}", stderr(&o));
}

#[test]
fn refused_tcp_connection_is_exit_5_and_named() {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let addr = format!("tcpout:127.0.0.1:{port}");
    let o = run(mavplan().args(["clear", "--link", &addr]));
    assert_eq!(code(&o), 5, "{}", stderr(&o));
    assert!(stderr(&o).contains(&addr), "{}", stderr(&o));
}

#[test]
fn a_file_that_is_not_a_mission_is_exit_3_before_any_link() {
    let dir = tempfile::tempdir().unwrap();
    let notes = dir.path().join("notes.plan");
    std::fs::write(&notes, "shopping list: eggs").unwrap();
    let addr = format!("udpout:127.0.0.1:{}", dead_port());
    for f in [
        notes.display().to_string(),
        fixture("bad/truncated.plan"),
        "/etc/hostname".to_string(),
    ] {
        let o = run(mavplan().args(["upload", &f, "--link", &addr, "--timeout", "30"]));
        assert_eq!(code(&o), 3, "{f}: {}", stderr(&o));
    }
}

fn flow(firmware: &str, file: &str) {
    let s = sim(firmware);
    let o = run(mavplan().args(["upload", &fixture(file), "--link", &s.address, "--json"]));
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON report");
    assert_eq!(j["result"], "verified");
    assert_eq!(j["firmware"], firmware);
    let sent = j["items_sent"].as_u64().unwrap();

    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("back.plan");
    let o = run(mavplan()
        .args(["download", "--link", &s.address, "--out"])
        .arg(&out));
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let original = mavplan::formats::read_mission(Path::new(&fixture(file))).unwrap();
    let back = mavplan::formats::read_mission(&out).expect("downloaded file reads");
    assert_eq!(back.items.len(), original.items.len());
    assert_eq!(
        back.to_wire_items().len() as u64,
        sent,
        "home counted only on ArduPilot"
    );
    for (a, b) in original.items.iter().zip(&back.items) {
        assert_eq!(a.command, b.command);
        assert!((a.lat_e7 - b.lat_e7).abs() <= 1);
        assert!((a.lon_e7 - b.lon_e7).abs() <= 1);
    }

    let o = run(mavplan().args(["clear", "--link", &s.address]));
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let out2 = dir.path().join("empty.plan");
    let o = run(mavplan()
        .args(["download", "--link", &s.address, "--out"])
        .arg(&out2));
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("downloaded 0 items"));
}

#[test]
fn upload_download_clear_against_px4_sim() {
    flow("px4", "qgc_guide_takeoff.plan");
}

#[test]
fn upload_download_clear_against_ardupilot_sim() {
    flow("ardupilot", "ardupilot_copter.waypoints");
}

#[test]
fn px4_refuses_the_terrain_frame_with_a_plain_message() {
    let s = sim("px4");
    let o = run(mavplan().args([
        "upload",
        &fixture("ardupilot_copter.waypoints"),
        "--link",
        &s.address,
        "--json",
    ]));
    assert_eq!(code(&o), 5, "{}", stderr(&o));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON on failure too");
    assert_eq!(j["result"], "failed");
    let e = stderr(&o);
    assert!(e.contains("this autopilot does not support frame 1"), "{e}");
    assert!(e.contains("PX4 keeps the previous mission"), "{e}");
}

#[test]
fn tcp_like_ardupilot_sitl_and_reconnect() {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let mut child = mavplan()
        .args([
            "sim-vehicle",
            "--firmware",
            "ardupilot",
            "--seconds",
            "120",
            "--listen",
        ])
        .arg(format!("tcpin:127.0.0.1:{port}"))
        .stderr(Stdio::null())
        .spawn()
        .expect("sim runs");
    let addr = format!("tcpout:127.0.0.1:{port}");
    // Wait until it accepts connections.
    let start = Instant::now();
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "sim did not listen"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let o = run(mavplan().args([
        "upload",
        &fixture("ardupilot_copter.waypoints"),
        "--link",
        &addr,
    ]));
    let o2 = run(mavplan().args(["clear", "--link", &addr]));
    let _ = child.kill();
    let _ = child.wait();
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("verified"));
    assert_eq!(code(&o2), 0, "second connection: {}", stderr(&o2));
}

#[test]
fn thirty_percent_loss_through_the_binaries() {
    for (fw, file) in [
        ("px4", "qgc_guide_takeoff.plan"),
        ("ardupilot", "ardupilot_copter.waypoints"),
    ] {
        let s = sim_with(
            fw,
            &[
                "--loss",
                "0.3",
                "--duplicate",
                "0.05",
                "--reorder",
                "--seed",
                "3",
                "--request-interval-ms",
                "100",
            ],
        );
        let o = run(mavplan().args([
            "upload",
            &fixture(file),
            "--link",
            &s.address,
            "--json",
            "--timeout",
            "30",
            "--step-timeout-ms",
            "150",
        ]));
        assert_eq!(code(&o), 0, "{fw}: {}", stderr(&o));
        let j: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON report");
        assert_eq!(j["result"], "verified", "{fw}");
    }
}

#[test]
fn booting_ardupilot_is_waited_for() {
    let s = sim_with("ardupilot", &["--boot-ms", "2500"]);
    let o = run(mavplan().args([
        "upload",
        &fixture("ardupilot_copter.waypoints"),
        "--link",
        &s.address,
    ]));
    assert_eq!(code(&o), 0, "{}", stderr(&o));
}

#[test]
fn signing_through_the_binaries() {
    let s = sim_with("ardupilot", &["--signing-key", "mavplan test passphrase"]);
    let o = run(mavplan().args([
        "upload",
        &fixture("ardupilot_copter.waypoints"),
        "--link",
        &s.address,
        "--signing-key",
        "mavplan test passphrase",
    ]));
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    // Without the key the signed vehicle ignores us: a link failure, bounded.
    let o = run(mavplan().args([
        "clear",
        "--link",
        &s.address,
        "--timeout",
        "3",
        "--step-timeout-ms",
        "100",
    ]));
    assert_eq!(code(&o), 5, "{}", stderr(&o));
}

#[test]
fn download_json_reports_each_list_and_clear_takes_only() {
    for firmware in ["px4", "ardupilot"] {
        let s = sim(firmware);
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("back.plan");
        let o = run(mavplan()
            .args(["download", "--link", &s.address, "--json", "--out"])
            .arg(&out));
        assert_eq!(code(&o), 0, "{}", stderr(&o));
        let j: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
        let lists: Vec<&str> = j["lists"]
            .as_array()
            .unwrap()
            .iter()
            .map(|l| l["list"].as_str().unwrap())
            .collect();
        assert_eq!(lists, ["mission", "fence", "rally"], "{firmware}");
        for l in j["lists"].as_array().unwrap() {
            assert_eq!(l["items"], 0);
            assert!(l["download"]["retries"].is_u64(), "{l}");
        }
        let o = run(mavplan().args(["clear", "--link", &s.address, "--only", "fence"]));
        assert_eq!(code(&o), 0, "{}", stderr(&o));
        assert!(
            String::from_utf8_lossy(&o.stdout).contains("cleared the fence list"),
            "{}",
            String::from_utf8_lossy(&o.stdout)
        );
        let o = run(mavplan().args(["clear", "--link", &s.address, "--only", "nofly"]));
        assert_eq!(code(&o), 2, "{}", stderr(&o));
    }
}
