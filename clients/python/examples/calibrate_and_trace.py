#!/usr/bin/env python3
"""Calibrates finger 0 (both joints), traces the cylinder of the default
simulated scene and plots the traced points and the fitted circle to a PNG.

    pip install ./clients/python matplotlib
    handd --data-dir /tmp/handd-example &          # the simulated hand
    python clients/python/examples/calibrate_and_trace.py --out trace.png

The default scene is the paper's 127 mm cylinder, axis vertical through
(0.30, 0, ·) m; the trace starts from a guess 10 % too large (70 mm
radius). The plot looks along the fitted axis: the points, the fitted
circle and, dashed, the scene's true cylinder.
"""

from __future__ import annotations

import argparse
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from handd_client import Client, HanddError, cylinder  # noqa: E402

SCENE_CENTER = (0.30, 0.0, 0.10)  # scenes/default.toml
SCENE_RADIUS = 0.0635


def plane_basis(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors spanning the plane perpendicular to ``axis`` (the
    first as close to world x as the plane allows)."""
    axis = axis / np.linalg.norm(axis)
    ref = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = ref - axis * (ref @ axis)
    u /= np.linalg.norm(u)
    return u, np.cross(axis, u)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--url", default="http://127.0.0.1:7400", help="the daemon")
    p.add_argument("--token", help="the daemon's token, if it has one")
    p.add_argument("--out", default="calibrate_and_trace.png", help="the PNG to write")
    p.add_argument("--duration", type=float, default=10, help="calibration length per joint, s (3 to 120)")
    p.add_argument("--passes", type=int, default=3, help="trace passes across the cylinder (1 to 10)")
    args = p.parse_args()

    with Client(args.url, token=args.token) as c:
        try:
            c.enable()
            for joint in (0, 1):
                cal = c.calibrate(0, joint, duration_s=args.duration, activate=True)
                errs = ", ".join(f"{a['mean_abs_error_deg']:.2f}°" for a in cal.report["per_axis"])
                print(f"joint {joint}: calibration {cal.calibration_id}, mean error x/y/z {errs}")
            guess = cylinder(SCENE_CENTER, (0.0, 0.0, 1.0), 0.07)
            tr = c.trace(0, guess, passes=args.passes)
        except HanddError as e:
            print(f"handd refused: {e}", file=sys.stderr)
            return 1
        finally:
            try:
                c.disable()
            except HanddError:
                pass

    fit = tr.fit
    print(f"traced {len(tr.points)} points: diameter {tr.diameter_mm:.2f} mm, "
          f"rms residual {fit.rms_residual_mm:.2f} mm")

    center = np.array(fit.center)
    u, v = plane_basis(np.array(fit.axis))
    pts = np.array(tr.points) - center
    mm = 1000.0
    a = np.linspace(0, 2 * np.pi, 361)
    true_c = np.array(SCENE_CENTER) - center
    fig, ax = plt.subplots(figsize=(6.4, 6.4), dpi=100)
    ax.plot((true_c @ u + SCENE_RADIUS * np.cos(a)) * mm, (true_c @ v + SCENE_RADIUS * np.sin(a)) * mm,
            "--", color="0.6", lw=1, label=f"scene cylinder ({2 * SCENE_RADIUS * mm:.1f} mm)")
    ax.plot(fit.radius * np.cos(a) * mm, fit.radius * np.sin(a) * mm, "-", color="tab:red", lw=1.5,
            label=f"fitted circle ({fit.diameter_mm:.2f} mm, rms {fit.rms_residual_mm:.2f} mm)")
    ax.plot(pts @ u * mm, pts @ v * mm, ".", ms=2, color="tab:blue", alpha=0.5,
            label=f"traced points ({len(tr.points)})")
    ax.plot([0], [0], "+", color="tab:red", ms=10)
    ax.set_aspect("equal")
    ax.set_xlabel("mm (about world x, across the fitted axis)")
    ax.set_ylabel("mm (about world y)")
    ax.set_title("finger 0 traces the default scene's cylinder")
    ax.grid(True, lw=0.3)
    ax.legend(loc="center", bbox_to_anchor=(0.5, 0.3), fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
