#!/usr/bin/env python3
"""Presses a pad of a finger (by default finger 0's distal pad) on a knob
with the simulated arm, rocks the hand ±5° about the contact for 2 s, and
compares the live contact point of every estimate with the simulator's
truth.

    pip install ./clients/python numpy
    handd --scene scenes/knob.toml --data-dir /tmp/handd-knob &
    python clients/python/examples/press_and_rock.py [--pad proximal]

The pads come from the daemon's hand model (``GET /v1/model``: each link's
box and pad face, the joints' rest frames), so ``--hand-model`` daemons work
too; the knob is scenes/knob.toml's unless ``--knob`` and ``--knob-radius``
say otherwise (the scene is not served by the API). The finger's joints are
calibrated first (the knob must be out of the fingers' way until the arm
moves). From where the arm holds the hand now, it moves the hand until the
pad's centre lies 10 mm in front of the knob, approaches along the pad's
normal at 5 mm/s until the estimate says ``contact``, presses 3 mm further
and rocks about two axes perpendicular to the normal; then it backs off and
returns the hand to where it was, so that another run can follow on the
same daemon (``--skip-calibration``). The estimates and the ``sim_truth``
messages of the same samples (the same ``seq``) come over ``/v1/stream``;
the figures are over the second half of the rocking: how many estimates
had a ``live`` point, their median and 90th-percentile error against the
true contact, and the share of errors within twice ``uncertainty_m``.
Exits 1 when no estimate of the second half had a live point; with
``--check``, also unless the live points lay on the pad pressed on at least
90 % of the samples, their median error is at most 3 mm and at least 90 %
of the errors lie within 2σ.
"""

from __future__ import annotations

import argparse
import math
import sys
import threading
import time

import numpy as np

from handd_client import Client, HanddError
from handd_client.client import to_json

# scenes/knob.toml's knob (a sphere) and how far in front of it the pad's
# centre starts its approach.
KNOB, KNOB_RADIUS, STANDOFF = (0.1785, 0.105, 0.06971), 0.005, 0.010
IDENTITY = (0.0, 0.0, 0.0, 1.0)


def quat_mul(a, b):
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz)


def quat_of(v: np.ndarray):
    """The unit quaternion (x, y, z, w) of the rotation vector ``v`` (rad)."""
    a = float(np.linalg.norm(v))
    if a < 1e-15:
        return IDENTITY
    s = math.sin(a / 2) / a
    return (v[0] * s, v[1] * s, v[2] * s, math.cos(a / 2))


def matrix(q) -> np.ndarray:
    """The rotation matrix of the unit quaternion ``q`` (x, y, z, w)."""
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def rotate(q, p: np.ndarray) -> np.ndarray:
    return matrix(q) @ p


def quat(o: dict):
    return (o["x"], o["y"], o["z"], o["w"])


def rest_pads(finger: dict) -> dict[str, tuple[np.ndarray, np.ndarray, str]]:
    """Each padded link of ``finger`` (a finger of ``GET /v1/model``): the
    centre of its pad face and the face's outward normal in the hand frame,
    with every joint at rest, and the face's name."""
    pads = {}
    r, t = np.eye(3), np.zeros(3)
    for link in finger["links"]:
        joint = link["joint"]
        t = t + r @ np.array(joint["position"], dtype=float)
        r = r @ matrix(quat(joint["orientation"]))
        face = link.get("pad")
        if not face:
            continue
        lo, hi = np.array(link["box"]["min"], dtype=float), np.array(link["box"]["max"], dtype=float)
        axis, sign = "xyz".index(face[1]), 1.0 if face[0] == "+" else -1.0
        centre = (lo + hi) / 2
        centre[axis] = hi[axis] if sign > 0 else lo[axis]
        normal = np.zeros(3)
        normal[axis] = sign
        pads[link["name"]] = (t + r @ centre, r @ normal, face)
    return pads


def pose(p: np.ndarray, q) -> dict:
    return {"position": [float(v) for v in p],
            "orientation": dict(zip("xyzw", (float(v) for v in q)))}


def move(c: Client, waypoints: list[tuple[np.ndarray, tuple, float]]) -> None:
    c.request("POST", "/v1/sim/arm", json={
        "waypoints": [{"pose": pose(p, q), "duration_s": d} for p, q, d in waypoints]})


def until_contact(c: Client, finger: int, timeout_s: float) -> np.ndarray | None:
    """The arm's position when the finger's estimate first says contact."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        e = c.request("GET", "/v1/estimates/latest")["estimates"][finger]
        if e and e["contact"] == "contact":
            return np.array(c.request("GET", "/v1/sim/arm")["pose"]["position"])
        time.sleep(0.005)
    return None


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--url", default="http://127.0.0.1:7400", help="the daemon")
    p.add_argument("--token", help="the daemon's token, if it has one")
    p.add_argument("--duration", type=float, default=10, help="calibration length per joint, s (3 to 120)")
    p.add_argument("--finger", type=int, default=0, help="the finger pressed (index)")
    p.add_argument("--pad", help="the link whose pad is pressed (default: the finger's last padded link)")
    p.add_argument("--knob", type=float, nargs=3, default=KNOB, metavar=("X", "Y", "Z"),
                   help="the knob's centre in world, m (default: scenes/knob.toml's)")
    p.add_argument("--knob-radius", type=float, default=KNOB_RADIUS, help="the knob's radius, m")
    p.add_argument("--check", action="store_true",
                   help="exit 1 unless the live point meets the figures above (for tests)")
    p.add_argument("--skip-calibration", action="store_true", help="use the active calibrations")
    args = p.parse_args()

    with Client(args.url, token=args.token) as c:
        try:
            fingers = c.request("GET", "/v1/model")["fingers"]
            if not 0 <= args.finger < len(fingers):
                print(f"the hand has fingers 0 to {len(fingers) - 1}", file=sys.stderr)
                return 2
            finger = fingers[args.finger]
            pads = rest_pads(finger)
            if not pads:
                print(f"finger {args.finger} has no padded link", file=sys.stderr)
                return 2
            pad = args.pad or list(pads)[-1]
            if pad not in pads:
                print(f"finger {args.finger}'s padded links are {', '.join(pads)}, not {pad}", file=sys.stderr)
                return 2
            c.enable()
            if not args.skip_calibration:
                for joint in range(len(finger["links"])):
                    cal = c.calibrate(args.finger, joint, duration_s=args.duration, activate=True)
                    errs = ", ".join(f"{a['mean_abs_error_deg']:.2f}°" for a in cal.report["per_axis"])
                    print(f"joint {joint}: calibration {cal.calibration_id}, mean error x/y/z {errs}")
            # The hand as the arm holds it now (once it has stopped), and the
            # pad in world there.
            deadline = time.monotonic() + 10.0
            while (arm := c.request("GET", "/v1/sim/arm"))["moving"] and time.monotonic() < deadline:
                time.sleep(0.05)
            held = arm["pose"]
            home, q0 = np.array(held["position"], dtype=float), quat(held["orientation"])
            centre, normal, face = pads[pad]
            centre, normal = home + rotate(q0, centre), rotate(q0, normal)
            # The hand where the pad's centre is STANDOFF in front of the knob.
            shift = np.array(args.knob) - (args.knob_radius + STANDOFF) * normal - centre
            start = home + shift
            try:
                move(c, [(start, q0, 2.0)])
                time.sleep(2.3)
                move(c, [(start + normal * 0.020, q0, 4.0)])  # 5 mm/s
                at = until_contact(c, args.finger, 5.0)
                if at is None:
                    print("no contact within 20 mm of the approach", file=sys.stderr)
                    return 1
                pressed = at + normal * 0.003
                move(c, [(pressed, q0, 0.6), (pressed, q0, 0.4)])
                time.sleep(1.1)
                # Rock about the point aimed at (the pad centre, as pressed).
                pivot = centre + shift + (pressed - start)
                a = np.cross(normal, [0.3, 0.8, -0.2])
                a /= np.linalg.norm(a)
                b = np.cross(normal, a)
                amp, legs = math.radians(5.0), 400
                rock = []
                for k in range(1, legs + 1):
                    phi = 2 * math.pi * 2 * k / legs  # two cycles in 2 s
                    q = quat_of(a * amp * math.sin(phi) + b * amp * math.sin(2 * phi))
                    rock.append((rotate(q, pressed - pivot) + pivot, quat_mul(q, q0), 2.0 / legs))

                rate = float(c.request("GET", "/v1/hand")["sample_rate_hz"])
                est: dict[int, dict] = {}
                truth: dict[int, dict] = {}
                failed: list[BaseException] = []
                done = threading.Event()
                subscribed = threading.Event()

                def read() -> None:
                    try:
                        with c.stream(["estimate", "sim_truth"], fingers=[args.finger], recv_timeout=5) as s:
                            subscribed.set()
                            for m in s:
                                d = to_json(m)
                                if d.get("topic") == "estimate":
                                    est[d["seq"]] = d["data"]
                                elif d.get("topic") == "sim_truth":
                                    truth[d["seq"]] = d["data"]
                                if done.is_set():
                                    return
                    except BaseException as e:  # reported below
                        failed.append(e)
                        subscribed.set()

                reader = threading.Thread(target=read, daemon=True)
                reader.start()
                if not subscribed.wait(10) or failed:
                    print(f"the stream did not open: {failed[0] if failed else 'timeout'}", file=sys.stderr)
                    return 1
                # The rocking's samples: those after the latest estimate now.
                first = c.request("GET", "/v1/estimates/latest")["estimates"][args.finger]["seq"]
                move(c, rock)
                time.sleep(2.3)
                done.set()
                reader.join(10)
                if failed:
                    print(f"the stream failed: {failed[0]}", file=sys.stderr)
                    return 1
                est, truth = dict(est), dict(truth)
            finally:
                # Back off along the normal to the approach's start, then
                # home, however the run ended (a later run starts there).
                try:
                    move(c, [(start, q0, 1.0), (home, q0, 2.0)])
                    time.sleep(3.2)
                except HanddError as e:
                    print(f"the hand was not brought back: {e}", file=sys.stderr)
        except HanddError as e:
            print(f"handd refused: {e}", file=sys.stderr)
            return 1

    # The second half of the rocking (2 s at the hand's sample rate).
    n = round(2.0 * rate)
    half = [s for s in range(first + n // 2 + 1, first + n + 1) if s in est and s in truth]
    errors, within, sources, on_pad = [], 0, {}, 0
    out_of_range = sum(any(est[s]["quality"].get("out_of_range") or []) for s in half)
    consistent = sum(est[s]["quality"].get("single_contact_consistent") is True for s in half)
    for s in half:
        cp, contacts = est[s].get("contact_point"), truth[s].get("contacts") or []
        if not cp or not contacts:
            continue
        where = cp["source"] if cp["source"] != "live" else f"live on {cp['link']}:{cp.get('face')}"
        sources[where] = sources.get(where, 0) + 1
        if cp["source"] != "live":
            continue
        on_pad += cp["link"] == pad and cp.get("face") == face
        err = float(np.linalg.norm(np.array(cp["point_world"]) - np.array(contacts[0]["point"])))
        errors.append(err)
        within += cp.get("uncertainty_m") is not None and err <= 2 * cp["uncertainty_m"]
    print(f"second half of the rocking: {len(half)} samples, contact points by source {sources}; "
          f"{out_of_range} with a joint out of its calibrated range, {consistent} consistent with one contact")
    if not errors:
        print("no live contact point", file=sys.stderr)
        return 1
    print(f"live point: median error {np.median(errors) * 1e3:.2f} mm, "
          f"90th percentile {np.percentile(errors, 90) * 1e3:.2f} mm, "
          f"{100 * within / len(errors):.1f} % within 2σ")
    if args.check:
        problems = []
        if on_pad < 0.9 * len(half):
            problems.append(f"a live point on the {pad} pad on {on_pad} of {len(half)} samples")
        if np.median(errors) > 3e-3:
            problems.append("median error over 3 mm")
        if within < 0.9 * len(errors):
            problems.append("under 90 % of the errors within 2σ")
        if problems:
            print("check failed: " + "; ".join(problems), file=sys.stderr)
            return 1
        print("check: ok")
    return 0


if __name__ == "__main__":
    sys.exit(main())
