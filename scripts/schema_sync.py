"""Checks that openapi.yaml's copies of the stream payloads agree with their source.

The source of truth of every stream payload is its JSON Schema in
api/schemas/payload/*.json (checked against live daemon messages by
scripts/stream_check.py). openapi.yaml describes the same objects by hand for
the HTTP answers (GET /v1/hand, GET /v1/jobs/{id}, GET /v1/estimates/latest)
and for the data of the events of GET /v1/estimates/stream. This script
resolves every $ref on both sides (files relative to the referring file, local
#/$defs, #/components/schemas), reduces each schema to a semantic form and
compares the two forms recursively:

- per value, the set of JSON types allowed, null included (type lists,
  oneOf/anyOf with a {"type": "null"} branch, enum or const with null);
- per type its constraints: enum/const sets; minimum, maximum, exclusive
  bounds, multipleOf; pattern, minLength, maxLength; items, prefixItems,
  minItems, maxItems, uniqueItems; property names, required sets,
  additionalProperties; oneOf/anyOf branches of the same type as a set;
- title, description, examples, $schema, $id, format and the other pure
  annotations are ignored. A keyword the script does not understand (not,
  if/then, patternProperties, OpenAPI 3.0's nullable, ...) is an error, never
  skipped.

additionalProperties (absent = true) is compared by direction, the one
difference that is only a warning: every payload schema is closed, while
openapi.yaml leaves its response objects open (as the Python client reads
them: it keeps keys a newer daemon adds), so "payload closed, openapi open"
is a warning (the copy still admits every real message); "openapi closed,
payload open" is an error (the copy would refuse messages the source admits).
--strict makes the warnings errors.

The pairing is checked too: every payload file is paired or listed as having
no counterpart; a payload whose description names an openapi component is
paired with it; every topic branch of openapi's StreamDataMessage is a checked
copy; the topic lists of StreamDataMessage and StreamEvent are
api/schemas/common.json#/$defs/Topic.

Prints every difference with its path and the JSON pointer on each side, and
a summary line; exits 1 on any difference, 0 when every pair agrees.

--self-test mutates in-memory copies of openapi.yaml (a dropped required
name, an added property, a changed leaf type, a nullable field made
non-nullable, a changed enum, a changed bound, a closed open object, a $ref
cycle, and three of the pairing) and exits 1 unless the comparison reports
every one; with --check the check follows when the self-test passes.

Usage: python scripts/schema_sync.py [--self-test [--check]] [--strict] [-v]
"""

import copy
import json
import pathlib
import re
import sys
import urllib.parse

import yaml

ROOT = pathlib.Path(__file__).resolve().parent.parent
PAYLOADS = ROOT / "api" / "schemas" / "payload"
COMMON = ROOT / "api" / "schemas" / "common.json"
OPENAPI = ROOT / "openapi.yaml"

# ---- the pairs ---------------------------------------------------------------
# payload name -> (openapi location, what the copy describes). A location is a
# JSON pointer into openapi.yaml, or ("topic", T): the `data` of the
# StreamDataMessage branch `if topic == T`.
PAIRS = {
    "estimate": ("#/components/schemas/Estimate",
                 "an entry of GET /v1/estimates/latest (LatestEstimates.estimates[])"),
    "status": ("#/components/schemas/Hand",
               "the body of GET /v1/hand (and of POST /v1/hand/<command>)"),
    "job": ("#/components/schemas/Job", "the body of GET /v1/jobs/{id}"),
    "joints": (("topic", "joints"), "the data of a joints event of GET /v1/estimates/stream"),
    "raw": (("topic", "raw"), "the data of a raw event of GET /v1/estimates/stream"),
}
# Payloads openapi.yaml has no copy of, and why (listed on every run).
NO_COUNTERPART = {
    "sim_truth": "no HTTP answer carries it; StreamDataMessage leaves the data of a "
                 "sim_truth event an open object (api/asyncapi.yaml describes it)",
}
# Deliberate differences between an HTTP copy and its stream payload, each
# with its reason: (payload name, logical path, what) -> reason, where `what`
# is the text of the difference as printed (e.g. "maximum 65535 vs absent").
# An entry that no longer matches a difference is an error (it would hide a
# future one). None at present: the HTTP answers are the stream payloads.
EXCEPTIONS = {
}

# ---- loading and $refs -----------------------------------------------------------


class SchemaError(Exception):
    """A schema the comparison cannot take (bad $ref, cycle, unknown keyword)."""


def load(path):
    with open(path, encoding="utf-8") as f:
        return yaml.safe_load(f) if path.suffix in (".yaml", ".yml") else json.load(f)


def rel(path):
    try:
        return path.relative_to(ROOT).as_posix()
    except ValueError:
        return str(path)


def esc(key):
    return str(key).replace("~", "~0").replace("/", "~1")


def unesc(raw):
    return urllib.parse.unquote(raw).replace("~1", "/").replace("~0", "~")


class Docs:
    """Loaded documents by path; `override` puts an in-memory copy in place of a file."""

    def __init__(self, override=None):
        self.docs = dict(override or {})

    def get(self, path):
        path = path.resolve()
        if path not in self.docs:
            if not path.is_file():
                raise SchemaError(f"no file {rel(path)}")
            self.docs[path] = load(path)
        return self.docs[path]

    def at(self, path, ptr):
        node = self.get(path)
        for raw in ptr.lstrip("#").lstrip("/").split("/") if ptr.strip("#/") else []:
            key = unesc(raw)
            if isinstance(node, list) and key.isdigit() and int(key) < len(node):
                node = node[int(key)]
            elif isinstance(node, dict) and key in node:
                node = node[key]
            else:
                raise SchemaError(f"no {ptr} in {rel(path)}")
        return node

    def resolve(self, path, ref):
        target, _, frag = ref.partition("#")
        if re.match(r"^[a-z][a-z0-9+.-]*:", target):
            raise SchemaError(f"$ref {ref} points outside the repository")
        file = (path.parent / target).resolve() if target else path.resolve()
        ptr = "#" + frag
        return file, ptr, self.at(file, ptr)


def label(path, ptr):
    return f"{rel(path)}{ptr}"


# ---- the semantic form -------------------------------------------------------------

TYPES = ("null", "boolean", "integer", "number", "string", "array", "object")
ANY_TYPES = ("null", "boolean", "number", "string", "array", "object")  # number covers integer
ANNOTATIONS = {"title", "description", "examples", "example", "$schema", "$id", "$comment",
               "$anchor", "$defs", "definitions", "format", "default", "deprecated",
               "readOnly", "writeOnly", "contentMediaType", "contentEncoding", "contentSchema",
               "externalDocs", "xml"}
NUM_KW = ("minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum", "multipleOf")
STR_KW = ("pattern", "minLength", "maxLength")
ARR_KW = ("minItems", "maxItems", "uniqueItems")
OBJ_KW = ("minProperties", "maxProperties")
STRUCT = {"type", "enum", "const", "$ref", "allOf", "anyOf", "oneOf", "items", "prefixItems",
          "properties", "required", "additionalProperties"}
KNOWN = STRUCT | set(NUM_KW) | set(STR_KW) | set(ARR_KW) | set(OBJ_KW)
DEFAULTS = {"minItems": 0, "uniqueItems": False, "minLength": 0, "minProperties": 0}
TYPE_KW = {"integer": NUM_KW, "number": NUM_KW, "string": STR_KW, "array": ARR_KW,
           "object": OBJ_KW, "boolean": (), "null": ()}


def canon(v):
    """A hashable, order-free form of a JSON value (1 and 1.0 alike)."""
    def fix(x):
        if isinstance(x, float) and x.is_integer():
            return int(x)
        if isinstance(x, list):
            return [fix(y) for y in x]
        if isinstance(x, dict):
            return {k: fix(y) for k, y in x.items()}
        return x
    return json.dumps(fix(v), sort_keys=True, ensure_ascii=False)


def is_type(v, t):
    if t == "null":
        return v is None
    if t == "boolean":
        return isinstance(v, bool)
    if t == "integer":
        return (isinstance(v, int) and not isinstance(v, bool)) or (
            isinstance(v, float) and v.is_integer())
    if t == "number":
        return isinstance(v, (int, float)) and not isinstance(v, bool)
    if t == "string":
        return isinstance(v, str)
    if t == "array":
        return isinstance(v, list)
    return isinstance(v, dict)


def num(v, where, key):
    if isinstance(v, str):  # YAML 1.1 reads 1e-3 as a string
        try:
            return float(v)
        except ValueError:
            pass
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise SchemaError(f"{where}: {key} is not a number: {v!r}")
    return v


class Alt:
    """One alternative of one JSON type: its constraints."""

    def __init__(self, t, loc):
        self.type = t
        self.loc = loc
        self.kw = {}            # scalar constraints; "enum" is a frozenset of canon()
        self.items = None       # Norm, or None = anything
        self.prefix = None      # [Norm], or None
        self.props = {}         # name -> Norm
        self.required = frozenset()
        self.additional = True  # True, False or a Norm

    def free(self):
        return (not self.kw and self.items is None and self.prefix is None and not self.props
                and not self.required and self.additional is True)

    def retyped(self, t):
        a = copy.copy(self)
        a.type = t
        return a


class Norm:
    """A schema as the set of JSON types it allows, each with its alternatives."""

    def __init__(self, loc, alts=None):
        self.loc = loc
        self.alts = alts if alts is not None else {}  # type -> [Alt]

    @staticmethod
    def any(loc):
        return Norm(loc, {t: [Alt(t, loc)] for t in ANY_TYPES})

    def is_any(self):
        return set(self.alts) >= set(ANY_TYPES) and all(
            a.free() for t in ANY_TYPES for a in self.alts[t])

    def types(self):
        if self.is_any():
            return "any"
        return "{" + ",".join(t for t in TYPES if t in self.alts) + "}"


class Normaliser:
    def __init__(self, docs):
        self.docs = docs
        self.problems = []  # (loc, text): keywords not understood (reported as errors)

    def norm(self, node, path, ptr, stack=()):
        loc = label(path, ptr)
        if node is True or node == {}:
            return Norm.any(loc)
        if node is False:
            return Norm(loc)
        if not isinstance(node, dict):
            raise SchemaError(f"{loc}: not a schema: {node!r}")
        for k in node:
            if k not in KNOWN and k not in ANNOTATIONS and not str(k).startswith("x-"):
                self.problems.append((loc, f"keyword {k!r} is not understood by schema_sync.py"
                                      + (" (OpenAPI 3.0; 3.1 writes type: [T, 'null'])"
                                         if k == "nullable" else "")))
        parts = [self.local(node, path, ptr, loc, stack)]
        if "$ref" in node:
            file, tptr, target = self.docs.resolve(path, node["$ref"])
            here = (file, tptr)
            if here in stack:
                chain = " -> ".join(label(p, q) for p, q in stack[stack.index(here):] + (here,))
                raise SchemaError(f"$ref cycle: {chain}")
            r = self.norm(target, file, tptr, stack + (here,))
            r.loc = f"{loc} -> {r.loc}"
            parts.append(r)
        for i, sub in enumerate(node.get("allOf", [])):
            parts.append(self.norm(sub, path, f"{ptr}/allOf/{i}", stack))
        for kw in ("oneOf", "anyOf"):
            if kw in node:
                branches = [self.norm(b, path, f"{ptr}/{kw}/{i}", stack)
                            for i, b in enumerate(node[kw])]
                parts.append(union(branches, f"{loc}/{kw}"))
        out = parts[0]
        for p in parts[1:]:
            out = intersect(out, p)
        out.loc = parts[1].loc if len(parts) > 1 and parts[0].is_any() and "$ref" in node else loc
        return out

    def local(self, node, path, ptr, loc, stack):
        """The node's own keywords (no $ref, allOf, oneOf, anyOf)."""
        t = node.get("type")
        if t is None:
            types = None
        else:
            types = [t] if isinstance(t, str) else list(t)
            for x in types:
                if x not in TYPES:
                    raise SchemaError(f"{loc}: unknown type {x!r}")
        values = None
        if "enum" in node:
            values = list(node["enum"])
        if "const" in node:
            c = canon(node["const"])
            values = [node["const"]] if values is None else [v for v in values if canon(v) == c]
        if types is None:
            if values is None:
                types = list(ANY_TYPES)
            else:
                types = [x for x in TYPES if any(is_type(v, x) for v in values)]
                if "integer" in types and all(
                        is_type(v, "integer") for v in values if is_type(v, "number")):
                    types.remove("number")
                else:
                    types = [x for x in types if x != "integer"]
        alts = {}
        for x in types:
            a = Alt(x, loc)
            if values is not None:
                vs = {canon(v) for v in values if is_type(v, x)}
                if not vs:
                    continue
                if x != "null" and not (x == "boolean" and len(vs) == 2):
                    a.kw["enum"] = frozenset(vs)
            for k in TYPE_KW[x]:
                if k in node and node[k] != DEFAULTS.get(k, object()):
                    v = node[k]
                    if k not in ("pattern", "uniqueItems"):
                        v = num(v, loc, k)
                    a.kw[k] = v
            if x == "array":
                if "items" in node:
                    a.items = self.norm(node["items"], path, f"{ptr}/items", stack)
                    if a.items.is_any():
                        a.items = None
                if "prefixItems" in node:
                    a.prefix = [self.norm(s, path, f"{ptr}/prefixItems/{i}", stack)
                                for i, s in enumerate(node["prefixItems"])]
            if x == "object":
                for name, s in (node.get("properties") or {}).items():
                    a.props[name] = self.norm(s, path, f"{ptr}/properties/{esc(name)}", stack)
                a.required = frozenset(node.get("required") or [])
                ap = node.get("additionalProperties", True)
                if ap is True or ap == {}:
                    a.additional = True
                elif ap is False:
                    a.additional = False
                else:
                    a.additional = self.norm(ap, path, f"{ptr}/additionalProperties", stack)
            alts[x] = [a]
        return Norm(loc, alts)


def eff(n, t):
    """n's alternatives for type t (an integer may be a number)."""
    if t in n.alts:
        return n.alts[t]
    if t == "integer" and "number" in n.alts:
        return [a.retyped("integer") for a in n.alts["number"]]
    return []


def intersect(a, b):
    """Both a and b (allOf, $ref with siblings)."""
    if a.is_any():
        return Norm(b.loc, dict(b.alts))
    if b.is_any():
        return Norm(a.loc, dict(a.alts))
    out = {}
    for t in TYPES:
        if t == "integer" and "integer" not in a.alts and "integer" not in b.alts:
            continue  # two numbers make a number, not also an integer
        la, lb = eff(a, t), eff(b, t)
        if la and lb:
            out[t] = [alt_and(x, y) for x in la for y in lb]
    return Norm(a.loc, out)


LOWER = {"minimum", "exclusiveMinimum", "minItems", "minLength", "minProperties"}
UPPER = {"maximum", "exclusiveMaximum", "maxItems", "maxLength", "maxProperties"}


def alt_and(x, y):
    if x.free():
        return y.retyped(x.type)
    if y.free():
        return x.retyped(x.type)
    a = copy.copy(x)
    a.kw = dict(x.kw)
    for k, v in y.kw.items():
        if k not in a.kw or a.kw[k] == v:
            a.kw[k] = v
        elif k in LOWER:
            a.kw[k] = max(a.kw[k], v)
        elif k in UPPER:
            a.kw[k] = min(a.kw[k], v)
        elif k == "enum":
            a.kw[k] = a.kw[k] & v
        elif k == "uniqueItems":
            a.kw[k] = a.kw[k] or v
        else:
            raise SchemaError(f"{x.loc} and {y.loc}: two different {k} together")
    if x.items is not None and y.items is not None:
        a.items = intersect(x.items, y.items)
    else:
        a.items = x.items or y.items
    if x.prefix is not None and y.prefix is not None:
        raise SchemaError(f"{x.loc} and {y.loc}: two prefixItems together")
    a.prefix = x.prefix or y.prefix
    a.props = dict(x.props)
    for k, v in y.props.items():
        a.props[k] = intersect(a.props[k], v) if k in a.props else v
    a.required = x.required | y.required
    if x.additional is True:
        a.additional = y.additional if not y.props or y.additional is True else None
    elif y.additional is True:
        a.additional = x.additional if not x.props else None
    else:
        a.additional = None
    if a.additional is None:
        raise SchemaError(f"{x.loc} and {y.loc}: additionalProperties across allOf/$ref "
                          "siblings is not understood by schema_sync.py")
    return a


def union(branches, loc):
    """Any of the branches (oneOf, anyOf): alternatives per type."""
    out = {}
    for b in branches:
        for t, alts in b.alts.items():
            out.setdefault(t, []).extend(alts)
    for t, alts in list(out.items()):
        if any(a.free() for a in alts):
            out[t] = [next(a for a in alts if a.free())]
            continue
        kept = []
        for a in alts:
            for i, k in enumerate(kept):
                if not diff_alt(a, k, "", a.loc, k.loc):
                    break
                if "enum" in a.kw and "enum" in k.kw:
                    a2, k2 = copy.copy(a), copy.copy(k)
                    a2.kw = {**a.kw, "enum": frozenset()}
                    k2.kw = {**k.kw, "enum": frozenset()}
                    if not diff_alt(a2, k2, "", a.loc, k.loc):
                        m = copy.copy(k)
                        m.kw = {**k.kw, "enum": k.kw["enum"] | a.kw["enum"]}
                        kept[i] = m
                        break
            else:
                kept.append(a)
        out[t] = kept
    if "number" in out and any(a.free() for a in out["number"]):
        out.pop("integer", None)
    return Norm(loc, out)


# ---- the comparison ------------------------------------------------------------------


class Diff:
    def __init__(self, severity, path, what, left, right):
        self.severity, self.path, self.what, self.left, self.right = (
            severity, path, what, left, right)

    def line(self):
        return f"{self.path}: {self.what}"


def fmt(v):
    if isinstance(v, frozenset):
        return "{" + ",".join(sorted(json.loads(x) if isinstance(json.loads(x), str) else x
                                     for x in v)) + "}"
    if isinstance(v, bool):
        return "true" if v else "false"
    return json.dumps(v) if isinstance(v, str) else str(v)


def names(s):
    return "{" + ",".join(sorted(s)) + "}"


def where(loc, alt_loc):
    """A value's place, with the place of its branch when that is elsewhere."""
    return loc if alt_loc in loc else f"{loc} (branch {alt_loc})"


def diff_norm(a, b, path):
    """Differences of payload form a and openapi form b at logical path."""
    out = []
    if a.is_any() and b.is_any():
        return out
    ta = set(a.alts)
    tb = set(b.alts)
    if ta != tb or a.is_any() != b.is_any():
        out.append(Diff("error", path, f"types {a.types()} vs {b.types()}", a.loc, b.loc))
    for t in TYPES:
        if t not in ta or t not in tb:
            continue
        la, lb = a.alts[t], b.alts[t]
        if len(la) == 1 and len(lb) == 1:
            out += diff_alt(la[0], lb[0], path, where(a.loc, la[0].loc), where(b.loc, lb[0].loc))
            continue
        left, right = list(la), list(lb)
        for x in list(left):
            for y in right:
                if not diff_alt(x, y, path, x.loc, y.loc):
                    left.remove(x)
                    right.remove(y)
                    break
        if len(left) == 1 and len(right) == 1:
            out += diff_alt(left[0], right[0], f"{path}<{t}>", left[0].loc, right[0].loc)
        elif left or right:
            out.append(Diff("error", path, f"{t} branches: {len(la)} vs {len(lb)}, "
                            f"{len(left)} payload and {len(right)} openapi branches unmatched",
                            " ".join(x.loc for x in left) or a.loc,
                            " ".join(y.loc for y in right) or b.loc))
    return out


def diff_alt(x, y, path, la, lb):
    out = []
    for k in sorted(set(x.kw) | set(y.kw)):
        vx, vy = x.kw.get(k), y.kw.get(k)
        if vx != vy:
            out.append(Diff("error", path, f"{k} {fmt(vx) if k in x.kw else 'absent'} vs "
                            f"{fmt(vy) if k in y.kw else 'absent'}", la, lb))
    if x.type == "array":
        ix = x.items or Norm.any(la)
        iy = y.items or Norm.any(lb)
        out += diff_norm(ix, iy, f"{path}[]")
        px, py = x.prefix or [], y.prefix or []
        if len(px) != len(py):
            out.append(Diff("error", path, f"prefixItems {len(px)} vs {len(py)}", la, lb))
        for i, (p, q) in enumerate(zip(px, py)):
            out += diff_norm(p, q, f"{path}[{i}]")
    if x.type == "object":
        for n in sorted(set(x.props) - set(y.props)):
            out.append(Diff("error", path, f"property {n} only in payload", x.props[n].loc, lb))
        for n in sorted(set(y.props) - set(x.props)):
            out.append(Diff("error", path, f"property {n} only in openapi", la, y.props[n].loc))
        if x.required != y.required:
            parts = []
            if x.required - y.required:
                parts.append(f"only in payload {names(x.required - y.required)}")
            if y.required - x.required:
                parts.append(f"only in openapi {names(y.required - x.required)}")
            out.append(Diff("error", path, "required " + "; ".join(parts), la, lb))
        ax, ay = x.additional, y.additional
        if isinstance(ax, Norm) or isinstance(ay, Norm):
            out += diff_norm(ax if isinstance(ax, Norm) else Norm.any(la) if ax else Norm(la),
                             ay if isinstance(ay, Norm) else Norm.any(lb) if ay else Norm(lb),
                             f"{path}.*")
        elif ax is False and ay is True:
            out.append(Diff("warning", path, "additionalProperties false vs true (absent)",
                            la, lb))
        elif ax is True and ay is False:
            out.append(Diff("error", path, "additionalProperties true vs false: openapi "
                            "refuses keys the payload admits", la, lb))
        for n in sorted(set(x.props) & set(y.props)):
            out += diff_norm(x.props[n], y.props[n], f"{path}.{n}")
    return out


# ---- pairs and checks ----------------------------------------------------------------


def topic_branches(oa):
    """StreamDataMessage's `if topic == T then data` branches: T -> (index, data)."""
    sdm = oa.get("components", {}).get("schemas", {}).get("StreamDataMessage", {})
    out = {}
    for i, br in enumerate(sdm.get("allOf", [])):
        t = br.get("if", {}).get("properties", {}).get("topic", {}).get("const")
        data = br.get("then", {}).get("properties", {}).get("data")
        if t is not None and data is not None:
            out[t] = (i, data)
    return out


def locate(oa, where):
    """(JSON pointer, display name) of an openapi location."""
    if isinstance(where, tuple):
        _, topic = where
        br = topic_branches(oa)
        if topic not in br:
            raise SchemaError(f"openapi.yaml: StreamDataMessage has no branch for topic {topic}")
        return (f"#/components/schemas/StreamDataMessage/allOf/{br[topic][0]}/then/properties/data",
                f"StreamDataMessage[{topic}].data")
    return where, where.rsplit("/", 1)[-1]


def compare_pair(docs, name, where):
    """(display name, openapi pointer, [Diff]) of one pair."""
    oa = docs.get(OPENAPI)
    ptr, disp = locate(oa, where)
    n = Normaliser(docs)
    p = PAYLOADS / f"{name}.json"
    a = n.norm(docs.get(p), p, "#")
    b = n.norm(docs.at(OPENAPI, ptr), OPENAPI, ptr)
    seen = set()
    bad = [Diff("error", loc, text, loc, loc) for loc, text in n.problems
           if not ((loc, text) in seen or seen.add((loc, text)))]
    return disp, ptr, bad + diff_norm(a, b, disp)


def structure_checks(docs):
    """Errors of the pairing itself and of openapi's topic lists."""
    errs = []
    files = sorted(p.stem for p in PAYLOADS.glob("*.json"))
    for f in files:
        if (f in PAIRS) == (f in NO_COUNTERPART):
            errs.append(f"payload/{f}.json: in {'both' if f in PAIRS else 'neither'} of PAIRS "
                        "and NO_COUNTERPART of scripts/schema_sync.py")
    for f in sorted((set(PAIRS) | set(NO_COUNTERPART)) - set(files)):
        errs.append(f"scripts/schema_sync.py names payload {f}, which has no api/schemas/payload/{f}.json")
    oa = docs.get(OPENAPI)
    for f in files:
        desc = docs.get(PAYLOADS / f"{f}.json").get("description", "")
        for m in re.findall(r"components\.schemas\.([A-Za-z0-9_]+)", desc):
            want = f"#/components/schemas/{m}"
            if f not in PAIRS or PAIRS[f][0] != want:
                errs.append(f"payload/{f}.json's description names openapi.yaml {want}, "
                            "but the pair of schema_sync.py is not it")
    branches = topic_branches(oa)
    for t, (i, data) in sorted(branches.items()):
        if t not in PAIRS:
            errs.append(f"openapi.yaml StreamDataMessage/allOf/{i}: topic {t}'s data is a copy "
                        "no pair checks")
        elif isinstance(PAIRS[t][0], str) and data.get("$ref") != PAIRS[t][0]:
            errs.append(f"openapi.yaml StreamDataMessage/allOf/{i}: topic {t}'s data is not "
                        f"$ref {PAIRS[t][0]}, the copy checked")
    topics = set(docs.at(COMMON, "#/$defs/Topic")["enum"])
    if topics != set(files):
        errs.append(f"common.json Topic {names(topics)} vs payload files {names(files)}")
    schemas = oa.get("components", {}).get("schemas", {})
    lists = [("StreamDataMessage", "topic", topics),
             ("StreamEvent", "event", topics | {"dropped"})]
    for comp, prop, want in lists:
        got = set(schemas.get(comp, {}).get("properties", {}).get(prop, {}).get("enum", []))
        if got != want:
            parts = []
            if want - got:
                parts.append(f"missing {names(want - got)}")
            if got - want:
                parts.append(f"extra {names(got - want)}")
            errs.append(f"openapi.yaml#/components/schemas/{comp}/properties/{prop}/enum: "
                        f"{'; '.join(parts)} (api/schemas/common.json#/$defs/Topic)")
    return errs


def run(docs, strict=False, verbose=False, quiet=False):
    """Compares every pair; returns (errors, warnings, lines)."""
    lines = []
    errors = warnings = 0
    for e in structure_checks(docs):
        lines.append(f"  ERROR {e}")
        errors += 1
    used = set()
    for name, (where, what) in PAIRS.items():
        try:
            disp, ptr, diffs = compare_pair(docs, name, where)
        except SchemaError as e:
            lines.append(f"pair payload/{name}.json <-> openapi.yaml {where} ({what})")
            lines.append(f"  ERROR {e}")
            errors += 1
            continue
        lines.append(f"pair payload/{name}.json <-> openapi.yaml{ptr} ({what})")
        warn = []
        for d in diffs:
            key = (name, d.path, d.what)
            if key in EXCEPTIONS:
                used.add(key)
                lines.append(f"  excepted {d.line()}  [{EXCEPTIONS[key]}]")
                continue
            if d.severity == "warning" and not strict:
                warn.append(d)
                continue
            errors += 1
            lines.append(f"  ERROR {d.line()}")
            if d.path != d.left:  # (a keyword not understood names its place as its path)
                lines.append(f"        payload: {d.left}")
                lines.append(f"        openapi: {d.right}")
        warnings += len(warn)
        if warn and verbose:
            for d in warn:
                lines.append(f"  warning {d.line()}")
                lines.append(f"        payload: {d.left}")
                lines.append(f"        openapi: {d.right}")
        elif warn:
            lines.append(f"  warning: open in openapi, closed in the payload (additionalProperties): "
                         f"{', '.join(d.path for d in warn)}")
    for key in sorted(set(EXCEPTIONS) - used):
        lines.append(f"  ERROR exception {key} of schema_sync.py matches no difference")
        errors += 1
    for name, why in NO_COUNTERPART.items():
        lines.append(f"no counterpart: payload/{name}.json ({why})")
    return errors, warnings, lines


def summary(errors, warnings):
    return (f"schema_sync: {len(PAIRS)} pairs checked (" + ", ".join(PAIRS) + f"), "
            f"{len(NO_COUNTERPART)} payload without a counterpart ("
            + ", ".join(NO_COUNTERPART) + f"): {errors} differences, {warnings} warnings")


# ---- self-test -------------------------------------------------------------------


def walk(doc, node, path, seen):
    """(node, path) of every schema under node, $refs followed within doc."""
    if not isinstance(node, dict) or id(node) in seen:
        return
    seen.add(id(node))
    yield node, path
    if isinstance(node.get("$ref"), str) and node["$ref"].startswith("#/"):
        target = doc
        for raw in node["$ref"][2:].split("/"):
            target = target[unesc(raw)]
        yield from walk(doc, target, path, seen)
    for k, s in (node.get("properties") or {}).items():
        yield from walk(doc, s, f"{path}.{k}", seen)
    if isinstance(node.get("items"), dict):
        yield from walk(doc, node["items"], f"{path}[]", seen)
    for kw in ("oneOf", "anyOf", "allOf"):
        for i, s in enumerate(node.get(kw, [])):
            yield from walk(doc, s, f"{path}/{kw}/{i}", seen)


def root_node(doc, ptr):
    node = doc
    for raw in ptr[2:].split("/"):
        node = node[int(raw)] if isinstance(node, list) else node[unesc(raw)]
    while set(node) - ANNOTATIONS == {"$ref"}:
        node = root_node(doc, node["$ref"])
    return node


def first(doc, root, disp, pred):
    return next(((n, p) for n, p in walk(doc, root, disp, set()) if pred(n)), (None, None))


LEAF = ("integer", "number", "string", "boolean")


def mutations(doc, root, disp):
    """(name, what, apply, expect) of each mutation of the openapi copy rooted at root:
    apply() edits doc in place; expect, when given, must be in the reported line."""
    out = []
    req = root.get("required") or []
    if req:
        out.append(("drop_required", f"{disp}.required - {req[-1]}", lambda: req.pop(), None))
    out.append(("add_property", f"{disp}.zz_mutant",
                lambda: root.setdefault("properties", {}).__setitem__("zz_mutant", {"type": "string"}), None))
    leaf = lambda n: n.get("type") in LEAF and "enum" not in n and "const" not in n
    n, p = first(doc, root, disp, leaf)
    if n is not None:
        new = "string" if n["type"] != "string" else "integer"
        out.append(("leaf_type", f"{p}: {n['type']} -> {new}",
                    lambda n=n, new=new: n.__setitem__("type", new), None))
    nullable = lambda n: (isinstance(n.get("type"), list) and "null" in n["type"]) or any(
        b.get("type") == "null" for kw in ("oneOf", "anyOf") for b in n.get(kw, []))
    n, p = first(doc, root, disp, nullable)
    if n is not None:
        def drop_null(n=n):
            if isinstance(n.get("type"), list):
                n["type"] = [t for t in n["type"] if t != "null"]
            for kw in ("oneOf", "anyOf"):
                if kw in n:
                    n[kw] = [b for b in n[kw] if b.get("type") != "null"]
        out.append(("drop_null", f"{p}: nullable -> not nullable", drop_null, None))
    else:  # no nullable field: the other way round
        n, p = first(doc, root, disp, leaf)
        if n is not None:
            out.append(("add_null", f"{p}: {n['type']} -> [{n['type']}, null] (no nullable field)",
                        lambda n=n: n.__setitem__("type", [n["type"], "null"]), None))
    n, p = first(doc, root, disp, lambda n: "enum" in n or "const" in n)
    if n is not None:
        if "enum" in n:
            out.append(("change_enum", f"{p}.enum - {n['enum'][-1]}", lambda n=n: n["enum"].pop(), None))
        else:
            out.append(("change_enum", f"{p}.const", lambda n=n: n.__setitem__("const", "zz_mutant"), None))
    else:
        out.append(("change_enum", None, None, None))
    bounds = ("minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum", "minItems", "maxItems")
    n, p = first(doc, root, disp, lambda n: any(k in n for k in bounds))
    if n is not None:
        k = next(k for k in bounds if k in n)
        out.append(("change_bound", f"{p}.{k} + 1",
                    lambda n=n, k=k, p=p: n.__setitem__(k, num(n[k], p, k) + 1), None))
    n, p = first(doc, root, disp, lambda n: n.get("type") in ("object", ["object", "null"])
                 and not n.get("properties") and "additionalProperties" not in n)
    if n is not None:
        out.append(("close_open_object", f"{p}: additionalProperties false",
                    lambda n=n: n.__setitem__("additionalProperties", False), "additionalProperties"))
    else:
        out.append(("close_open_object", None, None, None))

    def cycle():
        schemas = doc["components"]["schemas"]
        schemas["ZzCycleA"] = {"type": "object", "properties": {"b": {"$ref": "#/components/schemas/ZzCycleB"}}}
        schemas["ZzCycleB"] = {"$ref": "#/components/schemas/ZzCycleA"}
        root.setdefault("properties", {})["zz_cycle"] = {"$ref": "#/components/schemas/ZzCycleA"}
    out.append(("ref_cycle", f"{disp}.zz_cycle -> ZzCycleA -> ZzCycleB -> ZzCycleA", cycle,
                "$ref cycle"))
    return out


def outcome(docs, name, where):
    """The error lines one pair reports (a crash is one line too)."""
    try:
        _, _, diffs = compare_pair(docs, name, where)
    except SchemaError as e:
        return {f"schema error: {e}"}
    except RecursionError:
        return {"crash: RecursionError (a $ref cycle not detected)"}
    return {d.line() for d in diffs if d.severity == "error"}


def run_errors(docs):
    _, _, lines = run(docs)
    return {x.strip() for x in lines if x.strip().startswith("ERROR")}


def global_mutations(doc):
    """(name, what, apply, expect) of mutations of the pairing and the topic lists."""
    schemas = doc["components"]["schemas"]
    out = []
    event = schemas["StreamEvent"]["properties"]["event"]["enum"]
    out.append(("topic_list", f"StreamEvent.event.enum - {event[0]}",
                lambda: event.pop(0), "StreamEvent"))
    out.append(("unchecked_copy", "StreamDataMessage: a sim_truth branch with an inline data",
                lambda: schemas["StreamDataMessage"]["allOf"].append(
                    {"if": {"properties": {"topic": {"const": "sim_truth"}}},
                     "then": {"properties": {"data": {"type": "object"}}}}),
                "no pair checks"))
    est = PAIRS["estimate"][0]
    out.append(("wrong_branch_ref", "StreamDataMessage[estimate].data -> $ref Hand",
                lambda: next(b for b in schemas["StreamDataMessage"]["allOf"]
                             if b["if"]["properties"]["topic"].get("const") == "estimate")
                ["then"]["properties"]["data"].__setitem__("$ref", "#/components/schemas/Hand"),
                est))
    return out


def self_test():
    """Every mutation of a copy of openapi.yaml must add an error; 0 when all do."""
    base_doc = load(OPENAPI)
    missed = total = 0

    def verdict(label, what, got, expect):
        nonlocal missed, total
        total += 1
        hit = sorted(g for g in got if expect is None or expect in g)
        if hit:
            print(f"  caught {label} ({what}): {hit[0]}")
        else:
            missed += 1
            print(f"  MISSED {label} ({what}): " + (f"no difference reported" if not got else
                  f"not the expected one ({expect!r}): {sorted(got)[0]}"))

    for name, (where, _) in PAIRS.items():
        base = outcome(Docs(), name, where)
        ptr, disp = locate(base_doc, where)
        count = len(mutations(copy.deepcopy(base_doc), root_node(base_doc, ptr), disp))
        for i in range(count):
            doc = copy.deepcopy(base_doc)  # a fresh copy per mutation
            mname, what, apply, expect = mutations(doc, root_node(doc, ptr), disp)[i]
            if apply is None:
                print(f"  n/a    {name}/{mname}: the copy has no such field")
                continue
            apply()
            verdict(f"{name}/{mname}", what,
                    outcome(Docs({OPENAPI.resolve(): doc}), name, where) - base, expect)
    base = run_errors(Docs())
    for i in range(len(global_mutations(copy.deepcopy(base_doc)))):
        doc = copy.deepcopy(base_doc)
        mname, what, apply, expect = global_mutations(doc)[i]
        apply()
        verdict(f"pairing/{mname}", what, run_errors(Docs({OPENAPI.resolve(): doc})) - base, expect)
    print(f"schema_sync self-test: {total - missed} of {total} mutations caught over "
          f"{len(PAIRS)} pairs and the pairing" + (f", {missed} MISSED" if missed else ""))
    return 1 if missed else 0


def main(argv):
    flags = ("--self-test", "--check", "--strict", "-v", "--verbose")
    if any(a not in flags for a in argv):
        print(__doc__.strip().rsplit("\n", 1)[-1], file=sys.stderr)
        return 2
    rc = 0
    if "--self-test" in argv:
        rc = self_test()
        if "--check" not in argv or rc:
            return rc
    errors, warnings, lines = run(Docs(), strict="--strict" in argv,
                                  verbose="-v" in argv or "--verbose" in argv)
    print("\n".join(lines))
    print(summary(errors, warnings))
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
