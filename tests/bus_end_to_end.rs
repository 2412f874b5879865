//! The simulated hand on the in-process bus, driven on a paused tokio clock:
//! the host sees 1 kHz per finger with no gaps, and the hand stops its motor
//! when the host heartbeat stops.

use std::time::Duration;

use handd::bus::{Bus, BusError, InProcessBus};
use handd::estimation::model::HandModel;
use handd::hand::device::DeviceView;
use handd::hand::protocol::{
    ActuatorCommand, DeviceState as HandState, FaultCode, Message, decode, encode,
};
use handd::sim::firmware::Firmware;
use handd::sim::hand::{SimConfig, SimHand};
use handd::sim::node;
use handd::sim::scene::Scene;

fn firmware() -> Firmware {
    let scene = Scene {
        objects: Vec::new(),
        ..Scene::default_scene()
    };
    Firmware::new(
        SimHand::new(HandModel::default_sdm(), scene, SimConfig::default()),
        1,
    )
}

#[tokio::test(start_paused = true)]
async fn one_khz_per_finger_without_gaps() {
    let bus = InProcessBus::new();
    let mut host = bus.endpoint();
    let task = tokio::spawn(node::run(firmware(), bus.endpoint(), Some(2000)));
    let mut dev = DeviceView::new(4);
    let mut times = Vec::new();
    while times.len() < 8000 {
        match tokio::time::timeout(Duration::from_millis(100), host.recv()).await {
            Ok(Ok(rx)) => {
                if let Some(s) = dev.on_frame(&rx.frame, rx.t) {
                    times.push(s.t);
                }
            }
            Ok(Err(BusError::Lagged { missed })) => panic!("host lagged by {missed}"),
            Ok(Err(e)) => panic!("{e}"),
            Err(_) => break,
        }
    }
    task.await.unwrap().unwrap();
    assert_eq!(times.len(), 8000, "4 fingers × 2000 samples");
    assert_eq!(dev.gaps(), 0);
    for n in &dev.nodes {
        assert_eq!(n.frames, 2000);
        assert!((n.link_health - 1.0).abs() < 1e-12);
    }
    // 2000 samples over 2 s of bus time: 1 kHz.
    let span = times.last().unwrap() - times.first().unwrap();
    assert!((span - 1.999).abs() < 0.002, "{span}");
}

#[tokio::test(start_paused = true)]
async fn motor_stops_when_the_host_heartbeat_stops() {
    let bus = InProcessBus::new();
    let mut host = bus.endpoint();
    let task = tokio::spawn(node::run(firmware(), bus.endpoint(), Some(400)));
    let hb = encode(&Message::HostHeartbeat { counter: 0 });
    let enable = encode(&Message::ActuatorCommand(ActuatorCommand::current_from_a(
        0.3, true, 1,
    )));
    let mut last_hb = None;
    let mut enabled_seen = false;
    let mut fault_at = None;
    let mut t_now = 0.0;
    // Heartbeats every 20 ms until 0.2 s, then none.
    while fault_at.is_none() {
        if t_now < 0.2 && last_hb.is_none_or(|t: f64| t_now - t >= 0.02) {
            host.send(hb).await.unwrap();
            host.send(enable).await.unwrap();
            last_hb = Some(t_now);
        }
        let Ok(Ok(rx)) = tokio::time::timeout(Duration::from_millis(50), host.recv()).await else {
            break;
        };
        t_now = rx.t;
        match decode(&rx.frame) {
            Ok(Message::ActuatorStatus(s)) if s.state == HandState::Enabled => enabled_seen = true,
            Ok(Message::Fault {
                code: FaultCode::HostHeartbeatLost,
                ..
            }) => fault_at = Some(rx.t),
            _ => {}
        }
    }
    task.abort();
    assert!(enabled_seen, "the motor ran while heartbeats came");
    let stop = fault_at.expect("the hand reported the lost heartbeat");
    let last = last_hb.unwrap();
    assert!(
        stop - last <= 0.100,
        "stopped {:.3} s after the last heartbeat",
        stop - last
    );
    assert!(stop - last >= 0.060 - 0.002);
}
