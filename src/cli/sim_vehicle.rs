//! `mavplan sim-vehicle`: a simulated PX4 or ArduPilot mission service, with seeded
//! loss, duplication and reordering, for tests, demos and `sitl/try-sim-vehicle.sh`.

use std::io::Write;
use std::path::PathBuf;
use std::time::Duration;

use clap::{Args, ValueEnum};

use super::link_args;
use crate::error::{CliResult, Exit, Failure};
use crate::link::{LinkAddress, MissionList, SigningKey};
use crate::mission::{Firmware, mav_type};
use crate::sim::{FaultConfig, VehicleConfig, run};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum VehicleKind {
    Copter,
    Plane,
}

#[derive(Debug, Args)]
pub struct SimVehicleArgs {
    /// Address to serve on, e.g. udpin:127.0.0.1:14550 (port 0 picks a free port; the
    /// real address is printed on stderr), tcpin:127.0.0.1:5760.
    #[arg(long, value_name = "ADDR", default_value = "udpin:127.0.0.1:14550")]
    pub listen: String,
    /// Which autopilot's mission service to imitate.
    #[arg(long, value_enum)]
    pub firmware: Firmware,
    /// Copter or Plane (ArduPilot normalizes NAV_WAYPOINT params differently).
    #[arg(long, value_enum, default_value = "copter")]
    pub vehicle: VehicleKind,
    /// Probability of dropping each message, each direction.
    #[arg(long, value_name = "P", default_value_t = 0.0)]
    pub loss: f64,
    /// Probability of sending a message twice.
    #[arg(long, value_name = "P", default_value_t = 0.0)]
    pub duplicate: f64,
    /// Deliver some messages after the next one.
    #[arg(long)]
    pub reorder: bool,
    /// Seed for the fault injection (same seed, same faults).
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub seed: u64,
    /// Stop after this many seconds.
    #[arg(long = "seconds", value_name = "N", default_value_t = 600.0)]
    pub seconds: f64,
    /// Write the mission held at exit as JSON.
    #[arg(long, value_name = "FILE")]
    pub dump: Option<PathBuf>,
    /// Refuse uploads with MAV_MISSION_NO_SPACE for this long after start (boot).
    #[arg(long = "boot-ms", value_name = "MS", default_value_t = 0)]
    pub boot_ms: u64,
    /// Re-request a missing item after this many milliseconds (real autopilots: ~1000).
    #[arg(
        long = "request-interval-ms",
        value_name = "MS",
        default_value_t = 1000,
        hide = true
    )]
    pub request_interval_ms: u64,
    /// MAVLink system id of the vehicle.
    #[arg(long, default_value_t = 1)]
    pub system_id: u8,
    /// MAVLink 2 signing key (hex or passphrase); unsigned messages are then ignored.
    #[arg(long, value_name = "HEX|PASSPHRASE")]
    pub signing_key: Option<String>,
}

fn probability(name: &str, p: f64) -> CliResult<f64> {
    if (0.0..=1.0).contains(&p) {
        Ok(p)
    } else {
        Err(Failure::msg(
            Exit::Usage,
            format!("--{name} must be a probability from 0 to 1, not {p}"),
        ))
    }
}

pub fn run(a: SimVehicleArgs) -> CliResult {
    let address: LinkAddress = a.listen.parse().map_err(|e| Failure::new(Exit::Usage, e))?;
    let faults = FaultConfig {
        loss: probability("loss", a.loss)?,
        duplicate: probability("duplicate", a.duplicate)?,
        reorder: a.reorder,
        seed: a.seed,
    };
    if !(a.seconds.is_finite() && a.seconds > 0.0 && a.seconds < 1e7) {
        return Err(Failure::msg(
            Exit::Usage,
            "--seconds must be a positive number",
        ));
    }
    let signing = match &a.signing_key {
        Some(k) => Some(SigningKey::parse(k).map_err(|e| Failure::msg(Exit::Usage, e))?),
        None => None,
    };
    let mut cfg = VehicleConfig::new(a.firmware);
    cfg.vehicle_type = match a.vehicle {
        VehicleKind::Copter => mav_type::QUADROTOR,
        VehicleKind::Plane => mav_type::FIXED_WING,
    };
    cfg.boot_busy = Duration::from_millis(a.boot_ms);
    cfg.request_interval = Duration::from_millis(a.request_interval_ms.max(1));
    cfg.me.system = a.system_id;
    let rt = link_args::runtime()?;
    let report = rt.block_on(async {
        let deadline = tokio::time::Instant::now() + Duration::from_secs_f64(a.seconds);
        let interrupted = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let mut items = Vec::new();
        let mut others = Vec::new();
        loop {
            let (conn, actual) = run::open_listener(&address, signing.as_ref())
                .await
                .map_err(link_args::link_failure)?;
            // Not eprintln!: a closed stderr must not stop the vehicle.
            let _ = writeln!(
                std::io::stderr(),
                "sim-vehicle: {:?} system {} listening on {actual} (loss {}, duplicate {}, reorder {}, seed {})",
                a.firmware, a.system_id, faults.loss, faults.duplicate, faults.reorder, faults.seed
            );
            let flag = interrupted.clone();
            let stop = async move {
                tokio::select! {
                    _ = tokio::time::sleep_until(deadline) => {}
                    _ = tokio::signal::ctrl_c() => flag.store(true, std::sync::atomic::Ordering::SeqCst),
                }
            };
            let report = run::serve_lists(conn, cfg.clone(), faults, items, others, stop).await;
            let done = interrupted.load(std::sync::atomic::Ordering::SeqCst)
                || tokio::time::Instant::now() >= deadline;
            // A TCP ground station hung up: keep the mission and accept the next one,
            // as SITL does.
            if done || !matches!(address, LinkAddress::TcpIn { .. }) {
                return Ok::<_, Failure>(report);
            }
            items = report.items;
            others = vec![
                (MissionList::Fence, report.fence),
                (MissionList::Rally, report.rally),
            ];
        }
    })?;
    let _ = writeln!(
        std::io::stderr(),
        "sim-vehicle: stopping with {} items, {} fence items, {} rally points ({} messages in, {} out)",
        report.items.len(),
        report.fence.len(),
        report.rally.len(),
        report.messages_received,
        report.messages_sent
    );
    if let Some(path) = &a.dump {
        let text = serde_json::to_string_pretty(&report).unwrap_or_default();
        crate::io_util::write_atomic(path, text.as_bytes())
            .map_err(|e| Failure::msg(Exit::BadInput, format!("{}: {e}", path.display())))?;
    }
    Ok(())
}
