//! The ground-station endpoint against simulated vehicles in simulated time: discovery
//! (one vehicle, two, none, the autopilot component among others), firmware from the
//! heartbeat, one transfer at a time, cancel, and lossy or scheduled-fault links.
//! Expected times and numbers are worked out by hand from the configured periods
//! (1 Hz heartbeats, 20 ms one-way delay, 1.1 s discovery window, 10 s timeout).

use std::cell::Cell;
use std::rc::Rc;
use std::time::{Duration, Instant};

use mavlink::dialects::ardupilotmega::{
    HEARTBEAT_DATA, MavAutopilot, MavMessage, MavModeFlag, MavState, MavType,
};

use super::endpoint::*;
use super::protocol::{Operation, Outcome, ProtocolError, Step};
use super::verify;
use super::wire::Peer;
use crate::mission::{AltFrame, Firmware, Home, Mission, MissionItem, cmd, mav_type};
use crate::sim::{Direction, Fate, FaultConfig, SimNet, SimVehicle, VehicleConfig};

fn sim(firmware: Firmware, system: u8, now: Instant) -> SimVehicle {
    let mut cfg = VehicleConfig::new(firmware);
    cfg.me.system = system;
    SimVehicle::new(cfg, now)
}

fn net(cfg: EndpointConfig, vehicles: Vec<SimVehicle>, faults: FaultConfig) -> SimNet<Endpoint> {
    let now = Instant::now();
    SimNet::new(now, Endpoint::new(cfg, now), cfg.me, vehicles, faults)
}

/// A net whose vehicles start at the same instant as the endpoint.
fn net_with(
    cfg: EndpointConfig,
    vehicles: &[(Firmware, u8)],
    faults: FaultConfig,
) -> SimNet<Endpoint> {
    let mut n = net(cfg, Vec::new(), faults);
    let now = n.now;
    n.vehicles = vehicles.iter().map(|&(f, s)| sim(f, s, now)).collect();
    n.dies_at = vec![None; vehicles.len()];
    n
}

/// Run until an event matches `stop`; every event up to and including it.
fn events_until(
    net: &mut SimNet<Endpoint>,
    limit: Duration,
    stop: impl Fn(&EndpointEvent) -> bool,
) -> Vec<EndpointEvent> {
    let mut seen = Vec::new();
    let found = net.run_until(limit, |ep| {
        while let Some(e) = ep.poll_event() {
            let hit = stop(&e);
            seen.push(e);
            if hit {
                return true;
            }
        }
        false
    });
    assert!(found, "no such event within {limit:?}; saw {seen:?}");
    seen
}

fn discover(net: &mut SimNet<Endpoint>) -> Result<Vehicle, DiscoveryError> {
    let events = events_until(net, Duration::from_secs(30), |e| {
        matches!(
            e,
            EndpointEvent::Connected(_) | EndpointEvent::DiscoveryFailed(_)
        )
    });
    match events.last() {
        Some(EndpointEvent::Connected(v)) => Ok(*v),
        Some(EndpointEvent::DiscoveryFailed(e)) => Err(e.clone()),
        other => panic!("{other:?}"),
    }
}

fn finish(net: &mut SimNet<Endpoint>) -> Result<Outcome, ProtocolError> {
    let events = events_until(net, Duration::from_secs(600), |e| {
        matches!(e, EndpointEvent::Finished(_))
    });
    match events.last() {
        Some(EndpointEvent::Finished(r)) => r.clone(),
        other => panic!("{other:?}"),
    }
}

fn mission(firmware: Firmware, n: usize) -> Mission {
    let mut m = Mission::new(firmware, mav_type::QUADROTOR);
    m.home = Some(Home::new(47.397_742, 8.545_594, 488.0));
    for i in 0..n {
        let c = if i == 0 {
            cmd::NAV_TAKEOFF
        } else {
            cmd::NAV_WAYPOINT
        };
        m.items.push(MissionItem::nav(
            c,
            47.397_742 + i as f64 * 1.3e-4,
            8.545_594 + i as f64 * 0.9e-4,
            30.0 + i as f64 * 1.5,
            AltFrame::Relative,
            [0.0, 0.0, 0.0, f32::NAN],
        ));
    }
    m
}

fn heartbeat(mavtype: MavType, autopilot: MavAutopilot) -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype,
        autopilot,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_STANDBY,
        mavlink_version: 3,
    })
}

fn ms(n: u64) -> Duration {
    Duration::from_millis(n)
}

#[test]
fn firmware_is_told_by_the_heartbeat_autopilot_field() {
    // MAV_AUTOPILOT_PX4 is 12, MAV_AUTOPILOT_ARDUPILOTMEGA is 3 (MAVLink common.xml).
    for (firmware, autopilot) in [(Firmware::Px4, 12), (Firmware::ArduPilot, 3)] {
        let mut n = net_with(
            EndpointConfig::default(),
            &[(firmware, 1)],
            FaultConfig::default(),
        );
        let start = n.now;
        let v = discover(&mut n).unwrap();
        assert_eq!(v.firmware, firmware);
        assert_eq!(v.autopilot, autopilot);
        assert_eq!(v.vehicle_type, mav_type::QUADROTOR);
        assert_eq!(
            v.peer,
            Peer {
                system: 1,
                component: 1
            }
        );
        // First heartbeat sent at 0 arrives at 20 ms; then the 1.1 s window.
        assert_eq!(n.now - start, ms(1120));
    }
}

#[test]
fn the_firmware_option_overrides_the_heartbeat() {
    let cfg = EndpointConfig {
        firmware: Some(Firmware::ArduPilot),
        ..EndpointConfig::default()
    };
    let mut n = net_with(cfg, &[(Firmware::Px4, 1)], FaultConfig::default());
    let v = discover(&mut n).unwrap();
    assert_eq!(v.firmware, Firmware::ArduPilot);
    assert_eq!(v.autopilot, 12);
}

#[test]
fn an_autopilot_that_is_neither_is_an_error() {
    let t0 = Instant::now();
    let mut ep = Endpoint::new(EndpointConfig::default(), t0);
    let vehicle = Peer {
        system: 4,
        component: 1,
    };
    let hb = heartbeat(
        MavType::MAV_TYPE_QUADROTOR,
        MavAutopilot::MAV_AUTOPILOT_GENERIC,
    );
    ep.handle(t0, vehicle, &hb);
    ep.handle_timeout(t0 + ms(1099));
    assert_eq!(ep.poll_event(), None, "still inside the window");
    ep.handle_timeout(t0 + ms(1100));
    assert_eq!(
        ep.poll_event(),
        Some(EndpointEvent::DiscoveryFailed(
            DiscoveryError::UnknownAutopilot {
                system: 4,
                autopilot: 0
            }
        ))
    );
    assert_eq!(ep.poll_timeout(), None);
}

#[test]
fn no_heartbeat_fails_after_the_timeout_with_our_heartbeat_going_meanwhile() {
    let cfg = EndpointConfig::default();
    let mut n = net(cfg, Vec::new(), FaultConfig::default());
    let sent = Rc::new(Cell::new(0u32));
    let count = sent.clone();
    n.set_schedule(move |dir, m| {
        if dir == Direction::Up && matches!(m, MavMessage::HEARTBEAT(_)) {
            count.set(count.get() + 1);
        }
        Fate::Deliver
    });
    let start = n.now;
    assert_eq!(
        discover(&mut n),
        Err(DiscoveryError::NoHeartbeat {
            timeout: Duration::from_secs(10),
            target_system: None
        })
    );
    assert_eq!(n.now - start, Duration::from_secs(10));
    // At 0, 1, ..., 9 s; none with the failure at 10 s, and nothing afterwards.
    n.flush();
    assert_eq!(sent.get(), 10);
    assert_eq!(n.ground.poll_timeout(), None);
}

#[test]
fn a_target_system_that_is_not_there_is_no_heartbeat() {
    let cfg = EndpointConfig {
        target_system: Some(5),
        heartbeat_timeout: Duration::from_secs(3),
        ..EndpointConfig::default()
    };
    let mut n = net_with(cfg, &[(Firmware::Px4, 1)], FaultConfig::default());
    let e = discover(&mut n).unwrap_err();
    assert_eq!(
        e,
        DiscoveryError::NoHeartbeat {
            timeout: Duration::from_secs(3),
            target_system: Some(5)
        }
    );
    assert!(e.to_string().contains("system 5"), "{e}");
}

#[test]
fn lost_heartbeats_delay_discovery_by_whole_periods() {
    let mut n = net_with(
        EndpointConfig::default(),
        &[(Firmware::Px4, 1)],
        FaultConfig::default(),
    );
    let mut lost = 0;
    n.set_schedule(move |dir, m| match (dir, m) {
        (Direction::Down(_), MavMessage::HEARTBEAT(_)) if lost < 3 => {
            lost += 1;
            Fate::Drop
        }
        _ => Fate::Deliver,
    });
    let start = n.now;
    discover(&mut n).unwrap();
    // Heartbeats at 0, 1 and 2 s are lost; the one at 3 s arrives at 3.02 s.
    assert_eq!(n.now - start, ms(4120));
}

#[test]
fn two_vehicles_without_a_target_system_is_an_error_naming_both() {
    let vehicles = [(Firmware::ArduPilot, 3), (Firmware::ArduPilot, 7)];
    let mut n = net_with(EndpointConfig::default(), &vehicles, FaultConfig::default());
    let e = discover(&mut n).unwrap_err();
    assert_eq!(
        e,
        DiscoveryError::SeveralVehicles {
            systems: vec![3, 7]
        }
    );
}

#[test]
fn with_a_target_system_the_chosen_vehicle_gets_the_mission() {
    let cfg = EndpointConfig {
        target_system: Some(7),
        ..EndpointConfig::default()
    };
    let vehicles = [(Firmware::ArduPilot, 3), (Firmware::Px4, 7)];
    let mut n = net_with(cfg, &vehicles, FaultConfig::default());
    let v = discover(&mut n).unwrap();
    assert_eq!(v.peer.system, 7);
    assert_eq!(v.firmware, Firmware::Px4);
    let now = n.now;
    let sent = n.ground.upload(&mission(Firmware::Px4, 6), now).unwrap();
    assert_eq!(finish(&mut n), Ok(Outcome::Uploaded { count: 6 }));
    assert_eq!(n.vehicles[1].items().len(), sent.len());
    assert!(
        n.vehicles[0].items().is_empty(),
        "the other vehicle untouched"
    );
    // The other vehicle is reported once it is heard after discovery.
    events_until(&mut n, Duration::from_secs(3), |e| {
        *e == EndpointEvent::OtherVehicle(3)
    });
    assert_eq!(n.ground.other_vehicles(), vec![3]);
}

#[test]
fn the_autopilot_component_wins_over_a_gimbal_and_a_companion() {
    let ap = heartbeat(
        MavType::MAV_TYPE_QUADROTOR,
        MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
    );
    let gimbal = heartbeat(
        MavType::MAV_TYPE_GIMBAL,
        MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
    );
    let companion = heartbeat(
        MavType::MAV_TYPE_ONBOARD_CONTROLLER,
        MavAutopilot::MAV_AUTOPILOT_INVALID,
    );
    let at = |component| Peer {
        system: 1,
        component,
    };
    let expected = Vehicle {
        peer: at(1),
        firmware: Firmware::ArduPilot,
        vehicle_type: mav_type::QUADROTOR,
        autopilot: 3,
    };
    let orders: [&[(u8, &MavMessage)]; 2] = [
        &[(154, &gimbal), (191, &companion), (1, &ap)],
        &[(1, &ap), (154, &gimbal), (191, &companion)],
    ];
    for order in orders {
        let t0 = Instant::now();
        let mut ep = Endpoint::new(EndpointConfig::default(), t0);
        for (i, (component, msg)) in order.iter().enumerate() {
            ep.handle(t0 + ms(100 * i as u64), at(*component), msg);
        }
        ep.handle_timeout(t0 + ms(1100));
        assert_eq!(ep.poll_event(), Some(EndpointEvent::Connected(expected)));
        assert_eq!(ep.vehicle(), Some(expected));
    }
    // A companion computer alone is no vehicle.
    let t0 = Instant::now();
    let mut ep = Endpoint::new(EndpointConfig::default(), t0);
    ep.handle(t0, at(191), &companion);
    ep.handle_timeout(t0 + Duration::from_secs(10));
    assert!(matches!(
        ep.poll_event(),
        Some(EndpointEvent::DiscoveryFailed(
            DiscoveryError::NoHeartbeat { .. }
        ))
    ));
}

#[test]
fn our_heartbeat_keeps_going_while_idle_after_discovery() {
    let mut n = net_with(
        EndpointConfig::default(),
        &[(Firmware::Px4, 1)],
        FaultConfig::default(),
    );
    discover(&mut n).unwrap();
    let sent = Rc::new(Cell::new(0u32));
    let count = sent.clone();
    n.set_schedule(move |dir, m| {
        if dir == Direction::Up && matches!(m, MavMessage::HEARTBEAT(_)) {
            count.set(count.get() + 1);
        }
        Fate::Deliver
    });
    // Connected at 1.12 s; heartbeats due at 2, 3, 4, 5, 6 s.
    n.run_until(ms(5000), |_| false);
    n.flush();
    assert_eq!(sent.get(), 5);
}

#[test]
fn one_transfer_at_a_time_and_none_before_discovery() {
    let mut n = net_with(
        EndpointConfig::default(),
        &[(Firmware::Px4, 1)],
        FaultConfig::default(),
    );
    let now = n.now;
    assert_eq!(
        n.ground.start(Operation::Download, now),
        Err(EndpointError::NotConnected)
    );
    discover(&mut n).unwrap();
    let now = n.now;
    n.ground.start(Operation::Download, now).unwrap();
    assert_eq!(
        n.ground.start(Operation::Clear, now),
        Err(EndpointError::Busy)
    );
    assert_eq!(finish(&mut n), Ok(Outcome::Downloaded(vec![])));
    let now = n.now;
    n.ground.start(Operation::Clear, now).unwrap();
    assert_eq!(finish(&mut n), Ok(Outcome::Cleared));
}

/// Upload 30 items, cancel after item 5 was asked for; the vehicle must stop at once
/// (well before its own 8 s give-up), then a download works.
fn cancel_mid_upload(firmware: Firmware) -> (Vec<MissionItem>, Vec<MissionItem>) {
    let mut n = net_with(
        EndpointConfig::default(),
        &[(firmware, 1)],
        FaultConfig::default(),
    );
    let old = mission(firmware, 4).to_wire_items();
    n.vehicles[0].set_items(old.clone());
    discover(&mut n).unwrap();
    let now = n.now;
    n.ground.upload(&mission(firmware, 30), now).unwrap();
    events_until(
        &mut n,
        Duration::from_secs(30),
        |e| matches!(e, EndpointEvent::Progress { done, .. } if *done >= 5),
    );
    assert!(n.vehicles[0].is_receiving());
    n.ground.cancel();
    assert!(matches!(
        n.ground.poll_event(),
        Some(EndpointEvent::Stats(_))
    ));
    assert!(matches!(
        n.ground.poll_event(),
        Some(EndpointEvent::Finished(Err(ProtocolError::Cancelled {
            during: Step::UploadItem(_)
        })))
    ));
    assert!(!n.ground.is_busy());
    // Two one-way delays later the vehicle has heard the cancel.
    n.run_until(ms(100), |_| false);
    assert!(
        !n.vehicles[0].is_receiving(),
        "{firmware:?} still receiving"
    );
    let now = n.now;
    n.ground.start(Operation::Download, now).unwrap();
    let Ok(Outcome::Downloaded(back)) = finish(&mut n) else {
        panic!("download after cancel");
    };
    assert_eq!(format!("{back:?}"), format!("{:?}", n.vehicles[0].items()));
    (old, back)
}

#[test]
fn cancel_mid_upload_px4_keeps_the_old_mission() {
    let (old, back) = cancel_mid_upload(Firmware::Px4);
    // (Debug text, because NaN params are not equal to themselves.)
    assert_eq!(format!("{back:?}"), format!("{old:?}"));
}

#[test]
fn cancel_mid_upload_ardupilot_keeps_what_it_wrote() {
    let (old, back) = cancel_mid_upload(Firmware::ArduPilot);
    let new = mission(Firmware::ArduPilot, 30).to_wire_items();
    // Items 0..=4 were asked for and written over the old ones (home + 4 items);
    // item 5 may have been on its way with the cancel.
    assert!(back.len() >= old.len());
    for i in 1..5 {
        assert_eq!(back[i].lat_e7, new[i].lat_e7, "item {i} overwritten");
    }
}

#[test]
fn upload_renumbers_do_jump_targets_for_the_vehicle() {
    // PX4 numbering: takeoff 0, waypoints 1 and 2, DO_JUMP 3 back to waypoint 1,
    // three times. On ArduPilot home is 0, so that waypoint is seq 2 and the jump
    // is seq 4.
    let mut m = mission(Firmware::Px4, 3);
    m.items.push(MissionItem::command_only(
        cmd::DO_JUMP,
        [1.0, 3.0, 0.0, 0.0],
    ));
    let mut n = net_with(
        EndpointConfig::default(),
        &[(Firmware::ArduPilot, 1)],
        FaultConfig::default(),
    );
    discover(&mut n).unwrap();
    let now = n.now;
    n.ground.upload(&m, now).unwrap();
    assert_eq!(finish(&mut n), Ok(Outcome::Uploaded { count: 5 }));
    let held = n.vehicles[0].items();
    assert_eq!(held[4].command, cmd::DO_JUMP);
    assert_eq!(held[4].params[0], 2.0);
    assert_eq!(held[2].lat_e7, m.items[1].lat_e7);
}

fn lossy_round_trip(firmware: Firmware, faults: FaultConfig) {
    let mut n = net_with(EndpointConfig::default(), &[(firmware, 1)], faults);
    let v = discover(&mut n).unwrap_or_else(|e| panic!("{faults:?}: {e}"));
    assert_eq!(v.firmware, firmware);
    let now = n.now;
    let sent = n.ground.upload(&mission(firmware, 40), now).unwrap();
    assert_eq!(
        finish(&mut n),
        Ok(Outcome::Uploaded { count: sent.len() }),
        "{firmware:?} {faults:?}"
    );
    let now = n.now;
    n.ground.start(Operation::Download, now).unwrap();
    let Ok(Outcome::Downloaded(back)) = finish(&mut n) else {
        panic!("download {firmware:?} {faults:?}");
    };
    let r = verify::compare(firmware, mav_type::QUADROTOR, &sent, &back);
    assert!(r.verified(), "{firmware:?} {faults:?}: {}", r.describe());
}

#[test]
fn lossy_duplicating_reordering_links_discover_upload_and_verify() {
    for firmware in [Firmware::Px4, Firmware::ArduPilot] {
        for seed in 0..4 {
            lossy_round_trip(
                firmware,
                FaultConfig {
                    loss: 0.3,
                    duplicate: 0.1,
                    reorder: true,
                    seed,
                },
            );
        }
    }
}

#[test]
fn a_lost_final_ack_and_duplicated_items_still_upload() {
    for firmware in [Firmware::Px4, Firmware::ArduPilot] {
        let mut n = net_with(
            EndpointConfig::default(),
            &[(firmware, 1)],
            FaultConfig::default(),
        );
        let acks_lost = Rc::new(Cell::new(0u32));
        let lost = acks_lost.clone();
        n.set_schedule(move |dir, m| match (dir, m) {
            (Direction::Up, MavMessage::MISSION_ITEM_INT(_)) => Fate::Duplicate,
            (Direction::Down(_), MavMessage::MISSION_ACK(_)) if lost.get() == 0 => {
                lost.set(1);
                Fate::Drop
            }
            _ => Fate::Deliver,
        });
        discover(&mut n).unwrap();
        let now = n.now;
        let sent = n.ground.upload(&mission(firmware, 10), now).unwrap();
        assert_eq!(finish(&mut n), Ok(Outcome::Uploaded { count: sent.len() }));
        assert_eq!(acks_lost.get(), 1);
        let held = n.vehicles[0].items();
        assert!(verify::compare(firmware, mav_type::QUADROTOR, &sent, held).verified());
    }
}
