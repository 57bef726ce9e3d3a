//! The simulated vehicle's mission service as a sans-IO state machine.
//!
//! It behaves like the named autopilot where their mission services differ, because
//! those differences are what break ground stations:
//!
//! * ArduPilot: seq 0 is home; it asks for items with the legacy MISSION_REQUEST;
//!   it accepts the terrain frame (10/11); it writes each item into the stored mission
//!   as it arrives (a failed upload leaves the old mission partly overwritten); it
//!   reads frames back as plain numbers (6 -> 3, 11 -> 10) and DO_ commands in frame 0;
//!   it normalizes params (NaN -> 0; Copter drops NAV_WAYPOINT param2/param3, Plane
//!   drops param1) and stores altitude in centimetres; during boot it refuses uploads
//!   with MAV_MISSION_NO_SPACE.
//! * PX4: no home item; it refuses the terrain frame with MAV_MISSION_UNSUPPORTED_FRAME;
//!   it commits the new mission only when the upload completes (a failed upload leaves
//!   the old mission); it asks with the request type (INT or legacy) it last got.
//!
//! Both re-request an item that does not arrive and give up on a stalled upload, as
//! the real ones do, so a lossy link can be recovered from either end, and both stop
//! an upload when the ground station cancels it (MISSION_ACK OPERATION_CANCELLED).
//! Both take the item they expect whether or not they asked for it again. An item
//! with another seq: ArduPilot answers MISSION_ACK INVALID_SEQUENCE and keeps
//! receiving (`MissionItemProtocol::handle_mission_item`), PX4 ignores it; after an
//! upload completed, a repeated last item is re-ACKed ACCEPTED by PX4 and answered
//! MAV_MISSION_ERROR by ArduPilot (it is no longer receiving).
//!
//! Fence and rally lists (mission_type FENCE / RALLY) are kept beside the mission,
//! with no home item, and checked and stored as each firmware does:
//! * ArduPilot (`MissionItemProtocol_Fence`, `_Rally`): fence items in a global frame,
//!   param1 finite and a vertex count of at most 255, read back in frame 0 with
//!   altitude 0, the list written whole when complete; rally points only
//!   MAV_CMD_NAV_RALLY_POINT in a relative frame (else UNSUPPORTED_FRAME), altitude an
//!   int16 of whole metres, read back in frame 3.
//! * PX4 (`mavlink_mission.cpp`): fence and rally items in a global frame, polygons of
//!   at least 3 vertices (else MAV_MISSION_ERROR), fence items read back absolute
//!   (GLOBAL_INT) with only param1, rally points with no params; fence or rally
//!   commands in the mission list are refused with MAV_MISSION_ERROR. Its mission
//!   items keep only the params PX4 stores for each positional NAV command, yaw
//!   wrapped to [0, 360), flags as 0/1 (see [`crate::link::verify`]).
//!
//! [`SimVehicle`] has the shape of the ground station's machines
//! ([`crate::link::Machine`]): messages and time in, messages out and the next
//! wake-up, its 1 Hz heartbeat included, so it runs the same in a tokio loop
//! ([`super::run`]) and in simulated time ([`super::SimNet`]).

// The legacy MISSION_REQUEST / MISSION_ITEM are deprecated in MAVLink, but ArduPilot
// still asks with MISSION_REQUEST, so they must be handled.
#![allow(deprecated)]

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use mavlink::dialects::ardupilotmega::{
    HEARTBEAT_DATA, MISSION_ACK_DATA, MISSION_COUNT_DATA, MISSION_REQUEST_DATA,
    MISSION_REQUEST_INT_DATA, MavAutopilot, MavMessage, MavMissionResult, MavMissionType,
    MavModeFlag, MavState, MavType,
};
use num_traits::FromPrimitive;

use crate::link::Machine;
use crate::link::protocol::MissionList;
use crate::link::wire::{self, Peer};
use crate::mission::fence::fence_cmd;
use crate::mission::{Firmware, MissionItem, cmd, frame, mav_type};

/// How the simulated vehicle behaves.
#[derive(Debug, Clone)]
pub struct VehicleConfig {
    pub firmware: Firmware,
    /// MAV_TYPE reported in HEARTBEAT (decides ArduPilot Copter vs Plane quirks).
    pub vehicle_type: u8,
    /// Our own system and component id.
    pub me: Peer,
    /// Most mission items the vehicle can store.
    pub capacity: usize,
    /// Most fence items.
    pub fence_capacity: usize,
    /// Most rally points.
    pub rally_capacity: usize,
    /// Uploads are refused with MAV_MISSION_NO_SPACE for this long after start
    /// (ArduPilot before its storage is ready).
    pub boot_busy: Duration,
    /// Re-request an item that has not arrived after this long.
    pub request_interval: Duration,
    /// Abandon an upload with no progress for this long.
    pub give_up_after: Duration,
    /// Period of the vehicle's heartbeat (MAVLink's 1 Hz).
    pub heartbeat_interval: Duration,
}

impl VehicleConfig {
    /// Defaults close to the real autopilot: 1 s re-request, 8 s upload timeout.
    pub fn new(firmware: Firmware) -> Self {
        VehicleConfig {
            firmware,
            vehicle_type: match firmware {
                Firmware::ArduPilot => mav_type::QUADROTOR,
                Firmware::Px4 => mav_type::QUADROTOR,
            },
            me: Peer {
                system: 1,
                component: 1,
            },
            capacity: 700,
            // The simulator's limits, not claimed to be either firmware's (they
            // depend on the board's storage and parameters).
            fence_capacity: 64,
            rally_capacity: 10,
            boot_busy: Duration::ZERO,
            request_interval: Duration::from_millis(1000),
            give_up_after: Duration::from_secs(8),
            heartbeat_interval: Duration::from_secs(1),
        }
    }
}

#[derive(Debug)]
struct Receiving {
    from: Peer,
    list: MissionList,
    count: u16,
    next: u16,
    /// PX4: the items of this upload, committed on completion.
    buffer: Vec<MissionItem>,
    last_request_at: Instant,
    last_progress_at: Instant,
}

/// The simulated mission service. See the module docs.
#[derive(Debug)]
pub struct SimVehicle {
    cfg: VehicleConfig,
    started: Instant,
    /// Mission, fence and rally, in [`MissionList::ALL`] order.
    stored: [Vec<MissionItem>; 3],
    rx: Option<Receiving>,
    /// The last completed upload (who, how many, which list), to answer a repeated
    /// last item when our final ACK was lost.
    completed: Option<(Peer, u16, MissionList)>,
    /// PX4 asks with the request type it last got (INT or legacy).
    int_mode: bool,
    next_heartbeat: Instant,
    outbox: VecDeque<MavMessage>,
}

impl SimVehicle {
    pub fn new(cfg: VehicleConfig, now: Instant) -> Self {
        SimVehicle {
            cfg,
            started: now,
            stored: Default::default(),
            rx: None,
            completed: None,
            int_mode: true,
            next_heartbeat: now,
            outbox: VecDeque::new(),
        }
    }

    pub fn config(&self) -> &VehicleConfig {
        &self.cfg
    }

    /// The mission as the vehicle holds it (wire numbering: ArduPilot's home at 0).
    pub fn items(&self) -> &[MissionItem] {
        &self.stored[0]
    }

    /// One of the three lists as the vehicle holds it.
    pub fn list_items(&self, list: MissionList) -> &[MissionItem] {
        &self.stored[index(list)]
    }

    /// Replace the stored mission (for tests: "an old mission was on the vehicle").
    pub fn set_items(&mut self, items: Vec<MissionItem>) {
        self.set_list(MissionList::Mission, items)
    }

    /// Replace one stored list.
    pub fn set_list(&mut self, list: MissionList, items: Vec<MissionItem>) {
        self.stored[index(list)] = items.iter().map(|i| self.normalize(list, i)).collect();
    }

    /// Whether an upload is in progress.
    pub fn is_receiving(&self) -> bool {
        self.rx.is_some()
    }

    pub fn heartbeat(&self) -> MavMessage {
        let autopilot = match self.cfg.firmware {
            Firmware::ArduPilot => MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            Firmware::Px4 => MavAutopilot::MAV_AUTOPILOT_PX4,
        };
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: MavType::from_u8(self.cfg.vehicle_type).unwrap_or(MavType::MAV_TYPE_GENERIC),
            autopilot,
            base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            system_status: MavState::MAV_STATE_STANDBY,
            mavlink_version: 3,
        })
    }

    /// The next message to send, if any.
    pub fn poll_transmit(&mut self) -> Option<MavMessage> {
        self.outbox.pop_front()
    }

    /// When [`SimVehicle::handle_timeout`] next has work: the heartbeat, or a
    /// re-request or giving up during an upload.
    pub fn poll_timeout(&self) -> Option<Instant> {
        let upload = self.rx.as_ref().map(|r| {
            (r.last_request_at + self.cfg.request_interval)
                .min(r.last_progress_at + self.cfg.give_up_after)
        });
        Some(upload.map_or(self.next_heartbeat, |u| u.min(self.next_heartbeat)))
    }

    /// Time passed: send the heartbeat when due, re-request a missing item, or
    /// abandon a stalled upload.
    pub fn handle_timeout(&mut self, now: Instant) {
        if now >= self.next_heartbeat {
            let hb = self.heartbeat();
            self.outbox.push_back(hb);
            while self.next_heartbeat <= now {
                self.next_heartbeat += self.cfg.heartbeat_interval;
            }
        }
        let out = self.upload_timers(now);
        self.outbox.extend(out);
    }

    /// A message arrived from `from`; the answers are queued for
    /// [`SimVehicle::poll_transmit`].
    pub fn handle(&mut self, now: Instant, from: Peer, msg: &MavMessage) {
        let out = self.answer(now, from, msg);
        self.outbox.extend(out);
    }

    fn upload_timers(&mut self, now: Instant) -> Vec<MavMessage> {
        let Some(r) = &mut self.rx else {
            return Vec::new();
        };
        if now >= r.last_progress_at + self.cfg.give_up_after {
            let (to, list) = (r.from, r.list);
            self.rx = None;
            return vec![ack(
                to,
                MavMissionResult::MAV_MISSION_OPERATION_CANCELLED,
                list,
            )];
        }
        if now >= r.last_request_at + self.cfg.request_interval {
            r.last_request_at = now;
            let (to, seq, list) = (r.from, r.next, r.list);
            return vec![self.request(to, seq, list)];
        }
        Vec::new()
    }

    fn request(&self, to: Peer, seq: u16, list: MissionList) -> MavMessage {
        let legacy = match self.cfg.firmware {
            Firmware::ArduPilot => true,
            Firmware::Px4 => !self.int_mode,
        };
        let mission_type = list.mav_type();
        if legacy {
            MavMessage::MISSION_REQUEST(MISSION_REQUEST_DATA {
                seq,
                target_system: to.system,
                target_component: to.component,
                mission_type,
            })
        } else {
            MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
                seq,
                target_system: to.system,
                target_component: to.component,
                mission_type,
            })
        }
    }

    /// The answers to a message from `from`.
    fn answer(&mut self, now: Instant, from: Peer, msg: &MavMessage) -> Vec<MavMessage> {
        let me = self.cfg.me;
        let for_me =
            |ts: u8, tc: u8| (ts == me.system || ts == 0) && (tc == me.component || tc == 0);
        let list_of = MissionList::from_mav_type;
        match msg {
            MavMessage::MISSION_COUNT(c) if for_me(c.target_system, c.target_component) => {
                let Some(list) = list_of(c.mission_type) else {
                    return vec![ack_raw(
                        from,
                        MavMissionResult::MAV_MISSION_UNSUPPORTED,
                        c.mission_type,
                    )];
                };
                self.on_count(now, from, c.count, list)
            }
            MavMessage::MISSION_ITEM_INT(i) if for_me(i.target_system, i.target_component) => {
                let Some(list) = list_of(i.mission_type) else {
                    return Vec::new();
                };
                self.int_mode = true;
                self.on_item(now, from, i.seq, wire::item_from_int(i), list)
            }
            MavMessage::MISSION_ITEM(i) if for_me(i.target_system, i.target_component) => {
                let Some(list) = list_of(i.mission_type) else {
                    return Vec::new();
                };
                self.int_mode = false;
                self.on_item(now, from, i.seq, wire::item_from_float(i), list)
            }
            MavMessage::MISSION_REQUEST_LIST(r) if for_me(r.target_system, r.target_component) => {
                let Some(list) = list_of(r.mission_type) else {
                    return vec![ack_raw(
                        from,
                        MavMissionResult::MAV_MISSION_UNSUPPORTED,
                        r.mission_type,
                    )];
                };
                vec![count(
                    from,
                    self.stored[index(list)].len() as u16,
                    r.mission_type,
                )]
            }
            MavMessage::MISSION_REQUEST_INT(r) if for_me(r.target_system, r.target_component) => {
                self.int_mode = true;
                let Some(list) = list_of(r.mission_type) else {
                    return Vec::new();
                };
                match self.stored[index(list)].get(r.seq as usize) {
                    Some(it) => wire::item_to_int(it, r.seq, from)
                        .map(|mut m| {
                            m.mission_type = r.mission_type;
                            vec![MavMessage::MISSION_ITEM_INT(m)]
                        })
                        .unwrap_or_default(),
                    None => Vec::new(),
                }
            }
            MavMessage::MISSION_REQUEST(r) if for_me(r.target_system, r.target_component) => {
                self.int_mode = false;
                let Some(list) = list_of(r.mission_type) else {
                    return Vec::new();
                };
                match self.stored[index(list)].get(r.seq as usize) {
                    Some(it) => wire::item_to_float(it, r.seq, from)
                        .map(|mut m| {
                            m.mission_type = r.mission_type;
                            vec![MavMessage::MISSION_ITEM(m)]
                        })
                        .unwrap_or_default(),
                    None => Vec::new(),
                }
            }
            MavMessage::MISSION_CLEAR_ALL(c) if for_me(c.target_system, c.target_component) => {
                let all = c.mission_type == MavMissionType::MAV_MISSION_TYPE_ALL;
                let lists: Vec<MissionList> = match list_of(c.mission_type) {
                    Some(l) => vec![l],
                    // PX4 clears all three at once; ArduPilot has no such list.
                    None if all && self.cfg.firmware == Firmware::Px4 => MissionList::ALL.to_vec(),
                    None => {
                        return vec![ack_raw(
                            from,
                            MavMissionResult::MAV_MISSION_UNSUPPORTED,
                            c.mission_type,
                        )];
                    }
                };
                for l in lists {
                    self.stored[index(l)].clear();
                    if self.rx.as_ref().is_some_and(|r| r.list == l) {
                        self.rx = None;
                    }
                    if self.completed.is_some_and(|c| c.2 == l) {
                        self.completed = None;
                    }
                }
                vec![ack_raw(
                    from,
                    MavMissionResult::MAV_MISSION_ACCEPTED,
                    c.mission_type,
                )]
            }
            MavMessage::MISSION_ACK(a)
                if for_me(a.target_system, a.target_component)
                    && a.mavtype == MavMissionResult::MAV_MISSION_OPERATION_CANCELLED =>
            {
                // The uploading ground station gave up: stop asking for items.
                // PX4 drops the half-received buffer; ArduPilot keeps what it wrote.
                if self.rx.as_ref().is_some_and(|r| r.from == from) {
                    self.rx = None;
                }
                Vec::new()
            }
            _ => Vec::new(),
        }
    }

    fn capacity(&self, list: MissionList) -> usize {
        match list {
            MissionList::Mission => self.cfg.capacity,
            MissionList::Fence => self.cfg.fence_capacity,
            MissionList::Rally => self.cfg.rally_capacity,
        }
    }

    /// Whether this list is written item by item as it arrives (ArduPilot's mission
    /// and rally points) rather than committed whole at the end.
    fn writes_as_it_goes(&self, list: MissionList) -> bool {
        self.cfg.firmware == Firmware::ArduPilot && list != MissionList::Fence
    }

    fn on_count(&mut self, now: Instant, from: Peer, n: u16, list: MissionList) -> Vec<MavMessage> {
        if now < self.started + self.cfg.boot_busy {
            return vec![ack(from, MavMissionResult::MAV_MISSION_NO_SPACE, list)];
        }
        if let Some(r) = &self.rx
            && r.from != from
        {
            return vec![ack(from, MavMissionResult::MAV_MISSION_DENIED, list)];
        }
        if n as usize > self.capacity(list) {
            self.rx = None;
            return vec![ack(from, MavMissionResult::MAV_MISSION_NO_SPACE, list)];
        }
        self.completed = None;
        if n == 0 {
            self.rx = None;
            self.stored[index(list)].clear();
            self.completed = Some((from, 0, list));
            return vec![ack(from, MavMissionResult::MAV_MISSION_ACCEPTED, list)];
        }
        // A new MISSION_COUNT (also a second upload in the middle of one) starts over.
        self.rx = Some(Receiving {
            from,
            list,
            count: n,
            next: 0,
            buffer: Vec::with_capacity(n as usize),
            last_request_at: now,
            last_progress_at: now,
        });
        vec![self.request(from, 0, list)]
    }

    fn on_item(
        &mut self,
        now: Instant,
        from: Peer,
        seq: u16,
        item: MissionItem,
        list: MissionList,
    ) -> Vec<MavMessage> {
        let firmware = self.cfg.firmware;
        let receiving = self.rx.as_ref().filter(|r| r.list == list);
        let Some(r) = receiving else {
            // Our final ACK was lost and the ground station repeats the last item:
            // PX4 ACKs it again, ArduPilot (no longer receiving) answers ERROR.
            if let Some((who, n, l)) = self.completed
                && who == from
                && l == list
                && n > 0
                && seq == n - 1
            {
                let result = match firmware {
                    Firmware::Px4 => MavMissionResult::MAV_MISSION_ACCEPTED,
                    Firmware::ArduPilot => MavMissionResult::MAV_MISSION_ERROR,
                };
                return vec![ack(from, result, list)];
            }
            if self.rx.is_none() && self.completed.is_some_and(|c| c.0 == from) {
                return vec![ack(from, MavMissionResult::MAV_MISSION_ERROR, list)];
            }
            return Vec::new();
        };
        if r.from != from {
            return Vec::new();
        }
        if seq != r.next {
            // Not the item expected: ArduPilot says so and keeps receiving; PX4
            // ignores it. Both wait for the right one (and re-request it on their
            // timer).
            return match firmware {
                Firmware::ArduPilot => {
                    vec![ack(
                        from,
                        MavMissionResult::MAV_MISSION_INVALID_SEQUENCE,
                        list,
                    )]
                }
                Firmware::Px4 => Vec::new(),
            };
        }
        if let Some(refusal) = self.refusal(list, &item) {
            self.rx = None;
            return vec![ack(from, refusal, list)];
        }
        let stored = self.normalize(list, &item);
        let writes_as_it_goes = self.writes_as_it_goes(list);
        let i = index(list);
        let Some(r) = &mut self.rx else {
            return Vec::new();
        };
        if writes_as_it_goes {
            // Written straight into the stored list, as ArduPilot does.
            let s = seq as usize;
            if s < self.stored[i].len() {
                self.stored[i][s] = stored;
            } else {
                self.stored[i].push(stored);
            }
        } else {
            r.buffer.push(stored);
        }
        r.next += 1;
        r.last_progress_at = now;
        r.last_request_at = now;
        if r.next == r.count {
            let n = r.count;
            let buffer = std::mem::take(&mut r.buffer);
            if writes_as_it_goes {
                self.stored[i].truncate(n as usize);
            } else {
                self.stored[i] = buffer;
            }
            self.rx = None;
            self.completed = Some((from, n, list));
            return vec![ack(from, MavMissionResult::MAV_MISSION_ACCEPTED, list)];
        }
        let next = r.next;
        vec![self.request(from, next, list)]
    }

    /// Why this firmware refuses `item` in `list`, if it does.
    fn refusal(&self, list: MissionList, item: &MissionItem) -> Option<MavMissionResult> {
        use MavMissionResult::*;
        use fence_cmd::*;
        let global = matches!(
            item.frame,
            frame::GLOBAL
                | frame::GLOBAL_RELATIVE_ALT
                | frame::GLOBAL_INT
                | frame::GLOBAL_RELATIVE_ALT_INT
        );
        let terrain = matches!(
            item.frame,
            frame::GLOBAL_TERRAIN_ALT | frame::GLOBAL_TERRAIN_ALT_INT
        );
        let fence_item = (FENCE_RETURN_POINT..=FENCE_CIRCLE_EXCLUSION).contains(&item.command);
        let vertex = matches!(
            item.command,
            FENCE_POLYGON_VERTEX_INCLUSION | FENCE_POLYGON_VERTEX_EXCLUSION
        );
        match (self.cfg.firmware, list) {
            (_, MissionList::Mission) => {
                if !self.frame_supported(item.frame) {
                    return Some(MAV_MISSION_UNSUPPORTED_FRAME);
                }
                let px4_foreign = fence_item || item.command == RALLY_POINT;
                (self.cfg.firmware == Firmware::Px4 && px4_foreign).then_some(MAV_MISSION_ERROR)
            }
            (Firmware::ArduPilot, MissionList::Fence) => {
                if !(global || terrain) {
                    Some(MAV_MISSION_UNSUPPORTED_FRAME)
                } else if !item.params[0].is_finite()
                    || (vertex && !(0.0..=255.0).contains(&item.params[0]))
                {
                    Some(MAV_MISSION_INVALID_PARAM1)
                } else if !fence_item {
                    Some(MAV_MISSION_UNSUPPORTED)
                } else {
                    None
                }
            }
            (Firmware::ArduPilot, MissionList::Rally) => {
                if item.command != RALLY_POINT {
                    Some(MAV_MISSION_UNSUPPORTED)
                } else if !matches!(
                    item.frame,
                    frame::GLOBAL_RELATIVE_ALT | frame::GLOBAL_RELATIVE_ALT_INT
                ) {
                    Some(MAV_MISSION_UNSUPPORTED_FRAME)
                } else if !(f32::from(i16::MIN)..=f32::from(i16::MAX)).contains(&item.alt_m) {
                    Some(MAV_MISSION_INVALID_PARAM7)
                } else {
                    None
                }
            }
            (Firmware::Px4, l) => {
                let ours = match l {
                    MissionList::Fence => fence_item,
                    _ => item.command == RALLY_POINT,
                };
                if !global {
                    Some(MAV_MISSION_UNSUPPORTED_FRAME)
                } else if !ours {
                    Some(MAV_MISSION_UNSUPPORTED)
                } else if vertex && (item.params[0] + 0.5) < 3.0 {
                    Some(MAV_MISSION_ERROR)
                } else {
                    None
                }
            }
        }
    }

    fn frame_supported(&self, f: u8) -> bool {
        match self.cfg.firmware {
            Firmware::ArduPilot => matches!(
                f,
                frame::GLOBAL
                    | frame::MISSION
                    | frame::GLOBAL_RELATIVE_ALT
                    | frame::GLOBAL_INT
                    | frame::GLOBAL_RELATIVE_ALT_INT
                    | frame::GLOBAL_TERRAIN_ALT
                    | frame::GLOBAL_TERRAIN_ALT_INT
            ),
            Firmware::Px4 => matches!(
                f,
                frame::GLOBAL
                    | frame::MISSION
                    | frame::GLOBAL_RELATIVE_ALT
                    | frame::GLOBAL_INT
                    | frame::GLOBAL_RELATIVE_ALT_INT
            ),
        }
    }

    /// The item as this autopilot stores it in `list` and reads it back.
    fn normalize(&self, list: MissionList, item: &MissionItem) -> MissionItem {
        let mut it = *item;
        let px4 = self.cfg.firmware == Firmware::Px4;
        match list {
            MissionList::Fence => {
                it.params = [it.params[0], 0.0, 0.0, 0.0];
                it.autocontinue = false;
                if px4 {
                    // A fresh mission_item_s is not relative: absolute in INT mode.
                    it.frame = frame::GLOBAL_INT;
                    if (fence_cmd::FENCE_POLYGON_VERTEX_INCLUSION
                        ..=fence_cmd::FENCE_POLYGON_VERTEX_EXCLUSION)
                        .contains(&it.command)
                    {
                        it.params[0] = (it.params[0] + 0.5).floor();
                    }
                } else {
                    it.frame = frame::GLOBAL;
                    it.alt_m = 0.0;
                    if (fence_cmd::FENCE_POLYGON_VERTEX_INCLUSION
                        ..=fence_cmd::FENCE_POLYGON_VERTEX_EXCLUSION)
                        .contains(&it.command)
                    {
                        it.params[0] = it.params[0].trunc();
                    }
                }
                return it;
            }
            MissionList::Rally => {
                it.params = [0.0; 4];
                it.autocontinue = false;
                if px4 {
                    it.frame = int_frame(it.frame);
                } else {
                    it.frame = frame::GLOBAL_RELATIVE_ALT;
                    it.alt_m = it.alt_m.trunc();
                }
                return it;
            }
            MissionList::Mission => {}
        }
        if px4 {
            return px4_mission_item(it);
        }
        it.frame = if cmd::is_nav(it.command) {
            match it.frame {
                frame::GLOBAL_INT => frame::GLOBAL,
                frame::GLOBAL_RELATIVE_ALT_INT => frame::GLOBAL_RELATIVE_ALT,
                frame::GLOBAL_TERRAIN_ALT_INT => frame::GLOBAL_TERRAIN_ALT,
                f => f,
            }
        } else {
            frame::GLOBAL
        };
        for p in &mut it.params {
            if p.is_nan() {
                *p = 0.0;
            }
        }
        if it.command == cmd::NAV_WAYPOINT {
            if self.cfg.vehicle_type == mav_type::FIXED_WING {
                it.params[0] = 0.0;
            } else {
                it.params[1] = 0.0;
                it.params[2] = 0.0;
            }
        }
        it.alt_m = ((it.alt_m as f64 * 100.0).round() / 100.0) as f32;
        it
    }
}

/// The _INT variant of a global frame (PX4 reads positions back in INT mode so).
fn int_frame(f: u8) -> u8 {
    match f {
        frame::GLOBAL => frame::GLOBAL_INT,
        frame::GLOBAL_RELATIVE_ALT => frame::GLOBAL_RELATIVE_ALT_INT,
        f => f,
    }
}

/// A mission item as PX4's mission manager stores and reads back a positional NAV
/// command: only the params it keeps for that command (its
/// `format_mavlink_mission_item`), yaw in [0, 360), flags as 0 or 1. Items in
/// frame MISSION are kept verbatim.
fn px4_mission_item(mut it: MissionItem) -> MissionItem {
    if it.frame == frame::MISSION {
        return it;
    }
    it.frame = int_frame(it.frame);
    let yaw = |v: f32| {
        if v.is_finite() {
            v.rem_euclid(360.0)
        } else {
            v
        }
    };
    let flag = |v: f32| if v > 0.0 { 1.0 } else { 0.0 };
    let [p1, p2, p3, p4] = it.params;
    it.params = match it.command {
        cmd::NAV_WAYPOINT => [p1, p2, 0.0, yaw(p4)],
        cmd::NAV_LOITER_UNLIM => [0.0, 0.0, p3, yaw(p4)],
        cmd::NAV_LOITER_TIME => [p1, flag(p2), p3, flag(p4)],
        cmd::NAV_LAND => [0.0, p2, 0.0, yaw(p4)],
        cmd::NAV_TAKEOFF | cmd::NAV_VTOL_TAKEOFF | cmd::NAV_VTOL_LAND => [0.0, 0.0, 0.0, yaw(p4)],
        cmd::NAV_LOITER_TO_ALT => [flag(p1), p2, 0.0, flag(p4)],
        _ => it.params,
    };
    it
}

fn index(list: MissionList) -> usize {
    match list {
        MissionList::Mission => 0,
        MissionList::Fence => 1,
        MissionList::Rally => 2,
    }
}

fn ack(to: Peer, result: MavMissionResult, list: MissionList) -> MavMessage {
    ack_raw(to, result, list.mav_type())
}

fn ack_raw(to: Peer, result: MavMissionResult, mission_type: MavMissionType) -> MavMessage {
    MavMessage::MISSION_ACK(MISSION_ACK_DATA {
        target_system: to.system,
        target_component: to.component,
        mavtype: result,
        mission_type,
        opaque_id: 0,
    })
}

fn count(to: Peer, n: u16, mission_type: MavMissionType) -> MavMessage {
    MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
        count: n,
        target_system: to.system,
        target_component: to.component,
        mission_type,
        opaque_id: 0,
    })
}

impl Machine for SimVehicle {
    fn handle(&mut self, now: Instant, from: Peer, msg: &MavMessage) {
        SimVehicle::handle(self, now, from, msg)
    }
    fn handle_timeout(&mut self, now: Instant) {
        SimVehicle::handle_timeout(self, now)
    }
    fn poll_transmit(&mut self) -> Option<MavMessage> {
        SimVehicle::poll_transmit(self)
    }
    fn poll_timeout(&self) -> Option<Instant> {
        SimVehicle::poll_timeout(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::wire::item_to_int;
    use crate::mission::AltFrame;
    use mavlink::dialects::ardupilotmega::MISSION_COUNT_DATA;

    const GCS: Peer = Peer {
        system: 255,
        component: 190,
    };

    fn wp(lat_deg: f64, alt_frame: AltFrame) -> MissionItem {
        MissionItem::nav(cmd::NAV_WAYPOINT, lat_deg, 8.5, 30.0, alt_frame, [0.0; 4])
    }

    /// What the vehicle answers to `msg` (its heartbeats aside).
    fn answers(v: &mut SimVehicle, now: Instant, msg: &MavMessage) -> Vec<MavMessage> {
        v.handle(now, GCS, msg);
        drain(v)
    }

    /// What the vehicle sends when woken at `now` (its heartbeats aside).
    fn wake(v: &mut SimVehicle, now: Instant) -> Vec<MavMessage> {
        v.handle_timeout(now);
        drain(v)
    }

    fn drain(v: &mut SimVehicle) -> Vec<MavMessage> {
        std::iter::from_fn(|| v.poll_transmit())
            .filter(|m| !matches!(m, MavMessage::HEARTBEAT(_)))
            .collect()
    }

    fn count_msg(n: u16) -> MavMessage {
        MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
            count: n,
            target_system: 1,
            target_component: 1,
            mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
            opaque_id: 0,
        })
    }

    fn item_msg(it: &MissionItem, seq: u16) -> MavMessage {
        MavMessage::MISSION_ITEM_INT(
            item_to_int(
                it,
                seq,
                Peer {
                    system: 1,
                    component: 1,
                },
            )
            .unwrap(),
        )
    }

    #[test]
    fn ardupilot_failed_upload_leaves_the_old_mission_partly_overwritten() {
        let now = Instant::now();
        let mut v = SimVehicle::new(VehicleConfig::new(Firmware::ArduPilot), now);
        let old: Vec<_> = (0..4)
            .map(|i| wp(40.0 + i as f64, AltFrame::Relative))
            .collect();
        v.set_items(old.clone());
        let new: Vec<_> = (0..4)
            .map(|i| wp(50.0 + i as f64, AltFrame::Relative))
            .collect();
        let out = answers(&mut v, now, &count_msg(4));
        assert!(
            matches!(out[0], MavMessage::MISSION_REQUEST(_)),
            "legacy request"
        );
        answers(&mut v, now, &item_msg(&new[0], 0));
        answers(&mut v, now, &item_msg(&new[1], 1));
        let mut bad = new[2];
        bad.frame = 1; // MAV_FRAME_LOCAL_NED: refused
        let out = answers(&mut v, now, &item_msg(&bad, 2));
        assert!(matches!(
            &out[0],
            MavMessage::MISSION_ACK(a) if a.mavtype == MavMissionResult::MAV_MISSION_UNSUPPORTED_FRAME
        ));
        let lats: Vec<i32> = v.items().iter().map(|i| i.lat_e7).collect();
        assert_eq!(
            lats,
            vec![500_000_000, 510_000_000, 420_000_000, 430_000_000]
        );
    }

    #[test]
    fn px4_asks_with_the_request_type_it_last_got() {
        let now = Instant::now();
        let mut v = SimVehicle::new(VehicleConfig::new(Firmware::Px4), now);
        let out = answers(&mut v, now, &count_msg(3));
        assert!(matches!(out[0], MavMessage::MISSION_REQUEST_INT(_)));
        let it = wp(47.0, AltFrame::Relative);
        let legacy = crate::link::wire::item_to_float(
            &it,
            0,
            Peer {
                system: 1,
                component: 1,
            },
        )
        .unwrap();
        let out = answers(&mut v, now, &MavMessage::MISSION_ITEM(legacy));
        assert!(matches!(out[0], MavMessage::MISSION_REQUEST(_)));
        let out = answers(&mut v, now, &item_msg(&it, 1));
        assert!(matches!(out[0], MavMessage::MISSION_REQUEST_INT(_)));
        // Not committed until complete.
        assert!(v.items().is_empty());
    }

    #[test]
    fn busy_with_one_gcs_denies_another() {
        let now = Instant::now();
        let mut v = SimVehicle::new(VehicleConfig::new(Firmware::Px4), now);
        answers(&mut v, now, &count_msg(3));
        let other = Peer {
            system: 254,
            component: 190,
        };
        v.handle(now, other, &count_msg(2));
        let out = drain(&mut v);
        assert!(matches!(
            &out[0],
            MavMessage::MISSION_ACK(a) if a.mavtype == MavMissionResult::MAV_MISSION_DENIED
        ));
    }

    #[test]
    fn stalled_upload_is_abandoned_and_reasked_meanwhile() {
        let now = Instant::now();
        let mut v = SimVehicle::new(VehicleConfig::new(Firmware::ArduPilot), now);
        answers(&mut v, now, &count_msg(3));
        let out = wake(&mut v, now + Duration::from_millis(1100));
        assert!(matches!(out[0], MavMessage::MISSION_REQUEST(_)));
        let out = wake(&mut v, now + Duration::from_secs(9));
        assert!(matches!(
            &out[0],
            MavMessage::MISSION_ACK(a) if a.mavtype == MavMissionResult::MAV_MISSION_OPERATION_CANCELLED
        ));
        assert!(!v.is_receiving());
    }

    #[test]
    fn a_cancel_stops_the_upload_only_from_the_ground_station_uploading() {
        let now = Instant::now();
        let mut v = SimVehicle::new(VehicleConfig::new(Firmware::Px4), now);
        answers(&mut v, now, &count_msg(3));
        let cancel = MavMessage::MISSION_ACK(MISSION_ACK_DATA {
            target_system: 1,
            target_component: 1,
            mavtype: MavMissionResult::MAV_MISSION_OPERATION_CANCELLED,
            mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
            opaque_id: 0,
        });
        let other = Peer {
            system: 254,
            component: 190,
        };
        v.handle(now, other, &cancel);
        assert!(v.is_receiving(), "another ground station cannot cancel");
        assert!(answers(&mut v, now, &cancel).is_empty());
        assert!(!v.is_receiving());
        // No re-request follows a cancelled upload.
        assert!(wake(&mut v, now + Duration::from_secs(2)).is_empty());
    }
}
