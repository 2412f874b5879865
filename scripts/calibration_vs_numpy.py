#!/usr/bin/env python3
"""Compare handd's calibration fit (eq. 1-2, "paper" features) with numpy.

Generates seeded noisy data with numpy, writes it as raw little-endian f64
rows (V0, V1, theta_x, theta_y, theta_z), runs
`cargo run --release --example calibration_fit` on it (CARGO_TARGET_DIR is
honoured through cargo's environment), fits the same features with
numpy.linalg.lstsq, and prints both times (fastest of the repetitions, each
timing feature construction + solve only), their ratio, and the difference
of the matrices relative to the Frobenius norm of numpy's matrix.

Usage: calibration_vs_numpy.py [--n N] [--reps R] [--seed S] [--check]
With --check, exits 1 if the relative difference exceeds 1e-9.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

A_TRUE = np.array([
    [0.30, -0.05, 0.02, 0.10, 0.04, -0.01, 0.06],
    [0.80, 0.10, -0.06, -0.40, 0.05, 0.03, -0.12],
    [0.05, 0.01, -0.02, 0.20, -0.03, 0.02, 0.04],
])
TOLERANCE = 1e-9


def features(v0, v1):
    """The paper's eq. 1 with the typo fixed: V0, V0^2, V0^3, V1, V1^2, V1^3, V0*V1."""
    return np.column_stack([v0, v0**2, v0**3, v1, v1**2, v1**3, v0 * v1])


def generate(n, seed):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 1e-3
    v0 = 0.3 * np.sin(2 * np.pi * 1.3 * t) + 0.15 * np.sin(2 * np.pi * 3.7 * t + 1.0)
    v1 = 0.25 * np.cos(2 * np.pi * 0.9 * t) + 0.2 * np.sin(2 * np.pi * 2.9 * t + 0.3)
    v0 += rng.uniform(-0.1, 0.1, n)
    v1 += rng.uniform(-0.1, 0.1, n)
    theta = features(v0, v1) @ A_TRUE.T + rng.normal(0.0, 2e-3, (n, 3))
    return np.column_stack([v0, v1, theta])


def numpy_fit(data, reps):
    best, a = float("inf"), None
    for _ in range(reps):
        start = time.perf_counter()
        phi = features(data[:, 0], data[:, 1])
        x, *_ = np.linalg.lstsq(phi, data[:, 2:5], rcond=None)
        best = min(best, time.perf_counter() - start)
        a = x.T
    return a, best


def rust_fit(path, reps):
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    # HANDD_CALIBRATION_FIT: an already built example binary (scripts/test.sh
    # passes the one of its release build); else cargo builds and runs it.
    built = os.environ.get("HANDD_CALIBRATION_FIT")
    if built:
        cmd = [built, path, str(reps)]
    else:
        cmd = ["cargo", "run", "--quiet", "--release", "--all-features", "--example", "calibration_fit",
               "--", path, str(reps)]
    out = subprocess.run(cmd, cwd=root, check=True, capture_output=True, text=True)
    res = json.loads(out.stdout.strip().splitlines()[-1])
    return np.array(res["matrix"]), res["seconds"], res


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=1_000_000)
    p.add_argument("--reps", type=int, default=5)
    p.add_argument("--seed", type=int, default=12345)
    p.add_argument("--check", action="store_true")
    args = p.parse_args()

    data = generate(args.n, args.seed)
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "calibration.f64")
        data.astype("<f8").tofile(path)
        a_rust, t_rust, res = rust_fit(path, args.reps)
    a_np, t_np = numpy_fit(data, args.reps)

    diff = float(np.max(np.abs(a_rust - a_np)) / np.linalg.norm(a_np))
    print(f"n = {args.n}, repetitions = {args.reps} (fastest shown)")
    print(f"rust  fit: {t_rust * 1e3:9.3f} ms  (method {res['method']}, "
          f"cond {res['condition_number']:.3g})")
    print(f"numpy fit: {t_np * 1e3:9.3f} ms  (features + lstsq)")
    print(f"numpy / rust time ratio: {t_np / t_rust:.2f}")
    print(f"max |A_rust - A_numpy| / ||A_numpy||_F = {diff:.3e}")
    if args.check and not diff <= TOLERANCE:
        print(f"FAIL: difference {diff:.3e} exceeds {TOLERANCE:g}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
