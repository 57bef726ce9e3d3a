//! Fuzzing the mission protocol machines with arbitrary message sequences (issue #12
//! item 6), on the stable toolchain with proptest: the ground station's transfer
//! (upload, download, clear), its endpoint (discovery, then a transfer), and the
//! simulated vehicle (both firmwares), each fed messages from any peer, in any order,
//! with any field values, and time that jumps ahead.
//!
//! Messages come two ways: built from the dialect's own types with fields drawn near
//! the values the protocol uses (sequence numbers around the mission's size, our own
//! ids, the mission type) so the machines get deep into their states; and decoded by
//! rust-mavlink from arbitrary payload bytes for every mission-protocol message id, as
//! a real link delivers what the radio gives it.
//!
//! Properties:
//! 1. No machine panics.
//! 2. An upload reported done sent every item the vehicle could hold: each of
//!    0..n went out at least once, and the count reported is n.
//! 3. A download reported done holds as many items as the vehicle announced.
//! 4. A transfer finishes at most once and wants no more time or sending after.
//!
//! CI runs a few hundred cases (seconds); a long run is
//! `PROPTEST_CASES=10000000 cargo test --release --test fuzz_protocol` (docs/reliability.md).

// The legacy MISSION_REQUEST is deprecated in the dialect, and still sent by old
// ground stations and vehicles: the machines must survive it.
#![allow(deprecated)]

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use mavlink::dialects::ardupilotmega::{
    HEARTBEAT_DATA, MISSION_ACK_DATA, MISSION_CLEAR_ALL_DATA, MISSION_COUNT_DATA,
    MISSION_ITEM_INT_DATA, MISSION_REQUEST_DATA, MISSION_REQUEST_INT_DATA, MavAutopilot, MavCmd,
    MavFrame, MavMessage, MavMissionResult, MavMissionType, MavModeFlag, MavState, MavType,
};
use mavlink::{MavlinkVersion, Message};
use mavplan::link::{
    Endpoint, EndpointConfig, EndpointEvent, Event, GCS, Machine, Operation, Outcome, Peer, Timing,
    Transfer,
};
use mavplan::mission::{AltFrame, Firmware, MissionItem, cmd};
use mavplan::sim::{SimVehicle, VehicleConfig};
use num_traits::FromPrimitive;
use proptest::prelude::*;

/// The vehicle the ground station talks to.
const VEHICLE: Peer = Peer {
    system: 1,
    component: 1,
};

/// Mission-protocol message ids (and the heartbeat) whose payloads are fuzzed raw.
const IDS: &[u32] = &[0, 39, 40, 41, 42, 43, 44, 45, 46, 47, 51, 73, 77];

#[derive(Debug, Clone)]
enum Action {
    /// A message from `from`.
    Msg { from: Peer, msg: Box<MavMessage> },
    /// The next message in flight (to the vehicle, or to the ground station) arrives.
    Pass { to_vehicle: bool },
    /// The next message in flight is lost.
    Drop { to_vehicle: bool },
    /// The clock moves on by this many milliseconds (then timers fire).
    Wait(u32),
    /// The operator cancels.
    Cancel,
}

fn peer() -> impl Strategy<Value = Peer> {
    prop_oneof![
        8 => Just(VEHICLE),
        1 => Just(GCS),
        1 => (any::<u8>(), any::<u8>()).prop_map(|(system, component)| Peer { system, component }),
    ]
}

/// Where a message is addressed: mostly to whoever the machine is.
fn target() -> impl Strategy<Value = (u8, u8)> {
    prop_oneof![
        4 => Just((GCS.system, GCS.component)),
        4 => Just((VEHICLE.system, VEHICLE.component)),
        1 => Just((0, 0)),
        1 => (any::<u8>(), any::<u8>()),
    ]
}

fn seq() -> impl Strategy<Value = u16> {
    prop_oneof![8 => 0u16..8, 1 => any::<u16>()]
}

fn mission_type() -> impl Strategy<Value = MavMissionType> {
    prop_oneof![
        8 => Just(MavMissionType::MAV_MISSION_TYPE_MISSION),
        1 => (0u32..4).prop_map(|k| MavMissionType::from_u32(k).unwrap_or_default()),
        1 => Just(MavMissionType::MAV_MISSION_TYPE_ALL),
    ]
}

fn number() -> impl Strategy<Value = f32> {
    prop_oneof![
        4 => -1000.0f32..1000.0,
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => Just(f32::NEG_INFINITY),
        1 => Just(f32::MAX),
        1 => any::<f32>(),
    ]
}

/// A message built from the dialect's types, fields near the protocol's own values.
fn structured() -> impl Strategy<Value = MavMessage> {
    let request =
        (seq(), target(), mission_type(), any::<bool>()).prop_map(|(seq, t, mt, legacy)| {
            if legacy {
                MavMessage::MISSION_REQUEST(MISSION_REQUEST_DATA {
                    seq,
                    target_system: t.0,
                    target_component: t.1,
                    mission_type: mt,
                })
            } else {
                MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
                    seq,
                    target_system: t.0,
                    target_component: t.1,
                    mission_type: mt,
                })
            }
        });
    let count = (seq(), target(), mission_type()).prop_map(|(count, t, mt)| {
        MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
            count,
            target_system: t.0,
            target_component: t.1,
            mission_type: mt,
            opaque_id: 0,
        })
    });
    let ack = (0u32..16, target(), mission_type()).prop_map(|(r, t, mt)| {
        MavMessage::MISSION_ACK(MISSION_ACK_DATA {
            target_system: t.0,
            target_component: t.1,
            mavtype: MavMissionResult::from_u32(r).unwrap_or_default(),
            mission_type: mt,
            opaque_id: 0,
        })
    });
    let item = (
        seq(),
        target(),
        mission_type(),
        prop::sample::select(vec![16u32, 17, 19, 20, 21, 22, 31, 177, 178, 183, 206, 400]),
        prop::sample::select(vec![0u32, 3, 6, 10, 11, 2]),
        [number(), number(), number(), number(), number()],
        (any::<i32>(), any::<i32>(), any::<u8>(), any::<u8>()),
    )
        .prop_map(|(seq, t, mt, c, f, p, (x, y, current, autocontinue))| {
            MavMessage::MISSION_ITEM_INT(MISSION_ITEM_INT_DATA {
                param1: p[0],
                param2: p[1],
                param3: p[2],
                param4: p[3],
                x,
                y,
                z: p[4],
                seq,
                command: MavCmd::from_u32(c).unwrap_or_default(),
                target_system: t.0,
                target_component: t.1,
                frame: MavFrame::from_u32(f).unwrap_or_default(),
                current,
                autocontinue,
                mission_type: mt,
            })
        });
    let clear = (target(), mission_type()).prop_map(|(t, mt)| {
        MavMessage::MISSION_CLEAR_ALL(MISSION_CLEAR_ALL_DATA {
            target_system: t.0,
            target_component: t.1,
            mission_type: mt,
        })
    });
    let heartbeat = (0u32..40, 0u32..20).prop_map(|(ty, ap)| {
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: MavType::from_u32(ty).unwrap_or_default(),
            autopilot: MavAutopilot::from_u32(ap).unwrap_or_default(),
            base_mode: MavModeFlag::empty(),
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        })
    });
    prop_oneof![4 => request, 2 => count, 2 => ack, 3 => item, 1 => clear, 2 => heartbeat]
}

/// A message rust-mavlink decodes from arbitrary payload bytes (None: it refused them).
fn raw() -> impl Strategy<Value = Option<MavMessage>> {
    (
        prop::sample::select(IDS),
        prop::collection::vec(any::<u8>(), 0..60),
    )
        .prop_map(|(id, payload)| MavMessage::parse(MavlinkVersion::V2, id, &payload).ok())
}

fn action() -> impl Strategy<Value = Action> {
    prop_oneof![
        12 => any::<bool>().prop_map(|to_vehicle| Action::Pass { to_vehicle }),
        2 => any::<bool>().prop_map(|to_vehicle| Action::Drop { to_vehicle }),
        10 => (peer(), structured()).prop_map(|(from, msg)| Action::Msg { from, msg: Box::new(msg) }),
        // Payloads rust-mavlink refuses to decode never reach a machine (as on a real
        // link): they become a moment of silence, not a rejected case.
        3 => (peer(), raw()).prop_map(|(from, m)| match m {
            Some(msg) => Action::Msg { from, msg: Box::new(msg) },
            None => Action::Wait(0),
        }),
        4 => prop_oneof![0u32..50, 0u32..3_000, 0u32..60_000].prop_map(Action::Wait),
        1 => Just(Action::Cancel),
    ]
}

fn items(n: usize) -> Vec<MissionItem> {
    (0..n)
        .map(|k| {
            MissionItem::nav(
                cmd::NAV_WAYPOINT,
                46.0 + 0.01 * k as f64,
                -121.0,
                100.0,
                AltFrame::Relative,
                [0.0; 4],
            )
        })
        .collect()
}

/// Advance the clock by `ms`, firing every timer that falls due on the way.
fn wait(m: &mut impl Machine, now: &mut Instant, ms: u32) {
    let until = *now + Duration::from_millis(ms.into());
    while let Some(t) = m.poll_timeout() {
        if t > until {
            break;
        }
        *now = (*now).max(t);
        m.handle_timeout(*now);
    }
    *now = until;
}

fn vehicle(ardupilot: bool, now: Instant) -> SimVehicle {
    let firmware = if ardupilot {
        Firmware::ArduPilot
    } else {
        Firmware::Px4
    };
    let mut cfg = VehicleConfig::new(firmware);
    cfg.me = VEHICLE;
    cfg.capacity = 5;
    cfg.boot_busy = Duration::ZERO;
    SimVehicle::new(cfg, now)
}

fn fast_timing() -> Timing {
    Timing {
        step_timeout: Duration::from_millis(300),
        max_silent_retries: 3,
        max_step_attempts: 6,
        ..Timing::default()
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: std::env::var("PROPTEST_CASES").ok().and_then(|c| c.parse().ok()).unwrap_or(400),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn transfer_survives_any_sequence(
        op in 0usize..3,
        n in 0usize..6,
        ardupilot in any::<bool>(),
        actions in prop::collection::vec(action(), 0..64),
    ) {
        let mut now = Instant::now();
        let operation = match op {
            0 => Operation::Upload(items(n)),
            1 => Operation::Download,
            _ => Operation::Clear,
        };
        let mut t = Transfer::new(operation, GCS, VEHICLE, fast_timing(), now);
        // A real peer whose messages the fuzzer delivers, drops, or mixes with its own.
        let mut v = vehicle(ardupilot, now);
        v.set_items(items(2));
        let (mut to_vehicle, mut to_gcs) = (VecDeque::new(), VecDeque::new());
        let mut sent = Vec::new();
        let mut finished = 0;
        // Every count heard from the vehicle's id: a download can only come back with
        // one of them.
        let mut counts: Vec<usize> = Vec::new();
        for a in actions {
            while let Some(m) = t.poll_transmit() {
                if let MavMessage::MISSION_ITEM_INT(d) = &m {
                    sent.push(d.seq);
                }
                to_vehicle.push_back(m);
            }
            while let Some(m) = v.poll_transmit() {
                to_gcs.push_back(m);
            }
            let mut to_transfer = |msg: &MavMessage, from: Peer, t: &mut Transfer| {
                if let MavMessage::MISSION_COUNT(d) = msg
                    && from == VEHICLE
                {
                    counts.push(d.count.into());
                }
                t.handle(now, from, msg);
            };
            match a {
                Action::Msg { from, msg } => to_transfer(&msg, from, &mut t),
                Action::Pass { to_vehicle: true } => {
                    if let Some(m) = to_vehicle.pop_front() {
                        v.handle(now, GCS, &m);
                    }
                }
                Action::Pass { to_vehicle: false } => {
                    if let Some(m) = to_gcs.pop_front() {
                        to_transfer(&m, VEHICLE, &mut t);
                    }
                }
                Action::Drop { to_vehicle: true } => drop(to_vehicle.pop_front()),
                Action::Drop { to_vehicle: false } => drop(to_gcs.pop_front()),
                Action::Wait(ms) => {
                    let mut vnow = now;
                    wait(&mut v, &mut vnow, ms);
                    wait(&mut t, &mut now, ms);
                }
                Action::Cancel => t.cancel(),
            }
            while let Some(e) = t.poll_event() {
                if let Event::Finished(r) = e {
                    finished += 1;
                    match r {
                        Ok(Outcome::Uploaded { count }) => {
                            prop_assert_eq!(count, n);
                            for k in 0..n as u16 {
                                prop_assert!(sent.contains(&k), "upload done without item {}", k);
                            }
                        }
                        Ok(Outcome::Downloaded(got)) => {
                            prop_assert!(
                                counts.contains(&got.len()),
                                "downloaded {} items, the vehicle announced {:?}", got.len(), counts
                            );
                        }
                        _ => {}
                    }
                }
            }
            if t.is_finished() {
                prop_assert!(t.poll_timeout().is_none(), "a finished transfer wants time");
            }
        }
        prop_assert!(finished <= 1, "finished {} times", finished);
    }

    #[test]
    fn endpoint_survives_any_sequence(
        op in 0usize..3,
        actions in prop::collection::vec(action(), 0..48),
    ) {
        let mut now = Instant::now();
        let cfg = EndpointConfig { timing: fast_timing(), ..EndpointConfig::default() };
        let mut ep = Endpoint::new(cfg, now);
        let mut started = false;
        for a in actions {
            match a {
                Action::Msg { from, msg } => ep.handle(now, from, &msg),
                Action::Wait(ms) => wait(&mut ep, &mut now, ms),
                Action::Cancel => ep.cancel(),
                Action::Pass { .. } | Action::Drop { .. } => {}
            }
            while ep.poll_transmit().is_some() {}
            while let Some(e) = ep.poll_event() {
                if let EndpointEvent::Connected(_) = e {
                    prop_assert!(ep.vehicle().is_some());
                }
            }
            if !started && ep.vehicle().is_some() {
                let operation = match op {
                    0 => Operation::Upload(items(3)),
                    1 => Operation::Download,
                    _ => Operation::Clear,
                };
                prop_assert!(ep.start(operation, now).is_ok());
                started = true;
            }
        }
    }

    #[test]
    fn vehicle_survives_any_sequence(
        ardupilot in any::<bool>(),
        actions in prop::collection::vec(action(), 0..48),
    ) {
        let mut now = Instant::now();
        let mut v = vehicle(ardupilot, now);
        for a in actions {
            match a {
                // The vehicle hears the ground station (and anyone else).
                Action::Msg { from, msg } => {
                    let from = if from == VEHICLE { GCS } else { from };
                    v.handle(now, from, &msg)
                }
                Action::Wait(ms) => wait(&mut v, &mut now, ms),
                Action::Pass { .. } | Action::Drop { .. } | Action::Cancel => {}
            }
            while v.poll_transmit().is_some() {}
            prop_assert!(v.items().len() <= 5 + 1, "{} items stored", v.items().len());
        }
    }
}
