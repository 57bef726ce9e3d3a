//! Every shipped mission spec plans, writes its five files, passes `mavplan check`
//! from both the .plan and the .waypoints it wrote, loads in pymavlink, and has no
//! leg below the requested clearance by an independent sampler (pymavlink reading
//! the .waypoints, gdallocationinfo giving the ground). Its fence and rally points go
//! to a `sim-vehicle` of each firmware and come back as the file has them.

use std::path::{Path, PathBuf};
use std::process::Command;

mod common;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn run(cmd: &mut Command) -> (i32, String, String) {
    let out = cmd.output().unwrap_or_else(|e| panic!("{cmd:?}: {e}"));
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn mavplan() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mavplan"))
}

fn python(script: &str) -> Command {
    let mut c = Command::new("python3");
    c.arg(root().join("tests/peers").join(script));
    c
}

fn specs() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(root().join("missions"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    v.sort();
    assert!(v.len() >= 5, "one spec per shipped DEM: {v:?}");
    v
}

fn plan_and_check(spec: &Path) {
    let text = std::fs::read_to_string(spec).unwrap();
    let t: toml::Table = toml::from_str(&text).unwrap();
    let name = t["name"].as_str().unwrap();
    let dem = spec.parent().unwrap().join(t["dem"].as_str().unwrap());
    let clearance = t["clearance"].as_float().unwrap();
    let radius = t["turn_radius"].as_float().unwrap();
    let firmware = t["firmware"].as_str().unwrap();
    let vehicle = t["vehicle"].as_str().unwrap();
    let out = tempfile::tempdir().unwrap();

    let (code, stdout, stderr) = run(mavplan()
        .arg("plan")
        .arg(spec)
        .arg("--out-dir")
        .arg(out.path()));
    assert_eq!(code, 0, "{name}: {stdout}\n{stderr}");
    // A return home is checked at the RTL altitude the plan states.
    let rtl: Vec<String> = stdout
        .split("checked at ")
        .nth(1)
        .and_then(|r| r.split(" m above home").next())
        .map(|h| vec!["--rtl-alt".into(), h.to_string()])
        .unwrap_or_default();
    for ext in ["plan", "waypoints", "geojson", "kml", "route.json"] {
        let f = out.path().join(format!("{name}.{ext}"));
        assert!(
            f.metadata().is_ok_and(|m| m.len() > 0),
            "{name}: no {}",
            f.display()
        );
    }
    for (file, extra) in [
        (format!("{name}.plan"), vec![]),
        (format!("{name}.waypoints"), vec!["--firmware", firmware]),
    ] {
        let (code, stdout, stderr) = run(mavplan()
            .arg("check")
            .arg(out.path().join(&file))
            .arg("--dem")
            .arg(&dem)
            .args([
                "--clearance",
                &clearance.to_string(),
                "--turn-radius",
                &radius.to_string(),
                "--vehicle",
                vehicle,
            ])
            .args(&rtl)
            .args(&extra));
        assert_eq!(code, 0, "{name}: check {file}: {stdout}\n{stderr}");
        assert!(stdout.contains("PASS"), "{stdout}");
    }
    // PX4 has no terrain frame (it refuses such a mission), so a terrain-frame
    // mission's fence and rally points go to PX4 without it (`--only`).
    let frame = t
        .get("frame")
        .and_then(|f| f.as_str())
        .unwrap_or("relative");
    let firmwares: &[(&str, bool)] = &[("px4", frame != "terrain"), ("ardupilot", true)];
    round_trip_fence_and_rally(
        name,
        &out.path().join(format!("{name}.plan")),
        out.path(),
        firmwares,
    );
    let wp = out.path().join(format!("{name}.waypoints"));
    let (code, stdout, stderr) = run(python("wp_load.py").arg(&wp));
    assert_eq!(
        code, 0,
        "pymavlink must load {name}.waypoints (pip install pymavlink): {stderr}"
    );
    let items: Vec<serde_json::Value> = serde_json::from_str(&stdout).unwrap();
    assert!(items.len() >= 3, "{name}: {items:?}");

    let step = if name == "christmas" { "2.5" } else { "15" };
    let (code, stdout, stderr) = run(python("leg_clearance.py")
        .arg(&wp)
        .arg(&dem)
        .arg(step)
        .arg(vehicle));
    assert_eq!(code, 0, "{name}: {stderr}");
    let legs: Vec<serde_json::Value> = serde_json::from_str(&stdout).unwrap();
    assert!(!legs.is_empty());
    for leg in legs {
        let c = leg["min_clearance_m"].as_f64().unwrap();
        assert!(
            c >= clearance,
            "{name}: leg {leg} below the {clearance} m clearance"
        );
    }
}

/// The fence polygons and rally points of a `.plan` as (inclusion, vertices) and
/// (lat, lon, alt) lists.
#[allow(clippy::type_complexity)]
fn fence_and_rally(plan: &Path) -> (Vec<(bool, Vec<(f64, f64)>)>, Vec<(f64, f64, f64)>) {
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(plan).unwrap()).unwrap();
    let num = |v: &serde_json::Value| v.as_f64().unwrap();
    let polys = j["geoFence"]["polygons"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            (
                p["inclusion"].as_bool().unwrap(),
                p["polygon"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|v| (num(&v[0]), num(&v[1])))
                    .collect(),
            )
        })
        .collect();
    let rally = j["rallyPoints"]["points"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| (num(&p[0]), num(&p[1]), num(&p[2])))
        .collect();
    (polys, rally)
}

/// Upload the `.plan` (mission, fence and rally points, each verified by read-back)
/// to a simulated vehicle of each firmware given, download it again, and find the
/// same fence and rally points: positions to the 1e-7° MAVLink carries, altitudes
/// exactly (ArduPilot keeps whole metres, and the plan writes whole metres).
fn round_trip_fence_and_rally(name: &str, plan: &Path, dir: &Path, firmwares: &[(&str, bool)]) {
    let (polys, rally) = fence_and_rally(plan);
    assert!(
        polys.iter().any(|p| p.0 && p.1.len() >= 3),
        "{name}: an inclusion fence"
    );
    assert!(!rally.is_empty(), "{name}: rally points");
    for &(firmware, with_mission) in firmwares {
        let sim = common::sim(firmware);
        let upload = |only: Option<&str>| {
            let mut c = mavplan();
            c.arg("upload")
                .arg(plan)
                .args(["--link", &sim.address, "--json"]);
            if let Some(list) = only {
                c.args(["--only", list]);
            }
            let (code, stdout, stderr) = run(&mut c);
            assert_eq!(code, 0, "{name} to {firmware}: {stdout}\n{stderr}");
            let j: serde_json::Value = serde_json::from_str(&stdout).unwrap();
            j["lists"]
                .as_array()
                .unwrap()
                .iter()
                .map(|l| l["list"].as_str().unwrap().to_string())
                .collect::<Vec<String>>()
        };
        if with_mission {
            assert_eq!(
                upload(None),
                ["mission", "fence", "rally"],
                "{name} to {firmware}"
            );
        } else {
            assert_eq!(upload(Some("fence")), ["fence"], "{name} to {firmware}");
            assert_eq!(upload(Some("rally")), ["rally"], "{name} to {firmware}");
        }
        let back = dir.join(format!("{name}.{firmware}.back.plan"));
        let (code, stdout, stderr) = run(mavplan()
            .args(["download", "--link", &sim.address, "--out"])
            .arg(&back));
        assert_eq!(code, 0, "{name} from {firmware}: {stdout}\n{stderr}");
        let (polys_back, rally_back) = fence_and_rally(&back);
        assert_eq!(polys_back.len(), polys.len(), "{name} via {firmware}");
        for (a, b) in polys.iter().zip(&polys_back) {
            assert_eq!(a.0, b.0, "{name} via {firmware}: inclusion");
            assert_eq!(a.1.len(), b.1.len(), "{name} via {firmware}: vertices");
            for (p, q) in a.1.iter().zip(&b.1) {
                assert!(
                    (p.0 - q.0).abs() < 1.5e-7 && (p.1 - q.1).abs() < 1.5e-7,
                    "{name} via {firmware}: fence vertex {p:?} came back as {q:?}"
                );
            }
        }
        assert_eq!(rally_back.len(), rally.len(), "{name} via {firmware}");
        for (p, q) in rally.iter().zip(&rally_back) {
            assert!(
                (p.0 - q.0).abs() < 1.5e-7 && (p.1 - q.1).abs() < 1.5e-7 && p.2 == q.2,
                "{name} via {firmware}: rally point {p:?} came back as {q:?}"
            );
        }
    }
}

#[test]
fn every_shipped_mission_plans_checks_and_loads_in_pymavlink() {
    // One thread per spec: each runs separate processes, so the specs overlap.
    let specs = specs();
    std::thread::scope(|s| {
        for spec in &specs {
            s.spawn(move || plan_and_check(spec));
        }
    });
}

#[test]
fn same_spec_and_seed_give_the_same_files() {
    let spec = root().join("missions/exploradores.toml");
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    for d in [&a, &b] {
        let (code, _, stderr) = run(mavplan()
            .arg("plan")
            .arg(&spec)
            .arg("--out-dir")
            .arg(d.path()));
        assert_eq!(code, 0, "{stderr}");
    }
    for ext in ["plan", "waypoints", "geojson", "kml", "route.json"] {
        let f = format!("exploradores.{ext}");
        assert_eq!(
            std::fs::read(a.path().join(&f)).unwrap(),
            std::fs::read(b.path().join(&f)).unwrap(),
            "{f} differs between two runs"
        );
    }
}

#[test]
fn terrain_frame_is_refused_for_px4() {
    let spec = root().join("missions/tujunga.toml");
    let out = tempfile::tempdir().unwrap();
    let (code, _, stderr) = run(mavplan()
        .arg("plan")
        .arg(&spec)
        .args(["--firmware", "px4", "--frame", "terrain"])
        .arg("--out-dir")
        .arg(out.path()));
    assert_eq!(code, 3, "{stderr}");
    assert!(
        stderr.contains("PX4") && stderr.contains("terrain"),
        "{stderr}"
    );
    assert_eq!(
        std::fs::read_dir(out.path()).unwrap().count(),
        0,
        "no file may be written"
    );
}

#[test]
fn missing_and_bad_spec_values_are_named() {
    let out = tempfile::tempdir().unwrap();
    let (code, _, stderr) = run(mavplan().arg("plan").arg("--out-dir").arg(out.path()));
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("clearance"), "{stderr}");
    let spec = out.path().join("bad.toml");
    std::fs::write(&spec, "clearence = 100.0\n").unwrap();
    let (code, _, stderr) = run(mavplan().arg("plan").arg(&spec));
    assert_eq!(code, 3, "{stderr}");
    assert!(stderr.contains("clearence"), "{stderr}");
    // A flag overrides the spec: a clearance that buries the start makes the plan fail, exit 4,
    // and nothing is written.
    let (code, _, stderr) = run(mavplan()
        .arg("plan")
        .arg(root().join("missions/exploradores.toml"))
        .args(["--clearance", "2500"])
        .arg("--out-dir")
        .arg(out.path().join("x")));
    assert_eq!(code, 4, "{stderr}");
    assert!(
        !out.path().join("x").exists()
            || std::fs::read_dir(out.path().join("x")).unwrap().count() == 0
    );
}
