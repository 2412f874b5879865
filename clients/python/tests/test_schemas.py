"""The payload dataclasses against the project's JSON Schemas (api/schemas/)
and openapi.yaml, and parsing that tolerates what a newer daemon adds."""

from __future__ import annotations

import copy
import dataclasses
import json
from typing import Any

import pytest

import handd_client.models as m
from handd_client import parse_message, from_dict

from schemacheck import API, load, mismatches

# (class, schema) pairs: every class must agree with its schema exactly.
CASES = [
    (m.Estimate, "payload/estimate.json"),
    (m.ContactPoint, "payload/estimate.json#/$defs/ContactPoint"),
    (m.Quality, "payload/estimate.json#/$defs/Quality"),
    (m.Hand, "payload/status.json"),
    (m.Job, "payload/job.json"),
    (m.Joints, "payload/joints.json"),
    (m.RawReading, "payload/raw.json"),
    (m.SimTruth, "payload/sim_truth.json"),
    (m.Pose, "common.json#/$defs/Pose"),
    (m.Quat, "common.json#/$defs/Quat"),
    (m.Hello, "server/hello.json"),
    (m.Subscribed, "server/subscribed.json"),
    (m.Unsubscribed, "server/unsubscribed.json"),
    (m.Ok, "server/ok.json"),
    (m.ErrorMessage, "server/error.json"),
    (m.Dropped, "server/dropped.json"),
    (m.EstimateMessage, "server/estimate.json"),
    (m.JointsMessage, "server/joints.json"),
    (m.RawMessage, "server/raw.json"),
    (m.SimTruthMessage, "server/sim_truth.json"),
    (m.StatusMessage, "server/status.json"),
    (m.JobMessage, "server/job.json"),
    (m.Health, "openapi.yaml#/components/schemas/Health"),
    (m.Estimate, "openapi.yaml#/components/schemas/Estimate"),
    (m.Job, "openapi.yaml#/components/schemas/Job"),
    (m.ShapeFit, "openapi.yaml#/components/schemas/ShapeFit"),
    (m.TraceResult, "openapi.yaml#/components/schemas/TraceJobResult"),
]


@pytest.mark.parametrize("cls,spec", CASES, ids=[f"{c.__name__}-{s}" for c, s in CASES])
def test_class_agrees_with_schema(cls, spec):
    assert mismatches(cls, spec) == []


def test_calibration_result_agrees_keeping_the_report_as_a_dict():
    assert mismatches(m.CalibrationResult, "openapi.yaml#/components/schemas/CalibrationJobResult",
                      opaque=("CalibrationResult.report",)) == []


def test_hand_agrees_with_openapi():
    assert mismatches(m.Hand, "openapi.yaml#/components/schemas/Hand") == []


def test_every_server_message_has_a_class():
    refs = {b["$ref"] for b in load(API / "server-message.json")["oneOf"]}
    covered = {spec for _, spec in CASES if spec.startswith("server/")}
    assert refs == covered
    topics = set(load(API / "common.json")["$defs"]["Topic"]["enum"])
    assert topics == set(m._TOPICS)


# ---- the checker can fail ----

@dataclasses.dataclass
class QuatMissingW:
    x: float
    y: float
    z: float
    extra: dict = dataclasses.field(default_factory=dict, metadata={"extra": True})


@dataclasses.dataclass
class PoseWrongTypes:
    position: list[int]  # the schema says numbers
    orientation: m.Quat | None  # the schema refuses null
    extra: dict = dataclasses.field(default_factory=dict, metadata={"extra": True})


@dataclasses.dataclass
class ContactPointNotNullable:
    link: str
    face: str  # the schema admits null
    source: str
    point_link: list[float]
    point_world: list[float]
    uncertainty_m: float | None
    readings: int = 0  # required in the schema
    extra: dict = dataclasses.field(default_factory=dict, metadata={"extra": True})


def test_checker_finds_a_missing_field():
    errors = mismatches(QuatMissingW, "common.json#/$defs/Quat")
    assert len(errors) == 2 and "only in the schema ['w']" in errors[0]


def test_checker_finds_wrong_types_and_nulls():
    errors = mismatches(PoseWrongTypes, "common.json#/$defs/Pose")
    assert any("position[]: int but the schema's type is 'number'" in e for e in errors)
    assert any("orientation: the schema refuses null" in e for e in errors)


def test_checker_finds_nullability_and_required_in_a_nested_schema():
    errors = mismatches(ContactPointNotNullable, "payload/estimate.json#/$defs/ContactPoint")
    assert any("face: the schema admits null" in e for e in errors)
    assert any("without default in the class" in e for e in errors)


# ---- parsing ----

ESTIMATE: dict[str, Any] = {
    "t": 1797000000.25, "seq": 4120, "finger": 0, "sync": 4120,
    "joints": [[0.001, -0.12, 0.0], [0.0, -0.05, 0.002]],
    "volts": [2.51, 2.48, 2.5, 2.49],
    "contact": "contact",
    "contact_point": {"link": "distal", "face": "-z", "source": "live",
                      "point_link": [0.025, 0.0, -0.007], "point_world": [0.18, 0.1, 0.07],
                      "uncertainty_m": 0.0012, "readings": 340},
    "force": [-0.02, 0.003, 0.026], "force_magnitude": 0.0329, "unobservable": None,
    "quality": {"calibration_missing": False, "stale": False, "single_contact_consistent": True,
                "out_of_range": [False, False], "pose_age_s": 0, "pose_extrapolated": False,
                "stuck_sensors": []},
    "age_s": 0.0008,
}


def test_the_sample_estimate_is_valid():
    jsonschema = pytest.importorskip("jsonschema")
    from referencing import Registry, Resource

    registry = Registry().with_resources(
        (p.resolve().as_uri(), Resource.from_contents(json.loads(p.read_text())))
        for p in API.rglob("*.json"))
    schema = {"$ref": (API / "payload/estimate.json").resolve().as_uri()}
    jsonschema.Draft202012Validator(schema, registry=registry).validate(ESTIMATE)
    bad = copy.deepcopy(ESTIMATE)
    del bad["quality"]["stale"]
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.Draft202012Validator(schema, registry=registry).validate(bad)


def test_parse_estimate():
    e = from_dict(m.Estimate, ESTIMATE)
    assert isinstance(e.contact_point, m.ContactPoint) and isinstance(e.quality, m.Quality)
    assert e.contact_point.point_world == [0.18, 0.1, 0.07]
    assert e.contact_point.readings == 340
    assert e.quality.pose_age_s == 0.0 and isinstance(e.quality.pose_age_s, float)
    assert e.joints[0][1] == -0.12 and e.unobservable is None
    assert e.extra == {}


def test_parse_keeps_unknown_keys_at_every_level():
    newer = copy.deepcopy(ESTIMATE)
    newer["torque_estimate"] = [1, 2]
    newer["contact_point"]["normal"] = [0, 0, -1]
    newer["quality"]["saturated"] = True
    e = from_dict(m.Estimate, newer)
    assert e.extra == {"torque_estimate": [1, 2]}
    assert e.contact_point.extra == {"normal": [0, 0, -1]}
    assert e.quality.extra == {"saturated": True}
    assert e == from_dict(m.Estimate, ESTIMATE)  # extras do not count in equality


def test_parse_refuses_a_missing_required_key():
    bad = copy.deepcopy(ESTIMATE)
    del bad["contact_point"]["source"]
    with pytest.raises(ValueError, match=r"Estimate\.contact_point: missing required key 'source'"):
        from_dict(m.Estimate, bad)


def test_parse_messages():
    msg = parse_message({"topic": "estimate", "finger": 0, "seq": 412, "t": 1.5, "data": ESTIMATE})
    assert isinstance(msg, m.EstimateMessage) and msg.data.seq == 4120
    d = parse_message({"op": "dropped", "topic": "joints", "finger": 2, "count": 7})
    assert isinstance(d, m.Dropped) and (d.finger, d.count) == (2, 7)
    d2 = parse_message({"op": "dropped", "topic": "status", "count": 1})
    assert d2.finger is None
    u = parse_message({"topic": "tactile", "finger": 0, "seq": 1, "t": 2.0, "data": {}})
    assert isinstance(u, m.UnknownMessage) and u.topic == "tactile"
    assert isinstance(parse_message({"op": "welcome"}), m.UnknownMessage)
    e = parse_message({"op": "error", "id": 1, "request": "subscribe", "code": "invalid_request",
                       "message": "fingers: 9 is not a finger"})
    assert isinstance(e, m.ErrorMessage) and e.code == "invalid_request"
