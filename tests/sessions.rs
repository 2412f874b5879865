//! Sessions that replay exactly, on the whole daemon with its simulated hand:
//! an MCAP recording made over the API during a trace job, and one during a
//! localize job, recomputed offline by `handd replay` to the recorded
//! estimates, every field of every sample, world contact points included;
//! and the negative control, the same session with each of the arm's poses
//! taken one sample late, which must not replay to them.
//!
//! The comparison here is the test's own: the replay's output lines
//! against the estimate messages read from the file with the `mcap` crate.

mod common;

use std::collections::HashMap;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use handd::session::Event;
use handd::session::replay::{TOPIC, decode, encode};
use serde_json::{Value, json};

use common::{Daemon, TempDir, bin, calibrate_finger_0, get, post, run_job};

/// Records a session while `job` runs; answers the file.
async fn record_during(c: &reqwest::Client, d: &Daemon, job: Value) -> (Value, Vec<u8>) {
    let (s, rec) = post(c, &d.url("/v1/recordings"), Some(json!({"kind": "mcap"}))).await;
    assert_eq!(s, 201, "{rec}");
    let id = rec["id"].as_i64().expect("an id");
    // A little of the hand at rest first.
    tokio::time::sleep(Duration::from_millis(300)).await;
    let job = run_job(c, d, job, 120).await;
    let (s, rec) = post(c, &d.url(&format!("/v1/recordings/{id}/stop")), None).await;
    assert_eq!(s, 200, "{rec}");
    assert_eq!(rec["status"], "finished", "{rec}");
    assert_eq!(rec["lost"], 0, "{rec}");
    let r = c
        .get(d.url(&format!("/v1/recordings/{id}/file")))
        .send()
        .await
        .expect("GET file");
    assert_eq!(r.status().as_u16(), 200);
    (job, r.bytes().await.expect("the file").to_vec())
}

/// The estimates the file holds, by finger and seq, as the bytes written.
fn recorded(file: &[u8]) -> HashMap<(u64, u64), Vec<u8>> {
    let mut out = HashMap::new();
    for m in mcap::MessageStream::new(file).expect("the MCAP reads") {
        let m = m.expect("a message");
        if !m.channel.topic.ends_with("/estimate") {
            continue;
        }
        let v: Value = serde_json::from_slice(&m.data).expect("JSON");
        let key = (v["finger"].as_u64().unwrap(), v["seq"].as_u64().unwrap());
        assert!(
            out.insert(key, m.data.into_owned()).is_none(),
            "{key:?} twice"
        );
    }
    out
}

/// Runs `handd replay FILE --out OUT --check --json`; answers its output
/// lines and summary.
fn replay_cli(dir: &Path, name: &str, file: &[u8]) -> (Vec<Vec<u8>>, Value, bool) {
    let input = dir.join(format!("{name}.mcap"));
    let out = dir.join(format!("{name}.jsonl"));
    std::fs::write(&input, file).expect("written");
    let o = Command::new(bin("handd", env!("CARGO_BIN_EXE_handd")))
        .arg("replay")
        .arg(&input)
        .arg("--out")
        .arg(&out)
        .args(["--check", "--json"])
        .output()
        .expect("handd replay runs");
    let stderr = String::from_utf8_lossy(&o.stderr);
    let summary: Value = stderr
        .lines()
        .find_map(|l| serde_json::from_str(l).ok())
        .unwrap_or_else(|| panic!("no summary in {stderr}"));
    let lines = std::fs::read(&out)
        .expect("the output")
        .split(|b| *b == b'\n')
        .filter(|l| !l.is_empty())
        .map(<[u8]>::to_vec)
        .collect();
    (lines, summary, o.status.success())
}

/// Checks a session replays to its recording, exactly; answers how many
/// estimates had a world contact point.
fn check_exact(dir: &Path, name: &str, file: &[u8]) -> usize {
    let want = recorded(file);
    let started = Instant::now();
    let (lines, summary, ok) = replay_cli(dir, name, file);
    let elapsed = started.elapsed().as_secs_f64();
    assert!(ok, "handd replay --check failed: {summary}");
    assert!(want.len() > 1000, "{} estimates recorded", want.len());
    let mut seen = HashMap::new();
    let mut with_point = 0;
    for l in &lines {
        let v: Value = serde_json::from_slice(l).expect("a JSON line");
        let key = (v["finger"].as_u64().unwrap(), v["seq"].as_u64().unwrap());
        let r = want
            .get(&key)
            .unwrap_or_else(|| panic!("{key:?} was not recorded"));
        assert!(
            r == l,
            "{key:?}:\n recorded {}\n replayed {}",
            String::from_utf8_lossy(r),
            String::from_utf8_lossy(l)
        );
        if v["contact_point"]["point_world"].is_array() && v["contact"] == "contact" {
            with_point += 1;
        }
        seen.insert(key, ());
    }
    assert_eq!(seen.len(), want.len(), "every recorded estimate recomputed");
    let span = summary["span_s"].as_f64().unwrap();
    eprintln!(
        "{name}: {} estimates, {} in contact with a world point, identical; {span:.1} s of \
         session replayed in {elapsed:.2} s with the process start ({:.0}x real time)",
        lines.len(),
        with_point,
        span / elapsed
    );
    with_point
}

/// The same file with each of the arm's poses applied one event of a
/// sample later: the arm's pose reaches the pipeline a sample late.
fn poses_one_sample_late(file: &[u8]) -> Vec<u8> {
    let mut events: Vec<Event> = Vec::new();
    for m in mcap::MessageStream::new(file).expect("the MCAP reads") {
        let m = m.expect("a message");
        if m.channel.topic == TOPIC {
            events.push(decode(&m.data).expect("an event"));
        }
    }
    let mut shifted = Vec::with_capacity(events.len());
    let mut held: Vec<Event> = Vec::new();
    let mut moved = 0;
    for e in events {
        match e {
            Event::ArmPose { .. } => {
                held.push(e);
                moved += 1;
            }
            Event::Sample { .. } => {
                shifted.push(e);
                shifted.append(&mut held);
            }
            e => shifted.push(e),
        }
    }
    assert!(moved > 100, "{moved} arm poses");
    let mut out = std::io::Cursor::new(Vec::new());
    {
        let mut w = mcap::WriteOptions::new()
            .compression(None)
            .create(&mut out)
            .expect("a writer");
        let mut channels = HashMap::new();
        let mut buf = Vec::new();
        let mut session = None;
        for m in mcap::MessageStream::new(file).expect("the MCAP reads") {
            let m = m.expect("a message");
            if m.channel.topic == TOPIC {
                session.get_or_insert(m.channel.clone());
                continue;
            }
            let id = *channels.entry(m.channel.id).or_insert_with(|| {
                w.add_channel(
                    0,
                    &m.channel.topic,
                    &m.channel.message_encoding,
                    &Default::default(),
                )
                .expect("a channel")
            });
            let header = mcap::records::MessageHeader {
                channel_id: id,
                sequence: m.sequence,
                log_time: m.log_time,
                publish_time: m.publish_time,
            };
            w.write_to_known_channel(&header, &m.data).expect("written");
        }
        let session = session.expect("a session channel");
        let id = w
            .add_channel(
                0,
                &session.topic,
                &session.message_encoding,
                &Default::default(),
            )
            .expect("a channel");
        for (k, e) in shifted.iter().enumerate() {
            encode(e, &mut buf).expect("encoded");
            let header = mcap::records::MessageHeader {
                channel_id: id,
                sequence: k as u32,
                log_time: 0,
                publish_time: 0,
            };
            w.write_to_known_channel(&header, &buf).expect("written");
        }
        w.finish().expect("finished");
    }
    out.into_inner()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sessions_of_a_trace_and_a_localize_job_replay_to_their_estimates() {
    let dir = TempDir::new("sessions");
    calibrate_finger_0(&dir.0);
    let c = reqwest::Client::builder()
        .timeout(Duration::from_secs(30))
        .build()
        .expect("a client");

    // A trace of the default scene's cylinder.
    let d = Daemon::start(&dir.0, &[]);
    let (s, hand) = post(&c, &d.url("/v1/hand/enable"), None).await;
    assert_eq!(s, 200, "{hand}");
    let (job, trace) = record_during(
        &c,
        &d,
        json!({"kind": "trace", "finger": 0, "passes": 1,
               "target": {"kind": "cylinder", "center": [0.30, 0.0, 0.10], "axis": [0, 0, 1], "radius": 0.0635}}),
    )
    .await;
    assert_eq!(job["status"], "succeeded", "{job}");
    let (_, hand) = get(&c, &d.url("/v1/hand")).await;
    assert!(hand["fingers"][0]["calibrations"][1].is_i64(), "{hand}");
    drop(d);
    let touched = check_exact(&dir.0, "trace", &trace);
    assert!(touched > 200, "{touched} estimates in contact");

    // The negative control: the arm's poses a sample late.
    let late = poses_one_sample_late(&trace);
    let summary = handd::session::replay::replay(&late, |_, _| Ok(()), |_, _| {})
        .expect("the shifted session replays");
    eprintln!(
        "poses one sample late: {} of {} estimates differ",
        summary.differing, summary.estimates
    );
    assert!(!summary.exact(), "{summary:?}");
    assert!(summary.differing >= 100, "{summary:?}");

    // Served as a read-only daemon, the session ends on the recorded last
    // estimates.
    let served = TempDir::new("sessions-served");
    let file = served.0.join("trace.mcap");
    std::fs::write(&file, &trace).expect("written");
    let d = Daemon::start(
        &served.0,
        &["--replay", file.to_str().expect("UTF-8"), "--replay-fast"],
    );
    let until = Instant::now() + Duration::from_secs(60);
    loop {
        let (s, h) = get(&c, &d.url("/v1/hand")).await;
        assert_eq!(s, 200);
        if h["bus"]["ended"] == true {
            break;
        }
        assert!(
            Instant::now() < until,
            "the served session did not end: {h}"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let (_, latest) = get(&c, &d.url("/v1/estimates/latest")).await;
    let want = recorded(&trace);
    for finger in 0..4u64 {
        let last = want
            .iter()
            .filter(|((f, _), _)| *f == finger)
            .max_by_key(|((_, seq), _)| *seq)
            .map(|(_, bytes)| serde_json::from_slice::<Value>(bytes).unwrap())
            .expect("recorded estimates");
        // Every field but the age, which `latest` gives as of now (the
        // session is in the past).
        let mut served = latest["estimates"][finger as usize].clone();
        let mut last = last;
        assert!(
            served["age_s"].as_f64().is_some_and(|a| a >= 0.0),
            "{served}"
        );
        served["age_s"] = Value::Null;
        last["age_s"] = Value::Null;
        assert_eq!(served, last, "finger {finger}");
    }
    let (s, v) = post(&c, &d.url("/v1/hand/enable"), None).await;
    assert_eq!(s, 409, "a served session is read-only: {v}");
    drop(d);

    // A localize job on the pin.
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/pin.toml");
    let d = Daemon::start(&dir.0, &["--scene", scene]);
    post(&c, &d.url("/v1/hand/enable"), None).await;
    let (job, localize) = record_during(
        &c,
        &d,
        json!({"kind": "localize", "finger": 0,
               "approach": {"point": [0.181, 0.105, 0.074], "direction": [-0.5, 0.0, -0.866]}}),
    )
    .await;
    assert_eq!(job["status"], "succeeded", "{job}");
    drop(d);
    let touched = check_exact(&dir.0, "localize", &localize);
    assert!(touched > 100, "{touched} estimates in contact");
}
