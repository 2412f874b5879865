//! The `handd` command line as a user runs it.

mod common;

use std::io::Write;
use std::process::{Command, Stdio};

use common::TempDir;

fn handd() -> Command {
    Command::new(env!("CARGO_BIN_EXE_handd"))
}

fn run_with_stdin(args: &[&str], stdin: &str) -> std::process::Output {
    let mut child = handd()
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(stdin.as_bytes())
        .unwrap();
    child.wait_with_output().unwrap()
}

#[test]
fn model_check_names_the_bad_field() {
    let dir = TempDir::new("cli");
    let path = dir.0.join("bad.json");
    let text = include_str!("../api/default-model.json").replacen("0.05", "-0.05", 1);
    std::fs::write(&path, text).unwrap();
    let out = handd()
        .args(["model", "check", path.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("fingers[0].links[0].joint.stiffness"),
        "stderr: {err}"
    );
}

#[test]
fn model_default_toml_round_trips_through_check() {
    let out = handd()
        .args(["model", "default", "--format", "toml"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let dir = TempDir::new("cli-toml");
    let path = dir.0.join("m.toml");
    std::fs::write(&path, &out.stdout).unwrap();
    let check = handd()
        .args(["model", "check", path.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        check.status.success(),
        "{}",
        String::from_utf8_lossy(&check.stderr)
    );
}

#[test]
fn compute_force_from_stdin() {
    // Flexion −0.1 rad of the base joint (K_yy = 0.05): τ_y = −0.005 N·m.
    let out = run_with_stdin(
        &["compute", "force"],
        r#"{"finger":0,"joints":[[0,-0.1,0],[0,0,0]],
            "contact":{"link":"proximal","point":[0.05,0,-0.008]}}"#,
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!((v["torques"][0][1].as_f64().unwrap() + 0.005).abs() < 1e-12);
    assert!(v["unobservable"].is_array());
}

#[test]
fn compute_rejects_malformed_json_with_a_message() {
    let out = run_with_stdin(&["compute", "force"], r#"{"finger":"zero"}"#);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("finger"), "stderr: {err}");
}

fn handd_sim() -> Command {
    Command::new(env!("CARGO_BIN_EXE_handd-sim"))
}

#[test]
fn sim_scene_check_names_the_bad_field() {
    let dir = TempDir::new("sim-cli");
    let path = dir.0.join("bad.toml");
    let text = include_str!("../scenes/default.toml").replace("0.0635", "-0.0635");
    std::fs::write(&path, text).unwrap();
    let out = handd_sim()
        .args(["scene", path.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("objects[0].radius"), "stderr: {err}");
}

#[test]
fn sim_run_streams_one_row_per_finger_and_sample() {
    let out = handd_sim()
        .args(["run", "--seconds", "0.002"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "t,finger,c0,c1,c2,c3");
    assert_eq!(lines.len(), 1 + 2 * 4);
    // Four 16-bit counts near the 2.5 V quiescent point (32767 ± a few volts' worth).
    let counts: Vec<u32> = lines[1]
        .split(',')
        .skip(2)
        .map(|c| c.parse().unwrap())
        .collect();
    assert_eq!(counts.len(), 4);
    assert!(counts.iter().all(|&c| c > 1000 && c < 64535));
}

#[test]
fn sim_runs_a_hand_model_from_a_file_and_names_a_bad_one() {
    let model = concat!(env!("CARGO_MANIFEST_DIR"), "/models/paper-finger.toml");
    let out = handd_sim()
        .args(["--hand-model", model, "run", "--seconds", "0.002"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        String::from_utf8(out.stdout).unwrap().lines().count(),
        1 + 2 * 4
    );

    let dir = TempDir::new("sim-model");
    let bad = dir.0.join("bad.toml");
    let text = std::fs::read_to_string(model).unwrap().replacen(
        "stiffness = [[0.114",
        "stiffness = [[-0.114",
        1,
    );
    std::fs::write(&bad, text).unwrap();
    let out = handd_sim()
        .args([
            "--hand-model",
            bad.to_str().unwrap(),
            "experiment",
            "calibration",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("stiffness"), "stderr: {err}");
}
