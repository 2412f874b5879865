use std::sync::{Arc, RwLock};
use std::time::Duration;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde_json::Value;
use tokio::sync::broadcast;
use tokio_util::sync::CancellationToken;

use super::subscription::{Frame, SubscribeError, Subscription, decimation};
use super::*;
use crate::pipeline::{ContactState, Quality};

fn estimate(finger: usize, seq: u64) -> Arc<Estimate> {
    Arc::new(Estimate {
        t: 1_700_000_000.0 + seq as f64 * 1e-3,
        seq,
        finger,
        sync: (seq % 65536) as u16,
        joints: vec![[0.0, 0.01 * finger as f64, 0.0], [0.0, 0.0, 0.0]],
        volts: vec![1.0, 2.0, 3.0, 4.0],
        contact: ContactState::None,
        contact_point: None,
        force: None,
        force_magnitude: None,
        unobservable: None,
        quality: Quality::default(),
        age_s: 0.0,
        hand_pose: Isometry3::identity(),
        counts: [1, 2, 3, u16::MAX],
        repeat: false,
    })
}

struct Rig {
    hub: Hub,
    est: broadcast::Sender<Arc<Estimate>>,
    _jobs: broadcast::Sender<crate::jobs::JobEvent>,
    stop: CancellationToken,
}

fn rig() -> Rig {
    let (est, rx) = broadcast::channel(16384);
    let (jobs, jrx) = broadcast::channel(16);
    let stop = CancellationToken::new();
    let model = Arc::new(RwLock::new(HandModel::default_sdm()));
    let hub = Hub::spawn(rx, jrx, None, model, 1000.0, stop.clone());
    Rig {
        hub,
        est,
        _jobs: jobs,
        stop,
    }
}

/// Every message of a frame, whether one object or an array.
fn messages(frame: &str) -> Vec<Value> {
    match serde_json::from_str::<Value>(frame).expect("a frame is JSON") {
        Value::Array(a) => a,
        v => vec![v],
    }
}

async fn collect(sub: &mut Subscription, want: usize) -> Vec<Value> {
    let mut out = Vec::new();
    while out.len() < want {
        let mut f = Frame::default();
        let got = tokio::time::timeout(Duration::from_secs(5), sub.next(&mut f, 1 << 20))
            .await
            .expect("messages arrive");
        assert!(got);
        out.extend(messages(&f.take()));
    }
    out
}

#[tokio::test]
async fn envelope_carries_the_payload_rendered_once() {
    let p = Published::render(
        Topic::Joints,
        Some(2),
        7,
        1.5,
        &serde_json::json!({"a": [1, 2]}),
    )
    .unwrap();
    let v: Value = serde_json::from_str(p.envelope()).unwrap();
    assert_eq!(
        v,
        serde_json::json!({"topic": "joints", "finger": 2, "seq": 7, "t": 1.5, "data": {"a": [1, 2]}})
    );
    assert_eq!(p.data(), r#"{"a":[1,2]}"#);
    let r: Value = serde_json::from_str(&p.renumbered(3)).unwrap();
    assert_eq!(r["seq"], 3);
    assert_eq!(r["data"], v["data"]);
    // Hand-wide topics have no finger.
    let s = Published::render(Topic::Status, None, 0, 2.0, &1).unwrap();
    let v: Value = serde_json::from_str(s.envelope()).unwrap();
    assert!(v.get("finger").is_none());
}

#[test]
fn decimation_factor_by_hand() {
    assert_eq!(decimation(None, 1000.0), Ok(1));
    assert_eq!(decimation(Some(1000.0), 1000.0), Ok(1));
    assert_eq!(decimation(Some(100.0), 1000.0), Ok(10));
    assert_eq!(decimation(Some(30.0), 1000.0), Ok(33));
    assert_eq!(decimation(Some(0.2), 1000.0), Ok(1000));
    assert!(decimation(Some(0.0), 1000.0).is_err());
    assert!(decimation(Some(2000.0), 1000.0).is_err());
    assert!(decimation(Some(f64::NAN), 1000.0).is_err());
}

#[tokio::test]
async fn subscription_filters_topics_and_fingers() {
    let r = rig();
    let mut sub = Subscription::new(r.hub.clone());
    let s = sub.subscribe(&[Topic::Joints], Some(&[1]), None).unwrap();
    assert_eq!(s.fingers, vec![1]);
    assert_eq!(s.rate_hz, 1000.0);
    tokio::time::sleep(Duration::from_millis(20)).await;
    for seq in 0..5 {
        for f in 0..4 {
            r.est.send(estimate(f, seq)).unwrap();
        }
    }
    let got = collect(&mut sub, 5).await;
    assert_eq!(got.len(), 5);
    for (i, m) in got.iter().enumerate() {
        assert_eq!(m["topic"], "joints");
        assert_eq!(m["finger"], 1);
        assert_eq!(m["seq"], i as u64);
        assert_eq!(m["data"]["joints"][0][1], 0.01);
        assert_eq!(m["data"]["sync"], i as u64);
    }
    r.stop.cancel();
}

#[tokio::test]
async fn decimated_stream_is_consecutive() {
    let r = rig();
    let mut sub = Subscription::new(r.hub.clone());
    let s = sub
        .subscribe(&[Topic::Estimate], Some(&[0]), Some(100.0))
        .unwrap();
    assert_eq!(s.rate_hz, 100.0);
    tokio::time::sleep(Duration::from_millis(20)).await;
    for seq in 0..50 {
        r.est.send(estimate(0, seq)).unwrap();
    }
    let got = collect(&mut sub, 5).await;
    let seqs: Vec<u64> = got.iter().map(|m| m["seq"].as_u64().unwrap()).collect();
    assert_eq!(seqs, vec![0, 1, 2, 3, 4]);
    // The 10th, 20th, … sample: their own sequence numbers are in the data.
    let src: Vec<u64> = got
        .iter()
        .map(|m| m["data"]["seq"].as_u64().unwrap())
        .collect();
    assert_eq!(src, vec![0, 10, 20, 30, 40]);
    r.stop.cancel();
}

#[tokio::test]
async fn unwatched_topics_are_not_rendered() {
    let r = rig();
    let mut sub = Subscription::new(r.hub.clone());
    sub.subscribe(&[Topic::Raw], None, None).unwrap();
    assert!(r.hub.wanted(Topic::Raw));
    assert!(!r.hub.wanted(Topic::Estimate));
    tokio::time::sleep(Duration::from_millis(20)).await;
    r.est.send(estimate(3, 0)).unwrap();
    let got = collect(&mut sub, 1).await;
    assert_eq!(got[0]["topic"], "raw");
    assert_eq!(
        got[0]["data"]["counts"],
        serde_json::json!([1, 2, 3, 65535])
    );
    // One message rendered: raw for the one estimate, nothing else.
    assert_eq!(r.hub.counters().messages.load(Ordering::Relaxed), 1);
    sub.unsubscribe(&[]);
    assert!(!r.hub.wanted(Topic::Raw));
    assert!(sub.is_empty());
    r.stop.cancel();
}

#[tokio::test]
async fn a_client_that_falls_behind_is_told_what_it_missed() {
    let r = rig();
    let mut sub = Subscription::new(r.hub.clone());
    sub.subscribe(&[Topic::Joints], Some(&[0]), None).unwrap();
    tokio::time::sleep(Duration::from_millis(20)).await;
    r.est.send(estimate(0, 0)).unwrap();
    let first = collect(&mut sub, 1).await;
    assert_eq!(first[0]["seq"], 0);
    // Far more sample periods than the ring holds, one batch each (every
    // finger of a SYNC, then a yield: the test runtime has one thread, so
    // the hub takes just that period).
    let total = BATCH_CAPACITY as u64 + 500;
    for seq in 1..=total {
        for f in 0..4 {
            r.est.send(estimate(f, seq)).unwrap();
        }
        tokio::task::yield_now().await;
    }
    tokio::time::sleep(Duration::from_millis(100)).await;
    let mut got = Vec::new();
    loop {
        let mut f = Frame::default();
        let more =
            tokio::time::timeout(Duration::from_millis(200), sub.next(&mut f, 1 << 22)).await;
        if more.is_err() {
            break;
        }
        got.extend(messages(&f.take()));
    }
    let dropped: Vec<&Value> = got.iter().filter(|m| m["op"] == "dropped").collect();
    assert_eq!(dropped.len(), 1, "one notice");
    assert_eq!(dropped[0]["topic"], "joints");
    assert_eq!(dropped[0]["finger"], 0);
    let data: Vec<u64> = got
        .iter()
        .filter(|m| m.get("op").is_none())
        .map(|m| m["seq"].as_u64().unwrap())
        .collect();
    // The notice counts exactly the gap, and the newest data arrived.
    let gap = data[0] - 1;
    assert_eq!(dropped[0]["count"].as_u64().unwrap(), gap);
    assert_eq!(*data.last().unwrap(), total);
    assert!(data.windows(2).all(|w| w[1] == w[0] + 1));
    assert_eq!(r.hub.counters().dropped.load(Ordering::Relaxed), gap);
    r.stop.cancel();
}

#[tokio::test]
async fn refuses_bad_subscriptions() {
    let r = rig();
    let mut sub = Subscription::new(r.hub.clone());
    assert_eq!(
        sub.subscribe(&[Topic::Joints], Some(&[4]), None),
        Err(SubscribeError::NoSuchFinger {
            finger: 4,
            fingers: 4
        })
    );
    assert_eq!(
        sub.subscribe(&[], None, None),
        Err(SubscribeError::NoTopics)
    );
    assert!(sub.subscribe(&[Topic::Joints], None, Some(-1.0)).is_err());
    assert!(!r.hub.wanted(Topic::Joints));
    r.stop.cancel();
}

#[test]
fn frame_is_one_message_or_an_array() {
    use super::subscription::Outbox;
    let mut f = Frame::default();
    assert!(f.is_empty());
    f.push(r#"{"a":1}"#);
    assert_eq!(f.take(), r#"{"a":1}"#);
    f.push(r#"{"a":1}"#);
    f.push(r#"{"b":2}"#);
    assert_eq!(f.count(), 2);
    assert_eq!(f.take(), r#"[{"a":1},{"b":2}]"#);
    assert!(f.is_empty());
}

#[test]
fn transforms_chain_reaches_the_link_frames() {
    // Hand translated and turned; the chain composed back must give the
    // kinematics' own link frames (a second path through the same chain).
    let model = HandModel::default_sdm();
    let hand = Isometry3::from_parts(
        Translation3::new(0.1, -0.2, 0.3),
        UnitQuaternion::from_scaled_axis(Vector3::new(0.0, 0.0, 0.5)),
    );
    let mut e = (*estimate(1, 0)).clone();
    e.hand_pose = hand;
    e.joints = vec![[0.0, 0.2, 0.05], [0.0, 0.3, 0.0]];
    let v = transforms::frame_transforms(&model, &e);
    let tf = v["transforms"].as_array().unwrap();
    // world → hand, then three per link, named as the URDF's frames.
    assert_eq!(tf.len(), 1 + 3 * 2);
    let pairs: Vec<(&str, &str)> = tf
        .iter()
        .map(|t| {
            (
                t["parent_frame_id"].as_str().unwrap(),
                t["child_frame_id"].as_str().unwrap(),
            )
        })
        .collect();
    assert_eq!(
        pairs,
        [
            ("world", "hand"),
            ("hand", "f1_proximal_x_link"),
            ("f1_proximal_x_link", "f1_proximal_y_link"),
            ("f1_proximal_y_link", "f1_proximal"),
            ("f1_proximal", "f1_distal_x_link"),
            ("f1_distal_x_link", "f1_distal_y_link"),
            ("f1_distal_y_link", "f1_distal"),
        ]
    );
    let iso = |t: &Value| {
        let p = &t["translation"];
        let q = &t["rotation"];
        Isometry3::from_parts(
            Translation3::new(
                p["x"].as_f64().unwrap(),
                p["y"].as_f64().unwrap(),
                p["z"].as_f64().unwrap(),
            ),
            UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                q["w"].as_f64().unwrap(),
                q["x"].as_f64().unwrap(),
                q["y"].as_f64().unwrap(),
                q["z"].as_f64().unwrap(),
            )),
        )
    };
    let world_t_link1 = tf.iter().map(iso).fold(Isometry3::identity(), |a, b| a * b);
    let world_t_link0 = tf[..4]
        .iter()
        .map(iso)
        .fold(Isometry3::identity(), |a, b| a * b);
    let joints: Vec<Vector3<f64>> = e.joints.iter().map(|j| Vector3::from(*j)).collect();
    let pose = crate::estimation::kinematics::forward(&model.fingers[1], &hand, &joints).unwrap();
    for (got, want) in [
        (world_t_link0, pose.links[0].world_t_link),
        (world_t_link1, pose.links[1].world_t_link),
    ] {
        assert!((got.translation.vector - want.translation.vector).norm() < 1e-12);
        assert!(got.rotation.angle_to(&want.rotation) < 1e-12);
    }
    assert_eq!(
        tf[0]["timestamp"],
        serde_json::json!({"sec": 1_700_000_000u64, "nsec": 0})
    );
}

#[test]
fn sync_group_done_by_hand() {
    let e = |finger, sync| estimate(finger, sync);
    assert!(!sync_group_done(&[], 4));
    assert!(!sync_group_done(&[e(0, 5)], 4));
    assert!(!sync_group_done(&[e(0, 5), e(2, 5), e(3, 5)], 4));
    assert!(sync_group_done(&[e(0, 5), e(2, 5), e(3, 5), e(1, 5)], 4));
    // The same finger twice is not two fingers.
    assert!(!sync_group_done(&[e(1, 5), e(1, 5)], 2));
    // A later SYNC ends the period even with a finger missing.
    assert!(sync_group_done(&[e(0, 5), e(1, 5), e(0, 6)], 4));
    assert!(sync_group_done(&[e(0, 5)], 1));
}

/// The fingers of one SYNC arrive one by one (here 1 ms apart on the
/// paused clock, within GROUP_WAIT of each other): they leave the hub as
/// one batch, so each client is woken and written to once per period.
#[tokio::test(start_paused = true)]
async fn one_sample_period_goes_out_as_one_batch() {
    let r = rig();
    let _interest = r.hub.interest(Topic::Joints);
    let mut ring = r.hub.subscribe();
    let gap = Duration::from_millis(1);
    let batch_of = |b: &Batch| -> Vec<(usize, u64)> {
        b.iter()
            .map(|p| {
                let v: Value = serde_json::from_str(p.envelope()).unwrap();
                (
                    v["finger"].as_u64().unwrap() as usize,
                    v["seq"].as_u64().unwrap(),
                )
            })
            .collect()
    };
    for f in 0..4 {
        r.est.send(estimate(f, 10)).unwrap();
        tokio::time::sleep(gap).await;
    }
    let b = ring.recv().await.unwrap();
    assert_eq!(batch_of(&b), [(0, 10), (1, 10), (2, 10), (3, 10)]);

    // Finger 3 is silent: the next SYNC's first estimate closes the period.
    for f in 0..3 {
        r.est.send(estimate(f, 11)).unwrap();
        tokio::time::sleep(gap).await;
    }
    r.est.send(estimate(0, 12)).unwrap();
    let b = ring.recv().await.unwrap();
    assert_eq!(batch_of(&b), [(0, 11), (1, 11), (2, 11), (0, 12)]);

    // The hand stops after one finger: it goes out after GROUP_WAIT.
    let sent = tokio::time::Instant::now();
    r.est.send(estimate(1, 13)).unwrap();
    let b = ring.recv().await.unwrap();
    assert_eq!(batch_of(&b), [(1, 13)]);
    let waited = sent.elapsed();
    assert!(
        waited >= GROUP_WAIT && waited < GROUP_WAIT * 3,
        "{waited:?}"
    );
    r.stop.cancel();
}
