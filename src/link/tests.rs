//! The transfer state machine against the simulated vehicle's state machine through
//! [`SimNet`], with seeded loss, duplicates and reordering, in simulated time: no
//! sockets, no sleeping, the same result on every run. The endpoint's tests (discovery,
//! cancel) are in `endpoint_tests`.

// The legacy MISSION_REQUEST / MISSION_ITEM are deprecated in MAVLink, but ArduPilot
// still asks with MISSION_REQUEST, so they must be handled.
#![allow(deprecated)]

use std::time::{Duration, Instant};

use mavlink::dialects::ardupilotmega::{
    MISSION_ACK_DATA, MISSION_REQUEST_INT_DATA, MavMessage, MavMissionResult, MavMissionType,
};

use super::protocol::*;
use super::verify;
use super::wire::Peer;
use crate::mission::{AltFrame, Firmware, Home, Mission, MissionItem, cmd, frame, mav_type};
use crate::sim::{FaultConfig, SimNet, SimVehicle, VehicleConfig};

const GCS: Peer = Peer {
    system: 255,
    component: 190,
};
const VEHICLE: Peer = Peer {
    system: 1,
    component: 1,
};

fn mission(firmware: Firmware, n: usize, alt_frame: AltFrame) -> Mission {
    let mut m = Mission::new(firmware, mav_type::QUADROTOR);
    m.home = Some(Home::new(46.85, -121.76, 1500.0));
    for i in 0..n {
        let c = if i == 0 {
            cmd::NAV_TAKEOFF
        } else {
            cmd::NAV_WAYPOINT
        };
        m.items.push(MissionItem::nav(
            c,
            46.85 + i as f64 * 1e-4,
            -121.76 - i as f64 * 0.77e-4,
            60.0 + i as f64 * 0.37,
            alt_frame,
            [0.0, 0.0, 0.0, f32::NAN],
        ));
        if i % 7 == 3 {
            m.items.push(MissionItem::command_only(
                cmd::DO_CHANGE_SPEED,
                [1.0, 12.0, -1.0, 0.0],
            ));
        }
    }
    m
}

/// A simulated network from a transfer of `op` to one vehicle.
fn net_for(v: SimVehicle, op: Operation, faults: FaultConfig, now: Instant) -> SimNet<Transfer> {
    let t = Transfer::new(op, GCS, VEHICLE, Timing::default(), now);
    SimNet::new(now, t, GCS, vec![v], faults)
}

/// Start a new transfer of `op` on `net`, replacing the old one.
fn restart(net: &mut SimNet<Transfer>, op: Operation) {
    net.ground = Transfer::new(op, GCS, VEHICLE, Timing::default(), net.now);
}

/// Run the transfer until it finishes (or simulated 10 minutes, which fails).
fn run(net: &mut SimNet<Transfer>) -> Result<Outcome, ProtocolError> {
    let mut result = None;
    let ended = net.run_until(Duration::from_secs(600), |t| {
        while let Some(e) = t.poll_event() {
            if let Event::Finished(r) = e {
                result = Some(r);
            }
        }
        result.is_some()
    });
    assert!(ended, "transfer did not end");
    result.expect("finished")
}

fn vehicle(fw: Firmware, now: Instant) -> SimVehicle {
    SimVehicle::new(VehicleConfig::new(fw), now)
}

fn upload_and_read_back(fw: Firmware, n: usize, faults: FaultConfig) {
    let now = Instant::now();
    let wire = mission(fw, n, AltFrame::Relative).to_wire_items();
    let op = Operation::Upload(wire.clone());
    let mut net = net_for(vehicle(fw, now), op, faults, now);
    assert_eq!(
        run(&mut net),
        Ok(Outcome::Uploaded { count: wire.len() }),
        "{fw:?} {faults:?}"
    );
    restart(&mut net, Operation::Download);
    let back = match run(&mut net) {
        Ok(Outcome::Downloaded(back)) => back,
        other => panic!("download failed {fw:?} {faults:?}: {other:?}"),
    };
    let r = verify::compare(fw, mav_type::QUADROTOR, &wire, &back);
    assert!(r.verified(), "{fw:?} {faults:?}: {}", r.describe());
    assert_eq!(net.vehicles[0].items().len(), wire.len());
}

#[test]
fn clean_link_both_firmwares() {
    for fw in [Firmware::Px4, Firmware::ArduPilot] {
        upload_and_read_back(fw, 20, FaultConfig::default());
    }
}

#[test]
fn lossy_duplicating_reordering_links_still_verify() {
    for fw in [Firmware::Px4, Firmware::ArduPilot] {
        for seed in 0..6 {
            for loss in [0.1, 0.3] {
                upload_and_read_back(
                    fw,
                    40,
                    FaultConfig {
                        loss,
                        duplicate: 0.1,
                        reorder: true,
                        seed,
                    },
                );
            }
        }
    }
}

#[test]
fn two_hundred_items_at_thirty_percent_loss() {
    for fw in [Firmware::Px4, Firmware::ArduPilot] {
        upload_and_read_back(
            fw,
            200,
            FaultConfig {
                loss: 0.3,
                seed: 42,
                ..FaultConfig::default()
            },
        );
    }
}

#[test]
fn vehicle_that_stops_answering_fails_with_no_answer() {
    let now = Instant::now();
    let wire = mission(Firmware::Px4, 50, AltFrame::Relative).to_wire_items();
    let v = vehicle(Firmware::Px4, now);
    let mut net = net_for(v, Operation::Upload(wire), FaultConfig::default(), now);
    net.dies_at[0] = Some(now + Duration::from_millis(200));
    let e = run(&mut net).unwrap_err();
    assert!(matches!(e, ProtocolError::NoAnswer { .. }), "{e}");
    // 1 + 5 retries of 1.5 s, in simulated time.
    assert!(
        net.now - now >= Duration::from_millis(8_900),
        "{:?}",
        net.now - now
    );
    assert!(net.now - now <= Duration::from_secs(10));
    // PX4 commits only on completion: nothing stored.
    assert!(net.vehicles[0].items().is_empty());
}

#[test]
fn no_vehicle_at_all_for_each_operation() {
    for op in [
        Operation::Download,
        Operation::Clear,
        Operation::Upload(vec![]),
    ] {
        let now = Instant::now();
        let v = vehicle(Firmware::Px4, now);
        let mut net = net_for(v, op.clone(), FaultConfig::default(), now);
        net.dies_at[0] = Some(now);
        let e = run(&mut net).unwrap_err();
        assert!(matches!(e, ProtocolError::NoAnswer { .. }), "{op:?}: {e}");
    }
}

#[test]
fn px4_refuses_terrain_frame_and_keeps_the_old_mission() {
    let now = Instant::now();
    let mut v = vehicle(Firmware::Px4, now);
    let old = mission(Firmware::Px4, 3, AltFrame::Relative).to_wire_items();
    v.set_items(old.clone());
    let wire = mission(Firmware::Px4, 5, AltFrame::Terrain).to_wire_items();
    let mut net = net_for(v, Operation::Upload(wire), FaultConfig::default(), now);
    let e = run(&mut net).unwrap_err();
    assert!(
        matches!(
            e,
            ProtocolError::Refused {
                result: MavMissionResult::MAV_MISSION_UNSUPPORTED_FRAME,
                frame: Some(frame::GLOBAL_TERRAIN_ALT_INT),
                ..
            }
        ),
        "{e:?}"
    );
    assert!(e.to_string().contains("does not support frame 11"), "{e}");
    // (Debug text, because NaN params are not equal to themselves.)
    assert_eq!(format!("{:?}", net.vehicles[0].items()), format!("{old:?}"));
}

#[test]
fn ardupilot_takes_terrain_frame_and_reads_it_back_plain() {
    let now = Instant::now();
    let wire = mission(Firmware::ArduPilot, 5, AltFrame::Terrain).to_wire_items();
    let v = vehicle(Firmware::ArduPilot, now);
    let op = Operation::Upload(wire.clone());
    let mut net = net_for(v, op, FaultConfig::default(), now);
    run(&mut net).unwrap();
    let held = net.vehicles[0].items();
    assert_eq!(held[1].frame, frame::GLOBAL_TERRAIN_ALT);
    let r = verify::compare(Firmware::ArduPilot, mav_type::QUADROTOR, &wire, held);
    assert!(r.verified(), "{}", r.describe());
    // NaN yaw read back as 0 is reported as normalized.
    assert!(r.normalized.iter().any(|n| n.field == "param4"));
}

#[test]
fn ardupilot_boot_refusal_is_waited_out() {
    let now = Instant::now();
    let mut cfg = VehicleConfig::new(Firmware::ArduPilot);
    cfg.boot_busy = Duration::from_secs(4);
    let v = SimVehicle::new(cfg, now);
    let wire = mission(Firmware::ArduPilot, 5, AltFrame::Relative).to_wire_items();
    let op = Operation::Upload(wire.clone());
    let mut net = net_for(v, op, FaultConfig::default(), now);
    assert_eq!(run(&mut net), Ok(Outcome::Uploaded { count: wire.len() }));
}

#[test]
fn too_many_items_is_no_space_after_retries() {
    let now = Instant::now();
    let mut cfg = VehicleConfig::new(Firmware::Px4);
    cfg.capacity = 10;
    let v = SimVehicle::new(cfg, now);
    let wire = mission(Firmware::Px4, 20, AltFrame::Relative).to_wire_items();
    let mut net = net_for(v, Operation::Upload(wire), FaultConfig::default(), now);
    let e = run(&mut net).unwrap_err();
    assert!(e.to_string().contains("no space"), "{e}");
}

/// MISSION_ACK of the mission list from the vehicle to us.
fn mission_ack(result: MavMissionResult) -> MavMessage {
    MavMessage::MISSION_ACK(MISSION_ACK_DATA {
        target_system: GCS.system,
        target_component: GCS.component,
        mavtype: result,
        mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        opaque_id: 0,
    })
}

/// The vehicle's MISSION_REQUEST_INT for mission item `seq`.
fn mission_request(seq: u16) -> MavMessage {
    MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
        seq,
        target_system: GCS.system,
        target_component: GCS.component,
        mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
    })
}

/// An upload of `n` PX4 items in the relative frame, driven by hand.
fn px4_upload(n: usize, now: Instant) -> Transfer {
    let wire = mission(Firmware::Px4, n, AltFrame::Relative).to_wire_items();
    Transfer::new(
        Operation::Upload(wire),
        GCS,
        VEHICLE,
        Timing::default(),
        now,
    )
}

/// A scripted vehicle that answers MISSION_COUNT with one ACK of `result`.
fn nack(result: MavMissionResult) -> ProtocolError {
    let now = Instant::now();
    let mut t = px4_upload(3, now);
    assert!(matches!(
        t.poll_transmit(),
        Some(MavMessage::MISSION_COUNT(_))
    ));
    // The vehicle asks for item 0 first, then refuses.
    t.handle(now, VEHICLE, &mission_request(0));
    t.handle(now, VEHICLE, &mission_ack(result));
    loop {
        match t.poll_event() {
            Some(Event::Finished(r)) => return r.unwrap_err(),
            Some(_) => continue,
            None => panic!("{result:?} did not finish the transfer"),
        }
    }
}

#[test]
fn every_nack_kind_ends_the_upload_with_a_plain_message() {
    use MavMissionResult::*;
    let cases = [
        (MAV_MISSION_DENIED, "vehicle refused: busy or armed?"),
        (MAV_MISSION_UNSUPPORTED_FRAME, "does not support frame 6"),
        (MAV_MISSION_NO_SPACE, "no space"),
        (MAV_MISSION_ERROR, "mission error"),
        (MAV_MISSION_UNSUPPORTED, "does not support this command"),
        (MAV_MISSION_INVALID, "invalid"),
        (MAV_MISSION_INVALID_PARAM1, "param1"),
        (MAV_MISSION_INVALID_PARAM4, "param4"),
        (MAV_MISSION_INVALID_PARAM5_X, "latitude"),
        (MAV_MISSION_INVALID_PARAM6_Y, "longitude"),
        (MAV_MISSION_INVALID_PARAM7, "altitude"),
        (MAV_MISSION_OPERATION_CANCELLED, "cancelled"),
    ];
    for (r, text) in cases {
        let e = nack(r);
        assert!(e.to_string().contains(text), "{r:?}: {e}");
    }
}

#[test]
fn stale_accept_before_all_items_is_ignored() {
    let now = Instant::now();
    let mut t = px4_upload(3, now);
    t.handle(
        now,
        VEHICLE,
        &mission_ack(MavMissionResult::MAV_MISSION_ACCEPTED),
    );
    assert!(!t.is_finished());
}

#[test]
fn an_accept_after_the_last_item_but_before_the_first_is_not_an_upload() {
    // Found by fuzz_protocol (6829 cases in): a vehicle that asks for the last of two
    // items first, then accepts. Every item had been "asked for up to the last" and the
    // last had gone, so the upload ended as done, but item 0 never left: the vehicle
    // cannot hold the mission. An upload is done only when every item has been sent.
    let now = Instant::now();
    let mut t = px4_upload(2, now);
    t.handle(now, VEHICLE, &mission_request(1));
    let mut sent = Vec::new();
    while let Some(m) = t.poll_transmit() {
        if let MavMessage::MISSION_ITEM_INT(d) = m {
            sent.push(d.seq);
        }
    }
    assert_eq!(sent, vec![1]);
    t.handle(
        now,
        VEHICLE,
        &mission_ack(MavMissionResult::MAV_MISSION_ACCEPTED),
    );
    while let Some(e) = t.poll_event() {
        assert!(
            !matches!(e, Event::Finished(Ok(Outcome::Uploaded { .. }))),
            "reported uploaded without item 0"
        );
    }
    assert!(!t.is_finished());
}

#[test]
fn messages_from_other_systems_or_mission_types_are_ignored() {
    let now = Instant::now();
    let mut t = Transfer::new(Operation::Clear, GCS, VEHICLE, Timing::default(), now);
    let ack = |mission_type| {
        MavMessage::MISSION_ACK(MISSION_ACK_DATA {
            target_system: GCS.system,
            target_component: GCS.component,
            mavtype: MavMissionResult::MAV_MISSION_ACCEPTED,
            mission_type,
            opaque_id: 0,
        })
    };
    t.handle(
        now,
        Peer {
            system: 2,
            component: 1,
        },
        &ack(MavMissionType::MAV_MISSION_TYPE_MISSION),
    );
    t.handle(now, VEHICLE, &ack(MavMissionType::MAV_MISSION_TYPE_FENCE));
    assert!(!t.is_finished());
    t.handle(now, VEHICLE, &ack(MavMissionType::MAV_MISSION_TYPE_MISSION));
    assert!(t.is_finished());
}

#[test]
fn second_upload_in_the_middle_wins() {
    let faults = FaultConfig {
        loss: 0.1,
        duplicate: 0.1,
        reorder: true,
        seed: 9,
    };
    let now = Instant::now();
    let first = mission(Firmware::ArduPilot, 30, AltFrame::Relative).to_wire_items();
    let second = mission(Firmware::ArduPilot, 12, AltFrame::Terrain).to_wire_items();
    // Run the first upload for a while, then abandon it for the second.
    let v = vehicle(Firmware::ArduPilot, now);
    let mut net = net_for(v, Operation::Upload(first), faults, now);
    net.run_until(Duration::from_millis(300), |_| false);
    assert!(
        net.vehicles[0].is_receiving(),
        "first upload should be in progress"
    );
    restart(&mut net, Operation::Upload(second.clone()));
    assert_eq!(
        run(&mut net),
        Ok(Outcome::Uploaded {
            count: second.len()
        })
    );
    restart(&mut net, Operation::Download);
    let Ok(Outcome::Downloaded(back)) = run(&mut net) else {
        panic!("download failed");
    };
    assert!(verify::compare(Firmware::ArduPilot, mav_type::QUADROTOR, &second, &back).verified());
}

#[test]
fn clear_then_download_is_empty() {
    let faults = FaultConfig {
        loss: 0.3,
        seed: 5,
        ..FaultConfig::default()
    };
    let now = Instant::now();
    let mut v = vehicle(Firmware::ArduPilot, now);
    v.set_items(mission(Firmware::ArduPilot, 4, AltFrame::Relative).to_wire_items());
    let mut net = net_for(v, Operation::Clear, faults, now);
    assert_eq!(run(&mut net), Ok(Outcome::Cleared));
    restart(&mut net, Operation::Download);
    assert_eq!(run(&mut net), Ok(Outcome::Downloaded(vec![])));
}

#[test]
fn download_of_legacy_answers_is_accepted() {
    // A vehicle answering with float MISSION_ITEM still downloads (positions to f32).
    let now = Instant::now();
    let mut t = Transfer::new(Operation::Download, GCS, VEHICLE, Timing::default(), now);
    let mut v = vehicle(Firmware::Px4, now);
    v.set_items(mission(Firmware::Px4, 2, AltFrame::Relative).to_wire_items());
    let mut steps = 0;
    loop {
        while let Some(m) = t.poll_transmit() {
            // Turn our INT requests into legacy requests to make the vehicle answer legacy.
            let m = match m {
                MavMessage::MISSION_REQUEST_INT(r) => MavMessage::MISSION_REQUEST(
                    mavlink::dialects::ardupilotmega::MISSION_REQUEST_DATA {
                        seq: r.seq,
                        target_system: r.target_system,
                        target_component: r.target_component,
                        mission_type: r.mission_type,
                    },
                ),
                m => m,
            };
            v.handle(now, GCS, &m);
            while let Some(a) = v.poll_transmit() {
                t.handle(now, VEHICLE, &a);
            }
        }
        if let Some(Event::Finished(r)) = t.poll_event() {
            let Ok(Outcome::Downloaded(items)) = r else {
                panic!("{r:?}")
            };
            assert_eq!(items.len(), v.items().len());
            break;
        }
        steps += 1;
        assert!(steps < 100);
    }
}

// ---- fence and rally lists, the measured step timeout, the unasked re-send ----

fn fence() -> crate::mission::fence::Geofence {
    use crate::mission::fence::{FenceCircle, FencePoint, FencePolygon, Geofence};
    Geofence {
        polygons: vec![
            FencePolygon {
                inclusion: true,
                vertices: vec![
                    FencePoint::new(46.84, -121.77),
                    FencePoint::new(46.87, -121.77),
                    FencePoint::new(46.87, -121.74),
                    FencePoint::new(46.84, -121.74),
                ],
            },
            FencePolygon {
                inclusion: false,
                vertices: vec![
                    FencePoint::new(46.850, -121.760),
                    FencePoint::new(46.852, -121.760),
                    FencePoint::new(46.852, -121.758),
                ],
            },
        ],
        circles: vec![FenceCircle {
            inclusion: false,
            center: FencePoint::new(46.86, -121.75),
            radius_m: 150.5,
        }],
        max_alt_amsl_m: None,
    }
}

fn rally_items() -> Vec<MissionItem> {
    use crate::mission::fence::RallyPoint;
    [(46.845, -121.765, 80.0), (46.865, -121.745, 123.7)]
        .iter()
        .map(|&(la, lo, alt)| RallyPoint::new(la, lo, alt, AltFrame::Relative).to_item())
        .collect()
}

fn list_net(
    fw: Firmware,
    list: MissionList,
    op: Operation,
    faults: FaultConfig,
) -> SimNet<Transfer> {
    let now = Instant::now();
    let t = Transfer::of_list(list, op, GCS, VEHICLE, Timing::default(), now);
    SimNet::new(now, t, GCS, vec![vehicle(fw, now)], faults)
}

fn restart_list(net: &mut SimNet<Transfer>, list: MissionList, op: Operation) {
    net.ground = Transfer::of_list(list, op, GCS, VEHICLE, Timing::default(), net.now);
}

#[test]
fn fence_and_rally_lists_round_trip_on_both_firmwares_beside_the_mission() {
    use crate::mission::fence::{Geofence, RallyPoint};
    let lossy = FaultConfig {
        loss: 0.2,
        duplicate: 0.05,
        reorder: true,
        seed: 5,
    };
    for fw in [Firmware::Px4, Firmware::ArduPilot] {
        for faults in [FaultConfig::default(), lossy] {
            let wire = mission(fw, 6, AltFrame::Relative).to_wire_items();
            let mut net = net_for(
                vehicle(fw, Instant::now()),
                Operation::Upload(wire.clone()),
                faults,
                Instant::now(),
            );
            assert!(run(&mut net).is_ok());
            for (list, items) in [
                (MissionList::Fence, fence().to_items()),
                (MissionList::Rally, rally_items()),
            ] {
                restart_list(&mut net, list, Operation::Upload(items.clone()));
                assert_eq!(
                    run(&mut net),
                    Ok(Outcome::Uploaded { count: items.len() }),
                    "{fw:?} {list} {faults:?}"
                );
                restart_list(&mut net, list, Operation::Download);
                let Ok(Outcome::Downloaded(back)) = run(&mut net) else {
                    panic!("{fw:?} {list}: download failed");
                };
                // No home item in these lists: seq 0 is the first vertex / point.
                assert_eq!(back.len(), items.len(), "{fw:?} {list}");
                assert_eq!(
                    (back[0].lat_e7, back[0].lon_e7),
                    (items[0].lat_e7, items[0].lon_e7)
                );
                let r = verify::compare_list(list, fw, mav_type::QUADROTOR, &items, &back);
                assert!(r.verified(), "{fw:?} {list}: {}", r.describe());
                match list {
                    MissionList::Fence => assert_eq!(Geofence::from_items(&back).unwrap(), fence()),
                    _ => {
                        let pts: Vec<_> = back.iter().filter_map(RallyPoint::from_item).collect();
                        assert_eq!(pts.len(), 2);
                        // ArduPilot keeps whole metres (int16), PX4 the float.
                        let want = if fw == Firmware::ArduPilot {
                            123.0
                        } else {
                            123.7
                        };
                        assert_eq!(pts[1].alt_m, want);
                    }
                }
            }
            // The mission is untouched by the other lists' transfers.
            let held = net.vehicles[0].items().to_vec();
            assert!(verify::compare(fw, mav_type::QUADROTOR, &wire, &held).verified());
            assert_eq!(
                net.vehicles[0].list_items(MissionList::Fence).len(),
                fence().to_items().len()
            );
            // Clearing the fence leaves mission and rally.
            restart_list(&mut net, MissionList::Fence, Operation::Clear);
            assert_eq!(run(&mut net), Ok(Outcome::Cleared));
            assert!(net.vehicles[0].list_items(MissionList::Fence).is_empty());
            assert_eq!(net.vehicles[0].list_items(MissionList::Rally).len(), 2);
            assert_eq!(net.vehicles[0].items().len(), wire.len());
        }
    }
}

#[test]
fn each_firmware_refuses_what_it_refuses_in_fence_and_rally_lists() {
    use MavMissionResult::*;
    // ArduPilot: a rally point relative to nothing (absolute frame) is an
    // unsupported frame; PX4 takes it.
    let mut abs = rally_items();
    abs[0].frame = frame::GLOBAL_INT;
    let mut net = list_net(
        Firmware::ArduPilot,
        MissionList::Rally,
        Operation::Upload(abs.clone()),
        FaultConfig::default(),
    );
    assert!(matches!(
        run(&mut net),
        Err(ProtocolError::Refused {
            result: MAV_MISSION_UNSUPPORTED_FRAME,
            ..
        })
    ));
    let mut net = list_net(
        Firmware::Px4,
        MissionList::Rally,
        Operation::Upload(abs),
        FaultConfig::default(),
    );
    assert!(run(&mut net).is_ok());
    // PX4: a polygon "of 2 vertices" is refused with MAV_MISSION_ERROR; ArduPilot
    // takes the items (its polygon check comes when the fence is used).
    let mut two = fence().to_items()[..2].to_vec();
    for it in &mut two {
        it.params[0] = 2.0;
    }
    let mut net = list_net(
        Firmware::Px4,
        MissionList::Fence,
        Operation::Upload(two.clone()),
        FaultConfig::default(),
    );
    assert!(matches!(
        run(&mut net),
        Err(ProtocolError::Refused {
            result: MAV_MISSION_ERROR,
            ..
        })
    ));
    let mut net = list_net(
        Firmware::ArduPilot,
        MissionList::Fence,
        Operation::Upload(two),
        FaultConfig::default(),
    );
    assert!(run(&mut net).is_ok());
    // A rally point in the fence list is no fence item on either.
    for fw in [Firmware::Px4, Firmware::ArduPilot] {
        let mut net = list_net(
            fw,
            MissionList::Fence,
            Operation::Upload(rally_items()),
            FaultConfig::default(),
        );
        let e = run(&mut net).unwrap_err();
        assert!(
            e.to_string().contains("does not support this command"),
            "{fw:?}: {e}"
        );
    }
}

/// Simulated time a 20-item upload to `fw` takes with `schedule` deciding each
/// message's fate, and how many item messages went up.
fn timed_upload(
    fw: Firmware,
    schedule: impl FnMut(crate::sim::Direction, &MavMessage) -> crate::sim::Fate + 'static,
) -> (Duration, Result<Outcome, ProtocolError>) {
    let now = Instant::now();
    let wire = mission(fw, 20, AltFrame::Relative).to_wire_items();
    let mut net = net_for(
        vehicle(fw, now),
        Operation::Upload(wire),
        FaultConfig::default(),
        now,
    );
    net.set_schedule(schedule);
    let r = run(&mut net);
    (net.now - now, r)
}

#[test]
fn a_lost_item_on_a_fast_link_costs_a_few_round_trips_not_the_vehicles_second() {
    use crate::sim::{Direction, Fate};
    for fw in [Firmware::Px4, Firmware::ArduPilot] {
        let (clean, r) = timed_upload(fw, |_, _| Fate::Deliver);
        assert!(r.is_ok());
        // Drop our first copy of item 12: the vehicle waits for it and would ask
        // again only after its 1 s re-request interval.
        let mut dropped = false;
        let (lossy, r) = timed_upload(fw, move |dir, m| match (dir, m) {
            (Direction::Up, MavMessage::MISSION_ITEM_INT(i)) if i.seq == 12 && !dropped => {
                dropped = true;
                Fate::Drop
            }
            _ => Fate::Deliver,
        });
        assert!(r.is_ok(), "{fw:?} {r:?}");
        let cost = lossy - clean;
        // The link's round trip is 40 ms (20 ms each way); the step timeout follows
        // it (bounded below by 50 ms), so the loss costs a few round trips at most
        // (item 13 goes with the re-sent 12, which wins one round trip back).
        assert!(
            cost < Duration::from_millis(400),
            "{fw:?}: the loss cost {cost:?}"
        );
        assert!(cost > Duration::ZERO, "{fw:?}: a loss that cost nothing?");
    }
}

#[test]
fn a_lost_request_gets_the_awaited_item_sent_unasked() {
    use crate::sim::{Direction, Fate};
    use std::cell::RefCell;
    use std::rc::Rc;
    for fw in [Firmware::Px4, Firmware::ArduPilot] {
        // Drop every request for item 7 (legacy or INT): the vehicle would never be
        // heard asking for it, so it can arrive only unasked.
        let item7_sent = Rc::new(RefCell::new(0));
        let seen = item7_sent.clone();
        let (_, r) = timed_upload(fw, move |dir, m| match (dir, m) {
            (Direction::Down(_), MavMessage::MISSION_REQUEST(q)) if q.seq == 7 => Fate::Drop,
            (Direction::Down(_), MavMessage::MISSION_REQUEST_INT(q)) if q.seq == 7 => Fate::Drop,
            (Direction::Up, MavMessage::MISSION_ITEM_INT(i)) if i.seq == 7 => {
                *seen.borrow_mut() += 1;
                Fate::Deliver
            }
            _ => Fate::Deliver,
        });
        let wire_len = mission(fw, 20, AltFrame::Relative).to_wire_items().len();
        assert_eq!(r, Ok(Outcome::Uploaded { count: wire_len }), "{fw:?}");
        assert!(*item7_sent.borrow() >= 1, "{fw:?}: item 7 never went");
    }
}

#[test]
fn a_lost_download_reply_costs_a_few_round_trips() {
    use crate::sim::Fate;
    for fw in [Firmware::Px4, Firmware::ArduPilot] {
        let now = Instant::now();
        let wire = mission(fw, 20, AltFrame::Relative).to_wire_items();
        let mut v = vehicle(fw, now);
        v.set_items(wire.clone());
        let mut net = net_for(v, Operation::Download, FaultConfig::default(), now);
        let clean = {
            assert!(run(&mut net).is_ok());
            net.now - now
        };
        let start = net.now;
        restart(&mut net, Operation::Download);
        let mut dropped = false;
        net.set_schedule(move |_, m| match m {
            MavMessage::MISSION_ITEM_INT(i) if i.seq == 9 && !dropped => {
                dropped = true;
                Fate::Drop
            }
            MavMessage::MISSION_ITEM(i) if i.seq == 9 && !dropped => {
                dropped = true;
                Fate::Drop
            }
            _ => Fate::Deliver,
        });
        let Ok(Outcome::Downloaded(back)) = run(&mut net) else {
            panic!("{fw:?}");
        };
        assert_eq!(back.len(), wire.len());
        let cost = (net.now - start).saturating_sub(clean);
        // The first download measured nothing yet when it began (1.5 s initial
        // timeout), but by item 9 the round trip is known.
        assert!(cost < Duration::from_millis(400), "{fw:?}: {cost:?}");
    }
}

#[test]
fn a_slow_link_gets_a_longer_step_timeout_and_still_no_needless_resends() {
    // 400 ms each way (a busy radio): a step timeout fixed near loopback's would
    // resend every item; the measured one waits for the answer.
    for fw in [Firmware::Px4, Firmware::ArduPilot] {
        let now = Instant::now();
        let wire = mission(fw, 15, AltFrame::Relative).to_wire_items();
        let mut net = net_for(
            vehicle(fw, now),
            Operation::Upload(wire),
            FaultConfig::default(),
            now,
        );
        net.delay = Duration::from_millis(400);
        let mut stats = None;
        let ended = net.run_until(Duration::from_secs(600), |t| {
            while let Some(e) = t.poll_event() {
                if let Event::Stats(s) = e {
                    stats = Some(s);
                }
            }
            stats.is_some()
        });
        assert!(ended);
        let s = stats.unwrap();
        assert_eq!(s.retries, 0, "{fw:?}: {s:?}");
        let rtt = s.rtt_ms.unwrap();
        assert!((790.0..=810.0).contains(&rtt), "{fw:?}: measured {rtt} ms");
    }
}

/// A 20-item upload at a 150 ms initial step timeout in which the first copy of
/// items 0..12 is lost (one silent timeout each, then the vehicle answers) and, once
/// the last item has gone, the vehicle's next `lost_after_last` messages (its ACK,
/// heartbeats, its answers to the re-sent last item) are lost too.
fn upload_with_silence_at_the_end(
    fw: Firmware,
    timing: Timing,
    lost_after_last: u32,
) -> (usize, Result<Outcome, ProtocolError>) {
    use crate::sim::{Direction, Fate};
    use std::collections::HashSet;
    let now = Instant::now();
    let wire = mission(fw, 20, AltFrame::Relative).to_wire_items();
    let last = wire.len() as u16 - 1;
    let t = Transfer::new(Operation::Upload(wire.clone()), GCS, VEHICLE, timing, now);
    let mut net = SimNet::new(now, t, GCS, vec![vehicle(fw, now)], FaultConfig::default());
    let mut lost_once = HashSet::new();
    let mut last_sent = false;
    let mut to_lose = lost_after_last;
    net.set_schedule(move |dir, m| match (dir, m) {
        (Direction::Up, MavMessage::MISSION_ITEM_INT(i)) => {
            last_sent |= i.seq == last;
            if i.seq <= 12 && lost_once.insert(i.seq) {
                Fate::Drop
            } else {
                Fate::Deliver
            }
        }
        (Direction::Down(_), _) if last_sent && to_lose > 0 => {
            to_lose -= 1;
            Fate::Drop
        }
        _ => Fate::Deliver,
    });
    (wire.len(), run(&mut net))
}

#[test]
fn silent_timeouts_of_earlier_steps_do_not_count_towards_giving_up() {
    // CI failure of 7bcdc30: at 30 % loss a PX4 upload gave up on the final ACK after
    // 3 tries, because the silent timeouts of earlier steps, each followed by an
    // answer, had been counted as "in a row". Twelve lost messages after the last
    // item are about 3 s of silence with 6 timeouts in it, fewer than the 10 allowed.
    let timing = Timing {
        step_timeout: Duration::from_millis(150),
        max_silent_retries: 10,
        ..Timing::default()
    };
    for fw in [Firmware::Px4, Firmware::ArduPilot] {
        let (n, r) = upload_with_silence_at_the_end(fw, timing, 12);
        assert_eq!(r, Ok(Outcome::Uploaded { count: n }), "{fw:?}");
    }
}

#[test]
fn a_short_step_timeout_does_not_give_up_between_two_heartbeats() {
    // A 150 ms step timeout alone would allow 0.9 s of silence: less than the
    // vehicle's heartbeat period, so one lost heartbeat and a few lost answers
    // (eight messages here, about 1.5 s) would end a transfer with a live vehicle.
    let timing = Timing {
        step_timeout: Duration::from_millis(150),
        ..Timing::default()
    };
    assert!(timing.silence_limit() >= Duration::from_secs(3));
    for fw in [Firmware::Px4, Firmware::ArduPilot] {
        let (n, r) = upload_with_silence_at_the_end(fw, timing, 8);
        assert_eq!(r, Ok(Outcome::Uploaded { count: n }), "{fw:?}");
    }
}
