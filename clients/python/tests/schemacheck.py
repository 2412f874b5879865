"""Holds a payload dataclass to a JSON Schema, recursively: the same
property names, the required ones exactly the fields without a default,
``null`` allowed exactly where the type says ``X | None``, and the JSON
type of every property (nested objects as nested dataclasses, arrays as
lists of the items' type). Resolves ``$ref`` across the files of
``api/schemas/`` and inside ``openapi.yaml``."""

from __future__ import annotations

import dataclasses
import json
import typing
from pathlib import Path
from typing import Any

from handd_client.models import _hints, _is_union, schema_fields

REPO = Path(__file__).resolve().parents[3]
API = REPO / "api" / "schemas"
OPENAPI = REPO / "openapi.yaml"

_docs: dict[Path, Any] = {}


def load(path: Path) -> Any:
    path = path.resolve()
    if path not in _docs:
        text = path.read_text()
        if path.suffix in (".yaml", ".yml"):
            import yaml

            _docs[path] = yaml.safe_load(text)
        else:
            _docs[path] = json.loads(text)
    return _docs[path]


def pointer(doc: Any, ptr: str) -> Any:
    node = doc
    for part in [p for p in ptr.split("/") if p]:
        node = node[part.replace("~1", "/").replace("~0", "~")]
    return node


def resolve(node: Any, base: Path) -> tuple[Any, Path]:
    """Follows ``$ref`` (a file relative to ``base``, a pointer, or both)."""
    while isinstance(node, dict) and "$ref" in node:
        file, _, ptr = node["$ref"].partition("#")
        if file:
            base = (base.parent / file).resolve()
        node = pointer(load(base), ptr)
    return node, base


def ref(spec: str) -> tuple[Any, Path]:
    """``"payload/estimate.json"``, ``"common.json#/$defs/Pose"`` (under
    api/schemas/) or ``"openapi.yaml#/components/schemas/Health"``."""
    file, _, ptr = spec.partition("#")
    base = OPENAPI if file == "openapi.yaml" else API / file
    return resolve(pointer(load(base), ptr), base)


def _is_null(node: Any, base: Path) -> bool:
    node, _ = resolve(node, base)
    return isinstance(node, dict) and node.get("type") == "null"


def split_null(node: Any, base: Path) -> tuple[bool, Any, Path]:
    """Whether the schema admits ``null``, and the schema of its non-null
    values."""
    node, base = resolve(node, base)
    t = node.get("type")
    if isinstance(t, list) and "null" in t:
        rest = [x for x in t if x != "null"]
        out = dict(node)
        out["type"] = rest[0] if len(rest) == 1 else rest
        if "enum" in out:
            out["enum"] = [e for e in out["enum"] if e is not None]
        return True, out, base
    if "oneOf" in node:
        nulls = [b for b in node["oneOf"] if _is_null(b, base)]
        others = [b for b in node["oneOf"] if not _is_null(b, base)]
        if len(others) == 1:
            inner, ibase = resolve(others[0], base)
            return bool(nulls), inner, ibase
    return False, node, base


def _json_type(node: dict) -> Any:
    if "type" in node:
        return node["type"]
    values = [node["const"]] if "const" in node else node.get("enum")
    if values:
        kinds = {type(v) for v in values}
        if kinds == {str}:
            return "string"
    return None


_PRIMITIVE = {str: "string", int: "integer", float: "number", bool: "boolean"}


class Options:
    """``required``: hold the required lists too; ``opaque``: paths (e.g.
    ``"CalibrationResult.report"``) the class keeps as a free dict."""

    def __init__(self, required: bool = True, opaque: frozenset[str] = frozenset()):
        self.required = required
        self.opaque = opaque


def check_type(tp: Any, node: Any, base: Path, path: str, errors: list[str],
               opt: Options, optional: bool = False) -> None:
    """``optional``: a property the schema does not require, whose default
    ``None`` in the class stands for an absent key."""
    nullable_s, inner, base = split_null(node, base)
    nullable_t = _is_union(tp) and type(None) in typing.get_args(tp)
    if nullable_t:
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        tp = args[0] if len(args) == 1 else typing.Union[tuple(args)]
    if nullable_s != nullable_t and not (optional and nullable_t):
        errors.append(f"{path}: the schema {'admits' if nullable_s else 'refuses'} null, "
                      f"the type {'admits' if nullable_t else 'refuses'} None")
    if tp is Any:
        return
    jt = _json_type(inner)
    origin = typing.get_origin(tp)
    if dataclasses.is_dataclass(tp):
        if jt != "object" or "properties" not in inner:
            errors.append(f"{path}: {tp.__name__} but the schema is not an object with properties")
            return
        check_class(tp, inner, base, path, errors, opt)
    elif origin is list:
        if jt != "array":
            errors.append(f"{path}: a list but the schema's type is {jt!r}")
        elif "items" in inner:
            (item,) = typing.get_args(tp)
            check_type(item, inner["items"], base, f"{path}[]", errors, opt)
    elif tp is dict or origin is dict:
        if jt != "object":
            errors.append(f"{path}: a dict but the schema's type is {jt!r}")
        elif "properties" in inner and path not in opt.opaque:
            errors.append(f"{path}: a free dict but the schema has properties {sorted(inner['properties'])}")
    elif tp in _PRIMITIVE:
        if jt != _PRIMITIVE[tp]:
            errors.append(f"{path}: {tp.__name__} but the schema's type is {jt!r}")
    else:
        errors.append(f"{path}: no rule for the type {tp!r}")


def check_class(cls: type, node: Any, base: Path, path: str, errors: list[str], opt: Options) -> None:
    node, base = resolve(node, base)
    props = node.get("properties", {})
    required = set(node.get("required", []))
    fields = {f.name: f for f in schema_fields(cls)}
    if set(fields) != set(props):
        errors.append(f"{path} ({cls.__name__}): fields only in the class {sorted(set(fields) - set(props))}, "
                      f"only in the schema {sorted(set(props) - set(fields))}")
    no_default = {n for n, f in fields.items()
                  if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING}
    if opt.required and no_default != required:
        errors.append(f"{path} ({cls.__name__}): required in the schema {sorted(required)}, "
                      f"without default in the class {sorted(no_default)}")
    hints = _hints(cls)
    for name in sorted(set(fields) & set(props)):
        optional = name not in required and fields[name].default is None
        check_type(hints[name], props[name], base, f"{path}.{name}", errors, opt, optional)


def mismatches(cls: type, spec: str, required: bool = True, opaque: tuple[str, ...] = ()) -> list[str]:
    """Every disagreement between ``cls`` and the schema at ``spec``."""
    node, base = ref(spec)
    errors: list[str] = []
    check_class(cls, node, base, cls.__name__, errors, Options(required, frozenset(opaque)))
    return errors
