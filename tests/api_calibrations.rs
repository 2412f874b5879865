//! `/v1/calibrations*`: uploads that are refused (and not stored), an
//! upload stored inactive with the fitted matrix, and activation. Driven
//! through the router in process.

mod common;

use common::api::{
    Answer, Api, Checks, PAPER_FEATURES, matrix_is_a, refused_uploads, rest_of_f0j0, upload_body,
    upload_f0j0,
};
use serde_json::{Value, json};

/// Posts each refused upload whose label passes `pick`, expecting its
/// status and code, then that none of them was stored and that the daemon
/// is fine.
async fn refuse_uploads(name: &str, pick: impl Fn(&str) -> bool) {
    let d = Api::start(name).await;
    let mut c = Checks::new();
    let mut n = 0;
    for (label, body, status, code) in refused_uploads() {
        if !pick(label) {
            continue;
        }
        n += 1;
        let a = d.post_json("/v1/calibrations", &body).await;
        c.err(&format!("upload {label}"), &a, status, code);
    }
    assert!(n > 0, "{name}: no upload picked");
    let a = d.get("/v1/calibrations").await.json();
    c.that(
        a["calibrations"].as_array().is_some_and(Vec::is_empty),
        format!("no refused upload was stored: {a}"),
    );
    c.still_fine(&d).await;
    c.finish(name);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn no_calibration_is_listed_before_the_first_upload() {
    let d = Api::start("no-calibrations").await;
    let a = d.get("/v1/calibrations").await;
    assert_eq!(a.status, 200, "list calibrations: {}", a.body);
    assert_eq!(
        a.json(),
        json!({"calibrations": []}),
        "no calibrations yet: {}",
        a.body
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_calibration_upload_missing_a_required_key_is_refused_with_400() {
    refuse_uploads(
        "a_calibration_upload_missing_a_required_key_is_refused_with_400",
        |l| l.starts_with("missing "),
    )
    .await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_calibration_upload_for_a_finger_or_joint_that_is_not_one_is_refused_with_400() {
    refuse_uploads(
        "a_calibration_upload_for_a_finger_or_joint_that_is_not_one_is_refused_with_400",
        |l| l.starts_with("finger ") || l.starts_with("joint "),
    )
    .await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_calibration_upload_with_a_field_of_the_wrong_kind_is_refused_with_400() {
    refuse_uploads(
        "a_calibration_upload_with_a_field_of_the_wrong_kind_is_refused_with_400",
        |l| {
            [
                "samples a string",
                "truth an object",
                "features unknown",
                "features bad monomial",
                "sync unknown",
                "rest a number",
            ]
            .contains(&l)
        },
    )
    .await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_calibration_upload_of_empty_or_inconsistent_data_is_refused_with_400() {
    refuse_uploads(
        "a_calibration_upload_of_empty_or_inconsistent_data_is_refused_with_400",
        |l| {
            [
                "empty data",
                "non-monotonic sample times",
                "ragged voltages",
                "2-axis truth",
                "empty samples and truth",
            ]
            .contains(&l)
        },
    )
    .await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_calibration_upload_of_constant_voltages_is_refused_with_422_unsolvable() {
    refuse_uploads(
        "a_calibration_upload_of_constant_voltages_is_refused_with_422_unsolvable",
        |l| l == "all-constant voltages",
    )
    .await;
}

/// openapi.yaml: CalibrationUpload has additionalProperties: false.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_calibration_upload_with_an_unknown_key_is_refused_with_400() {
    let d = Api::start("upload-unknown-key").await;
    let mut b = upload_body(0, 0, [2.5, 2.5]);
    b["comment"] = json!("unknown");
    let a = d.post_json("/v1/calibrations", &b).await;
    let problem = a.error_problem(400, "invalid_request");
    assert!(
        problem.is_none(),
        "calibration upload with an unknown key: {problem:?}"
    );
}

/// openapi.yaml: "every sample has as many voltages as the joint has
/// sensors" (2); stored anyway, such a calibration must not activate as
/// if it applied (409 `conflict`).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_calibration_upload_with_more_voltages_than_the_joint_has_sensors_is_refused() {
    let d = Api::start("upload-3-sensors").await;
    let mut c = Checks::new();
    let mut b = upload_body(0, 0, [2.5, 2.5]);
    for s in b["samples"].as_array_mut().into_iter().flatten() {
        let v0 = s["v"][0].clone();
        if let Some(v) = s["v"].as_array_mut() {
            v.push(v0);
        }
    }
    b["rest"] = json!([2.5, 2.5, 2.5]);
    let a = d.post_json("/v1/calibrations", &b).await;
    c.err(
        "calibration upload with 3 voltages for a 2-sensor joint",
        &a,
        400,
        "invalid_request",
    );
    if a.status == 201 {
        let id = a.json()["id"].as_i64().unwrap_or(0);
        let a = d.post(&format!("/v1/calibrations/{id}/activate")).await;
        c.err(
            "activating a 3-sensor calibration of a 2-sensor joint",
            &a,
            409,
            "conflict",
        );
        let h = d.get("/v1/hand").await.json();
        c.that(
            h["fingers"][0]["calibrations"][0] != id,
            format!(
                "GET /v1/hand lists the unusable calibration {id} as active: {}",
                h["fingers"][0]["calibrations"]
            ),
        );
    }
    c.finish("a_calibration_upload_with_more_voltages_than_the_joint_has_sensors_is_refused");
}

/// `POST /v1/calibrations/{id}/activate`.
async fn activate(d: &Api, id: i64) -> Answer {
    d.post(&format!("/v1/calibrations/{id}/activate")).await
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_uploaded_calibration_is_stored_inactive_with_the_fitted_matrix() {
    let d = Api::start("upload-stored").await;
    let rest00 = rest_of_f0j0(&d, json!({"kind": "tare", "duration_s": 0.2})).await;
    let body = serde_json::to_vec(&upload_body(0, 0, rest00)).expect("JSON");
    let a = d
        .request(
            "POST",
            "/v1/calibrations",
            Some("application/json; charset=utf-8"),
            Some(body),
            None,
        )
        .await;
    assert_eq!(a.status, 201, "upload: {}", a.body);
    let rec = a.json();
    let cal = rec["id"].as_i64().expect("an id");
    assert_eq!(
        a.header("location"),
        Some(format!("/v1/calibrations/{cal}"))
    );
    assert_eq!(rec["active"], false, "{rec}");
    assert_eq!(rec["source"], "upload", "{rec}");
    assert_eq!(rec["job_id"], Value::Null, "{rec}");
    assert_eq!(
        (rec["finger"].clone(), rec["joint"].clone()),
        (json!(0), json!(0))
    );
    assert_eq!(rec["features"], json!(PAPER_FEATURES));
    assert!(
        matrix_is_a(&rec["matrix"], 1e-6),
        "the stored matrix is A: {}",
        rec["matrix"]
    );
    assert_eq!(rec["rest"], json!(rest00));
    assert!(
        matrix_is_a(&rec["report"]["matrix"], 1e-6),
        "report: {}",
        rec["report"]
    );
    let got = d.get(&format!("/v1/calibrations/{cal}")).await;
    assert_eq!(got.status, 200);
    assert_eq!(got.json(), rec, "GET answers the stored record");
    let list = d.get("/v1/calibrations").await.json();
    assert_eq!(
        list["calibrations"].as_array().map(Vec::len),
        Some(1),
        "{list}"
    );
    assert_eq!(list["calibrations"][0]["id"], cal);
    let h = d.get("/v1/hand").await.json();
    assert_eq!(
        h["fingers"][0]["calibrations"],
        json!([null, null]),
        "not active yet"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_activated_calibration_is_shown_on_its_joint_and_no_other() {
    let d = Api::start("activate").await;
    let cal = upload_f0j0(&d, [2.5, 2.5]).await;
    let a = activate(&d, cal).await;
    assert_eq!(a.status, 200, "activate: {}", a.body);
    assert_eq!(a.json()["active"], true);
    assert_eq!(a.json()["id"], cal);
    let h = d.get("/v1/hand").await.json();
    assert_eq!(
        h["fingers"][0]["calibrations"],
        json!([cal, null]),
        "{}",
        h["fingers"]
    );
    for f in 1..4 {
        assert_eq!(
            h["fingers"][f]["calibrations"],
            json!([null, null]),
            "finger {f}"
        );
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn activating_a_second_calibration_of_a_joint_deactivates_the_first() {
    let d = Api::start("activate-second").await;
    let cal = upload_f0j0(&d, [2.5, 2.5]).await;
    assert_eq!(activate(&d, cal).await.status, 200);
    let cal2 = upload_f0j0(&d, [2.5, 2.5]).await;
    assert_ne!(cal2, cal);
    assert_eq!(activate(&d, cal2).await.status, 200);
    assert_eq!(
        d.get(&format!("/v1/calibrations/{cal}")).await.json()["active"],
        false
    );
    assert_eq!(
        d.get(&format!("/v1/calibrations/{cal2}")).await.json()["active"],
        true
    );
    let h = d.get("/v1/hand").await.json();
    assert_eq!(h["fingers"][0]["calibrations"], json!([cal2, null]));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn activating_the_first_calibration_again_brings_it_back() {
    let d = Api::start("activate-back").await;
    let cal = upload_f0j0(&d, [2.5, 2.5]).await;
    assert_eq!(activate(&d, cal).await.status, 200);
    let cal2 = upload_f0j0(&d, [2.5, 2.5]).await;
    assert_eq!(activate(&d, cal2).await.status, 200);
    assert_eq!(activate(&d, cal).await.status, 200);
    let h = d.get("/v1/hand").await.json();
    assert_eq!(h["fingers"][0]["calibrations"], json!([cal, null]));
}
