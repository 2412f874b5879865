"""The stream message schemas of api/schemas/ (JSON Schema draft 2020-12),
loaded once into a referencing registry, with one validator per message kind.

`validator(name)` gives the validator of one schema file (e.g.
"server/estimate.json"); `check_message(msg)` picks the server message's
schema by its `op` or `topic` and returns the list of violations (empty when
it is valid). Two implementations check: jsonschema (the reference) and
jsonschema-rs (compiled, for the bulk of a 1 kHz stream). Used by scripts/stream_check.py (messages of a live daemon) and
scripts/asyncapi_check.py (the documents themselves).
"""

import json
import pathlib
import urllib.parse

import jsonschema_rs
from jsonschema import Draft202012Validator
from referencing import Registry, Resource
from referencing.jsonschema import DRAFT202012

ROOT = pathlib.Path(__file__).resolve().parent.parent
SCHEMAS = ROOT / "api" / "schemas"

SERVER_OPS = ("hello", "subscribed", "unsubscribed", "ok", "error", "dropped")
TOPICS = ("estimate", "joints", "raw", "status", "job", "sim_truth")
PER_FINGER = ("estimate", "joints", "raw", "sim_truth")
CLIENT_OPS = ("subscribe", "unsubscribe", "publish", "command")


def schema_files():
    """Every schema file, as paths relative to api/schemas/."""
    return sorted(p.relative_to(SCHEMAS).as_posix() for p in SCHEMAS.rglob("*.json"))


def _load():
    docs = {}
    for rel in schema_files():
        path = SCHEMAS / rel
        with open(path, encoding="utf-8") as f:
            docs[rel] = json.load(f)
    resources = [
        (
            (SCHEMAS / rel).as_uri(),
            Resource.from_contents(doc, default_specification=DRAFT202012),
        )
        for rel, doc in docs.items()
    ]
    return docs, Registry().with_resources(resources)


DOCS, REGISTRY = _load()
_VALIDATORS = {}


def bundled(name, node=None, base=None, depth=0):
    """Schema `name` with every $ref replaced by its target (the schemas
    have no recursive references), so that validation needs no look-ups;
    a $ref beside other keywords becomes an allOf (its 2020-12 meaning)."""
    if node is None:
        node, base = DOCS[name], (SCHEMAS / name).as_uri()
    if depth > 50:
        raise ValueError(f"{name}: $refs nested too deep (a cycle?)")
    if isinstance(node, list):
        return [bundled(name, v, base, depth) for v in node]
    if not isinstance(node, dict):
        return node
    out = {k: bundled(name, v, base, depth) for k, v in node.items()
           if k not in ("$ref", "$defs", "$schema", "examples")}
    if "$ref" in node:
        target_uri = urllib.parse.urljoin(base, node["$ref"])
        resolved = REGISTRY.resolver(base_uri=base).lookup(node["$ref"]).contents
        target = bundled(name, resolved, target_uri.split("#")[0], depth + 1)
        if out.keys() <= {"description", "title"}:
            return target
        out["allOf"] = out.get("allOf", []) + [target]
    return out


def validator(name):
    """The validator of the schema file `name` (relative to api/schemas/):
    its bundled form, checked to give the same verdicts as the file with
    its references (by scripts/asyncapi_check.py)."""
    if name not in _VALIDATORS:
        if name not in DOCS:
            raise KeyError(f"no schema api/schemas/{name}")
        _VALIDATORS[name] = Draft202012Validator(bundled(name))
    return _VALIDATORS[name]


def referencing_validator(name):
    """The validator of schema file `name` through the registry, $refs
    resolved as a JSON Schema implementation resolves them."""
    uri = (SCHEMAS / name).as_uri()
    return Draft202012Validator({"$ref": uri}, registry=REGISTRY)


def schema_for(msg):
    """The schema file of one server message, or None when it is neither a
    known op nor a known topic."""
    if not isinstance(msg, dict):
        return None
    if "op" in msg:
        return f"server/{msg['op']}.json" if msg["op"] in SERVER_OPS else None
    if msg.get("topic") in TOPICS:
        return f"server/{msg['topic']}.json"
    return None


def errors(name, instance):
    """Violations of schema `name` by `instance`, as readable strings."""
    out = []
    for e in validator(name).iter_errors(instance):
        where = "/".join(str(p) for p in e.absolute_path) or "(root)"
        out.append(f"{name}: at {where}: {e.message[:300]}")
    return out


_FAST = {}
_CHECKED = {}


def fast_valid(name, instance):
    """Whether `instance` is valid against schema `name`, by jsonschema-rs
    (a second, compiled implementation, fast enough for every message of a
    1 kHz stream)."""
    if name not in _FAST:
        _FAST[name] = jsonschema_rs.Draft202012Validator(bundled(name))
    return _FAST[name].is_valid(instance)


def check_message(msg, cross_check=300):
    """Violations of one server message against its own schema. Every
    message goes through jsonschema-rs; the first `cross_check` of each
    kind, and every invalid one, also through jsonschema (the reference
    implementation), and the two must agree."""
    name = schema_for(msg)
    if name is None:
        return [f"not a known server message: {json.dumps(msg)[:200]}"]
    ok = fast_valid(name, msg)
    _CHECKED[name] = _CHECKED.get(name, 0) + 1
    if ok and _CHECKED[name] > cross_check:
        return []
    found = errors(name, msg)
    if ok == bool(found):
        found.append(f"{name}: jsonschema-rs says {'valid' if ok else 'invalid'}, jsonschema does not")
    return found
