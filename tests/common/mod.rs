//! What more than one test binary needs: a `mavplan sim-vehicle` on a free
//! loopback UDP port, killed when dropped.
#![allow(dead_code)] // each test binary uses its own part

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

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
