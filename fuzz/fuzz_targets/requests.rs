//! The JSON bodies of the compute endpoints on arbitrary text: each body
//! that deserialises into a request type is answered, with sizes capped
//! first so that one run stays short; answering must never panic, and an
//! answer must be JSON the API can send.
//!
//! The caps bound what the request lists (samples, readings, faces, links),
//! not the numbers in it: options such as `max_offset_s` and `sync_step_s`
//! reach the compute functions as given, as they do over HTTP.
#![no_main]

use handd_core::compute::{
    ForceRequest, LocalizeRequest, TraceRequest, calibration, calibration_request, force, localize,
    trace,
};
use handd_core::estimation::model::HandModel;
use libfuzzer_sys::fuzz_target;
use serde_json::Value;

/// Longest list of samples, truth points or readings answered.
const MAX_SAMPLES: usize = 128;
/// Most readings of a localisation (the face tuples grow as faces^readings).
const MAX_READINGS: usize = 3;
/// Most faces listed for a localisation.
const MAX_FACES: usize = 12;

/// A request's own model, if any, is small: few fingers of few links.
fn small_model(m: &Option<HandModel>) -> bool {
    m.as_ref().is_none_or(|m| {
        m.fingers.len() <= 4
            && m.fingers
                .iter()
                .all(|f| f.links.len() <= 3 && f.sensors.len() <= 6)
    })
}

fn answerable<T: serde::Serialize>(answer: &T) {
    serde_json::to_string(answer).expect("an answer serialises to JSON");
}

fuzz_target!(|input: &[u8]| {
    let Ok(body) = serde_json::from_slice::<Value>(input) else {
        return;
    };
    let model = HandModel::default_sdm();
    if let Ok(req) = serde_json::from_value::<ForceRequest>(body.clone()) {
        if small_model(&req.model) && req.joints.len() <= 8 {
            if let Ok(a) = force(&req, &model) {
                answerable(&a);
            }
        }
    }
    if let Ok(req) = serde_json::from_value::<LocalizeRequest>(body.clone()) {
        let faces_ok = req.faces.as_ref().is_none_or(|f| f.len() <= MAX_FACES);
        if small_model(&req.model) && req.readings.len() <= MAX_READINGS && faces_ok {
            if let Ok(a) = localize(&req, &model) {
                answerable(&a);
            }
        }
    }
    if let Ok(req) = serde_json::from_value::<TraceRequest>(body.clone()) {
        if small_model(&req.model) && req.samples.len() <= MAX_SAMPLES {
            if let Ok(a) = trace(&req, &model) {
                answerable(&a);
            }
        }
    }
    if let Ok(req) = calibration_request(body) {
        let sensors_ok = req.samples.iter().all(|s| s.v.len() <= 4);
        if req.samples.len() <= MAX_SAMPLES && req.truth.len() <= MAX_SAMPLES && sensors_ok {
            if let Ok(a) = calibration(&req) {
                answerable(&a);
            }
        }
    }
});
