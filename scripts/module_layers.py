#!/usr/bin/env python3
"""The layering of src/ and crates/handd-core/src: every top-level module uses
only the modules listed above it in the layout list of src/lib.rs (the core
crate's modules head that list, and src/lib.rs re-exports them), and inside
every module no two submodules import each other in a circle. Test code (files with "test" in
their name or under a tests/ folder, and everything after a file's first
#[cfg(test)]) and comments
are left out: tests may use the simulator as a fixture.

    python3 scripts/module_layers.py [--self-test] [--root src --root crates/handd-core/src]

Exits 1 naming every import that breaks the order and every circle.
"""
import argparse
import collections
import os
import re
import sys


def code(path):
    """A file's non-test, non-comment text."""
    src = open(path, encoding="utf-8").read()
    cut = src.find("#[cfg(test)]")
    if cut >= 0:
        src = src[:cut]
    return "\n".join(l for l in src.split("\n") if not l.lstrip().startswith("//"))


def is_test(parts):
    """A path (its components) of test code: a file or folder named for tests."""
    return any("test" in p for p in parts)


def names_in_groups(src, prefix):
    """Names `x` in `prefix{..., x::..., x, ...}` groups."""
    out = set()
    for grp in re.findall(re.escape(prefix) + r"\{([^}]*)\}", src, re.S):
        for part in grp.split(","):
            m = re.match(r"\s*([a-z_][a-z0-9_]*)", part)
            if m:
                out.add(m.group(1))
    return out


def top_level_edges(root):
    mods = set()
    for e in os.listdir(root):
        p = os.path.join(root, e)
        if os.path.isdir(p):
            mods.add(e)
        elif e.endswith(".rs") and e not in ("lib.rs", "main.rs"):
            mods.add(e[:-3])
    mods.discard("bin")
    edges = collections.defaultdict(set)
    for dp, _, fs in os.walk(root):
        for f in fs:
            rel = os.path.relpath(os.path.join(dp, f), root).split(os.sep)
            if not f.endswith(".rs") or is_test(rel):
                continue
            top = rel[0][:-3] if rel[0].endswith(".rs") else rel[0]
            if top not in mods:
                continue
            src = code(os.path.join(dp, f))
            used = set(re.findall(r"crate::([a-z_][a-z0-9_]*)", src)) | names_in_groups(src, "crate::")
            for m in used:
                if m in mods and m != top:
                    edges[top].add(m)
    return mods, edges


def inner_edges(root):
    """Per module folder: its submodules' imports of each other."""
    out = {}
    for base, dirs, files in os.walk(root):
        rel = os.path.relpath(base, root)
        if rel == "." or is_test(rel.split(os.sep)):
            continue
        dirs[:] = [d for d in dirs if not is_test([d])]
        path = "crate::" + rel.replace(os.sep, "::")
        subs = {f[:-3] for f in files if f.endswith(".rs") and f != "mod.rs"} | set(dirs)
        edges = collections.defaultdict(set)

        def add(me, src, own_super):
            used = set(re.findall(re.escape(path) + r"::([a-z_][a-z0-9_]*)", src))
            used |= names_in_groups(src, path + "::")
            if own_super:
                used |= set(re.findall(r"(?<![:\w])super::([a-z_][a-z0-9_]*)", src))
                used |= names_in_groups(src, "super::")
            for m in used:
                if m in subs and m != me:
                    edges[me].add(m)

        for f in files:
            if f.endswith(".rs") and f != "mod.rs" and "test" not in f:
                add(f[:-3], code(os.path.join(base, f)), True)
        for d in dirs:
            for b2, _, fs2 in os.walk(os.path.join(base, d)):
                for f in fs2:
                    if f.endswith(".rs") and not is_test(os.path.relpath(os.path.join(b2, f), base).split(os.sep)):
                        own = b2 == os.path.join(base, d) and f == "mod.rs"
                        add(d, code(os.path.join(b2, f)), own)
        out[path] = edges
    return out


def circles(edges):
    """Strongly connected components of more than one node (Tarjan)."""
    index, low, stack, on, found = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(edges.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    sys.setrecursionlimit(10000)
    for v in sorted(edges):
        if v not in index:
            visit(v)
    return found


def layer_order(lib_rs):
    return re.findall(r"^//! - \[`([a-z_][a-z0-9_]*)`\]", open(lib_rs, encoding="utf-8").read(), re.M)


def problems(order, mods, edges, inner):
    out = []
    for m in sorted(mods - set(order)):
        out.append(f"module {m} is not in the layout list of src/lib.rs")
    for a in sorted(edges):
        for b in sorted(edges[a]):
            if a in order and b in order and order.index(b) > order.index(a):
                out.append(f"{a} uses {b}, which is listed below it")
    for c in circles(edges):
        out.append("circle of imports among top-level modules: " + ", ".join(c))
    for path, e in sorted(inner.items()):
        for c in circles(e):
            out.append(f"circle of imports inside {path}: " + ", ".join(c))
    return out


def self_test():
    order = ["a", "b", "c"]
    good = {"b": {"a"}, "c": {"a", "b"}}
    assert problems(order, set(order), good, {}) == [], "a clean graph is clean"
    up = {"a": {"b"}}
    assert any("a uses b" in p for p in problems(order, set(order), up, {})), "an upward use is found"
    loop = {"x": {"y"}, "y": {"x"}}
    assert any("inside crate::m" in p for p in problems([], set(), {}, {"crate::m": loop})), "a circle is found"
    assert any("not in the layout" in p for p in problems(order, {"a", "b", "c", "d"}, good, {})), "an unlisted module is found"
    print("module_layers self-test: a clean graph passes; an upward use, a circle and an unlisted module fail")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", action="append", help="a crate's source folder; the first one's lib.rs holds the layout list")
    ap.add_argument("--self-test", action="store_true")
    a = ap.parse_args()
    if a.self_test:
        self_test()
    roots = a.root or ["src", os.path.join("crates", "handd-core", "src")]
    order = layer_order(os.path.join(roots[0], "lib.rs"))
    mods, edges, inner = set(), collections.defaultdict(set), {}
    for root in roots:
        m, e = top_level_edges(root)
        mods |= m
        for k, v in e.items():
            edges[k] |= v
        inner.update({f"{root}: {k}": v for k, v in inner_edges(root).items()})
    found = problems(order, mods, edges, inner)
    # The core crate's own list must be the head of the whole list, in order.
    for root in roots[1:]:
        own = layer_order(os.path.join(root, "lib.rs"))
        if own != order[: len(own)]:
            found.append(f"the layout list of {root}/lib.rs is not the head of {roots[0]}/lib.rs's")
    for p in found:
        print("module_layers:", p)
    if found:
        sys.exit(1)
    print(f"module_layers: {len(order)} top-level modules in order, no circle inside any module")


if __name__ == "__main__":
    main()
