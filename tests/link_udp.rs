//! End to end over real UDP sockets on 127.0.0.1: the tokio driver against the
//! simulated vehicle (in process), at 0, 10 and 30 % loss, both firmwares, plus
//! signing. Ports are ephemeral; every wait is bounded.

use std::time::Duration;

use mavplan::link::driver::{Link, LinkOptions, configure};
use mavplan::link::{LinkAddress, LinkError, SigningKey, Timing, verify};
use mavplan::mission::{AltFrame, Firmware, Home, Mission, MissionItem, cmd, mav_type};
use mavplan::sim::{FaultConfig, SimReport, VehicleConfig, run};
use tokio::sync::oneshot;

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
            8.545_594 + (i % 17) as f64 * 0.9e-4,
            30.0 + (i % 11) as f64 * 2.25,
            AltFrame::Relative,
            [0.0, 0.0, 0.0, f32::NAN],
        ));
        if i % 9 == 4 {
            m.items.push(MissionItem::command_only(
                cmd::DO_CHANGE_SPEED,
                [1.0, 8.0, -1.0, 0.0],
            ));
        }
    }
    m
}

/// Timings scaled for a loopback link so a lossy 200-item transfer takes seconds.
fn fast_timing() -> Timing {
    Timing {
        step_timeout: Duration::from_millis(100),
        max_silent_retries: 30,
        max_step_attempts: 80,
        ..Timing::default()
    }
}

struct Sim {
    address: String,
    stop: oneshot::Sender<()>,
    done: tokio::task::JoinHandle<SimReport>,
}

async fn start_sim(firmware: Firmware, faults: FaultConfig, signing: Option<&SigningKey>) -> Sim {
    start_sim_as(VehicleConfig::new(firmware), faults, signing).await
}

async fn start_sim_as(
    mut cfg: VehicleConfig,
    faults: FaultConfig,
    signing: Option<&SigningKey>,
) -> Sim {
    let listen: LinkAddress = "udpin:127.0.0.1:0".parse().unwrap();
    let (conn, actual) = run::open_listener(&listen, signing).await.unwrap();
    let port = actual.rsplit(':').next().unwrap();
    cfg.request_interval = Duration::from_millis(60);
    let (stop, rx) = oneshot::channel::<()>();
    let done = tokio::spawn(run::serve(conn, cfg, faults, Vec::new(), async {
        let _ = rx.await;
    }));
    Sim {
        address: format!("udpout:127.0.0.1:{port}"),
        stop,
        done,
    }
}

impl Sim {
    async fn finish(self) -> SimReport {
        let _ = self.stop.send(());
        tokio::time::timeout(Duration::from_secs(10), self.done)
            .await
            .expect("sim stops")
            .expect("sim task")
    }
}

async fn connect(
    address: &str,
    signing: Option<SigningKey>,
    timeout_s: u64,
) -> Result<Link, LinkError> {
    let mut o = LinkOptions::new(address.parse().unwrap());
    o.timing = fast_timing();
    o.heartbeat_timeout = Duration::from_secs(timeout_s);
    o.signing = signing;
    let mut conn = mavplan::link::driver::open(&o.address, None).await?;
    configure(&mut conn, o.signing.as_ref());
    Link::over(conn, &o).await
}

async fn upload_verify(firmware: Firmware, n: usize, loss: f64, seed: u64) {
    let faults = FaultConfig {
        loss,
        duplicate: if loss > 0.0 { 0.05 } else { 0.0 },
        reorder: loss > 0.0,
        seed,
    };
    let sim = start_sim(firmware, faults, None).await;
    let m = mission(firmware, n);
    let work = async {
        let mut link = connect(&sim.address, None, 20)
            .await
            .expect("vehicle found");
        assert_eq!(link.vehicle().firmware, firmware);
        let report = link.upload(&m, &mut |_, _| {}).await.expect("upload");
        assert!(
            report.verify.verified(),
            "{firmware:?} loss {loss}: {}",
            report.verify.describe()
        );
        let back = link.download(&mut |_, _| {}).await.expect("download");
        (report, back)
    };
    let (report, back) = tokio::time::timeout(Duration::from_secs(240), work)
        .await
        .expect("bounded");
    let held = sim.finish().await;
    // What the vehicle holds is what we sent, modulo the autopilot's normalizations.
    let r = verify::compare(firmware, mav_type::QUADROTOR, &report.sent, &held.items);
    assert!(r.verified(), "{}", r.describe());
    assert_eq!(back.items.len(), m.items.len());
    assert_eq!(back.home.is_some(), firmware == Firmware::ArduPilot);
    for (a, b) in m.items.iter().zip(&back.items) {
        assert_eq!(a.command, b.command);
        assert_eq!(a.lat_e7, b.lat_e7);
        assert_eq!(a.lon_e7, b.lon_e7);
        assert!((a.alt_m - b.alt_m).abs() <= 0.0105);
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn px4_clean_10_and_30_percent_loss() {
    for (loss, seed) in [(0.0, 1), (0.1, 2), (0.3, 3)] {
        upload_verify(Firmware::Px4, 25, loss, seed).await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn ardupilot_clean_10_and_30_percent_loss() {
    for (loss, seed) in [(0.0, 4), (0.1, 5), (0.3, 6)] {
        upload_verify(Firmware::ArduPilot, 25, loss, seed).await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_hundred_items_at_thirty_percent_loss_px4() {
    upload_verify(Firmware::Px4, 200, 0.3, 11).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_hundred_items_at_thirty_percent_loss_ardupilot() {
    upload_verify(Firmware::ArduPilot, 200, 0.3, 12).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn clear_leaves_nothing() {
    let sim = start_sim(Firmware::ArduPilot, FaultConfig::default(), None).await;
    let mut link = connect(&sim.address, None, 10).await.unwrap();
    link.upload(&mission(Firmware::ArduPilot, 5), &mut |_, _| {})
        .await
        .unwrap();
    link.clear().await.unwrap();
    let back = link.download(&mut |_, _| {}).await.unwrap();
    assert!(back.items.is_empty());
    drop(link);
    assert!(sim.finish().await.items.is_empty());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn signed_link_works_with_the_right_key() {
    let key = SigningKey::from_passphrase("correct horse battery staple");
    let sim = start_sim(Firmware::Px4, FaultConfig::default(), Some(&key)).await;
    let mut link = connect(&sim.address, Some(key), 10)
        .await
        .expect("signed heartbeat");
    let m = mission(Firmware::Px4, 6);
    let r = link.upload(&m, &mut |_, _| {}).await.unwrap();
    assert!(r.verify.verified());
    drop(link);
    assert_eq!(sim.finish().await.items.len(), m.items.len());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn with_signing_on_unsigned_answers_are_ignored() {
    // The vehicle does not sign: its heartbeats must not count.
    let sim = start_sim(Firmware::Px4, FaultConfig::default(), None).await;
    let key = SigningKey::from_passphrase("secret");
    let e = connect(&sim.address, Some(key), 2)
        .await
        .err()
        .expect("no heartbeat");
    assert!(matches!(e, LinkError::NoHeartbeat { .. }), "{e}");
    sim.finish().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn wrong_key_is_no_heartbeat() {
    let sim = start_sim(
        Firmware::ArduPilot,
        FaultConfig::default(),
        Some(&SigningKey::from_passphrase("one")),
    )
    .await;
    let e = connect(&sim.address, Some(SigningKey::from_passphrase("two")), 2)
        .await
        .err()
        .expect("no heartbeat");
    assert!(matches!(e, LinkError::NoHeartbeat { .. }), "{e}");
    sim.finish().await;
}

/// Like PX4 SITL: the vehicle sends to the ground station's port and we listen
/// (`udpin`), replying to whoever sent last once its heartbeat arrived.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn udpin_listening_for_a_vehicle_that_sends_first() {
    use mavlink::AsyncConnectable;
    let sock = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let port = sock.local_addr().unwrap().port();
    let mut conn = mavlink::UdpConfig::from_socket(sock, mavlink::UdpMode::Udpin)
        .unwrap()
        .connect_async::<mavlink::dialects::ardupilotmega::MavMessage>()
        .await
        .unwrap();
    configure(&mut conn, None);

    let vehicle_side: LinkAddress = format!("udpout:127.0.0.1:{port}").parse().unwrap();
    let (vconn, _) = run::open_listener(&vehicle_side, None).await.unwrap();
    let (stop, rx) = oneshot::channel::<()>();
    let done = tokio::spawn(run::serve(
        vconn,
        VehicleConfig::new(Firmware::Px4),
        FaultConfig::default(),
        Vec::new(),
        async {
            let _ = rx.await;
        },
    ));
    let mut o = LinkOptions::new(format!("udpin:127.0.0.1:{port}").parse().unwrap());
    o.timing = fast_timing();
    let m = mission(Firmware::Px4, 8);
    let r = tokio::time::timeout(Duration::from_secs(60), async {
        let mut link = Link::over(conn, &o).await.expect("vehicle heard");
        link.upload(&m, &mut |_, _| {}).await.expect("upload")
    })
    .await
    .expect("bounded");
    assert!(r.verify.verified(), "{}", r.verify.describe());
    let _ = stop.send(());
    let held = done.await.unwrap();
    assert_eq!(held.items.len(), m.items.len());
}

/// ArduPlane keeps NAV_WAYPOINT param2/param3 but drops param1; ArduCopter the other
/// way round. Both verify, with the dropped params reported as normalized.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn copter_and_plane_normalizations_verify() {
    for (vehicle_type, dropped) in [
        (mav_type::QUADROTOR, vec!["param2", "param3"]),
        (mav_type::FIXED_WING, vec!["param1"]),
    ] {
        let mut cfg = VehicleConfig::new(Firmware::ArduPilot);
        cfg.vehicle_type = vehicle_type;
        let sim = start_sim_as(cfg, FaultConfig::default(), None).await;
        let mut m = Mission::new(Firmware::ArduPilot, vehicle_type);
        m.home = Some(Home::new(47.0, 8.0, 400.0));
        m.items.push(MissionItem::nav(
            cmd::NAV_WAYPOINT,
            47.001,
            8.001,
            50.0,
            AltFrame::Relative,
            [3.0, 10.0, 5.0, 0.0],
        ));
        let mut link = connect(&sim.address, None, 10).await.unwrap();
        assert_eq!(link.vehicle().vehicle_type, vehicle_type);
        let r = link.upload(&m, &mut |_, _| {}).await.unwrap();
        assert!(r.verify.verified(), "{}", r.verify.describe());
        let fields: Vec<&str> = r
            .verify
            .normalized
            .iter()
            .map(|n| n.field.as_str())
            .collect();
        assert_eq!(fields, dropped);
        drop(link);
        sim.finish().await;
    }
}

/// Two vehicles heard on one udpin port: without --target-system that is an error
/// naming both; with it, the chosen one is the target.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn several_vehicles_need_a_target_system() {
    use mavlink::AsyncConnectable;
    async fn listener() -> (mavplan::link::driver::Connection, u16) {
        let sock = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
        let port = sock.local_addr().unwrap().port();
        let mut conn = mavlink::UdpConfig::from_socket(sock, mavlink::UdpMode::Udpin)
            .unwrap()
            .connect_async::<mavlink::dialects::ardupilotmega::MavMessage>()
            .await
            .unwrap();
        configure(&mut conn, None);
        (conn, port)
    }
    for target in [None, Some(7u8)] {
        let (conn, port) = listener().await;
        let mut stops = Vec::new();
        for system in [3u8, 7u8] {
            let to: LinkAddress = format!("udpout:127.0.0.1:{port}").parse().unwrap();
            let (vconn, _) = run::open_listener(&to, None).await.unwrap();
            let mut cfg = VehicleConfig::new(Firmware::ArduPilot);
            cfg.me.system = system;
            let (stop, rx) = oneshot::channel::<()>();
            stops.push(stop);
            tokio::spawn(run::serve(
                vconn,
                cfg,
                FaultConfig::default(),
                Vec::new(),
                async {
                    let _ = rx.await;
                },
            ));
        }
        let mut o = LinkOptions::new(format!("udpin:127.0.0.1:{port}").parse().unwrap());
        o.target_system = target;
        let r = tokio::time::timeout(Duration::from_secs(30), Link::over(conn, &o))
            .await
            .expect("bounded");
        match target {
            None => {
                let e = r.err().expect("several vehicles is an error");
                assert!(e.to_string().contains("[3, 7]"), "{e}");
                assert!(e.to_string().contains("--target-system"), "{e}");
            }
            Some(s) => assert_eq!(r.expect("chosen vehicle").vehicle().peer.system, s),
        }
        for s in stops {
            let _ = s.send(());
        }
    }
}

/// A library caller uploading a PX4-numbered mission to an ArduPilot vehicle gets
/// its DO_JUMP renumbered by `Link::upload` itself. PX4 numbering: takeoff 0,
/// waypoints 1..=3, DO_JUMP 4 back to waypoint 1. ArduPilot puts home at seq 0, so
/// that waypoint is seq 2 and the jump is seq 5.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn library_upload_renumbers_do_jump_for_an_ardupilot_vehicle() {
    let sim = start_sim(Firmware::ArduPilot, FaultConfig::default(), None).await;
    let mut m = mission(Firmware::Px4, 4);
    m.items.push(MissionItem::command_only(
        cmd::DO_JUMP,
        [1.0, 2.0, 0.0, 0.0],
    ));
    let mut link = connect(&sim.address, None, 10).await.unwrap();
    assert_eq!(link.vehicle().firmware, Firmware::ArduPilot);
    let r = link.upload(&m, &mut |_, _| {}).await.unwrap();
    assert!(r.verify.verified(), "{}", r.verify.describe());
    drop(link);
    let held = sim.finish().await.items;
    assert_eq!(held.len(), 6);
    assert_eq!(held[5].command, cmd::DO_JUMP);
    assert_eq!(held[5].params[0], 2.0);
    assert_eq!(held[2].lat_e7, m.items[1].lat_e7);
}

/// Dropping an upload's future cancels the transfer on the vehicle (MISSION_ACK
/// OPERATION_CANCELLED), so it stops asking for items long before its own 8 s
/// give-up, and the link still works afterwards.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn dropping_an_upload_cancels_it_and_the_link_goes_on() {
    let sim = start_sim(Firmware::Px4, FaultConfig::default(), None).await;
    let mut link = connect(&sim.address, None, 10).await.unwrap();
    let big = mission(Firmware::Px4, 300);
    // Give up on the upload (drop its future) once item 5 was asked for.
    let (tx, asked) = oneshot::channel::<()>();
    let mut tx = Some(tx);
    let mut on_progress = |done: usize, _| {
        if done >= 5
            && let Some(t) = tx.take()
        {
            let _ = t.send(());
        }
    };
    tokio::select! {
        r = link.upload(&big, &mut on_progress) => panic!("300 items uploaded at once: {r:?}"),
        _ = asked => {}
    }
    let small = mission(Firmware::Px4, 5);
    let r = link.upload(&small, &mut |_, _| {}).await.unwrap();
    assert!(r.verify.verified(), "{}", r.verify.describe());
    drop(link);
    assert_eq!(sim.finish().await.items.len(), small.items.len());
}
