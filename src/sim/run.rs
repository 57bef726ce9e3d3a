//! The simulated vehicle's tokio loop: messages through the fault injector into
//! [`SimVehicle`], its answers and heartbeats back out through it, woken when the
//! vehicle asks. No decision is made here.

use std::future::Future;
use std::sync::Arc;
use std::time::Duration;

use serde::Serialize;

use super::faults::{FaultConfig, Faults};
use super::vehicle::{SimVehicle, VehicleConfig};
use crate::link::MissionList;
use crate::link::driver::{Connection, send_as, spawn_reader};
use crate::mission::{Firmware, MissionItem};

/// What the simulated vehicle held when it stopped (the `--dump` file).
#[derive(Debug, Clone, Serialize)]
pub struct SimReport {
    pub firmware: Firmware,
    pub vehicle_type: u8,
    /// Items as the vehicle numbers them (ArduPilot: home at 0).
    pub items: Vec<MissionItem>,
    /// The fence and rally lists held (no home item).
    pub fence: Vec<MissionItem>,
    pub rally: Vec<MissionItem>,
    pub messages_received: u64,
    pub messages_sent: u64,
}

/// Serve the mission protocol on `conn` until `stop` resolves or the connection
/// closes. `initial` is a mission already on the vehicle.
pub async fn serve(
    conn: Connection,
    cfg: VehicleConfig,
    faults: FaultConfig,
    initial: Vec<MissionItem>,
    stop: impl Future<Output = ()>,
) -> SimReport {
    serve_lists(conn, cfg, faults, initial, Vec::new(), stop).await
}

/// Like [`serve`], with fence or rally lists already on the vehicle too.
pub async fn serve_lists(
    conn: Connection,
    cfg: VehicleConfig,
    faults: FaultConfig,
    initial: Vec<MissionItem>,
    other_lists: Vec<(MissionList, Vec<MissionItem>)>,
    stop: impl Future<Output = ()>,
) -> SimReport {
    let conn = Arc::new(conn);
    let me = cfg.me;
    let (mut rx, reader) = spawn_reader(conn.clone());
    let start = tokio::time::Instant::now();
    let mut vehicle = SimVehicle::new(cfg, start.into_std());
    vehicle.set_items(initial);
    for (list, items) in other_lists {
        vehicle.set_list(list, items);
    }
    let mut f_in = Faults::new(faults);
    let mut f_out = Faults::new(FaultConfig {
        seed: faults
            .seed
            .wrapping_mul(0x9E37_79B9_7F4A_7C15)
            .wrapping_add(1),
        ..faults
    });
    let (mut received, mut sent) = (0u64, 0u64);
    tokio::pin!(stop);
    loop {
        while let Some(m) = vehicle.poll_transmit() {
            for d in f_out.pass(m) {
                send_as(&conn, me, &d).await;
                sent += 1;
            }
        }
        let wake = vehicle
            .poll_timeout()
            .map(tokio::time::Instant::from_std)
            .unwrap_or_else(|| tokio::time::Instant::now() + Duration::from_secs(1));
        tokio::select! {
            _ = &mut stop => break,
            m = rx.recv() => {
                let Some((from, msg)) = m else { break };
                received += 1;
                let now = tokio::time::Instant::now().into_std();
                for msg in f_in.pass(msg) {
                    vehicle.handle(now, from, &msg);
                }
            }
            _ = tokio::time::sleep_until(wake) => {
                vehicle.handle_timeout(tokio::time::Instant::now().into_std());
            }
        }
    }
    reader.abort();
    SimReport {
        firmware: vehicle.config().firmware,
        vehicle_type: vehicle.config().vehicle_type,
        items: vehicle.items().to_vec(),
        fence: vehicle.list_items(MissionList::Fence).to_vec(),
        rally: vehicle.list_items(MissionList::Rally).to_vec(),
        messages_received: received,
        messages_sent: sent,
    }
}

/// Open `address` for the simulated vehicle. For `udpin` the socket is bound here so
/// port 0 works and the real port is known: returns the address actually listened on.
pub async fn open_listener(
    address: &crate::link::LinkAddress,
    signing: Option<&crate::link::SigningKey>,
) -> Result<(Connection, String), crate::link::LinkError> {
    use crate::link::LinkAddress;
    use mavlink::AsyncConnectable;
    if let LinkAddress::UdpIn { host, port } = address {
        let bind = |e: std::io::Error| crate::link::LinkError::Connect {
            address: address.to_string(),
            source: e,
        };
        let sock = std::net::UdpSocket::bind((host.as_str(), *port)).map_err(bind)?;
        let local = sock.local_addr().map_err(bind)?;
        let cfg = mavlink::UdpConfig::from_socket(sock, mavlink::UdpMode::Udpin).map_err(bind)?;
        let mut conn = cfg
            .connect_async::<mavlink::dialects::ardupilotmega::MavMessage>()
            .await
            .map_err(bind)?;
        crate::link::driver::configure(&mut conn, signing);
        return Ok((conn, format!("udpin:{local}")));
    }
    let conn = crate::link::driver::open(address, signing).await?;
    Ok((conn, address.to_string()))
}
