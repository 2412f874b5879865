"""The stream message schemas of api/schemas/ (JSON Schema draft 2020-12),
loaded once into a referencing registry, with one validator per message kind.

`validator(name)` gives the validator of one schema file (e.g.
"server/estimate.json"); `check_message(msg)` picks the server message's
schema by its `op` or `topic` and returns the list of violations (empty when
it is valid). Used by scripts/stream_check.py (messages of a live daemon) and
scripts/asyncapi_check.py (the documents themselves).
"""

import json
import pathlib

from jsonschema import Draft202012Validator
from referencing import Registry, Resource
from referencing.jsonschema import DRAFT202012

ROOT = pathlib.Path(__file__).resolve().parent.parent
SCHEMAS = ROOT / "api" / "schemas"

SERVER_OPS = ("hello", "subscribed", "unsubscribed", "ok", "error", "dropped")
TOPICS = ("estimate", "joints", "raw", "status", "job")
PER_FINGER = ("estimate", "joints", "raw")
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


def validator(name):
    """The validator of the schema file `name` (relative to api/schemas/)."""
    if name not in _VALIDATORS:
        if name not in DOCS:
            raise KeyError(f"no schema api/schemas/{name}")
        uri = (SCHEMAS / name).as_uri()
        _VALIDATORS[name] = Draft202012Validator({"$ref": uri}, registry=REGISTRY)
    return _VALIDATORS[name]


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


def check_message(msg):
    """Violations of one server message against its own schema."""
    name = schema_for(msg)
    if name is None:
        return [f"not a known server message: {json.dumps(msg)[:200]}"]
    return errors(name, msg)
