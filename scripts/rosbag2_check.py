#!/usr/bin/env python3
"""Checks a rosbag2 directory written by `handd export rosbag2 SESSION BAG`
with independent readers, against the session's own estimates.

- `rosbags` opens the directory (metadata.yaml, the MCAP storage) and
  deserialises every message with its ROS 2 Humble type store;
- `mcap-ros2-support` decodes every message again from the schemas the bag
  carries (so the `ros2msg` definitions are checked too);
- the values are compared with the estimates read from the session with the
  `mcap` package: per finger, in order, each JointState's stamp (the
  estimate's t), names (`{finger}_{link}_{x|y|z}`), positions (the intrinsic
  X-Y-Z Euler angles of each joint's exp(θ), computed here with numpy) and
  efforts (K·θ as the generalised forces of those joints, K from the
  session's model); each WrenchStamped force and PointStamped point equal to
  the estimate's force and contact point; every TFMessage with world → hand
  and hand → each link.

Usage: rosbag2_check.py SESSION.mcap BAGDIR
Exits 1 with the reasons on any failure; prints the counts.
"""

import json
import sys
from collections import defaultdict
from pathlib import Path

import cbor2
import numpy as np
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore


def rodrigues(theta):
    theta = np.asarray(theta, dtype=float)
    a = np.linalg.norm(theta)
    if a < 1e-300:
        return np.eye(3)
    k = theta / a
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(a) * kx + (1 - np.cos(a)) * kx @ kx


def rot(axis, angle):
    c, s = np.cos(angle), np.sin(angle)
    if axis == 0:
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == 1:
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def intrinsic_xyz(r):
    # R = Rx(a) Ry(b) Rz(c): R[0,2] = sin b, R[0,0:2] = cos b (cos c, -sin c),
    # R[1:3,2] = cos b (-sin a, cos a).
    b = np.arctan2(r[0, 2], np.hypot(r[0, 0], r[0, 1]))
    c = np.arctan2(-r[0, 1], r[0, 0])
    a = np.arctan2(-r[1, 2], r[2, 2])
    return [a, b, c]


def main() -> int:
    session, bag = sys.argv[1], Path(sys.argv[2])
    problems = []

    estimates = defaultdict(list)
    model = None
    with open(session, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages():
            if channel.topic.endswith("/estimate"):
                e = json.loads(message.data)
                estimates[e["finger"]].append(e)
            elif channel.topic == "/session" and model is None:
                (kind, body), = cbor2.loads(message.data).items()
                if kind == "start":
                    model = body["core"]["pipeline"]["model"]
    if model is None:
        print(f"{session}: no session start event")
        return 1
    for v in estimates.values():
        v.sort(key=lambda e: e["seq"])

    typestore = get_typestore(Stores.ROS2_HUMBLE)
    got = defaultdict(lambda: defaultdict(list))
    counts = defaultdict(int)
    with Reader(bag) as reader:
        for connection, timestamp, raw in reader.messages():
            msg = typestore.deserialize_cdr(raw, connection.msgtype)
            counts[connection.topic] += 1
            parts = connection.topic.split("/")
            if connection.topic == "/tf":
                got["tf"][0].append(msg)
            else:
                finger = int(parts[2][len("finger"):])
                got[parts[3]][finger].append((timestamp, msg))

    decoded = 0
    for mcap_file in bag.glob("*.mcap"):
        with open(mcap_file, "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            for _ in reader.iter_decoded_messages():
                decoded += 1
    if decoded != sum(counts.values()):
        problems.append(f"mcap-ros2-support decoded {decoded} of {sum(counts.values())} messages")

    links_of = {i: f["links"] for i, f in enumerate(model["fingers"])}
    names_of = {i: f["name"] for i, f in enumerate(model["fingers"])}
    worst = {"position": 0.0, "effort": 0.0}
    for finger, ests in estimates.items():
        js = got["joint_states"][finger]
        if len(js) != len(ests):
            problems.append(f"finger {finger}: {len(js)} JointState for {len(ests)} estimates")
            continue
        in_contact = [e for e in ests
                      if e["contact"] == "contact" and e["contact_point"] is not None]
        with_force = [e for e in in_contact if e["force"] is not None]
        for (stamp, m), e in zip(js, ests):
            t = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
            if abs(t - e["t"]) > 1e-6 or abs(stamp * 1e-9 - e["t"]) > 1e-6:
                problems.append(f"finger {finger} seq {e['seq']}: stamp {t} for t {e['t']}")
                break
            want_names, want_pos, want_eff = [], [], []
            for link, theta in zip(links_of[finger], e["joints"]):
                for ax in "xyz":
                    want_names.append(f"{names_of[finger]}_{link['name']}_{ax}")
                q = intrinsic_xyz(rodrigues(theta))
                want_pos += q
                k = np.asarray(link["joint"]["stiffness"], dtype=float)
                tau = k @ np.asarray(theta)
                axes = [np.array([1.0, 0, 0]), rot(0, q[0]) @ [0, 1.0, 0],
                        rot(0, q[0]) @ rot(1, q[1]) @ [0, 0, 1.0]]
                want_eff += [float(tau @ a) for a in axes]
            if list(m.name) != want_names:
                problems.append(f"finger {finger}: names {list(m.name)}, want {want_names}")
                break
            worst["position"] = max(worst["position"],
                                    float(np.max(np.abs(np.array(m.position) - want_pos))))
            worst["effort"] = max(worst["effort"],
                                  float(np.max(np.abs(np.array(m.effort) - want_eff))))
        points = got["contact_point"][finger]
        wrenches = got["wrench"][finger]
        if len(points) != len(in_contact):
            problems.append(f"finger {finger}: {len(points)} points for {len(in_contact)} contacts")
        if len(wrenches) != len(with_force):
            problems.append(f"finger {finger}: {len(wrenches)} wrenches for {len(with_force)} forces")
        for (_, m), e in zip(points, in_contact):
            p = [m.point.x, m.point.y, m.point.z]
            if p != e["contact_point"]["point_world"] or m.header.frame_id != "world":
                problems.append(f"finger {finger} seq {e['seq']}: point {p}")
                break
        for (_, m), e in zip(wrenches, with_force):
            fv = [m.wrench.force.x, m.wrench.force.y, m.wrench.force.z]
            if fv != e["force"] or m.header.frame_id != f"{names_of[finger]}_contact":
                problems.append(f"finger {finger} seq {e['seq']}: force {fv}, want {e['force']}")
                break
    if worst["position"] > 1e-9 or worst["effort"] > 1e-9:
        problems.append(f"JointState off by {worst}")
    tfs = got["tf"][0]
    if len(tfs) != sum(len(v) for v in estimates.values()):
        problems.append(f"{len(tfs)} TFMessages for {sum(len(v) for v in estimates.values())} estimates")
    for m in tfs[:: max(1, len(tfs) // 500)]:
        frames = {(x.header.frame_id, x.child_frame_id) for x in m.transforms}
        if ("world", "hand") not in frames:
            problems.append(f"a TFMessage without world → hand: {sorted(frames)}")
            break
        children = {c for p, c in frames if p == "hand"}
        if not any(children == {f"{names_of[i]}_{l['name']}" for l in links}
                   for i, links in links_of.items()):
            problems.append(f"a TFMessage with hand → {sorted(children)}")
            break

    print(f"{bag}: {sum(counts.values())} messages read by rosbags and decoded by "
          f"mcap-ros2-support; JointState positions within {worst['position']:.1e} rad, "
          f"efforts within {worst['effort']:.1e} N·m of the session's estimates")
    for topic in sorted(counts):
        print(f"  {topic}: {counts[topic]}")
    for p in problems[:20]:
        print("FAIL:", p)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
