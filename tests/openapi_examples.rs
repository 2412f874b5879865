//! `openapi.yaml` against the code: every example request is accepted and
//! answered, and the answers carry exactly the properties the schemas list.

use std::collections::BTreeSet;

use serde_json::Value;

use handd::compute::{self, ForceRequest, LocalizeRequest, TraceRequest};
use handd::estimation::model::HandModel;

const ENDPOINTS: [&str; 4] = ["calibration", "force", "localize", "trace"];

fn spec() -> Value {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/openapi.yaml");
    let text = std::fs::read_to_string(path).expect("openapi.yaml is readable");
    serde_norway::from_str(&text).expect("openapi.yaml is valid YAML")
}

fn operation<'a>(spec: &'a Value, kind: &str) -> &'a Value {
    let op = &spec["paths"][format!("/v1/compute/{kind}")]["post"];
    assert!(op.is_object(), "no POST /v1/compute/{kind}");
    op
}

/// Every example body of an operation's request (`example` or `examples`).
fn request_examples(op: &Value, kind: &str) -> Vec<Value> {
    let media = &op["requestBody"]["content"]["application/json"];
    let mut out: Vec<Value> = media["examples"]
        .as_object()
        .map(|m| m.values().map(|e| e["value"].clone()).collect())
        .unwrap_or_default();
    if !media["example"].is_null() {
        out.push(media["example"].clone());
    }
    assert!(!out.is_empty(), "{kind}: no example request");
    out
}

fn schema_ref<'a>(spec: &'a Value, media: &'a Value, what: &str) -> &'a Value {
    resolve(spec, &media["schema"], what)
}

/// Follows `$ref` (local `#/...` pointers only) until a schema without one.
fn resolve<'a>(spec: &'a Value, mut schema: &'a Value, at: &str) -> &'a Value {
    for _ in 0..16 {
        let Some(r) = schema.get("$ref").and_then(Value::as_str) else {
            return schema;
        };
        let pointer = r
            .strip_prefix('#')
            .unwrap_or_else(|| panic!("{at}: non-local $ref {r}"));
        schema = spec
            .pointer(pointer)
            .unwrap_or_else(|| panic!("{at}: dangling $ref {r}"));
    }
    panic!("{at}: $ref chain too long");
}

/// The alternatives of a schema: its `oneOf`/`anyOf` branches, or itself.
fn branches<'a>(spec: &'a Value, schema: &'a Value, at: &str) -> Vec<&'a Value> {
    let schema = resolve(spec, schema, at);
    match schema.get("oneOf").or_else(|| schema.get("anyOf")) {
        Some(Value::Array(list)) => list.iter().flat_map(|s| branches(spec, s, at)).collect(),
        _ => vec![schema],
    }
}

fn type_names(schema: &Value) -> Vec<&str> {
    match &schema["type"] {
        Value::String(s) => vec![s.as_str()],
        Value::Array(a) => a.iter().filter_map(Value::as_str).collect(),
        _ => Vec::new(),
    }
}

fn matches_type(value: &Value, schema: &Value) -> bool {
    let types = type_names(schema);
    if types.is_empty() {
        return true;
    }
    types.iter().any(|t| match *t {
        "null" => value.is_null(),
        "boolean" => value.is_boolean(),
        "integer" => value.as_u64().is_some() || value.as_i64().is_some(),
        "number" => value.is_number(),
        "string" => value.is_string(),
        "array" => value.is_array(),
        "object" => value.is_object(),
        _ => false,
    })
}

/// Checks `value` against `schema`, recursively: its JSON type, the
/// `required` properties of every object, and that every property an object
/// carries is listed in `properties`. Returns the problems found.
fn check(spec: &Value, schema: &Value, value: &Value, at: &str, problems: &mut Vec<String>) {
    let candidates: Vec<&Value> = branches(spec, schema, at)
        .into_iter()
        .filter(|s| matches_type(value, s))
        .collect();
    let Some(schema) = candidates.first() else {
        problems.push(format!("{at}: {value} matches no type of the schema"));
        return;
    };
    match value {
        Value::Object(map) => {
            let props = schema["properties"].as_object();
            for key in schema["required"].as_array().into_iter().flatten() {
                let key = key.as_str().unwrap_or_default();
                if !map.contains_key(key) {
                    problems.push(format!("{at}: required property `{key}` is missing"));
                }
            }
            for (key, v) in map {
                match props.and_then(|p| p.get(key)) {
                    Some(sub) => check(spec, sub, v, &format!("{at}.{key}"), problems),
                    None => problems.push(format!(
                        "{at}: property `{key}` is not listed in the schema's properties"
                    )),
                }
            }
        }
        Value::Array(items) => {
            if let Some(item_schema) = schema.get("items") {
                for (i, v) in items.iter().enumerate() {
                    check(spec, item_schema, v, &format!("{at}[{i}]"), problems);
                }
            }
        }
        _ => {}
    }
}

fn assert_conforms(spec: &Value, schema: &Value, value: &Value, at: &str) {
    let mut problems = Vec::new();
    check(spec, schema, value, at, &mut problems);
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

fn ok<T>(kind: &str, r: Result<T, compute::ComputeError>) -> T {
    r.unwrap_or_else(|e| panic!("{kind}: the example is refused: {e}"))
}

fn parse<T: serde::de::DeserializeOwned>(kind: &str, body: &Value) -> T {
    serde_json::from_value(body.clone())
        .unwrap_or_else(|e| panic!("{kind}: the example does not parse: {e}"))
}

/// Answers a request body the way `handd compute <kind>` does.
fn answer(kind: &str, body: &Value, model: &HandModel) -> Value {
    match kind {
        "calibration" => {
            let req = ok(kind, compute::calibration_request(body.clone()));
            serde_json::to_value(ok(kind, compute::calibration(&req)))
        }
        "force" => {
            let req: ForceRequest = parse(kind, body);
            serde_json::to_value(ok(kind, compute::force(&req, model)))
        }
        "localize" => {
            let req: LocalizeRequest = parse(kind, body);
            serde_json::to_value(ok(kind, compute::localize(&req, model)))
        }
        "trace" => {
            let req: TraceRequest = parse(kind, body);
            serde_json::to_value(ok(kind, compute::trace(&req, model)))
        }
        other => panic!("unknown endpoint {other}"),
    }
    .expect("answers serialise")
}

#[test]
fn the_four_compute_endpoints_are_described() {
    let spec = spec();
    for kind in ENDPOINTS {
        let methods: Vec<&String> = spec["paths"][format!("/v1/compute/{kind}")]
            .as_object()
            .unwrap_or_else(|| panic!("no /v1/compute/{kind}"))
            .keys()
            .collect();
        assert_eq!(methods, ["post"], "{kind}");
    }
}

#[test]
fn example_requests_are_answered_and_answers_match_the_schemas() {
    let spec = spec();
    let model = HandModel::default_sdm();
    for kind in ENDPOINTS {
        let op = operation(&spec, kind);
        let req_media = &op["requestBody"]["content"]["application/json"];
        let req_schema = schema_ref(&spec, req_media, kind);
        let ans_media = &op["responses"]["200"]["content"]["application/json"];
        let ans_schema = schema_ref(&spec, ans_media, kind);
        assert!(
            ans_schema["properties"].is_object(),
            "{kind}: the answer schema lists no properties"
        );
        for (i, body) in request_examples(op, kind).iter().enumerate() {
            let at = format!("{kind} example {i}");
            assert_conforms(&spec, req_schema, body, &format!("{at} request"));
            let ans = answer(kind, body, &model);
            assert!(ans.is_object(), "{at}: the answer is not an object");
            assert_conforms(&spec, ans_schema, &ans, &format!("{at} answer"));
        }
    }
}

/// The answers' top-level keys, required and listed, as a plain list so that
/// a missing or extra key is named even if the recursive check changes.
#[test]
fn answer_top_level_keys_are_required_and_listed() {
    let spec = spec();
    let model = HandModel::default_sdm();
    for kind in ENDPOINTS {
        let op = operation(&spec, kind);
        let ans_schema = schema_ref(
            &spec,
            &op["responses"]["200"]["content"]["application/json"],
            kind,
        );
        let listed: BTreeSet<&str> = ans_schema["properties"]
            .as_object()
            .map(|p| p.keys().map(String::as_str).collect())
            .unwrap_or_default();
        let required: BTreeSet<&str> = ans_schema["required"]
            .as_array()
            .map(|r| r.iter().filter_map(Value::as_str).collect())
            .unwrap_or_default();
        assert!(!required.is_empty(), "{kind}: nothing required");
        assert!(
            required.is_subset(&listed),
            "{kind}: required but not listed"
        );
        let body = &request_examples(op, kind)[0];
        let ans = answer(kind, body, &model);
        let got: BTreeSet<&str> = ans
            .as_object()
            .unwrap()
            .keys()
            .map(String::as_str)
            .collect();
        let missing: Vec<_> = required.difference(&got).collect();
        let unlisted: Vec<_> = got.difference(&listed).collect();
        assert!(
            missing.is_empty(),
            "{kind}: required but absent: {missing:?}"
        );
        assert!(
            unlisted.is_empty(),
            "{kind}: serialised but not in the schema: {unlisted:?}"
        );
    }
}

#[test]
fn error_responses_use_400_and_422() {
    let spec = spec();
    let body = resolve(&spec, &spec["components"]["schemas"]["Error"], "Error");
    assert_eq!(
        body["properties"]["error"]["properties"]["code"]["type"],
        "string"
    );
    for kind in ENDPOINTS {
        let responses = &operation(&spec, kind)["responses"];
        for (status, code) in [("400", "invalid_request"), ("422", "unsolvable")] {
            let r = resolve(&spec, &responses[status], kind);
            let media = &r["content"]["application/json"];
            let schema = schema_ref(&spec, media, kind);
            assert_eq!(schema, body, "{kind} {status}: not the error body");
            assert_eq!(media["example"]["error"]["code"], code, "{kind} {status}");
            assert_conforms(
                &spec,
                schema,
                &media["example"],
                &format!("{kind} {status}"),
            );
        }
    }
}
