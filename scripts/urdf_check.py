#!/usr/bin/env python3
"""Checks handd's URDF export with urchin (a URDF parser with forward
kinematics, independent of handd).

For the built-in model and for an unlike one (three fingers of 3, 2 and 1
links, other boxes, random rest rotations, coupled stiffness, names XML must
escape), installed in a live daemon with PUT /v1/model:

- GET /v1/model/urdf answers 200 application/xml, byte for byte what
  `handd model urdf --model FILE` writes (to a file and to stdout);
- urchin loads it; the links and joints are exactly the expected names,
  every compliant joint is three revolute joints about x, y, z, and every
  link carries its box as visual and collision geometry;
- the `handd:stiffness` of every joint is the model's (read with lxml);
- at N random deflections θ, urchin's forward kinematics with the joint
  positions computed here (the intrinsic X-Y-Z Euler angles of exp(θ), by
  Rodrigues' formula and atan2) equals handd's own forward kinematics
  (`examples/urdf_fk`) to 1e-9 m and 1e-9 rad.

It also checks that a model whose names collide in URDF gets 409 and a
clear error from the command, and that a bad model file fails cleanly.

Usage: urdf_check.py --handd BIN --fk BIN [--samples 500] [--seed 1]
Only loopback traffic; the daemon is started on 127.0.0.1:0 and stopped
by its PID. Exits 1 with the reasons on any failure.
"""

import argparse
import json
import math
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
from lxml import etree
from urchin import URDF

NS = "urn:handd:urdf"
TOL = 1e-9


def rodrigues(theta):
    """exp([θ]×) as a 3×3 matrix."""
    angle = float(np.linalg.norm(theta))
    if angle < 1e-300:
        return np.eye(3)
    k = np.asarray(theta, dtype=float) / angle
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * kx + (1 - math.cos(angle)) * kx @ kx


def rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def intrinsic_xyz(r):
    """(a, b, c) with R = Rx(a)·Ry(b)·Rz(c). R's last column is
    (sin b, −sin a cos b, cos a cos b) and its first row
    (cos b cos c, −cos b sin c, sin b)."""
    b = math.atan2(r[0, 2], math.hypot(r[1, 2], r[2, 2]))
    a = math.atan2(-r[1, 2], r[2, 2])
    c = math.atan2(-r[0, 1], r[0, 0])
    return a, b, c


def rotation_error(r1, r2):
    """The angle of r1ᵀ·r2, accurate for small angles."""
    d = r1.T @ r2
    v = np.array([d[2, 1] - d[1, 2], d[0, 2] - d[2, 0], d[1, 0] - d[0, 1]]) / 2
    return math.atan2(float(np.linalg.norm(v)), (np.trace(d) - 1) / 2)


def random_unit_quaternion(rng):
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    return {"x": q[0], "y": q[1], "z": q[2], "w": q[3]}


def odd_model(default, rng):
    """An unlike model built from the default one."""
    m = json.loads(json.dumps(default))
    f0, f1, f2 = (m["fingers"][i] for i in range(3))
    third = json.loads(json.dumps(f0["links"][1]))
    third["name"] = "tip <&>"
    third["joint"]["position"] = [0.05, 0.001, -0.002]
    third["box"] = {"min": [0.0, -0.006, -0.005], "max": [0.03, 0.006, 0.004]}
    third["tip"] = [0.03, 0.0, -0.005]
    del f0["links"][1]["tip"]
    f0["links"].append(third)
    f0["name"] = "thumb"
    # A SENSORS frame carries at most four voltages per finger.
    f0["sensors"] = [{"joint": 0, "count": 2}, {"joint": 1, "count": 1}, {"joint": 2, "count": 1}]
    f0.pop("tendon", None)
    f1["name"] = "index \"a\"&'b'"
    f1["links"][0]["name"] = "base link"
    f2["name"] = "stub"
    f2["links"] = f2["links"][:1]
    f2["links"][0]["box"] = {"min": [-0.01, -0.02, -0.01], "max": [0.09, 0.015, 0.012]}
    f2.pop("sensors", None)
    f2.pop("tendon", None)
    m["fingers"] = [f0, f1, f2]
    for finger in m["fingers"]:
        for k, link in enumerate(finger["links"]):
            link["joint"]["orientation"] = random_unit_quaternion(rng)
            if k == 0:
                link["joint"]["position"] = [float(v) for v in rng.uniform(-0.05, 0.05, 3)]
            link["joint"]["stiffness"] = [[0.4, 0.05, -0.02], [0.05, 0.3, 0.01], [-0.02, 0.01, 0.5]]
    return m


class Daemon:
    def __init__(self, handd, data_dir):
        self.stdout = open(data_dir / "stdout", "w+")
        self.stderr = open(data_dir / "stderr", "w+")
        self.proc = subprocess.Popen(
            [handd, "--listen", "127.0.0.1:0", "--data-dir", str(data_dir / "data")],
            stdout=self.stdout, stderr=self.stderr)
        self.url = None
        for _ in range(300):
            self.stdout.seek(0)
            for line in self.stdout.read().splitlines():
                if line.startswith("handd listening on "):
                    self.url = line.removeprefix("handd listening on ").strip()
            if self.url or self.proc.poll() is not None:
                break
            time.sleep(0.1)
        if not self.url:
            self.stderr.seek(0)
            raise SystemExit("handd did not start:\n" + self.stderr.read())

    def request(self, method, path, body=None):
        data = json.dumps(body).encode() if body is not None else None
        req = urllib.request.Request(self.url + path, data=data, method=method)
        if data is not None:
            req.add_header("Content-Type", "application/json")
        try:
            with urllib.request.urlopen(req, timeout=30) as r:
                return r.status, r.headers.get("content-type"), r.read()
        except urllib.error.HTTPError as e:
            return e.code, e.headers.get("content-type"), e.read()

    def stop(self):
        self.proc.terminate()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


def check_model(label, model, model_file, daemon, a, tmp, rng, problems):
    def fail(msg):
        problems.append(f"{label}: {msg}")

    status, _, body = daemon.request("PUT", "/v1/model", model)
    if status != 200:
        fail(f"PUT /v1/model: {status} {body[:300]!r}")
        return
    status, ctype, served = daemon.request("GET", "/v1/model/urdf")
    if status != 200 or (ctype or "").split(";")[0] != "application/xml":
        fail(f"GET /v1/model/urdf: {status} {ctype} {served[:300]!r}")
        return
    out = tmp / f"{label}.urdf"
    subprocess.run([a.handd, "model", "urdf", "--model", str(model_file), str(out)], check=True)
    stdout = subprocess.run([a.handd, "model", "urdf", "--model", str(model_file)],
                            check=True, capture_output=True).stdout
    if out.read_bytes() != served or stdout != served:
        fail("handd model urdf (file, stdout) differs from GET /v1/model/urdf")

    robot = URDF.load(str(out), lazy_load_meshes=True)
    fingers = model["fingers"]
    names = [(f["name"], l["name"]) for f in fingers for l in f["links"]]
    want_links = {"hand"}
    want_joints = set()
    for f, l in names:
        want_links |= {f"{f}_{l}", f"{f}_{l}_x_link", f"{f}_{l}_y_link"}
        want_joints |= {f"{f}_{l}_{ax}" for ax in "xyz"}
    got_links = {lk.name for lk in robot.links}
    got_joints = {j.name for j in robot.joints}
    if got_links != want_links:
        fail(f"links {sorted(got_links ^ want_links)} differ")
    if got_joints != want_joints:
        fail(f"joints {sorted(got_joints ^ want_joints)} differ")
    if robot.base_link.name != "hand":
        fail(f"base link {robot.base_link.name}")
    jmap = {j.name: j for j in robot.joints}
    lmap = {lk.name: lk for lk in robot.links}
    for fi, f in enumerate(fingers):
        parent = "hand"
        for l in f["links"]:
            base = f"{f['name']}_{l['name']}"
            chain = [parent, f"{base}_x_link", f"{base}_y_link", base]
            for k, ax in enumerate("xyz"):
                j = jmap.get(f"{base}_{ax}")
                if j is None:
                    continue
                axis = np.eye(3)["xyz".index(ax)]
                if (j.joint_type != "revolute" or not np.array_equal(j.axis, axis)
                        or j.parent != chain[k] or j.child != chain[k + 1]):
                    fail(f"joint {j.name}: {j.joint_type} axis {j.axis} {j.parent} → {j.child}")
                if k > 0 and not np.array_equal(j.origin, np.eye(4)):
                    fail(f"joint {j.name}: origin is not the identity")
            link = lmap.get(base)
            if link is not None:
                lo, hi = np.array(l["box"]["min"]), np.array(l["box"]["max"])
                shapes = [("visual", v) for v in link.visuals] + [("collision", c) for c in link.collisions]
                if sorted(k for k, _ in shapes) != ["collision", "visual"]:
                    fail(f"link {base}: {len(link.visuals)} visuals, {len(link.collisions)} collisions")
                for kind, s in shapes:
                    box = s.geometry.box
                    if (box is None or np.abs(box.size - (hi - lo)).max() > 1e-15
                            or np.abs(s.origin[:3, 3] - (lo + hi) / 2).max() > 1e-15
                            or not np.array_equal(s.origin[:3, :3], np.eye(3))):
                        fail(f"link {base}: {kind} is not the box {lo}..{hi}")
            parent = base

    # The stiffness, read with lxml (urchin skips handd's elements).
    doc = etree.fromstring(served)
    stiff = {}
    for cj in doc.findall(f"{{{NS}}}compliant_joint"):
        stiff[(cj.get("finger"), cj.get("link"))] = [float(v) for v in cj.findtext(f"{{{NS}}}stiffness").split()]
    for f in fingers:
        for l in f["links"]:
            want = [v for row in l["joint"]["stiffness"] for v in row]
            if stiff.get((f["name"], l["name"])) != want:
                fail(f"stiffness of {f['name']}/{l['name']}: {stiff.get((f['name'], l['name']))} ≠ {want}")

    # Forward kinematics: urchin at the Euler angles against handd.
    configs, cfgs, worst_euler = [], {j: [] for j in want_joints}, 0.0
    for s in range(a.samples):
        scale = 0.0 if s == 0 else a.scale
        config = []
        for f in fingers:
            thetas = []
            for l in f["links"]:
                theta = rng.uniform(-scale, scale, 3)
                r = rodrigues(theta)
                ang = intrinsic_xyz(r)
                worst_euler = max(worst_euler, rotation_error(rx(ang[0]) @ ry(ang[1]) @ rz(ang[2]), r))
                for ax, v in zip("xyz", ang):
                    cfgs[f"{f['name']}_{l['name']}_{ax}"].append(v)
                thetas.append([float(v) for v in theta])
            config.append(thetas)
        configs.append(config)
    if worst_euler > 1e-12:
        fail(f"the Euler decomposition itself is off by {worst_euler:e} rad")
    fk_args = [a.fk, str(model_file)]
    handd_fk = json.loads(subprocess.run(fk_args, input=json.dumps(configs), capture_output=True,
                                         text=True, check=True).stdout)
    urchin_fk = robot.link_fk_batch(cfgs={j: np.array(v) for j, v in cfgs.items()}, use_names=True)
    worst_m = worst_rad = 0.0
    for s in range(a.samples):
        for name, m in handd_fk[s].items():
            want = np.array(m)
            got = urchin_fk[name][s]
            worst_m = max(worst_m, float(np.linalg.norm(got[:3, 3] - want[:3, 3])))
            worst_rad = max(worst_rad, rotation_error(got[:3, :3], want[:3, :3]))
    n_links = len(names)
    print(f"{label}: {len(fingers)} fingers, {n_links} links, {a.samples} deflections "
          f"(|θ_i| ≤ {a.scale} rad): urchin vs handd FK max error {worst_m:.3e} m, "
          f"{worst_rad:.3e} rad; Euler decomposition {worst_euler:.1e} rad")
    if worst_m > TOL or worst_rad > TOL:
        fail(f"urchin's FK is off handd's by {worst_m:e} m, {worst_rad:e} rad (> {TOL})")


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--handd", required=True, help="the handd binary")
    ap.add_argument("--fk", required=True, help="the urdf_fk example binary")
    ap.add_argument("--samples", type=int, default=500)
    ap.add_argument("--scale", type=float, default=1.0,
                    help="each component of θ is uniform in [-scale, scale] rad")
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    rng = np.random.default_rng(a.seed)
    problems = []
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        default = json.loads(subprocess.run([a.handd, "model", "default"], check=True,
                                            capture_output=True, text=True).stdout)
        odd = odd_model(default, rng)
        files = {"default": tmp / "default.json", "odd": tmp / "odd.json"}
        files["default"].write_text(json.dumps(default))
        files["odd"].write_text(json.dumps(odd))
        daemon = Daemon(a.handd, tmp)
        try:
            check_model("default", default, files["default"], daemon, a, tmp, rng, problems)
            check_model("odd", odd, files["odd"], daemon, a, tmp, rng, problems)

            # Names that collide in URDF: finger "a" link "b_c", finger "a_b" link "c".
            clash = json.loads(json.dumps(default))
            clash["fingers"] = clash["fingers"][:2]
            clash["fingers"][0]["name"], clash["fingers"][0]["links"][0]["name"] = "a", "b_c"
            clash["fingers"][1]["name"], clash["fingers"][1]["links"][0]["name"] = "a_b", "c"
            status, _, body = daemon.request("PUT", "/v1/model", clash)
            if status != 200:
                problems.append(f"PUT of the colliding model: {status} {body[:200]!r}")
            status, _, body = daemon.request("GET", "/v1/model/urdf")
            err = json.loads(body or b"{}").get("error", {}) if status != 200 else {}
            if status != 409 or err.get("code") != "conflict" or "fingers[1].links[0].name" not in err.get("message", ""):
                problems.append(f"GET /v1/model/urdf of a colliding model: {status} {body[:300]!r}")
            clash_file = tmp / "clash.json"
            clash_file.write_text(json.dumps(clash))
            bad_file = tmp / "bad.json"
            bad_file.write_text(json.dumps(default).replace('"stiffness"', '"stifness"', 1))
            for f, want in [(clash_file, "fingers[1].links[0].name"),
                            (bad_file, "fingers[0].links[0].joint"),
                            (tmp / "missing.json", "missing.json")]:
                r = subprocess.run([a.handd, "model", "urdf", "--model", str(f)],
                                   capture_output=True, text=True)
                if r.returncode == 0 or want not in r.stderr or "panicked" in r.stderr or r.stdout:
                    problems.append(f"handd model urdf --model {f.name}: exit {r.returncode}, "
                                    f"stderr {r.stderr.strip()!r}")
                else:
                    print(f"handd model urdf --model {f.name}: {r.stderr.strip()}")
            if daemon.proc.poll() is not None:
                problems.append("handd died")
        finally:
            daemon.stop()
    for p in problems:
        print("FAIL:", p, file=sys.stderr)
    if not problems:
        print("urdf_check: ok")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
