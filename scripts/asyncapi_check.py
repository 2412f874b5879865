"""Checks api/asyncapi.yaml and api/schemas/ as documents, without a daemon.

- every schema file is a valid JSON Schema draft 2020-12 (its meta-schema);
- api/asyncapi.yaml is well-formed YAML, and every $ref in it and in the
  schema files resolves (local JSON pointers and files with fragments);
- every server and client schema is a message of the AsyncAPI document;
- the examples in the document and in the schemas validate, and hand-made
  messages that break the protocol (an extra key, a missing finger, a
  finger where none belongs, a wrong type) are refused.

Exits non-zero with the reasons on any failure.
Usage: python scripts/asyncapi_check.py
"""

import copy
import json
import sys
import urllib.parse

import yaml
from jsonschema import Draft202012Validator

import stream_schemas as ss

DOC = ss.ROOT / "api" / "asyncapi.yaml"
problems = []


def fail(msg):
    problems.append(msg)


def pointer(doc, fragment):
    """The value at JSON pointer `fragment` ('' = whole doc), or raises KeyError."""
    node = doc
    if not fragment:
        return node
    for raw in fragment.lstrip("/").split("/"):
        key = urllib.parse.unquote(raw).replace("~1", "/").replace("~0", "~")
        if isinstance(node, list):
            node = node[int(key)]
        elif isinstance(node, dict) and key in node:
            node = node[key]
        else:
            raise KeyError(fragment)
    return node


def refs(node, path=""):
    """Every ($ref value, where) in a document."""
    if isinstance(node, dict):
        for k, v in node.items():
            if k == "$ref" and isinstance(v, str):
                yield v, path
            else:
                yield from refs(v, f"{path}/{k}")
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from refs(v, f"{path}/{i}")


def load(path):
    with open(path, encoding="utf-8") as f:
        return yaml.safe_load(f) if path.suffix == ".yaml" else json.load(f)


def check_refs(path, doc, seen):
    """Follows every $ref of `doc` (a file at `path`), files recursively."""
    if path in seen:
        return
    seen.add(path)
    for ref, where in refs(doc):
        target, _, fragment = ref.partition("#")
        if target.startswith(("http:", "https:", "urn:")):
            fail(f"{path.name}{where}: $ref {ref} points outside the repository")
            continue
        file = (path.parent / target).resolve() if target else path
        if not file.is_file():
            fail(f"{path.name}{where}: $ref {ref}: no file {file}")
            continue
        other = doc if file == path else load(file)
        try:
            pointer(other, fragment)
        except (KeyError, IndexError, ValueError):
            fail(f"{path.name}{where}: $ref {ref}: no {fragment!r} in {file.name}")
            continue
        if file != path:
            check_refs(file, other, seen)


def check_meta():
    for rel, doc in ss.DOCS.items():
        if doc.get("$schema") != "https://json-schema.org/draft/2020-12/schema":
            fail(f"schemas/{rel}: $schema is not draft 2020-12")
        try:
            Draft202012Validator.check_schema(doc)
        except Exception as e:  # jsonschema.SchemaError, with its reason
            fail(f"schemas/{rel}: not a valid schema: {e}")


def check_coverage(doc):
    messages = doc.get("components", {}).get("messages", {})
    used = {}
    for name, m in messages.items():
        ref = m.get("payload", {}).get("schema", {}).get("$ref", "")
        used[ref.removeprefix("./schemas/")] = name
        for ex in m.get("examples", []):
            for e in ss.errors(ref.removeprefix("./schemas/"), ex.get("payload")):
                fail(f"asyncapi example of {name}: {e}")
    for rel in ss.schema_files():
        if rel.startswith(("server/", "client/")) and rel not in used:
            fail(f"schemas/{rel} is no message of api/asyncapi.yaml")
    for rel, sdoc in ss.DOCS.items():
        for ex in sdoc.get("examples", []):
            for e in ss.errors(rel, ex):
                fail(f"example in schemas/{rel}: {e}")
    stream = doc.get("channels", {}).get("stream", {}).get("messages", {})
    for op in ss.SERVER_OPS + ss.TOPICS + ss.CLIENT_OPS:
        if op not in stream:
            fail(f"channel stream has no message {op}")


def estimate(finger=1):
    """A hand-written estimate (in contact at the tip)."""
    return {
        "t": 1767225600.125, "seq": 125, "finger": finger, "sync": 125,
        "joints": [[0.0, -0.12, 0.01], [0.0, -0.03, 0.0]],
        "volts": [2.61, 2.48, 2.55, 2.50], "contact": "contact",
        "contact_point": {"link": "distal", "face": "-z", "source": "tip",
                          "point_link": [0.045, 0.0, -0.007],
                          "point_world": [0.31, 0.02, 0.09],
                          "uncertainty_m": None, "readings": 125},
        "force": [0.0, 0.8, -0.1], "force_magnitude": 0.806,
        "unobservable": None, "age_s": 0.0004,
        "quality": {"calibration_missing": False, "stale": False,
                    "single_contact_consistent": True, "out_of_range": [False, False],
                    "pose_age_s": 0.0, "pose_extrapolated": False, "stuck_sensors": []},
    }


def check_hand_made():
    good = [
        {"topic": "estimate", "finger": 1, "seq": 125, "t": 1767225600.125, "data": estimate()},
        {"topic": "joints", "finger": 0, "seq": 3, "t": 1.0,
         "data": {"finger": 0, "sync": 65535, "joints": [[0, 0, 0], [0, 0.1, 0]]}},
        {"topic": "raw", "finger": 3, "seq": 3, "t": 1.0,
         "data": {"finger": 3, "sync": 7, "counts": [0, 1, 65535, 32768], "volts": [0, 0, 5, 2.5]}},
        {"op": "dropped", "topic": "estimate", "finger": 2, "count": 17},
        {"op": "dropped", "topic": "status", "count": 1},
        {"op": "error", "request": None, "code": "invalid_request", "message": "not JSON"},
        {"op": "hello", "version": "0.1.0", "topics": list(ss.TOPICS), "fingers": 4, "rate_hz": 1000},
    ]
    for m in good:
        if not ss.referencing_validator(ss.schema_for(m)).is_valid(m):
            fail(f"the schema files with their $refs refuse {json.dumps(m)[:120]}")
        for e in ss.check_message(m, cross_check=0):
            fail(f"a valid hand-made message is refused: {e}")
    frame = [good[0], good[3]]
    for e in ss.errors("stream-frame.json", frame):
        fail(f"a valid batched frame is refused: {e}")

    def broken(base, change, why):
        m = copy.deepcopy(base)
        change(m)
        if not ss.check_message(m, cross_check=0):
            fail(f"an invalid message is accepted ({why}): {json.dumps(m)[:160]}")
        # The bundled schema (what stream_check.py validates with) and the
        # files with their $refs give the same verdict.
        name = ss.schema_for(m)
        if ss.referencing_validator(name).is_valid(m) != ss.validator(name).is_valid(m):
            fail(f"{name}: the bundled schema and the files disagree on ({why})")

    est = good[0]
    broken(est, lambda m: m.__setitem__("extra", 1), "extra envelope key")
    broken(est, lambda m: m["data"].__setitem__("pressure", 1), "extra estimate key")
    broken(est, lambda m: m.pop("finger"), "estimate without finger")
    broken(est, lambda m: m["data"].__setitem__("contact", "touching"), "bad contact state")
    broken(est, lambda m: m["data"]["quality"].__setitem__("stale", "no"), "quality not boolean")
    broken(est, lambda m: m["data"].__setitem__("force", [1, 2]), "force of 2 components")
    broken(good[2], lambda m: m["data"]["counts"].append(1), "5 counts")
    broken(good[2], lambda m: m["data"]["counts"].__setitem__(0, 70000), "count over 16 bit")
    broken(good[3], lambda m: m.pop("finger"), "per-finger drop without finger")
    broken(good[4], lambda m: m.__setitem__("finger", 0), "status drop with a finger")
    broken(good[4], lambda m: m.__setitem__("count", 0), "drop of 0")
    broken(good[5], lambda m: m.pop("message"), "error without message")
    broken(good[6], lambda m: m.__setitem__("topics", ["pressure"]), "unknown topic")
    if not ss.errors("stream-frame.json", []):
        fail("an empty batch is accepted")
    bad_sub = {"op": "subscribe", "topics": ["estimate"], "rate_hz": 0}
    if not ss.errors("client-message.json", bad_sub):
        fail("a subscribe at 0 Hz is accepted")
    if ss.errors("client-message.json", {"op": "command", "command": "estop"}):
        fail("a valid command is refused")


def main():
    check_meta()
    try:
        doc = load(DOC)
    except yaml.YAMLError as e:
        print(f"api/asyncapi.yaml is not well-formed YAML: {e}")
        return 1
    if doc.get("asyncapi") != "3.0.0":
        fail("api/asyncapi.yaml: asyncapi is not 3.0.0")
    seen = set()
    check_refs(DOC, doc, seen)
    for rel, sdoc in ss.DOCS.items():
        check_refs(ss.SCHEMAS / rel, sdoc, seen)
    check_coverage(doc)
    check_hand_made()
    for p in problems:
        print(f"FAIL {p}")
    n_refs = sum(1 for _ in refs(doc))
    print(f"asyncapi_check: {len(ss.DOCS)} schemas, {n_refs} $refs in asyncapi.yaml, "
          f"{len(seen)} files followed: {'ok' if not problems else f'{len(problems)} problems'}")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
