//! The MAVLink mission protocol as a sans-IO state machine (the ground-station side).
//!
//! A [`Transfer`] owns one operation (upload, download or clear). It consumes
//! messages ([`Transfer::handle`]) and time ([`Transfer::handle_timeout`]) and produces
//! messages to send ([`Transfer::poll_transmit`]), events ([`Transfer::poll_event`])
//! and the next instant it wants to be woken ([`Transfer::poll_timeout`]). It never
//! touches a socket or a clock, so tests drive it with simulated time through a lossy,
//! duplicating, reordering channel and get the same result on every run — the design
//! quinn-proto uses for QUIC.
//!
//! Retries: each step waits `step_timeout` (1.5 s, as QGC and MAVSDK do) and then
//! resends what the vehicle last needed (MISSION_COUNT, the last requested item, the
//! next MISSION_REQUEST_INT ...). It gives up after `max_silent_retries` (5) timeouts in
//! a row during which nothing at all was heard from the vehicle — the vehicle stopped
//! answering. While the vehicle is still heard (heartbeats, other answers) a lossy radio
//! link is alive, so one step may take up to `max_step_attempts` (25) tries before the
//! transfer fails as stuck; with 30 % loss each way a step then fails with probability
//! about 0.51^25, which keeps a 200-item upload-and-verify reliable where a flat 5
//! retries per item would fail most of the time.

// The legacy MISSION_REQUEST / MISSION_ITEM are deprecated in MAVLink, but ArduPilot
// still asks with MISSION_REQUEST, so they must be handled.
#![allow(deprecated)]

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use mavlink::dialects::ardupilotmega::{
    MISSION_ACK_DATA, MISSION_CLEAR_ALL_DATA, MISSION_COUNT_DATA, MISSION_ITEM_INT_DATA,
    MISSION_REQUEST_INT_DATA, MISSION_REQUEST_LIST_DATA, MavMessage, MavMissionResult,
    MavMissionType,
};

use super::wire::{self, Peer, WireError};
use crate::mission::MissionItem;

/// Retry policy of a transfer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Timing {
    /// How long one step waits for the vehicle before resending.
    pub step_timeout: Duration,
    /// Timeouts in a row with nothing heard from the vehicle before giving up.
    pub max_silent_retries: u32,
    /// Tries of one step (while the vehicle is still heard) before giving up.
    pub max_step_attempts: u32,
}

impl Default for Timing {
    fn default() -> Self {
        Timing {
            step_timeout: Duration::from_millis(1500),
            max_silent_retries: 5,
            max_step_attempts: 25,
        }
    }
}

/// What a transfer does.
#[derive(Debug, Clone, PartialEq)]
pub enum Operation {
    /// Write these items (already numbered as the vehicle numbers them, see
    /// [`crate::mission::Mission::to_wire_items`]).
    Upload(Vec<MissionItem>),
    /// Read all items.
    Download,
    /// MISSION_CLEAR_ALL.
    Clear,
}

/// How a transfer ended well.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    Uploaded { count: usize },
    Downloaded(Vec<MissionItem>),
    Cleared,
}

/// Why a transfer failed. Messages are meant for the operator.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProtocolError {
    /// The vehicle answered MISSION_ACK with an error.
    #[error("{}", describe_refusal(*result, *frame, *during))]
    Refused {
        result: MavMissionResult,
        /// Frame of the item last sent, for UNSUPPORTED_FRAME.
        frame: Option<u8>,
        during: Step,
    },
    /// Nothing at all heard from the vehicle for several step timeouts.
    #[error("the vehicle stopped answering ({during}, {attempts} tries)")]
    NoAnswer { during: Step, attempts: u32 },
    /// The vehicle is heard but never completes this step.
    #[error("the vehicle does not complete the mission protocol ({during}, {attempts} tries)")]
    Stuck { during: Step, attempts: u32 },
    /// The ground station cancelled the transfer (the vehicle was told with
    /// MISSION_ACK OPERATION_CANCELLED).
    #[error("the transfer was cancelled ({during})")]
    Cancelled { during: Step },
    /// An item cannot be put on the wire.
    #[error(transparent)]
    Encode(#[from] WireError),
}

/// The step a transfer was in, for error messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Step {
    /// Upload: waiting for the first request after MISSION_COUNT.
    Count,
    /// Upload: item `seq` was the last one asked for.
    UploadItem(u16),
    /// Upload: all items sent, waiting for MISSION_ACK.
    FinalAck,
    /// Download: waiting for MISSION_COUNT after MISSION_REQUEST_LIST.
    List,
    /// Download: waiting for item `seq`.
    DownloadItem(u16),
    /// Clear: waiting for MISSION_ACK.
    Clear,
}

impl std::fmt::Display for Step {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Step::Count => write!(f, "upload: waiting for the vehicle to request item 0"),
            Step::UploadItem(s) => write!(f, "upload: after item {s}"),
            Step::FinalAck => write!(f, "upload: waiting for the final MISSION_ACK"),
            Step::List => write!(f, "download: waiting for MISSION_COUNT"),
            Step::DownloadItem(s) => write!(f, "download: waiting for item {s}"),
            Step::Clear => write!(f, "clear: waiting for MISSION_ACK"),
        }
    }
}

/// A plain-language reading of a MISSION_ACK error.
pub fn describe_refusal(result: MavMissionResult, frame: Option<u8>, during: Step) -> String {
    use MavMissionResult::*;
    let what = match result {
        MAV_MISSION_DENIED => "vehicle refused: busy or armed?".to_string(),
        MAV_MISSION_UNSUPPORTED_FRAME => match frame {
            Some(f) => format!(
                "this autopilot does not support frame {f} ({}); use another altitude frame",
                frame_name(f)
            ),
            None => "this autopilot does not support the item's frame".to_string(),
        },
        MAV_MISSION_NO_SPACE => {
            "vehicle has no space for this many items (or is still booting: wait and retry)"
                .to_string()
        }
        MAV_MISSION_INVALID_SEQUENCE => {
            "vehicle received an item out of sequence (another ground station uploading?)"
                .to_string()
        }
        MAV_MISSION_UNSUPPORTED => "vehicle does not support this command".to_string(),
        MAV_MISSION_INVALID => "vehicle rejected an item as invalid".to_string(),
        MAV_MISSION_INVALID_PARAM1 => "vehicle rejected param1 of an item".to_string(),
        MAV_MISSION_INVALID_PARAM2 => "vehicle rejected param2 of an item".to_string(),
        MAV_MISSION_INVALID_PARAM3 => "vehicle rejected param3 of an item".to_string(),
        MAV_MISSION_INVALID_PARAM4 => "vehicle rejected param4 of an item".to_string(),
        MAV_MISSION_INVALID_PARAM5_X => "vehicle rejected the latitude (x) of an item".to_string(),
        MAV_MISSION_INVALID_PARAM6_Y => "vehicle rejected the longitude (y) of an item".to_string(),
        MAV_MISSION_INVALID_PARAM7 => "vehicle rejected the altitude (z) of an item".to_string(),
        MAV_MISSION_OPERATION_CANCELLED => "vehicle cancelled the transfer".to_string(),
        MAV_MISSION_ERROR => "vehicle reported a mission error".to_string(),
        other => format!("vehicle answered {other:?}"),
    };
    format!("{what} ({during})")
}

fn frame_name(f: u8) -> &'static str {
    match f {
        0 => "GLOBAL",
        2 => "MISSION",
        3 => "GLOBAL_RELATIVE_ALT",
        5 => "GLOBAL_INT",
        6 => "GLOBAL_RELATIVE_ALT_INT",
        10 => "GLOBAL_TERRAIN_ALT",
        11 => "GLOBAL_TERRAIN_ALT_INT",
        _ => "unknown",
    }
}

/// What a transfer reports to its driver.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// `done` of `total` items moved so far.
    Progress { done: usize, total: usize },
    /// The transfer is over; no more messages or timeouts follow.
    Finished(Result<Outcome, ProtocolError>),
}

#[derive(Debug)]
enum State {
    Upload {
        items: Vec<MISSION_ITEM_INT_DATA>,
        frames: Vec<u8>,
        last_requested: Option<u16>,
        highest_requested: Option<u16>,
    },
    List,
    Items {
        count: u16,
        got: Vec<MissionItem>,
    },
    Clear,
    Done,
}

/// One mission-protocol operation against one vehicle. See the module docs.
#[derive(Debug)]
pub struct Transfer {
    me: Peer,
    target: Peer,
    timing: Timing,
    state: State,
    outbox: VecDeque<MavMessage>,
    events: VecDeque<Event>,
    deadline: Option<Instant>,
    heard_since_send: bool,
    silent_retries: u32,
    step_attempts: u32,
    /// MAV_MISSION_NO_SPACE answers to MISSION_COUNT so far (a booting ArduPilot
    /// gives these until its storage is ready).
    no_space_refusals: u32,
}

impl Transfer {
    /// Start `op` from `me` (our system/component) to `target`; the first message is
    /// queued at once. Items that cannot be encoded fail the transfer immediately.
    pub fn new(op: Operation, me: Peer, target: Peer, timing: Timing, now: Instant) -> Self {
        let mut t = Transfer {
            me,
            target,
            timing,
            state: State::Done,
            outbox: VecDeque::new(),
            events: VecDeque::new(),
            deadline: None,
            heard_since_send: false,
            silent_retries: 0,
            step_attempts: 0,
            no_space_refusals: 0,
        };
        match op {
            Operation::Upload(items) => {
                if items.len() > u16::MAX as usize {
                    t.finish(Err(ProtocolError::Refused {
                        result: MavMissionResult::MAV_MISSION_NO_SPACE,
                        frame: None,
                        during: Step::Count,
                    }));
                    return t;
                }
                let mut encoded = Vec::with_capacity(items.len());
                for (i, it) in items.iter().enumerate() {
                    match wire::item_to_int(it, i as u16, target) {
                        Ok(e) => encoded.push(e),
                        Err(e) => {
                            t.finish(Err(e.into()));
                            return t;
                        }
                    }
                }
                t.state = State::Upload {
                    frames: items.iter().map(|i| i.frame).collect(),
                    items: encoded,
                    last_requested: None,
                    highest_requested: None,
                };
            }
            Operation::Download => t.state = State::List,
            Operation::Clear => t.state = State::Clear,
        }
        t.send_step(now);
        t
    }

    /// The next message to send, if any.
    pub fn poll_transmit(&mut self) -> Option<MavMessage> {
        self.outbox.pop_front()
    }

    /// The next event, if any.
    pub fn poll_event(&mut self) -> Option<Event> {
        self.events.pop_front()
    }

    /// When [`Transfer::handle_timeout`] should next be called; None once finished.
    pub fn poll_timeout(&self) -> Option<Instant> {
        self.deadline
    }

    /// Whether the transfer has finished (its Finished event may still be queued).
    pub fn is_finished(&self) -> bool {
        matches!(self.state, State::Done)
    }

    /// Stop the transfer now. An upload or download in progress is cancelled on the
    /// vehicle too, with MISSION_ACK OPERATION_CANCELLED as the mission protocol
    /// defines, so it stops re-requesting items at once instead of timing out (PX4
    /// then keeps its previous mission; ArduPilot keeps what it has written so far).
    /// The transfer finishes with [`ProtocolError::Cancelled`]; nothing happens if it
    /// had finished already.
    pub fn cancel(&mut self) {
        if self.is_finished() {
            return;
        }
        let during = self.step();
        if !matches!(self.state, State::Clear) {
            let ack = self.ack(MavMissionResult::MAV_MISSION_OPERATION_CANCELLED);
            self.outbox.push_back(ack);
        }
        self.finish(Err(ProtocolError::Cancelled { during }));
    }

    fn finish(&mut self, r: Result<Outcome, ProtocolError>) {
        self.state = State::Done;
        self.deadline = None;
        self.events.push_back(Event::Finished(r));
    }

    fn step(&self) -> Step {
        match &self.state {
            State::Upload {
                items,
                last_requested,
                ..
            } => match last_requested {
                None => Step::Count,
                Some(s) if *s as usize + 1 == items.len() => Step::FinalAck,
                Some(s) => Step::UploadItem(*s),
            },
            State::List => Step::List,
            State::Items { got, .. } => Step::DownloadItem(got.len() as u16),
            State::Clear | State::Done => Step::Clear,
        }
    }

    /// Queue the message the current step needs and arm the step timer.
    fn send_step(&mut self, now: Instant) {
        let t = self.target;
        let mission_type = MavMissionType::MAV_MISSION_TYPE_MISSION;
        let msg = match &self.state {
            State::Upload {
                items,
                last_requested,
                ..
            } => match last_requested {
                None => MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
                    count: items.len() as u16,
                    target_system: t.system,
                    target_component: t.component,
                    mission_type,
                    opaque_id: 0,
                }),
                Some(s) => MavMessage::MISSION_ITEM_INT(items[*s as usize].clone()),
            },
            State::List => MavMessage::MISSION_REQUEST_LIST(MISSION_REQUEST_LIST_DATA {
                target_system: t.system,
                target_component: t.component,
                mission_type,
            }),
            State::Items { got, .. } => MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
                seq: got.len() as u16,
                target_system: t.system,
                target_component: t.component,
                mission_type,
            }),
            State::Clear => MavMessage::MISSION_CLEAR_ALL(MISSION_CLEAR_ALL_DATA {
                target_system: t.system,
                target_component: t.component,
                mission_type,
            }),
            State::Done => return,
        };
        self.outbox.push_back(msg);
        self.arm(now);
    }

    fn arm(&mut self, now: Instant) {
        self.deadline = Some(now + self.timing.step_timeout);
        self.heard_since_send = false;
    }

    /// A step moved forward: its retry budget starts again.
    fn progressed(&mut self) {
        self.silent_retries = 0;
        self.step_attempts = 0;
    }

    fn ack(&self, result: MavMissionResult) -> MavMessage {
        MavMessage::MISSION_ACK(MISSION_ACK_DATA {
            target_system: self.target.system,
            target_component: self.target.component,
            mavtype: result,
            mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
            opaque_id: 0,
        })
    }

    /// Time passed: resend the current step if its timer ran out, or give up.
    pub fn handle_timeout(&mut self, now: Instant) {
        let Some(deadline) = self.deadline else {
            return;
        };
        if now < deadline {
            return;
        }
        if self.heard_since_send {
            self.silent_retries = 0;
        } else {
            self.silent_retries += 1;
        }
        self.step_attempts += 1;
        let during = self.step();
        if self.silent_retries > self.timing.max_silent_retries {
            let attempts = self.step_attempts;
            self.finish(Err(ProtocolError::NoAnswer { during, attempts }));
        } else if self.step_attempts >= self.timing.max_step_attempts {
            let attempts = self.step_attempts;
            self.finish(Err(ProtocolError::Stuck { during, attempts }));
        } else {
            self.send_step(now);
        }
    }

    /// A message arrived from `from`. Messages from other systems, for other ground
    /// stations or for other mission types (fence, rally) are ignored; any message
    /// from the target (heartbeats too) shows the vehicle is alive.
    pub fn handle(&mut self, now: Instant, from: Peer, msg: &MavMessage) {
        if from != self.target || self.is_finished() {
            return;
        }
        self.heard_since_send = true;
        let for_me = |ts: u8, tc: u8, mt: MavMissionType| {
            (ts == self.me.system || ts == 0)
                && (tc == self.me.component || tc == 0)
                && mt == MavMissionType::MAV_MISSION_TYPE_MISSION
        };
        match msg {
            MavMessage::MISSION_REQUEST_INT(r)
                if for_me(r.target_system, r.target_component, r.mission_type) =>
            {
                self.on_request(now, r.seq)
            }
            MavMessage::MISSION_REQUEST(r)
                if for_me(r.target_system, r.target_component, r.mission_type) =>
            {
                self.on_request(now, r.seq)
            }
            MavMessage::MISSION_ACK(a)
                if for_me(a.target_system, a.target_component, a.mission_type) =>
            {
                self.on_ack(now, a.mavtype)
            }
            MavMessage::MISSION_COUNT(c)
                if for_me(c.target_system, c.target_component, c.mission_type) =>
            {
                self.on_count(now, c.count)
            }
            MavMessage::MISSION_ITEM_INT(i)
                if for_me(i.target_system, i.target_component, i.mission_type) =>
            {
                self.on_item(now, i.seq, wire::item_from_int(i))
            }
            MavMessage::MISSION_ITEM(i)
                if for_me(i.target_system, i.target_component, i.mission_type) =>
            {
                self.on_item(now, i.seq, wire::item_from_float(i))
            }
            _ => {}
        }
    }

    fn on_request(&mut self, now: Instant, seq: u16) {
        let State::Upload {
            items,
            last_requested,
            highest_requested,
            ..
        } = &mut self.state
        else {
            return;
        };
        if seq as usize >= items.len() {
            // A stale request from an earlier transfer; the vehicle will ask again.
            return;
        }
        let total = items.len();
        let new_high = highest_requested.is_none_or(|h| seq > h);
        *last_requested = Some(seq);
        if new_high {
            *highest_requested = Some(seq);
        }
        // Always answer, however often and in whatever order the vehicle asks.
        self.outbox
            .push_back(MavMessage::MISSION_ITEM_INT(items[seq as usize].clone()));
        self.arm(now);
        if new_high {
            self.progressed();
            self.events.push_back(Event::Progress {
                done: seq as usize,
                total,
            });
        }
    }

    fn on_ack(&mut self, now: Instant, result: MavMissionResult) {
        let accepted = result == MavMissionResult::MAV_MISSION_ACCEPTED;
        match &self.state {
            State::Upload {
                items,
                frames,
                last_requested,
                highest_requested,
            } => {
                let total = items.len();
                let all_asked =
                    total == 0 || highest_requested.map(|h| h as usize + 1) == Some(total);
                if accepted {
                    if all_asked {
                        self.events
                            .push_back(Event::Progress { done: total, total });
                        self.finish(Ok(Outcome::Uploaded { count: total }));
                    }
                    // An ACCEPTED before every item was asked for is stale (from an
                    // earlier transfer): ignore it.
                    return;
                }
                if result == MavMissionResult::MAV_MISSION_NO_SPACE
                    && last_requested.is_none()
                    && self.no_space_refusals < self.timing.max_silent_retries
                {
                    // Still booting, or really full: MISSION_COUNT is resent on the
                    // step timer, up to max_silent_retries times.
                    self.no_space_refusals += 1;
                    return;
                }
                let frame = last_requested.map(|s| frames[s as usize]);
                let during = self.step();
                self.finish(Err(ProtocolError::Refused {
                    result,
                    frame,
                    during,
                }));
            }
            State::Clear => {
                if accepted {
                    self.finish(Ok(Outcome::Cleared));
                } else {
                    self.finish(Err(ProtocolError::Refused {
                        result,
                        frame: None,
                        during: Step::Clear,
                    }));
                }
            }
            State::List | State::Items { .. } => {
                // ACCEPTED here is a stale answer to something earlier.
                if !accepted {
                    let during = self.step();
                    self.finish(Err(ProtocolError::Refused {
                        result,
                        frame: None,
                        during,
                    }));
                }
            }
            State::Done => {}
        }
        let _ = now;
    }

    fn on_count(&mut self, now: Instant, count: u16) {
        if !matches!(self.state, State::List) {
            return;
        }
        self.progressed();
        if count == 0 {
            let ack = self.ack(MavMissionResult::MAV_MISSION_ACCEPTED);
            self.outbox.push_back(ack);
            self.events.push_back(Event::Progress { done: 0, total: 0 });
            self.finish(Ok(Outcome::Downloaded(Vec::new())));
            return;
        }
        self.state = State::Items {
            count,
            got: Vec::with_capacity(count as usize),
        };
        self.events.push_back(Event::Progress {
            done: 0,
            total: count as usize,
        });
        self.send_step(now);
    }

    fn on_item(&mut self, now: Instant, seq: u16, item: MissionItem) {
        let State::Items { count, got } = &mut self.state else {
            return;
        };
        if seq as usize != got.len() {
            // Duplicate or reordered answer: the request for the one we need stands.
            return;
        }
        got.push(item);
        let (done, total) = (got.len(), *count as usize);
        let items = if done == total {
            std::mem::take(got)
        } else {
            Vec::new()
        };
        self.progressed();
        self.events.push_back(Event::Progress { done, total });
        if done == total {
            let ack = self.ack(MavMissionResult::MAV_MISSION_ACCEPTED);
            self.outbox.push_back(ack);
            self.finish(Ok(Outcome::Downloaded(items)));
        } else {
            self.send_step(now);
        }
    }
}

impl super::Machine for Transfer {
    fn handle(&mut self, now: Instant, from: Peer, msg: &MavMessage) {
        Transfer::handle(self, now, from, msg)
    }
    fn handle_timeout(&mut self, now: Instant) {
        Transfer::handle_timeout(self, now)
    }
    fn poll_transmit(&mut self) -> Option<MavMessage> {
        Transfer::poll_transmit(self)
    }
    fn poll_timeout(&self) -> Option<Instant> {
        Transfer::poll_timeout(self)
    }
}
