//! What more than one test binary needs: a `mavplan sim-vehicle` on a free
//! loopback UDP port, killed when dropped; a corpus mission planned through the library.
#![allow(dead_code)] // each test binary uses its own part

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use mavplan::mission::VehicleKind;
use mavplan::pipeline::{PlannedMission, no_progress};
use mavplan::{MissionRequest, Terrain, plan_mission};

fn mavplan() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mavplan"))
}

pub struct Sim {
    child: Child,
    pub address: String,
}

impl Drop for Sim {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

pub fn sim(firmware: &str) -> Sim {
    sim_with(firmware, &[])
}

pub fn sim_with(firmware: &str, extra: &[&str]) -> Sim {
    let mut child = mavplan()
        .args([
            "sim-vehicle",
            "--listen",
            "udpin:127.0.0.1:0",
            "--firmware",
            firmware,
            "--seconds",
            "120",
        ])
        .args(extra)
        .stderr(Stdio::piped())
        .spawn()
        .expect("sim runs");
    let err = child.stderr.take().unwrap();
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(err).lines().map_while(Result::ok) {
            if let Some(rest) = line.split(" listening on udpin:").nth(1) {
                let _ = tx.send(rest.split_whitespace().next().unwrap_or("").to_string());
            }
        }
    });
    let hostport = rx.recv_timeout(Duration::from_secs(20)).expect("sim ready");
    let port = hostport.rsplit(':').next().unwrap();
    Sim {
        child,
        address: format!("udpout:127.0.0.1:{port}"),
    }
}

/// A corpus mission planned through the library as `mavplan plan` plans it with seed 1:
/// on `dem` (a path from the crate root), from `points` (start, direction point and
/// goal, each "LAT,LON"), with `setup` for what the spec sets beyond the clearance and
/// the ceiling. The mission's own check must pass; it is returned with its flown 3-D
/// length.
pub fn plan_checked(
    dem: &str,
    points: [&str; 3],
    clearance_m: f64,
    ceiling_amsl_m: f64,
    vehicle: VehicleKind,
    setup: impl FnOnce(&mut MissionRequest),
) -> (PlannedMission, f64) {
    let t = Terrain::open(dem.as_ref()).unwrap();
    let [start, direction, goal] = points.map(|p| p.parse().unwrap());
    let mut r = MissionRequest::new(start, direction, goal, clearance_m, ceiling_amsl_m, vehicle);
    r.planner.seed = 1;
    setup(&mut r);
    let planned = plan_mission(&t, &r, &no_progress).unwrap();
    assert!(planned.check.ok(), "{:?}", planned.check.problems);
    let flown = planned.check.flown_length_3d_m;
    (planned, flown)
}
