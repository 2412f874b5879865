//! The JSON Schemas of the stream payloads, from their one source.
//!
//! `api/schemas/payload/*.json` describe the `data` of every stream message
//! (they are also what `/v1/stream`'s documentation and the interop checks
//! read). They refer to shared definitions in `api/schemas/common.json` and
//! to their own `$defs`. MCAP recordings and the Foxglove channels need
//! each schema as one self-contained document, so [`bundled`] inlines every
//! `$ref` of a payload schema; nothing else keeps a copy of these shapes.

use serde_json::{Map, Value};

const COMMON: &str = include_str!("../../api/schemas/common.json");
const ESTIMATE: &str = include_str!("../../api/schemas/payload/estimate.json");
const JOINTS: &str = include_str!("../../api/schemas/payload/joints.json");
const JOB: &str = include_str!("../../api/schemas/payload/job.json");
const STATUS: &str = include_str!("../../api/schemas/payload/status.json");
const SIM_TRUTH: &str = include_str!("../../api/schemas/payload/sim_truth.json");
const RAW: &str = include_str!("../../api/schemas/payload/raw.json");

/// A stream payload with a schema of its own.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Payload {
    Estimate,
    Joints,
    Job,
    Status,
    SimTruth,
    Raw,
}

impl Payload {
    pub const ALL: [Payload; 6] = [
        Payload::Estimate,
        Payload::Joints,
        Payload::Job,
        Payload::Status,
        Payload::SimTruth,
        Payload::Raw,
    ];

    /// The schema's name in MCAP files and Foxglove channels.
    pub fn schema_name(self) -> &'static str {
        match self {
            Payload::Estimate => "handd.Estimate",
            Payload::Joints => "handd.Joints",
            Payload::Job => "handd.Job",
            Payload::Status => "handd.Status",
            Payload::SimTruth => "handd.SimTruth",
            Payload::Raw => "handd.Raw",
        }
    }

    fn source(self) -> &'static str {
        match self {
            Payload::Estimate => ESTIMATE,
            Payload::Joints => JOINTS,
            Payload::Job => JOB,
            Payload::Status => STATUS,
            Payload::SimTruth => SIM_TRUTH,
            Payload::Raw => RAW,
        }
    }
}

/// The payload's schema as one document: every `$ref` replaced by what it
/// points at (keywords beside a `$ref` kept, and winning), `$defs` dropped,
/// `title` set to [`Payload::schema_name`].
pub fn bundled(payload: Payload) -> Value {
    let doc: Value = serde_json::from_str(payload.source()).expect("payload schemas are JSON");
    let common: Value = serde_json::from_str(COMMON).expect("common.json is JSON");
    let mut out = inline(&doc, &doc, &common, 0);
    if let Value::Object(m) = &mut out {
        m.remove("$defs");
        m.insert("title".into(), Value::from(payload.schema_name()));
    }
    out
}

/// Deeper than this, a `$ref` chain is a cycle (the schemas have none).
const MAX_DEPTH: usize = 32;

/// `v` with its refs resolved; `here` is the document `#/…` refs point into.
fn inline(v: &Value, here: &Value, common: &Value, depth: usize) -> Value {
    assert!(depth < MAX_DEPTH, "the payload schemas' $refs form a cycle");
    match v {
        Value::Object(m) => {
            let mut out = Map::new();
            if let Some(Value::String(r)) = m.get("$ref") {
                let (doc, pointer) = match r.split_once('#') {
                    Some(("", p)) => (here, p),
                    Some(("../common.json", p)) => (common, p),
                    _ => panic!("unresolvable $ref {r:?} in the payload schemas"),
                };
                let target = doc
                    .pointer(pointer)
                    .unwrap_or_else(|| panic!("$ref {r:?} points at nothing"));
                if let Value::Object(t) = inline(target, doc, common, depth + 1) {
                    out = t;
                }
            }
            for (k, x) in m {
                if k != "$ref" {
                    out.insert(k.clone(), inline(x, here, common, depth + 1));
                }
            }
            Value::Object(out)
        }
        Value::Array(a) => Value::Array(
            a.iter()
                .map(|x| inline(x, here, common, depth + 1))
                .collect(),
        ),
        other => other.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn refs(v: &Value) -> usize {
        match v {
            Value::Object(m) => {
                usize::from(m.contains_key("$ref")) + m.values().map(refs).sum::<usize>()
            }
            Value::Array(a) => a.iter().map(refs).sum(),
            _ => 0,
        }
    }

    #[test]
    fn every_payload_bundles_to_one_document_without_refs() {
        for p in Payload::ALL {
            let raw: Value = serde_json::from_str(p.source()).unwrap();
            let b = bundled(p);
            assert_eq!(refs(&b), 0, "{p:?}");
            assert!(b.get("$defs").is_none(), "{p:?}");
            assert_eq!(b["title"], p.schema_name());
            assert_eq!(b["$schema"], "https://json-schema.org/draft/2020-12/schema");
            // Nothing of the source's own keywords is lost.
            assert_eq!(b["required"], raw["required"], "{p:?}");
            let names = |v: &Value| {
                let mut k: Vec<String> = v["properties"]
                    .as_object()
                    .unwrap()
                    .keys()
                    .cloned()
                    .collect();
                k.sort();
                k
            };
            assert_eq!(names(&b), names(&raw), "{p:?}");
        }
    }

    #[test]
    fn refs_resolve_to_their_definitions_with_local_keywords_kept() {
        let b = bundled(Payload::Estimate);
        // finger: ../common.json#/$defs/Finger, an integer from 0.
        assert_eq!(b["properties"]["finger"]["type"], "integer");
        assert_eq!(b["properties"]["finger"]["minimum"], 0);
        // joints' items: RotationVector, itself a $ref to Vec3 with its own
        // description beside it.
        let item = &b["properties"]["joints"]["items"];
        assert_eq!(item["type"], "array");
        assert_eq!(item["minItems"], 3);
        assert_eq!(item["maxItems"], 3);
        assert!(
            item["description"].as_str().unwrap().contains("rotation"),
            "{item}"
        );
        // The contact point's local #/$defs/ContactPoint.
        let cp = &b["properties"]["contact_point"]["oneOf"];
        assert!(
            cp.as_array()
                .unwrap()
                .iter()
                .any(|s| s["properties"]["source"]["enum"].is_array()),
            "{cp}"
        );
    }

    #[test]
    fn a_ref_chain_in_a_made_up_document_is_followed() {
        let doc = serde_json::json!({
            "$defs": {"A": {"$ref": "#/$defs/B", "minimum": 1}, "B": {"type": "integer", "minimum": 0}},
            "properties": {"x": {"$ref": "#/$defs/A"}, "y": {"$ref": "../common.json#/$defs/Finger"}},
        });
        let common: Value = serde_json::from_str(COMMON).unwrap();
        let out = inline(&doc, &doc, &common, 0);
        assert_eq!(
            out["properties"]["x"],
            serde_json::json!({"type": "integer", "minimum": 1})
        );
        assert_eq!(out["properties"]["y"]["type"], "integer");
    }
}
