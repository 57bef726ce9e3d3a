//! The tokio driver: opens the connection and runs an [`Endpoint`] on it in one task,
//! feeding it messages and time and sending what it emits.
//!
//! Every decision (heartbeat timing, which vehicle, which firmware, retries) lives
//! in [`super::endpoint`] and [`super::protocol`], which tests run in simulated
//! time; this file only moves messages between the socket and the machine and
//! turns the machine's answers into [`Link`]'s async calls.

use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::{AsyncConnection, AsyncMavConnection, MavHeader, SigningConfig};
use tokio::sync::{mpsc, oneshot, watch};
use tokio::task::JoinHandle;

use super::address::LinkAddress;
use super::endpoint::{DiscoveryError, Endpoint, EndpointConfig, EndpointError, EndpointEvent};
pub use super::endpoint::{GCS, Vehicle};
use super::protocol::{
    Event, MissionList, Operation, Outcome, ProtocolError, Timing, TransferStats,
};
use super::signing::SigningKey;
use super::verify::{self, VerifyReport};
use super::wire::Peer;
use crate::mission::fence::{FenceItemsError, Geofence, RallyPoint};
use crate::mission::{Firmware, Mission, MissionItem};

/// A MAVLink connection carrying the ardupilotmega dialect.
pub type Connection = AsyncConnection<MavMessage>;

/// How to reach and talk to the vehicle.
#[derive(Debug, Clone)]
pub struct LinkOptions {
    pub address: LinkAddress,
    /// How long to wait for the vehicle's first heartbeat.
    pub heartbeat_timeout: Duration,
    /// Which vehicle, when several share the link; else the first one heard.
    pub target_system: Option<u8>,
    /// Overrides the firmware told by HEARTBEAT.autopilot.
    pub firmware: Option<Firmware>,
    /// MAVLink 2 signing: sign everything we send, ignore unsigned answers.
    pub signing: Option<SigningKey>,
    pub timing: Timing,
    /// After the first vehicle heartbeat, listen this long for others (one heartbeat
    /// period) so that several vehicles are an error rather than a guess.
    pub discovery_window: Duration,
}

impl LinkOptions {
    pub fn new(address: LinkAddress) -> Self {
        LinkOptions {
            address,
            heartbeat_timeout: EndpointConfig::default().heartbeat_timeout,
            target_system: None,
            firmware: None,
            signing: None,
            timing: Timing::default(),
            discovery_window: EndpointConfig::default().discovery_window,
        }
    }

    /// What the [`Endpoint`] needs of these options.
    pub fn endpoint_config(&self) -> EndpointConfig {
        EndpointConfig {
            target_system: self.target_system,
            firmware: self.firmware,
            heartbeat_timeout: self.heartbeat_timeout,
            discovery_window: self.discovery_window,
            timing: self.timing,
            ..EndpointConfig::default()
        }
    }
}

/// Why the link failed. Every message names the address or the step.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    #[error("serial device {path} does not exist (check the cable and the device name)")]
    NoDevice { path: String },
    #[error("cannot open {address}")]
    Connect {
        address: String,
        #[source]
        source: std::io::Error,
    },
    #[error(
        "no heartbeat from a vehicle on {address} within {timeout_s} s \
         (is the vehicle on and is this the right address?{hint})"
    )]
    NoHeartbeat {
        address: String,
        timeout_s: f64,
        hint: String,
    },
    #[error(
        "the vehicle (system {system}) reports autopilot {autopilot}, neither PX4 (12) nor \
         ArduPilot (3); pass --firmware px4|ardupilot"
    )]
    UnknownAutopilot { system: u8, autopilot: u8 },
    #[error("several vehicles on {address} (systems {systems:?}); choose one with --target-system")]
    SeveralVehicles { address: String, systems: Vec<u8> },
    #[error("the connection to {address} closed")]
    Closed { address: String },
    #[error(transparent)]
    Protocol(#[from] ProtocolError),
    /// A transfer of the fence or rally list failed (the mission's errors stay as
    /// they are, so existing messages do not change).
    #[error("{list}: {source}")]
    List {
        list: MissionList,
        #[source]
        source: ProtocolError,
    },
    #[error("the vehicle's fence list is not a fence: {0}")]
    BadFence(#[from] FenceItemsError),
    #[error("the vehicle's rally list holds item {seq} with MAV_CMD {command}, not a rally point")]
    BadRally { seq: usize, command: u16 },
    #[error(transparent)]
    Endpoint(#[from] EndpointError),
}

impl LinkError {
    /// The protocol error under this one, whichever list it came from.
    pub fn protocol(&self) -> Option<&ProtocolError> {
        match self {
            LinkError::Protocol(e) | LinkError::List { source: e, .. } => Some(e),
            _ => None,
        }
    }
}

impl LinkError {
    /// A discovery failure, with the address and what to check.
    fn discovery(e: DiscoveryError, opts: &LinkOptions) -> LinkError {
        let address = opts.address.to_string();
        match e {
            DiscoveryError::NoHeartbeat {
                timeout,
                target_system,
            } => {
                let hint = match (&opts.address, target_system) {
                    (_, Some(s)) => format!("; no heartbeat from system {s}"),
                    (LinkAddress::UdpIn { .. }, _) => {
                        "; with udpin the vehicle must send to this port".to_string()
                    }
                    _ => String::new(),
                };
                LinkError::NoHeartbeat {
                    address,
                    timeout_s: timeout.as_secs_f64(),
                    hint,
                }
            }
            DiscoveryError::SeveralVehicles { systems } => {
                LinkError::SeveralVehicles { address, systems }
            }
            DiscoveryError::UnknownAutopilot { system, autopilot } => {
                LinkError::UnknownAutopilot { system, autopilot }
            }
        }
    }
}

/// Open a connection (no traffic yet). A serial device is checked for existence first
/// so the error names it.
pub async fn open(
    address: &LinkAddress,
    signing: Option<&SigningKey>,
) -> Result<Connection, LinkError> {
    if let LinkAddress::Serial { path, .. } = address
        && !Path::new(path).exists()
    {
        return Err(LinkError::NoDevice { path: path.clone() });
    }
    let s = address.to_string();
    let mut conn = mavlink::connect_async::<MavMessage>(&s)
        .await
        .map_err(|source| LinkError::Connect {
            address: s.clone(),
            source,
        })?;
    configure(&mut conn, signing);
    Ok(conn)
}

/// Accept MAVLink 1 and 2 unless signing is on; with signing, sign what we send and
/// accept only correctly signed messages.
pub fn configure(conn: &mut Connection, signing: Option<&SigningKey>) {
    conn.set_protocol_version(mavlink::MavlinkVersion::V2);
    match signing {
        Some(k) => {
            conn.set_allow_recv_any_version(false);
            conn.setup_signing(Some(SigningConfig::new(k.0, 0, true, false)));
        }
        None => conn.set_allow_recv_any_version(true),
    }
}

/// Spawn the task that reads the connection into a channel (so the driver can wait
/// on messages and timers together without cancelling a half-read frame).
pub fn spawn_reader(
    conn: Arc<Connection>,
) -> (mpsc::UnboundedReceiver<(Peer, MavMessage)>, JoinHandle<()>) {
    let (tx, rx) = mpsc::unbounded_channel();
    let task = tokio::spawn(async move {
        loop {
            match conn.recv().await {
                Ok((h, m)) => {
                    let from = Peer {
                        system: h.system_id as u8,
                        component: h.component_id,
                    };
                    if tx.send((from, m)).is_err() {
                        return;
                    }
                }
                Err(mavlink::error::MessageReadError::Parse(_)) => continue,
                Err(mavlink::error::MessageReadError::Io(e)) => {
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock
                            | std::io::ErrorKind::Interrupted
                            | std::io::ErrorKind::TimedOut
                    ) {
                        continue;
                    }
                    return;
                }
            }
        }
    });
    (rx, task)
}

/// Send `msg` as `me`. Send errors are not fatal: on UDP they mean the peer is not
/// there yet, and a dead TCP link shows up as the reader closing.
pub async fn send_as(conn: &Connection, me: Peer, msg: &MavMessage) {
    let header = MavHeader {
        system_id: me.system as u32,
        component_id: me.component,
        sequence: 0,
    };
    let _ = conn.send(&header, msg).await;
}

/// Where a transfer is, for a progress display.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Progress {
    pub list: MissionList,
    pub done: usize,
    pub total: usize,
    /// Messages sent again so far because an answer was overdue.
    pub retries: u32,
}

/// One list uploaded and read back: the items sent, what the vehicle read back, the
/// comparison, and how each transfer went.
#[derive(Debug, Clone)]
pub struct ListReport {
    pub list: MissionList,
    /// The items as sent (vehicle numbering).
    pub sent: Vec<MissionItem>,
    pub read_back: Vec<MissionItem>,
    pub verify: VerifyReport,
    pub upload: TransferStats,
    pub download: TransferStats,
}

/// What an upload did, list by list (the mission first).
#[derive(Debug, Clone)]
pub struct UploadReport {
    pub vehicle: Vehicle,
    pub lists: Vec<ListReport>,
}

impl UploadReport {
    /// Every list read back as sent (modulo the firmware's known normalizations).
    pub fn verified(&self) -> bool {
        self.lists.iter().all(|l| l.verify.verified())
    }

    pub fn list(&self, list: MissionList) -> Option<&ListReport> {
        self.lists.iter().find(|l| l.list == list)
    }
}

/// The items `mission` puts in `list`, numbered as `vehicle` numbers them.
pub fn list_items(vehicle: &Vehicle, mission: &Mission, list: MissionList) -> Vec<MissionItem> {
    match list {
        MissionList::Mission => vehicle.wire_items(mission),
        MissionList::Fence => mission.fence.to_items(),
        MissionList::Rally => mission.rally.iter().map(RallyPoint::to_item).collect(),
    }
}

/// What [`Link`] asks of the driver task.
enum Command {
    /// Run `op` on `list`; its progress and end go to `events`. Dropping the receiver
    /// cancels.
    Start {
        list: MissionList,
        op: Operation,
        events: mpsc::UnboundedSender<Result<Event, EndpointError>>,
    },
}

/// A connected vehicle link.
///
/// One task owns the [`Endpoint`] for the life of the link, so the ground-station
/// heartbeat keeps going between operations (vehicles use it for their GCS-lost
/// failsafe). Dropping an operation's future cancels the transfer on the vehicle;
/// dropping the link cancels any transfer and stops the heartbeat.
pub struct Link {
    commands: mpsc::UnboundedSender<Command>,
    others: watch::Receiver<Vec<u8>>,
    vehicle: Vehicle,
    address: String,
}

impl Link {
    /// Open `opts.address`, start the 1 Hz heartbeat and wait for the vehicle.
    pub async fn connect(opts: &LinkOptions) -> Result<Link, LinkError> {
        let conn = open(&opts.address, opts.signing.as_ref()).await?;
        Link::over(conn, opts).await
    }

    /// Like [`Link::connect`] over a connection opened elsewhere (tests bind their
    /// own ephemeral sockets). The connection should already be [`configure`]d.
    pub async fn over(conn: Connection, opts: &LinkOptions) -> Result<Link, LinkError> {
        let address = opts.address.to_string();
        let endpoint = Endpoint::new(opts.endpoint_config(), now());
        let (found_tx, found_rx) = oneshot::channel();
        let (commands, commands_rx) = mpsc::unbounded_channel();
        let (others_tx, others) = watch::channel(Vec::new());
        tokio::spawn(drive(
            Arc::new(conn),
            endpoint,
            commands_rx,
            found_tx,
            others_tx,
        ));
        match found_rx.await {
            Ok(Ok(vehicle)) => Ok(Link {
                commands,
                others,
                vehicle,
                address,
            }),
            Ok(Err(e)) => Err(LinkError::discovery(e, opts)),
            Err(_) => Err(LinkError::Closed { address }),
        }
    }

    pub fn vehicle(&self) -> Vehicle {
        self.vehicle
    }

    /// System ids of other vehicles heard since the vehicle was chosen.
    pub fn other_vehicles(&self) -> Vec<u8> {
        self.others.borrow().clone()
    }

    fn closed(&self) -> LinkError {
        LinkError::Closed {
            address: self.address.clone(),
        }
    }

    /// Run one operation on the mission list to its end. `progress(done, total)` is
    /// called as items move. Upload items must be in the vehicle's numbering
    /// ([`Vehicle::wire_items`]).
    pub async fn run(
        &mut self,
        op: Operation,
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<Outcome, LinkError> {
        self.run_list(MissionList::Mission, op, &mut |p| progress(p.done, p.total))
            .await
            .map(|(o, _)| o)
    }

    /// Run one operation on `list` to its end, with how it went.
    pub async fn run_list(
        &mut self,
        list: MissionList,
        op: Operation,
        progress: &mut dyn FnMut(Progress),
    ) -> Result<(Outcome, TransferStats), LinkError> {
        let (events, mut rx) = mpsc::unbounded_channel();
        self.commands
            .send(Command::Start { list, op, events })
            .map_err(|_| self.closed())?;
        let mut stats = None;
        while let Some(e) = rx.recv().await {
            match e? {
                Event::Progress {
                    done,
                    total,
                    retries,
                } => progress(Progress {
                    list,
                    done,
                    total,
                    retries,
                }),
                Event::Stats(s) => {
                    tracing::info!(
                        "link: {:?} list: {:.0} ms, {} resend(s), round trip {}, step timeout {:.0} ms",
                        s.list,
                        s.elapsed_ms,
                        s.retries,
                        s.rtt_ms
                            .map_or("not measured".into(), |r| format!("{r:.1} ms")),
                        s.step_timeout_ms
                    );
                    stats = Some(s)
                }
                Event::Finished(r) => {
                    let stats = stats.unwrap_or(TransferStats {
                        list,
                        retries: 0,
                        rtt_ms: None,
                        step_timeout_ms: 0.0,
                        elapsed_ms: 0.0,
                    });
                    return match r {
                        Ok(o) => Ok((o, stats)),
                        Err(e) if list == MissionList::Mission => Err(LinkError::Protocol(e)),
                        Err(source) => Err(LinkError::List { list, source }),
                    };
                }
            }
        }
        Err(self.closed())
    }

    /// Upload `items` (vehicle numbering) to `list`, then download it again and
    /// compare. A refused or failed transfer is an error; a read-back that differs is
    /// a report with differences.
    pub async fn upload_list(
        &mut self,
        list: MissionList,
        items: Vec<MissionItem>,
        progress: &mut dyn FnMut(Progress),
    ) -> Result<ListReport, LinkError> {
        let (_, upload) = self
            .run_list(list, Operation::Upload(items.clone()), progress)
            .await?;
        let (outcome, download) = self.run_list(list, Operation::Download, progress).await?;
        let read_back = match outcome {
            Outcome::Downloaded(items) => items,
            _ => Vec::new(),
        };
        let verify = verify::compare_list(
            list,
            self.vehicle.firmware,
            self.vehicle.vehicle_type,
            &items,
            &read_back,
        );
        Ok(ListReport {
            list,
            sent: items,
            read_back,
            verify,
            upload,
            download,
        })
    }

    /// Upload `mission`'s mission list in the vehicle's numbering (DO_JUMP targets
    /// renumbered for its firmware, ArduPilot's home at seq 0), then download it again
    /// and compare. A refused or failed upload is an error; a read-back that differs
    /// is a report with differences.
    pub async fn upload(
        &mut self,
        mission: &Mission,
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<ListReport, LinkError> {
        let items = self.vehicle.wire_items(mission);
        self.upload_list(MissionList::Mission, items, &mut |p| {
            progress(p.done, p.total)
        })
        .await
    }

    /// Upload each of `lists` from `mission` (the mission list numbered as for
    /// [`Link::upload`]), each read back and compared before the next starts.
    pub async fn upload_lists(
        &mut self,
        mission: &Mission,
        lists: &[MissionList],
        progress: &mut dyn FnMut(Progress),
    ) -> Result<UploadReport, LinkError> {
        let mut out = Vec::new();
        for &list in lists {
            let items = list_items(&self.vehicle, mission, list);
            out.push(self.upload_list(list, items, progress).await?);
        }
        Ok(UploadReport {
            vehicle: self.vehicle,
            lists: out,
        })
    }

    /// Download one list's items as the vehicle numbers them.
    pub async fn download_list(
        &mut self,
        list: MissionList,
        progress: &mut dyn FnMut(Progress),
    ) -> Result<(Vec<MissionItem>, TransferStats), LinkError> {
        let (outcome, stats) = self.run_list(list, Operation::Download, progress).await?;
        let items = match outcome {
            Outcome::Downloaded(items) => items,
            _ => Vec::new(),
        };
        Ok((items, stats))
    }

    /// Download the mission (ArduPilot's home split off into `Mission::home`).
    pub async fn download(
        &mut self,
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<Mission, LinkError> {
        let (items, _) = self
            .download_list(MissionList::Mission, &mut |p| progress(p.done, p.total))
            .await?;
        Ok(Mission::from_wire_items(
            self.vehicle.firmware,
            self.vehicle.vehicle_type,
            &items,
        ))
    }

    /// Remove every mission item from the vehicle.
    pub async fn clear(&mut self) -> Result<(), LinkError> {
        self.clear_list(MissionList::Mission).await
    }

    /// Empty one list on the vehicle (MISSION_CLEAR_ALL with its mission_type).
    pub async fn clear_list(&mut self, list: MissionList) -> Result<(), LinkError> {
        self.run_list(list, Operation::Clear, &mut |_| {})
            .await
            .map(|_| ())
    }
}

/// Put a downloaded fence or rally list into `mission`.
pub fn fill_list(
    mission: &mut Mission,
    list: MissionList,
    items: &[MissionItem],
) -> Result<(), LinkError> {
    match list {
        MissionList::Mission => {
            let (fence, rally) = (mission.fence.clone(), mission.rally.clone());
            let m = mission.clone();
            *mission = Mission::from_wire_items(m.firmware, m.vehicle_type, items);
            mission.fence = fence;
            mission.rally = rally;
        }
        MissionList::Fence => {
            let max_alt = mission.fence.max_alt_amsl_m;
            mission.fence = Geofence::from_items(items)?;
            mission.fence.max_alt_amsl_m = max_alt;
        }
        MissionList::Rally => {
            mission.rally = items
                .iter()
                .enumerate()
                .map(|(seq, it)| {
                    RallyPoint::from_item(it).ok_or(LinkError::BadRally {
                        seq,
                        command: it.command,
                    })
                })
                .collect::<Result<_, _>>()?;
        }
    }
    Ok(())
}

fn now() -> std::time::Instant {
    tokio::time::Instant::now().into_std()
}

/// The driver task: the endpoint's messages and timers against the socket, and
/// [`Link`]'s commands. Ends when the link is dropped, the connection closes or
/// discovery fails.
async fn drive(
    conn: Arc<Connection>,
    mut ep: Endpoint,
    mut commands: mpsc::UnboundedReceiver<Command>,
    found: oneshot::Sender<Result<Vehicle, DiscoveryError>>,
    others: watch::Sender<Vec<u8>>,
) {
    let me = ep.config().me;
    let (mut rx, reader) = spawn_reader(conn.clone());
    let mut found = Some(found);
    let mut current: Option<mpsc::UnboundedSender<Result<Event, EndpointError>>> = None;
    loop {
        while let Some(m) = ep.poll_transmit() {
            send_as(&conn, me, &m).await;
        }
        while let Some(e) = ep.poll_event() {
            route(e, &mut found, &mut current, &others, &ep);
        }
        // None only after a failed discovery: nothing more to do.
        let Some(deadline) = ep.poll_timeout() else {
            break;
        };
        let abandoned = async {
            match &current {
                Some(tx) => tx.closed().await,
                None => std::future::pending().await,
            }
        };
        tokio::select! {
            m = rx.recv() => match m {
                Some((from, msg)) => ep.handle(now(), from, &msg),
                None => break,
            },
            c = commands.recv() => match c {
                Some(Command::Start { list, op, events }) => {
                    // `Link` runs one operation at a time (`&mut self`), so a transfer
                    // still running belongs to a future that was dropped.
                    ep.cancel();
                    while let Some(e) = ep.poll_event() {
                        route(e, &mut found, &mut current, &others, &ep);
                    }
                    match ep.start_list(list, op, now()) {
                        Ok(()) => current = Some(events),
                        Err(e) => { let _ = events.send(Err(e)); }
                    }
                }
                None => {
                    ep.cancel();
                    break;
                }
            },
            _ = abandoned => ep.cancel(),
            _ = tokio::time::sleep_until(deadline.into()) => ep.handle_timeout(now()),
        }
    }
    // A cancel queued on the way out still reaches the vehicle.
    while let Some(m) = ep.poll_transmit() {
        send_as(&conn, me, &m).await;
    }
    reader.abort();
}

/// Hand one endpoint event to whoever waits for it.
fn route(
    e: EndpointEvent,
    found: &mut Option<oneshot::Sender<Result<Vehicle, DiscoveryError>>>,
    current: &mut Option<mpsc::UnboundedSender<Result<Event, EndpointError>>>,
    others: &watch::Sender<Vec<u8>>,
    ep: &Endpoint,
) {
    match e {
        EndpointEvent::Connected(v) => {
            if let Some(tx) = found.take() {
                let _ = tx.send(Ok(v));
            }
        }
        EndpointEvent::DiscoveryFailed(err) => {
            if let Some(tx) = found.take() {
                let _ = tx.send(Err(err));
            }
        }
        EndpointEvent::OtherVehicle(_) => {
            others.send_replace(ep.other_vehicles());
        }
        EndpointEvent::Progress {
            done,
            total,
            retries,
        } => {
            if let Some(tx) = current {
                let _ = tx.send(Ok(Event::Progress {
                    done,
                    total,
                    retries,
                }));
            }
        }
        EndpointEvent::Stats(s) => {
            if let Some(tx) = current {
                let _ = tx.send(Ok(Event::Stats(s)));
            }
        }
        EndpointEvent::Finished(r) => {
            if let Some(tx) = current.take() {
                let _ = tx.send(Ok(Event::Finished(r)));
            }
        }
    }
}

/// What a failed upload leaves on the vehicle, for the error message.
pub fn state_after_failed_upload(firmware: Firmware) -> &'static str {
    match firmware {
        Firmware::ArduPilot => {
            "ArduPilot writes items as they arrive: the stored mission may now be partly \
             overwritten; upload again or clear it before flying"
        }
        Firmware::Px4 => {
            "PX4 keeps the previous mission until an upload completes: it is unchanged"
        }
    }
}
