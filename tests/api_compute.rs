//! The stateless `/v1/compute/*`: calibration, force, localize and trace,
//! each on data whose answer is known, and the bodies each refuses. Driven
//! through the router in process.

mod common;

use common::api::{
    Answer, Api, Checks, PAPER_FEATURES, calibration_body, force_body, localize_body, matrix_is_a,
    norm, refused_uploads, trace_body, vec3,
};
use serde_json::{Value, json};

const CALIBRATION: &str = "/v1/compute/calibration";
const FORCE: &str = "/v1/compute/force";
const LOCALIZE: &str = "/v1/compute/localize";
const TRACE: &str = "/v1/compute/trace";

/// `POST path` with `body`, expecting 200; the answer's JSON.
async fn ok(d: &Api, path: &str, body: &Value) -> Value {
    let a = d.post_json(path, body).await;
    assert_eq!(a.status, 200, "POST {path}: {}", a.body);
    a.json()
}

// --- POST /v1/compute/calibration ---

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn compute_calibration_recovers_the_generating_matrix_from_exact_data() {
    let d = Api::start("compute-calibration").await;
    let mut c = Checks::new();
    let a = d
        .post_json(CALIBRATION, &calibration_body([2.5, 2.5]))
        .await;
    if c.status("compute calibration", &a, 200) {
        let v = a.json();
        c.that(
            matrix_is_a(&v["matrix"], 1e-6),
            format!("recovers A: {}", v["matrix"]),
        );
        c.that(
            v["features"] == json!(PAPER_FEATURES),
            format!("paper features: {}", v["features"]),
        );
        c.that(
            v["n_samples"] == 400,
            format!("n_samples: {}", v["n_samples"]),
        );
        c.that(
            v["time_offset_s"] == 0.0,
            format!("no sync, no offset: {}", v["time_offset_s"]),
        );
        c.that(
            v["rest"] == json!([2.5, 2.5]),
            format!("rest as given: {}", v["rest"]),
        );
        c.that(
            v["per_axis"].as_array().is_some_and(|p| {
                p.len() == 3
                    && p.iter()
                        .all(|x| x["max_abs_error"].as_f64().is_some_and(|e| e < 1e-6))
            }),
            format!("exact data fit exactly: {}", v["per_axis"]),
        );
        c.that(
            matrix_is_a(&v["calibration"]["matrix"], 1e-6),
            "calibration.matrix is A",
        );
    }
    c.finish("compute_calibration_recovers_the_generating_matrix_from_exact_data");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn compute_calibration_takes_and_ignores_a_model() {
    let d = Api::start("compute-calibration-model").await;
    let model = d.get("/v1/model").await.json();
    let mut b = calibration_body([2.5, 2.5]);
    b["model"] = model;
    let a = d.post_json(CALIBRATION, &b).await;
    assert_eq!(
        a.status, 200,
        "compute calibration with a model: {}",
        a.body
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn compute_calibration_refuses_an_unknown_key_with_400() {
    let d = Api::start("compute-calibration-unknown").await;
    let model = d.get("/v1/model").await.json();
    let mut b = calibration_body([2.5, 2.5]);
    b["model"] = model;
    b["comment"] = json!("unknown");
    let a = d.post_json(CALIBRATION, &b).await;
    let problem = a.error_problem(400, "invalid_request");
    assert!(
        problem.is_none(),
        "compute calibration with an unknown key: {problem:?}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn compute_calibration_refuses_the_recordings_an_upload_is_refused_for() {
    let d = Api::start("compute-calibration-refused").await;
    let mut c = Checks::new();
    for (label, body, status, code) in refused_uploads() {
        if label.starts_with("missing finger")
            || label.starts_with("missing joint")
            || label.starts_with("finger")
            || label.starts_with("joint")
        {
            continue;
        }
        let mut body = body;
        if let Some(o) = body.as_object_mut() {
            o.remove("finger");
            o.remove("joint");
        }
        let a = d.post_json(CALIBRATION, &body).await;
        c.err(&format!("compute calibration {label}"), &a, status, code);
    }
    c.still_fine(&d).await;
    c.finish("compute_calibration_refuses_the_recordings_an_upload_is_refused_for");
}

/// The default features are built on the samples' sensors: none, or so
/// many that the fit would not fit in memory, is a 400 (not a panic or an
/// allocation the daemon dies of), and the daemon serves on.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn compute_calibration_refuses_no_sensors_and_too_many_with_400() {
    let d = Api::start("compute-calibration-sensors").await;
    let mut c = Checks::new();
    let truth: Vec<Value> = (0..50)
        .map(|k| json!({"t": k as f64 * 0.01, "angles": [0.001 * k as f64, 0.0, 0.0]}))
        .collect();
    for (label, v, features) in [
        ("no sensors", json!([]), json!("paper")),
        ("no sensors, cubic", json!([]), json!("cubic")),
        ("3000 sensors", json!(vec![0.5; 3000]), json!("paper")),
        ("30 sensors, cubic", json!(vec![0.5; 30]), json!("cubic")),
    ] {
        let samples: Vec<Value> = (0..50)
            .map(|k| json!({"t": k as f64 * 0.01, "v": v}))
            .collect();
        let body = json!({"samples": samples, "truth": truth, "features": features});
        let a = d.post_json(CALIBRATION, &body).await;
        c.err(
            &format!("compute calibration {label}"),
            &a,
            400,
            "invalid_request",
        );
    }
    c.still_fine(&d).await;
    c.finish("compute_calibration_refuses_no_sensors_and_too_many_with_400");
}

/// One sensor constant: the V1 columns vanish. Either refused as
/// unsolvable or answered with the rank it has (V0, V0², V0³).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn compute_calibration_with_a_dead_sensor_answers_rank_3_or_422_unsolvable() {
    let d = Api::start("compute-calibration-dead").await;
    let mut c = Checks::new();
    let mut one_dead = calibration_body([2.5, 2.5]);
    for s in one_dead["samples"].as_array_mut().into_iter().flatten() {
        s["v"][1] = json!(2.5);
    }
    let a = d.post_json(CALIBRATION, &one_dead).await;
    if a.status == 200 {
        let v = a.json();
        c.that(
            v["rank"] == 3,
            format!("one dead sensor: rank 3, got {}", v["rank"]),
        );
        c.that(
            v["condition_number"].is_null()
                || v["condition_number"].as_f64().is_some_and(|x| x > 1e6),
            format!(
                "one dead sensor: singular, condition {}",
                v["condition_number"]
            ),
        );
    } else {
        c.err("one dead sensor", &a, 422, "unsolvable");
    }
    c.finish("compute_calibration_with_a_dead_sensor_answers_rank_3_or_422_unsolvable");
}

// --- POST /v1/compute/force ---

fn force_of(v: &Value) -> Option<[f64; 3]> {
    vec3(&v["force"])
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn compute_force_is_zero_without_a_deflection() {
    let d = Api::start("force-at-rest").await;
    let f0 = force_of(&ok(&d, FORCE, &force_body(0.0)).await);
    assert!(
        f0.is_some_and(|f| norm(f) < 1e-9),
        "no deflection, no force: {f0:?}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn compute_force_is_not_zero_with_a_deflection() {
    let d = Api::start("force-deflected").await;
    let f1 = force_of(&ok(&d, FORCE, &force_body(1.0)).await);
    assert!(
        f1.is_some_and(|f| norm(f) > 1e-3),
        "a deflection, a force: {f1:?}"
    );
}

/// Small deflections: the geometry barely moves, F is linear in θ.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn compute_force_doubles_when_a_small_deflection_doubles() {
    let d = Api::start("force-linear").await;
    let fs = force_of(&ok(&d, FORCE, &force_body(1e-4)).await);
    let f2 = force_of(&ok(&d, FORCE, &force_body(2e-4)).await);
    assert!(
        matches!((fs, f2), (Some(a), Some(b))
            if norm(a) > 0.0 && (0..3).all(|k| (b[k] - 2.0 * a[k]).abs() < 0.01 * norm(a))),
        "force is linear in small θ: {fs:?} then {f2:?}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn compute_force_answers_the_joint_torques_as_stiffness_times_deflection() {
    let d = Api::start("force-torques").await;
    let v = ok(&d, FORCE, &force_body(1.0)).await;
    // K θ per joint, in the joint's rest frame: diag(0.3, 0.05, 0.4) ·
    // (0, −0.16, 0) and diag(1.5, 0.5, 2.0) · (0, −0.02, 0).
    let want = [[0.0, -0.008, 0.0], [0.0, -0.01, 0.0]];
    assert!(
        v["torques"].as_array().is_some_and(|t| {
            t.len() == 2
                && t.iter().zip(want).all(|(x, w)| {
                    vec3(x).is_some_and(|x| (0..3).all(|k| (x[k] - w[k]).abs() < 1e-12))
                })
        }),
        "torques are K θ: {}",
        v["torques"]
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn compute_force_magnitude_is_the_norm_of_the_force() {
    let d = Api::start("force-magnitude").await;
    let v = ok(&d, FORCE, &force_body(1.0)).await;
    let f1 = force_of(&v);
    assert!(
        v["force_magnitude"]
            .as_f64()
            .zip(f1)
            .is_some_and(|(m, f)| (m - norm(f)).abs() < 1e-9),
        "force_magnitude = |force|: {}",
        v["force_magnitude"]
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn compute_force_takes_the_contact_link_by_index() {
    let d = Api::start("force-link-index").await;
    let by_name = ok(&d, FORCE, &force_body(1.0)).await;
    let mut link_index = force_body(1.0);
    link_index["contact"]["link"] = json!(1);
    let by_index = ok(&d, FORCE, &link_index).await;
    assert_eq!(
        by_index["force"], by_name["force"],
        "link 1 is the distal link"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn compute_force_refuses_a_malformed_body_with_400() {
    let d = Api::start("force-refused").await;
    let mut c = Checks::new();
    let fb = force_body(1.0);
    let fcases = [
        ("finger 99", json!({"finger": 99}), None),
        ("finger -1", json!({"finger": -1}), None),
        ("finger \"0\"", json!({"finger": "0"}), None),
        (
            "finger 18446744073709551616",
            json!({"finger": 18446744073709551616.0}),
            None,
        ),
        ("one joint", json!({"joints": [[0.0, -0.16, 0.0]]}), None),
        (
            "joint of 2",
            json!({"joints": [[0.0, -0.16], [0.0, 0.0, 0.0]]}),
            None,
        ),
        ("joints a string", json!({"joints": "none"}), None),
        (
            "unknown link",
            json!({"contact": {"link": "middle", "point": [0.0, 0.0, 0.0]}}),
            None,
        ),
        (
            "link index 7",
            json!({"contact": {"link": 7, "point": [0.0, 0.0, 0.0]}}),
            None,
        ),
        (
            "contact point a string",
            json!({"contact": {"link": "distal", "point": "tip"}}),
            None,
        ),
        (
            "contact unknown key",
            json!({"contact": {"link": "distal", "point": [0.0, 0.0, 0.0], "face": "-z"}}),
            None,
        ),
        (
            "non-unit hand pose",
            json!({"hand_pose": {"position": [0, 0, 0], "orientation": {"x": 1, "y": 1, "z": 1, "w": 1}}}),
            None,
        ),
        ("unknown key", json!({"friction": 0.3}), None),
        ("missing contact", Value::Null, Some("contact")),
        ("missing joints", Value::Null, Some("joints")),
        ("missing finger", Value::Null, Some("finger")),
    ];
    for (label, patch, remove) in fcases {
        let mut b = fb.clone();
        if let Some(k) = remove {
            b.as_object_mut().map(|o| o.remove(k));
        }
        if let Some(o) = patch.as_object() {
            for (k, v) in o {
                b[k] = v.clone();
            }
        }
        let a = d.post_json(FORCE, &b).await;
        c.err(&format!("force {label}"), &a, 400, "invalid_request");
    }
    c.still_fine(&d).await;
    c.finish("compute_force_refuses_a_malformed_body_with_400");
}

/// A finite but absurd deflection: refused, whether as bad input or as
/// admitting no answer.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn compute_force_refuses_an_absurd_deflection_with_400_or_422() {
    let d = Api::start("force-absurd").await;
    let mut b = force_body(1.0);
    b["joints"] = json!([[0.0, -1e300, 0.0], [0.0, 0.0, 0.0]]);
    let a: Answer = d.post_json(FORCE, &b).await;
    let problem = if a.status == 422 {
        a.error_problem(422, "unsolvable")
    } else {
        a.error_problem(400, "invalid_request")
    };
    assert!(problem.is_none(), "force θ = 1e300 rad: {problem:?}");
}

// --- POST /v1/compute/localize ---

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn compute_localize_picks_the_pressed_proximal_pad_as_the_best_candidate() {
    let d = Api::start("localize").await;
    let mut c = Checks::new();
    let a = d.post_json(LOCALIZE, &localize_body()).await;
    if c.status("localize", &a, 200) {
        let v = a.json();
        let cands = v["candidates"].as_array().cloned().unwrap_or_default();
        c.that(!cands.is_empty(), format!("candidates: {v}"));
        match v["best"].as_u64() {
            Some(b) => {
                let best = &cands[b as usize];
                c.that(
                    best["faces"]
                        .as_array()
                        .is_some_and(|f| f.iter().all(|x| x == "proximal:-z")),
                    format!("the pressed proximal pad is the best: {}", best["faces"]),
                );
                c.that(
                    best["consistent"] == true,
                    format!("best is consistent: {best}"),
                );
                c.that(
                    vec3(&best["point"]).is_some(),
                    format!("best point: {}", best["point"]),
                );
            }
            None => c.that(false, format!("no best candidate: {v}")),
        }
    }
    c.finish("compute_localize_picks_the_pressed_proximal_pad_as_the_best_candidate");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn compute_localize_refuses_a_malformed_body_with_400() {
    let d = Api::start("localize-refused").await;
    let mut c = Checks::new();
    let lb = localize_body();
    let mut one_reading = lb.clone();
    if let Some(r) = one_reading["readings"].as_array_mut() {
        r.truncate(1);
    }
    let mut reading_unknown = lb.clone();
    reading_unknown["readings"][0]["force"] = json!([0, 0, 1]);
    let mut reading_joints = lb.clone();
    reading_joints["readings"][1]["joints"] = json!([[0.0, -0.14, 0.0]]);
    let mut no_readings = lb.clone();
    no_readings.as_object_mut().map(|o| o.remove("readings"));
    let lcases = [
        ("one reading", one_reading),
        ("unknown key in a reading", reading_unknown),
        ("one joint in a reading", reading_joints),
        ("missing readings", no_readings),
        ("face of an unknown link", {
            let mut b = lb.clone();
            b["faces"] = json!(["middle:-z"]);
            b
        }),
        ("face +q", {
            let mut b = lb.clone();
            b["faces"] = json!(["proximal:+q"]);
            b
        }),
        ("faces empty", {
            let mut b = lb.clone();
            b["faces"] = json!([]);
            b
        }),
        ("faces a string", {
            let mut b = lb.clone();
            b["faces"] = json!("proximal:-z");
            b
        }),
        ("finger 4", {
            let mut b = lb.clone();
            b["finger"] = json!(4);
            b
        }),
        ("min_angle 2", {
            let mut b = lb.clone();
            b["min_angle"] = json!(2.0);
            b
        }),
        ("max_candidates -1", {
            let mut b = lb.clone();
            b["max_candidates"] = json!(-1);
            b
        }),
        ("unknown key", {
            let mut b = lb.clone();
            b["guess"] = json!([0, 0, 0]);
            b
        }),
        ("method fancy", {
            let mut b = lb.clone();
            b["method"] = json!("fancy");
            b
        }),
        ("angle_noise 0", {
            let mut b = lb.clone();
            b["angle_noise"] = json!(0.0);
            b
        }),
        ("17 readings, exhaustive", {
            let mut b = lb.clone();
            let r = b["readings"][0].clone();
            b["readings"] = json!(vec![r; 17]);
            b["method"] = json!("exhaustive");
            b
        }),
        ("5001 readings", {
            let mut b = lb.clone();
            let r = b["readings"][0].clone();
            b["readings"] = json!(vec![r; 5001]);
            b
        }),
    ];
    for (label, b) in lcases {
        let a = d.post_json(LOCALIZE, &b).await;
        c.err(&format!("localize {label}"), &a, 400, "invalid_request");
    }
    c.still_fine(&d).await;
    c.finish("compute_localize_refuses_a_malformed_body_with_400");
}

// --- POST /v1/compute/trace ---

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn compute_trace_flags_contact_once_the_window_average_passes_the_threshold() {
    let d = Api::start("trace-contact").await;
    let v = ok(&d, TRACE, &trace_body()).await;
    // A 3-sample trailing average passes 0.1257 rad once three flexed
    // samples are in it: samples 4..9.
    let want: Vec<bool> = (0..10).map(|k| k >= 4).collect();
    assert_eq!(v["contact"], json!(want), "contact flags: {}", v["contact"]);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn compute_trace_answers_a_point_per_contact_sample_and_no_fit_unless_asked() {
    let d = Api::start("trace-points").await;
    let v = ok(&d, TRACE, &trace_body()).await;
    assert!(
        v["points"]
            .as_array()
            .is_some_and(|p| p.len() == 6 && p.iter().all(|x| vec3(x).is_some())),
        "a point per contact sample: {}",
        v["points"]
    );
    assert!(v["fit"].is_null(), "no fit asked, none given: {}", v["fit"]);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn compute_trace_refuses_a_malformed_body_with_400() {
    let d = Api::start("trace-refused").await;
    let mut c = Checks::new();
    let tb = trace_body();
    let mut sample_unknown = tb.clone();
    sample_unknown["samples"][0]["force"] = json!(1);
    let mut sample_no_t = tb.clone();
    sample_no_t["samples"][0]
        .as_object_mut()
        .map(|o| o.remove("t"));
    let mut sample_t_string = tb.clone();
    sample_t_string["samples"][0]["t"] = json!("0");
    let tcases = [
        ("unknown key in a sample", sample_unknown),
        ("sample without t", sample_no_t),
        ("t a string", sample_t_string),
        ("missing samples", {
            let mut b = tb.clone();
            b.as_object_mut().map(|o| o.remove("samples"));
            b
        }),
        ("finger \"0\"", {
            let mut b = tb.clone();
            b["finger"] = json!("0");
            b
        }),
        ("finger 9", {
            let mut b = tb.clone();
            b["finger"] = json!(9);
            b
        }),
        ("window 0", {
            let mut b = tb.clone();
            b["window"] = json!(0);
            b
        }),
        ("window -1", {
            let mut b = tb.clone();
            b["window"] = json!(-1);
            b
        }),
        ("negative thresholds", {
            let mut b = tb.clone();
            b["thresholds"] = json!([-0.1, 0.1, 0.1]);
            b
        }),
        ("thresholds of 2", {
            let mut b = tb.clone();
            b["thresholds"] = json!([0.1, 0.1]);
            b
        }),
        ("fit square", {
            let mut b = tb.clone();
            b["fit"] = json!("square");
            b
        }),
        ("joint 5", {
            let mut b = tb.clone();
            b["joint"] = json!(5);
            b
        }),
        ("hand_timing later", {
            let mut b = tb.clone();
            b["hand_timing"] = json!("later");
            b
        }),
        ("unknown key", {
            let mut b = tb.clone();
            b["speed"] = json!(1);
            b
        }),
    ];
    for (label, b) in tcases {
        let a = d.post_json(TRACE, &b).await;
        c.err(&format!("trace {label}"), &a, 400, "invalid_request");
    }
    c.still_fine(&d).await;
    c.finish("compute_trace_refuses_a_malformed_body_with_400");
}
