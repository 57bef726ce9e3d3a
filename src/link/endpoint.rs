//! The ground station's side of the link as a sans-IO state machine: the GCS
//! heartbeat, finding the vehicle, telling its firmware, and running one mission
//! [`Transfer`] at a time against it.
//!
//! An [`Endpoint`] has the same shape as [`Transfer`] (and as quinn-proto's
//! connection): it consumes messages ([`Endpoint::handle`]) and time
//! ([`Endpoint::handle_timeout`]) and produces messages to send
//! ([`Endpoint::poll_transmit`]), events ([`Endpoint::poll_event`]) and the next
//! instant it wants to be woken ([`Endpoint::poll_timeout`]). Time is always passed
//! in, so tests run discovery and transfers in simulated time (see
//! [`crate::sim::SimNet`]).
//!
//! Discovery, in order:
//! 1. Wait up to `heartbeat_timeout` for a vehicle's heartbeat (one that is not a
//!    ground station and names an autopilot), from `target_system` when one is set.
//! 2. Listen `discovery_window` more (one heartbeat period): uploading to the wrong
//!    one of several vehicles is worse than a second's wait. Another system heard
//!    then, with no `target_system`, is an error naming all of them. When the chosen
//!    system has several components, the autopilot (component 1) wins over, say, a
//!    gimbal or companion computer that also sends heartbeats.
//! 3. The firmware is `firmware` when set, else told by HEARTBEAT.autopilot of the
//!    chosen component (PX4 12, ArduPilot 3); any other autopilot is an error.
//!
//! Our heartbeat goes out at once and then every `heartbeat_interval` for as long as
//! the endpoint lives (not after a failed discovery): vehicles use it to tell that a
//! ground station is there.

use std::collections::{BTreeSet, VecDeque};
use std::time::{Duration, Instant};

use mavlink::dialects::ardupilotmega::{
    HEARTBEAT_DATA, MavAutopilot, MavMessage, MavModeFlag, MavState, MavType,
};
use num_traits::ToPrimitive;

use super::Machine;
use super::protocol::{
    Event, MissionList, Operation, Outcome, ProtocolError, Timing, Transfer, TransferStats,
};
use super::wire::Peer;
use crate::mission::{Firmware, Mission, MissionItem};

/// Our identity on the link: system 255, component 190 (MAV_COMP_ID_MISSIONPLANNER),
/// what ground stations conventionally use.
pub const GCS: Peer = Peer {
    system: 255,
    component: 190,
};

/// MAV_COMP_ID_AUTOPILOT1: the component that holds the mission.
const AUTOPILOT_COMPONENT: u8 = 1;

/// How the endpoint finds and talks to the vehicle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EndpointConfig {
    /// Our system and component.
    pub me: Peer,
    /// Which vehicle, when several share the link.
    pub target_system: Option<u8>,
    /// Overrides the firmware told by HEARTBEAT.autopilot.
    pub firmware: Option<Firmware>,
    /// How long to wait for the vehicle's first heartbeat.
    pub heartbeat_timeout: Duration,
    /// After the first vehicle heartbeat, listen this long for others.
    pub discovery_window: Duration,
    /// Period of our own heartbeat (MAVLink's 1 Hz).
    pub heartbeat_interval: Duration,
    /// Retry policy of every transfer.
    pub timing: Timing,
}

impl Default for EndpointConfig {
    fn default() -> Self {
        EndpointConfig {
            me: GCS,
            target_system: None,
            firmware: None,
            heartbeat_timeout: Duration::from_secs(10),
            // A little over one 1 Hz heartbeat period, so a second vehicle's next
            // heartbeat cannot fall just outside the window.
            discovery_window: Duration::from_millis(1100),
            heartbeat_interval: Duration::from_secs(1),
            timing: Timing::default(),
        }
    }
}

/// The vehicle found on the link.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Vehicle {
    pub peer: Peer,
    pub firmware: Firmware,
    /// MAV_TYPE from its heartbeat.
    pub vehicle_type: u8,
    /// MAV_AUTOPILOT from its heartbeat.
    pub autopilot: u8,
}

impl Vehicle {
    /// `mission` as this vehicle numbers its items: DO_JUMP targets renumbered for
    /// its firmware ([`Mission::for_firmware`]) and, on ArduPilot, home at seq 0.
    pub fn wire_items(&self, mission: &Mission) -> Vec<MissionItem> {
        mission.for_firmware(self.firmware).to_wire_items()
    }
}

/// Why no vehicle was chosen.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DiscoveryError {
    #[error("no heartbeat from a vehicle{} within {} s", target_text(*target_system), timeout.as_secs_f64())]
    NoHeartbeat {
        timeout: Duration,
        target_system: Option<u8>,
    },
    #[error("several vehicles (systems {systems:?}); choose one by its system id")]
    SeveralVehicles { systems: Vec<u8> },
    #[error(
        "the vehicle (system {system}) reports autopilot {autopilot}, neither PX4 (12) nor \
         ArduPilot (3); say which firmware it runs"
    )]
    UnknownAutopilot { system: u8, autopilot: u8 },
}

fn target_text(target_system: Option<u8>) -> String {
    target_system
        .map(|s| format!(" (system {s})"))
        .unwrap_or_default()
}

/// Why a transfer could not start.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum EndpointError {
    #[error("no vehicle chosen yet (discovery has not finished or failed)")]
    NotConnected,
    #[error("a mission transfer is already running; cancel it first")]
    Busy,
}

/// What the endpoint reports to its driver.
#[derive(Debug, Clone, PartialEq)]
pub enum EndpointEvent {
    /// Discovery finished: transfers now go to this vehicle.
    Connected(Vehicle),
    /// Discovery failed; the endpoint sends and wants nothing more.
    DiscoveryFailed(DiscoveryError),
    /// Once per system: a vehicle other than ours was heard after discovery.
    OtherVehicle(u8),
    /// The running transfer moved `done` of `total` items, after `retries` resends.
    Progress {
        done: usize,
        total: usize,
        retries: u32,
    },
    /// How the running transfer went; comes just before `Finished`.
    Stats(TransferStats),
    /// The running transfer is over; another may start.
    Finished(Result<Outcome, ProtocolError>),
}

#[derive(Debug)]
struct Candidate {
    peer: Peer,
    vehicle_type: u8,
    autopilot: u8,
}

#[derive(Debug)]
enum Phase {
    /// No vehicle heard yet; give up at `deadline`.
    Listening {
        deadline: Instant,
    },
    /// A vehicle heard; still listening for others until `window_end`.
    Choosing {
        chosen: Candidate,
        others: BTreeSet<u8>,
        window_end: Instant,
    },
    Connected(Vehicle),
    Failed,
}

/// The ground-station endpoint. See the module docs.
#[derive(Debug)]
pub struct Endpoint {
    cfg: EndpointConfig,
    phase: Phase,
    next_heartbeat: Instant,
    transfer: Option<Transfer>,
    others: BTreeSet<u8>,
    outbox: VecDeque<MavMessage>,
    events: VecDeque<EndpointEvent>,
}

impl Endpoint {
    /// Start discovery at `now`; the first heartbeat is due at once.
    pub fn new(cfg: EndpointConfig, now: Instant) -> Self {
        Endpoint {
            cfg,
            phase: Phase::Listening {
                deadline: now + cfg.heartbeat_timeout,
            },
            next_heartbeat: now,
            transfer: None,
            others: BTreeSet::new(),
            outbox: VecDeque::new(),
            events: VecDeque::new(),
        }
    }

    pub fn config(&self) -> &EndpointConfig {
        &self.cfg
    }

    /// The chosen vehicle, once discovery has finished.
    pub fn vehicle(&self) -> Option<Vehicle> {
        match &self.phase {
            Phase::Connected(v) => Some(*v),
            _ => None,
        }
    }

    /// System ids of other vehicles heard after discovery.
    pub fn other_vehicles(&self) -> Vec<u8> {
        self.others.iter().copied().collect()
    }

    /// Whether a transfer is running.
    pub fn is_busy(&self) -> bool {
        self.transfer.is_some()
    }

    /// Start `op` against the chosen vehicle. Upload items must already be in the
    /// vehicle's numbering; [`Endpoint::upload`] does that from a mission.
    pub fn start(&mut self, op: Operation, now: Instant) -> Result<(), EndpointError> {
        self.start_list(MissionList::Mission, op, now)
    }

    /// Start `op` on one of the vehicle's lists (mission, fence or rally).
    pub fn start_list(
        &mut self,
        list: MissionList,
        op: Operation,
        now: Instant,
    ) -> Result<(), EndpointError> {
        let vehicle = self.vehicle().ok_or(EndpointError::NotConnected)?;
        if self.transfer.is_some() {
            return Err(EndpointError::Busy);
        }
        let t = Transfer::of_list(list, op, self.cfg.me, vehicle.peer, self.cfg.timing, now);
        self.transfer = Some(t);
        self.drain_transfer();
        Ok(())
    }

    /// Upload `mission` to the chosen vehicle in its numbering (DO_JUMP targets
    /// renumbered for its firmware, ArduPilot's home at seq 0). Returns the items as
    /// sent, to compare with a read-back.
    pub fn upload(
        &mut self,
        mission: &Mission,
        now: Instant,
    ) -> Result<Vec<MissionItem>, EndpointError> {
        let vehicle = self.vehicle().ok_or(EndpointError::NotConnected)?;
        let items = vehicle.wire_items(mission);
        self.start(Operation::Upload(items.clone()), now)?;
        Ok(items)
    }

    /// Cancel the running transfer, if any (see [`Transfer::cancel`]); its
    /// `Finished(Err(Cancelled))` event follows.
    pub fn cancel(&mut self) {
        if let Some(t) = &mut self.transfer {
            t.cancel();
            self.drain_transfer();
        }
    }

    /// The next message to send, if any.
    pub fn poll_transmit(&mut self) -> Option<MavMessage> {
        self.outbox.pop_front()
    }

    /// The next event, if any.
    pub fn poll_event(&mut self) -> Option<EndpointEvent> {
        self.events.pop_front()
    }

    /// When [`Endpoint::handle_timeout`] should next be called; None after a failed
    /// discovery.
    pub fn poll_timeout(&self) -> Option<Instant> {
        let phase = match &self.phase {
            Phase::Failed => return None,
            Phase::Listening { deadline } => Some(*deadline),
            Phase::Choosing { window_end, .. } => Some(*window_end),
            Phase::Connected(_) => None,
        };
        let transfer = self.transfer.as_ref().and_then(Transfer::poll_timeout);
        [Some(self.next_heartbeat), phase, transfer]
            .into_iter()
            .flatten()
            .min()
    }

    /// Time passed: send our heartbeat when due, end discovery, drive the transfer.
    pub fn handle_timeout(&mut self, now: Instant) {
        if matches!(self.phase, Phase::Failed) {
            return;
        }
        match &self.phase {
            Phase::Listening { deadline } if now >= *deadline => {
                self.fail(DiscoveryError::NoHeartbeat {
                    timeout: self.cfg.heartbeat_timeout,
                    target_system: self.cfg.target_system,
                });
                return;
            }
            Phase::Choosing { window_end, .. } if now >= *window_end => self.choose(),
            _ => {}
        }
        if matches!(self.phase, Phase::Failed) {
            return;
        }
        if now >= self.next_heartbeat {
            self.outbox.push_back(gcs_heartbeat());
            // A driver woken late sends one heartbeat, not a burst of the missed ones.
            while self.next_heartbeat <= now {
                self.next_heartbeat += self.cfg.heartbeat_interval;
            }
        }
        if let Some(t) = &mut self.transfer {
            t.handle_timeout(now);
            self.drain_transfer();
        }
    }

    /// A message arrived from `from`.
    pub fn handle(&mut self, now: Instant, from: Peer, msg: &MavMessage) {
        if let MavMessage::HEARTBEAT(hb) = msg
            && is_vehicle(hb)
        {
            self.on_vehicle_heartbeat(now, from, hb);
        }
        if let Some(t) = &mut self.transfer {
            t.handle(now, from, msg);
            self.drain_transfer();
        }
    }

    fn on_vehicle_heartbeat(&mut self, now: Instant, from: Peer, hb: &HEARTBEAT_DATA) {
        let candidate = Candidate {
            peer: from,
            vehicle_type: hb.mavtype.to_u8().unwrap_or(0),
            autopilot: hb.autopilot.to_u8().unwrap_or(0),
        };
        let target = self.cfg.target_system;
        match &mut self.phase {
            Phase::Listening { .. } => {
                if target.is_none_or(|s| s == from.system) {
                    self.phase = Phase::Choosing {
                        chosen: candidate,
                        others: BTreeSet::new(),
                        window_end: now + self.cfg.discovery_window,
                    };
                }
            }
            Phase::Choosing { chosen, others, .. } => {
                if from.system == chosen.peer.system {
                    if from.component == AUTOPILOT_COMPONENT
                        && chosen.peer.component != AUTOPILOT_COMPONENT
                    {
                        *chosen = candidate;
                    }
                } else if target.is_none() {
                    others.insert(from.system);
                }
            }
            Phase::Connected(v) => {
                if from.system != v.peer.system && self.others.insert(from.system) {
                    self.events
                        .push_back(EndpointEvent::OtherVehicle(from.system));
                }
            }
            Phase::Failed => {}
        }
    }

    /// The discovery window is over: decide.
    fn choose(&mut self) {
        let Phase::Choosing { chosen, others, .. } =
            std::mem::replace(&mut self.phase, Phase::Failed)
        else {
            return;
        };
        if !others.is_empty() {
            let mut systems = others;
            systems.insert(chosen.peer.system);
            self.fail(DiscoveryError::SeveralVehicles {
                systems: systems.into_iter().collect(),
            });
            return;
        }
        let firmware = self
            .cfg
            .firmware
            .or(Firmware::from_mav_autopilot(chosen.autopilot));
        let Some(firmware) = firmware else {
            self.fail(DiscoveryError::UnknownAutopilot {
                system: chosen.peer.system,
                autopilot: chosen.autopilot,
            });
            return;
        };
        let v = Vehicle {
            peer: chosen.peer,
            firmware,
            vehicle_type: chosen.vehicle_type,
            autopilot: chosen.autopilot,
        };
        self.phase = Phase::Connected(v);
        self.events.push_back(EndpointEvent::Connected(v));
    }

    fn fail(&mut self, e: DiscoveryError) {
        self.phase = Phase::Failed;
        self.events.push_back(EndpointEvent::DiscoveryFailed(e));
    }

    /// Move what the transfer produced into our queues; forget it once finished.
    fn drain_transfer(&mut self) {
        let Some(t) = &mut self.transfer else {
            return;
        };
        while let Some(m) = t.poll_transmit() {
            self.outbox.push_back(m);
        }
        let mut finished = false;
        while let Some(e) = t.poll_event() {
            self.events.push_back(match e {
                Event::Progress {
                    done,
                    total,
                    retries,
                } => EndpointEvent::Progress {
                    done,
                    total,
                    retries,
                },
                Event::Stats(s) => EndpointEvent::Stats(s),
                Event::Finished(r) => {
                    finished = true;
                    EndpointEvent::Finished(r)
                }
            });
        }
        if finished {
            self.transfer = None;
        }
    }
}

impl Machine for Endpoint {
    fn handle(&mut self, now: Instant, from: Peer, msg: &MavMessage) {
        Endpoint::handle(self, now, from, msg)
    }
    fn handle_timeout(&mut self, now: Instant) {
        Endpoint::handle_timeout(self, now)
    }
    fn poll_transmit(&mut self) -> Option<MavMessage> {
        Endpoint::poll_transmit(self)
    }
    fn poll_timeout(&self) -> Option<Instant> {
        Endpoint::poll_timeout(self)
    }
}

/// A heartbeat from something that holds a mission: not a ground station, and
/// naming an autopilot (companion computers and many peripherals send INVALID).
fn is_vehicle(hb: &HEARTBEAT_DATA) -> bool {
    hb.mavtype != MavType::MAV_TYPE_GCS && hb.autopilot != MavAutopilot::MAV_AUTOPILOT_INVALID
}

/// The heartbeat a ground station sends.
pub fn gcs_heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_GCS,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}
