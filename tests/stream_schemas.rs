//! The stream payload schemas (`api/schemas/payload/`) against the two other
//! descriptions of the same JSON: `openapi.yaml` (the estimate, hand and job
//! bodies of the HTTP API) and the daemon's own serialisation (an estimate
//! of the live pipeline, a job record). The schemas forbid unknown keys, so
//! a field added on one side and not the other fails here, before a client
//! sees it. Values are validated against the schemas by
//! `scripts/stream_check.py` on a live daemon; this test compares the keys.

use std::collections::BTreeSet;
use std::path::Path;

use handd::estimation::model::HandModel;
use handd::hand::device::Sample;
use handd::pipeline::{Pipeline, PipelineConfig};
use handd::store::{JobRecord, JobStatus};
use nalgebra::Isometry3;
use serde_json::{Value, json};

fn read_json(rel: &str) -> Value {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(rel);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{rel}: {e}"));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

fn openapi() -> Value {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("openapi.yaml");
    let text = std::fs::read_to_string(path).expect("openapi.yaml");
    serde_norway::from_str(&text).expect("openapi.yaml parses")
}

fn names(v: &Value) -> BTreeSet<String> {
    match v {
        Value::Object(m) => m.keys().cloned().collect(),
        Value::Array(a) => a
            .iter()
            .filter_map(|s| s.as_str().map(str::to_string))
            .collect(),
        _ => BTreeSet::new(),
    }
}

/// (property names, required names) of an object schema.
fn shape(schema: &Value) -> (BTreeSet<String>, BTreeSet<String>) {
    (names(&schema["properties"]), names(&schema["required"]))
}

/// Every object schema the stream payloads share with `openapi.yaml`:
/// (payload file, JSON pointer in it, openapi component).
const SHARED: &[(&str, &str, &str)] = &[
    ("estimate.json", "", "Estimate"),
    ("estimate.json", "/$defs/ContactPoint", "ContactPoint"),
    ("estimate.json", "/$defs/Quality", "EstimateQuality"),
    ("status.json", "", "Hand"),
    ("status.json", "/$defs/BusHealth", "BusHealth"),
    ("status.json", "/$defs/FingerStatus", "FingerStatus"),
    ("status.json", "/$defs/ActuatorStatus", "ActuatorStatus"),
    ("job.json", "", "Job"),
];

#[test]
fn payload_schemas_have_the_keys_of_openapi() {
    let api = openapi();
    for (file, at, component) in SHARED {
        let doc = read_json(&format!("api/schemas/payload/{file}"));
        let ours = doc.pointer(at).unwrap_or_else(|| panic!("{file}#{at}"));
        let theirs = &api["components"]["schemas"][component];
        assert!(theirs.is_object(), "openapi.yaml has no {component}");
        let (props, required) = shape(ours);
        let (api_props, api_required) = shape(theirs);
        assert_eq!(
            props, api_props,
            "{file}#{at} vs openapi {component}: properties"
        );
        // openapi may leave a key optional that the daemon always sends;
        // the stream schema requires all of them.
        assert_eq!(props, required, "{file}#{at}: every key is required");
        assert!(
            api_required.is_subset(&required),
            "{file}#{at}: openapi {component} requires {api_required:?}"
        );
        assert_eq!(
            ours["additionalProperties"],
            json!(false),
            "{file}#{at} forbids unknown keys"
        );
    }
}

#[test]
fn estimate_schema_has_the_keys_the_pipeline_sends() {
    let model = HandModel::default_sdm();
    let mut pipeline = Pipeline::new(model, PipelineConfig::default()).expect("a pipeline");
    let sample = Sample {
        finger: 1,
        sync: 42,
        t: 1_767_225_600.0,
        counts: [32768, 33000, 32500, 32768],
    };
    let estimate = pipeline
        .process(&sample, &Isometry3::identity(), false)
        .expect("an estimate for finger 1");
    let sent = serde_json::to_value(&estimate).expect("an estimate serialises");
    let schema = read_json("api/schemas/payload/estimate.json");
    assert_eq!(names(&sent), names(&schema["properties"]));
    assert_eq!(
        names(&sent["quality"]),
        names(&schema["$defs"]["Quality"]["properties"])
    );
    assert_eq!(sent["finger"], json!(1));
    assert_eq!(sent["sync"], json!(42));
    // Four sensors, two joints of three components.
    assert_eq!(sent["volts"].as_array().map(Vec::len), Some(4));
    assert_eq!(sent["joints"], json!([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]));
}

#[test]
fn job_schema_has_the_keys_of_a_job_record() {
    let rec = JobRecord {
        id: 7,
        kind: "tare".to_string(),
        status: JobStatus::Running,
        params: json!({"kind": "tare"}),
        progress: 0.5,
        message: None,
        result: None,
        error: None,
        created_at: 1.0,
        started_at: Some(2.0),
        finished_at: None,
    };
    let sent = serde_json::to_value(&rec).expect("a job record serialises");
    let schema = read_json("api/schemas/payload/job.json");
    assert_eq!(names(&sent), names(&schema["properties"]));
    assert_eq!(sent["status"], json!("running"));
}
