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
//! Retries: each step waits one step timeout, set from the round trip measured during
//! the transfer as TCP sets its retransmission timeout ([`super::rto`]: RFC 6298,
//! bounded below and above, doubled on each loss), and then resends what the vehicle
//! last needed (MISSION_COUNT, the item it is waiting for, the next
//! MISSION_REQUEST_INT ...). So a lost exchange costs a few round trips: milliseconds
//! on loopback, what the radio needs on a slow link.
//!
//! On upload the vehicle paces the transfer and re-requests a missing item only after
//! about a second (both firmwares). When its next request is overdue, the item it is
//! waiting for is sent again without being asked: it is item `s` when our copy was
//! lost, `s + 1` when its request for `s + 1` was, so both go. Both firmwares accept an
//! item whose seq is the one they expect whether or not it was re-requested
//! (ArduPilot `MissionItemProtocol::handle_mission_item` checks only
//! `seq == request_i`; PX4 `handle_mission_item_both` only `seq == _transfer_seq`).
//! The other copy is harmless: PX4 ignores an unexpected seq silently, ArduPilot
//! answers it with MISSION_ACK INVALID_SEQUENCE and keeps receiving, so during an
//! upload that answer is not a refusal (a link that duplicates packets causes it too).
//! A copy that arrives after the upload completed is answered MAV_MISSION_ERROR by
//! both (ArduPilot: not receiving; PX4: no transfer, unless it is the last item,
//! which PX4 ACKs again); once the last item has gone, that answer means the upload
//! completed and its final ACK was lost or is still on the way, and the transfer ends
//! as uploaded. Every [`crate::link::Link::upload`] reads the list back
//! and compares it, so a vehicle that does not hold the list is never reported as
//! holding it.
//!
//! A transfer gives up when nothing at all was heard from the vehicle (not even a
//! heartbeat) for `max_silent_retries + 1` initial step timeouts, at least 3 s, and
//! for more than `max_silent_retries` timeouts since it was last heard (the vehicle
//! stopped answering), or
//! when one step took `max_step_attempts` (25) tries while the vehicle is still heard
//! (heartbeats, other answers): with 30 % loss each way a step then fails with
//! probability about 0.51^25, which keeps a 200-item upload-and-verify reliable.
//!
//! Mission, fence and rally lists move by the same protocol, told apart by
//! `mission_type` ([`MissionList`]); neither firmware has a home item in fence or
//! rally lists.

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

use super::rto::RtoEstimator;
use super::wire::{self, Peer, WireError};
use crate::mission::MissionItem;

/// Which of the vehicle's three lists a transfer moves (MAV_MISSION_TYPE).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum MissionList {
    Mission,
    Fence,
    Rally,
}

impl MissionList {
    /// All three, in the order an upload sends them (the mission first).
    pub const ALL: [MissionList; 3] =
        [MissionList::Mission, MissionList::Fence, MissionList::Rally];

    pub fn mav_type(self) -> MavMissionType {
        match self {
            MissionList::Mission => MavMissionType::MAV_MISSION_TYPE_MISSION,
            MissionList::Fence => MavMissionType::MAV_MISSION_TYPE_FENCE,
            MissionList::Rally => MavMissionType::MAV_MISSION_TYPE_RALLY,
        }
    }

    /// The list a MAV_MISSION_TYPE names (None for ALL or unknown values).
    pub fn from_mav_type(t: MavMissionType) -> Option<MissionList> {
        MissionList::ALL.into_iter().find(|l| l.mav_type() == t)
    }

    pub fn name(self) -> &'static str {
        match self {
            MissionList::Mission => "mission",
            MissionList::Fence => "fence",
            MissionList::Rally => "rally",
        }
    }
}

impl std::fmt::Display for MissionList {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Three periods of MAVLink's 1 Hz heartbeat.
const MIN_SILENCE_LIMIT: Duration = Duration::from_secs(3);

/// Retry policy of a transfer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Timing {
    /// How long a step waits for the vehicle before the first round trip is measured
    /// (1.5 s, as QGC and MAVSDK wait), and the unit of the silence limit.
    pub step_timeout: Duration,
    /// The measured step timeout is never shorter than this (a vehicle's mission
    /// service answers from its main loop, not at once).
    pub min_step_timeout: Duration,
    /// Nor longer than this, however often it is doubled.
    pub max_step_timeout: Duration,
    /// Give up when nothing was heard from the vehicle for this many initial step
    /// timeouts plus one, and for more than this many timeouts in a row.
    pub max_silent_retries: u32,
    /// Tries of one step (while the vehicle is still heard) before giving up.
    pub max_step_attempts: u32,
}

impl Default for Timing {
    fn default() -> Self {
        Timing {
            step_timeout: Duration::from_millis(1500),
            min_step_timeout: Duration::from_millis(50),
            max_step_timeout: Duration::from_secs(6),
            max_silent_retries: 5,
            max_step_attempts: 25,
        }
    }
}

impl Timing {
    /// How long the vehicle may stay silent before the transfer gives up: at least
    /// three of its 1 Hz heartbeat periods, so a short step timeout on a lossy link
    /// does not give up on a live vehicle because one heartbeat and a few answers
    /// were lost.
    pub fn silence_limit(&self) -> Duration {
        self.step_timeout
            .saturating_mul(self.max_silent_retries.saturating_add(1))
            .max(MIN_SILENCE_LIMIT)
    }
}

/// How a transfer went, for the operator and `--json`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct TransferStats {
    pub list: MissionList,
    /// Messages we sent again because an answer was overdue.
    pub retries: u32,
    /// The smoothed round trip measured, when one was.
    pub rtt_ms: Option<f64>,
    /// The step timeout in force at the end.
    pub step_timeout_ms: f64,
    /// From the first message to the end.
    pub elapsed_ms: f64,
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
    /// `done` of `total` items moved so far, after `retries` resends.
    Progress {
        done: usize,
        total: usize,
        retries: u32,
    },
    /// How the transfer went; comes just before [`Event::Finished`].
    Stats(TransferStats),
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
        /// Which items have been sent at least once (asked for or not): an upload is
        /// done only when every one has (a vehicle that accepts the list before
        /// asking for all of it does not hold it).
        sent: Vec<bool>,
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
    list: MissionList,
    timing: Timing,
    state: State,
    outbox: VecDeque<MavMessage>,
    events: VecDeque<Event>,
    deadline: Option<Instant>,
    rto: RtoEstimator,
    /// When the exchange now awaited was first sent, while it was sent only once
    /// (Karn's rule: an exchange sent twice gives no round-trip sample).
    sent_once_at: Option<Instant>,
    started: Instant,
    last_heard: Instant,
    /// Timeouts in a row with nothing heard during the wait.
    silent_retries: u32,
    retries: u32,
    step_attempts: u32,
    /// A download step was answered with an error once already.
    refused_once: bool,
    /// MAV_MISSION_NO_SPACE answers to MISSION_COUNT so far (a booting ArduPilot
    /// gives these until its storage is ready).
    no_space_refusals: u32,
}

impl Transfer {
    /// Start `op` from `me` (our system/component) to `target`; the first message is
    /// queued at once. Items that cannot be encoded fail the transfer immediately.
    pub fn new(op: Operation, me: Peer, target: Peer, timing: Timing, now: Instant) -> Self {
        Transfer::of_list(MissionList::Mission, op, me, target, timing, now)
    }

    /// Like [`Transfer::new`] for any of the vehicle's lists.
    pub fn of_list(
        list: MissionList,
        op: Operation,
        me: Peer,
        target: Peer,
        timing: Timing,
        now: Instant,
    ) -> Self {
        let mut t = Transfer {
            me,
            target,
            list,
            timing,
            state: State::Done,
            outbox: VecDeque::new(),
            events: VecDeque::new(),
            deadline: None,
            rto: RtoEstimator::new(
                timing.step_timeout,
                timing.min_step_timeout,
                timing.max_step_timeout,
            ),
            sent_once_at: None,
            started: now,
            last_heard: now,
            silent_retries: 0,
            retries: 0,
            refused_once: false,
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
                        Ok(mut e) => {
                            e.mission_type = list.mav_type();
                            encoded.push(e)
                        }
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
                    sent: vec![false; items.len()],
                };
            }
            Operation::Download => t.state = State::List,
            Operation::Clear => t.state = State::Clear,
        }
        t.send_step(now);
        t.sent_once_at = Some(now);
        t
    }

    /// Which list this transfer moves.
    pub fn list(&self) -> MissionList {
        self.list
    }

    /// How the transfer has gone so far (retries, measured round trip).
    pub fn stats(&self, now: Instant) -> TransferStats {
        TransferStats {
            list: self.list,
            retries: self.retries,
            rtt_ms: self.rto.srtt().map(|d| d.as_secs_f64() * 1e3),
            step_timeout_ms: self.rto.timeout().as_secs_f64() * 1e3,
            elapsed_ms: now.saturating_duration_since(self.started).as_secs_f64() * 1e3,
        }
    }

    fn progress(&mut self, done: usize, total: usize) {
        self.events.push_back(Event::Progress {
            done,
            total,
            retries: self.retries,
        });
    }

    /// The awaited exchange was answered: a round-trip sample if it was sent once.
    fn answered(&mut self, now: Instant) {
        match self.sent_once_at.take() {
            Some(at) => self.rto.sample(now.saturating_duration_since(at)),
            None => self.rto.answered(),
        }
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
        self.finish_at(self.last_heard, r)
    }

    fn finish_at(&mut self, now: Instant, r: Result<Outcome, ProtocolError>) {
        self.state = State::Done;
        self.deadline = None;
        let stats = self.stats(now.max(self.last_heard));
        self.events.push_back(Event::Stats(stats));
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
        let mission_type = self.list.mav_type();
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
        // Woken at the silence limit too, so giving up does not wait for a long
        // backed-off timeout.
        let silence_end = self.last_heard + self.timing.silence_limit();
        let next = now + self.rto.timeout();
        self.deadline = Some(if silence_end > now {
            next.min(silence_end)
        } else {
            next
        });
    }

    /// A step moved forward: its retry budget starts again.
    fn progressed(&mut self) {
        self.step_attempts = 0;
        self.refused_once = false;
    }

    fn ack(&self, result: MavMissionResult) -> MavMessage {
        MavMessage::MISSION_ACK(MISSION_ACK_DATA {
            target_system: self.target.system,
            target_component: self.target.component,
            mavtype: result,
            mission_type: self.list.mav_type(),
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
        self.step_attempts += 1;
        if now.saturating_duration_since(self.last_heard) >= self.rto.timeout() {
            self.silent_retries += 1;
        } else {
            self.silent_retries = 0;
        }
        let during = self.step();
        let attempts = self.step_attempts;
        // Silent both for long enough and for enough tries: a short measured timeout
        // must not give up on a vehicle between two of its heartbeats.
        let silent_long =
            now.saturating_duration_since(self.last_heard) >= self.timing.silence_limit();
        if silent_long && self.silent_retries > self.timing.max_silent_retries {
            self.finish_at(now, Err(ProtocolError::NoAnswer { during, attempts }));
            return;
        }
        if self.step_attempts >= self.timing.max_step_attempts {
            self.finish_at(now, Err(ProtocolError::Stuck { during, attempts }));
            return;
        }
        self.retries += 1;
        self.rto.backoff();
        self.sent_once_at = None;
        if let State::Upload {
            items,
            last_requested: Some(s),
            sent,
            ..
        } = &mut self.state
        {
            // The vehicle's next request is overdue: it waits for item s (ours was
            // lost) or s + 1 (its request was lost). Send both, in order.
            let s = *s as usize;
            self.outbox
                .push_back(MavMessage::MISSION_ITEM_INT(items[s].clone()));
            sent[s] = true;
            if let Some(next) = items.get(s + 1) {
                self.outbox
                    .push_back(MavMessage::MISSION_ITEM_INT(next.clone()));
                sent[s + 1] = true;
            }
            self.arm(now);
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
        self.last_heard = self.last_heard.max(now);
        // "In a row" means since the vehicle was last heard: silent timeouts of a
        // step the vehicle then answered must not count towards giving up later.
        self.silent_retries = 0;
        let list = self.list.mav_type();
        let for_me = |ts: u8, tc: u8, mt: MavMissionType| {
            (ts == self.me.system || ts == 0) && (tc == self.me.component || tc == 0) && mt == list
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
            sent,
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
        sent[seq as usize] = true;
        // Always answer, however often and in whatever order the vehicle asks.
        self.outbox
            .push_back(MavMessage::MISSION_ITEM_INT(items[seq as usize].clone()));
        if new_high {
            self.answered(now);
            self.progressed();
            self.sent_once_at = Some(now);
            self.progress(seq as usize, total);
        } else {
            self.sent_once_at = None;
        }
        self.arm(now);
    }

    fn on_ack(&mut self, now: Instant, result: MavMissionResult) {
        let accepted = result == MavMissionResult::MAV_MISSION_ACCEPTED;
        match &self.state {
            State::Upload {
                items,
                frames,
                last_requested,
                highest_requested,
                sent,
            } => {
                let total = items.len();
                let all_sent = sent.iter().all(|&s| s);
                let all_asked =
                    total == 0 || highest_requested.map(|h| h as usize + 1) == Some(total);
                // Once the last item has gone and some item went twice, both
                // firmwares answer a copy that arrives after they completed with
                // MAV_MISSION_ERROR (no transfer in progress): the upload is done and
                // its final ACK lost or still on the way. The read-back that follows
                // every upload ([`crate::link::Link::upload`]) shows what it holds.
                let sent_last = sent.last() == Some(&true);
                let repeat_after_done = sent_last && result == MavMissionResult::MAV_MISSION_ERROR;
                if accepted || repeat_after_done {
                    if all_sent && (all_asked || repeat_after_done) {
                        self.answered(now);
                        self.progress(total, total);
                        self.finish_at(now, Ok(Outcome::Uploaded { count: total }));
                    }
                    // An ACCEPTED before every item was asked for and sent is stale
                    // (from an earlier transfer) or from a vehicle that skipped
                    // items: ignore it, and the transfer goes on or times out.
                    return;
                }
                if result == MavMissionResult::MAV_MISSION_INVALID_SEQUENCE
                    && last_requested.is_some()
                {
                    // ArduPilot's answer to a copy it did not expect (ours or one the
                    // link duplicated); it keeps receiving and asks for the item it
                    // needs, so this ends nothing.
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
                    self.answered(now);
                    self.finish_at(now, Ok(Outcome::Cleared));
                } else {
                    self.finish(Err(ProtocolError::Refused {
                        result,
                        frame: None,
                        during: Step::Clear,
                    }));
                }
            }
            State::List | State::Items { .. } => {
                // ACCEPTED here is a stale answer to something earlier. So may an
                // error be: a copy of an upload item that reached the vehicle after
                // the upload completed is answered MAV_MISSION_ERROR. A real refusal
                // is given again when asked again, so it counts the second time.
                if !accepted && !self.refused_once {
                    self.refused_once = true;
                    self.send_step(now);
                    self.sent_once_at = None;
                    return;
                }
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
    }

    fn on_count(&mut self, now: Instant, count: u16) {
        if !matches!(self.state, State::List) {
            return;
        }
        self.progressed();
        self.answered(now);
        if count == 0 {
            let ack = self.ack(MavMissionResult::MAV_MISSION_ACCEPTED);
            self.outbox.push_back(ack);
            self.progress(0, 0);
            self.finish_at(now, Ok(Outcome::Downloaded(Vec::new())));
            return;
        }
        self.state = State::Items {
            count,
            got: Vec::with_capacity(count as usize),
        };
        self.progress(0, count as usize);
        self.send_step(now);
        self.sent_once_at = Some(now);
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
        self.answered(now);
        self.progress(done, total);
        if done == total {
            let ack = self.ack(MavMissionResult::MAV_MISSION_ACCEPTED);
            self.outbox.push_back(ack);
            self.finish_at(now, Ok(Outcome::Downloaded(items)));
        } else {
            self.send_step(now);
            self.sent_once_at = Some(now);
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
