#!/usr/bin/env python3
"""The engineer's typical pandas + scipy script, as the benchmark's baseline.

    python3 bench/pandas_scipy.py RUN.csv [--kn 2.1442501069] [--p0 b0,b1,b2,b3,alpha] [--json]

What a lab engineer writes today for one run (definitions: docs/DESIGN.md §1):
pandas.read_csv, the rate of Eq. (4), the time-weighted mean Ω_m, the
angle-time curve Θ of Eq. (6), then scipy.optimize.curve_fit of the 4-term
model Θ = b0 + b1 t + b2 t² + b3 e^(−αt) (Eq. 7) and of the 3-term model
(b2 = 0) on the raw time axis, with curve_fit's defaults (MINPACK
Levenberg–Marquardt, finite-difference Jacobian) and a hand-made initial
guess. Prints the same numbers as `rlg-sfc analyze --json` (a subset), and
with --json one JSON document on stdout, timings included.

This is deliberately *not* a tuned implementation: it is the baseline that
issue 5 measures rlg-sfc against. tests/fixtures/make_reference.py is the
careful independent reference.
"""

import json
import sys
import time

T_START = time.perf_counter()

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from scipy.optimize import curve_fit  # noqa: E402

T_IMPORTED = time.perf_counter()

ARCSEC_PER_REV = 1296000.0
ARCSEC_PER_RAD = 206264.80624709636


def read_kn(path):
    """K_n from a '# kn = …' comment line near the top of the file."""
    with open(path, encoding="utf-8-sig") as f:
        for _ in range(50):
            line = f.readline()
            if not line:
                break
            s = line.strip().lstrip("#").strip()
            if line.lstrip().startswith("#") and s.lower().startswith("kn"):
                return float(s.split("=", 1)[1])
    return None


def f4(t, b0, b1, b2, b3, alpha):
    return b0 + b1 * t + b2 * t * t + b3 * np.exp(-alpha * t)


def f3(t, b0, b1, b3, alpha):
    return b0 + b1 * t + b3 * np.exp(-alpha * t)


def main(argv):
    path = None
    kn = None
    as_json = False
    p0_4 = None
    i = 0
    while i < len(argv):
        a = argv[i]
        if a == "--kn":
            kn = float(argv[i + 1])
            i += 1
        elif a == "--json":
            as_json = True
        elif a == "--p0":
            p0_4 = [float(v) for v in argv[i + 1].split(",")]
            i += 1
        elif a.startswith("--p0="):
            p0_4 = [float(v) for v in a[len("--p0="):].split(",")]
        else:
            path = a
        i += 1
    if path is None:
        sys.exit("usage: pandas_scipy.py RUN.csv [--kn K] [--p0 b0,b1,b2,b3,alpha] [--json]")

    t0 = time.perf_counter()
    df = pd.read_csv(path, comment="#")
    if kn is None:
        kn = read_kn(path)
    count = df["count"].to_numpy(dtype=float)
    period = df["period_s"].to_numpy(dtype=float)
    t_read = time.perf_counter()

    # Eq. (4), t_i, Ω_m (time-weighted), Θ (Eq. 6), Ω_r.
    rate = (count - kn * ARCSEC_PER_REV) / (kn * period)  # deg/h = arcsec/s
    t = np.cumsum(period)
    omega_m = np.sum(rate * period) / np.sum(period)
    theta = np.cumsum((rate - omega_m) * period)
    omega_r = ARCSEC_PER_REV * len(period) / t[-1]  # arcsec/s

    # Hand-made initial guesses near the paper's Eq. (8). Without p0 the fit
    # does not converge to the answer: curve_fit starts from all ones
    # (α = 1 1/s, so e^(−αt) vanishes after a few seconds), and on the
    # 20 000-revolution benchmark run the 4-term fit "succeeds" at
    # α ≈ 8.7 1/s, b3 ≈ 3e7″ (the exponential fits the first revolution
    # only) with overflow warnings and no error (measured; the 3-term fit
    # happened to find its minimum there).
    # (--p0 b0,b1,b2,b3,alpha replaces it for a run that does not look like
    # the paper's; the 3-term guess drops b2.) curve_fit's defaults otherwise:
    # maxfev = 200·(parameters + 1); a fit that does not converge raises.
    if p0_4 is None:
        p0_4 = [-156.133, -0.01275, 6.3e-7, 152.324, 4.8e-4]
    p0_3 = [p0_4[0], p0_4[1], p0_4[3], p0_4[4]]
    failures = {}

    def fit(f, p0, key):
        try:
            p, cov = curve_fit(f, t, theta, p0=p0)
            return p, cov
        except RuntimeError as e:  # "Optimal parameters not found: ... maxfev"
            failures[key] = str(e)
            return np.full(len(p0), np.nan), np.full((len(p0), len(p0)), np.nan)

    t_fit0 = time.perf_counter()
    p4, cov4 = fit(f4, p0_4, "fit4")
    t_fit4 = time.perf_counter()
    p3, cov3 = fit(f3, p0_3, "fit3")
    t_fit3 = time.perf_counter()

    rms4 = float(np.sqrt(np.mean((theta - f4(t, *p4)) ** 2)))
    rms3 = float(np.sqrt(np.mean((theta - f3(t, *p3)) ** 2)))
    b0, b1, b2, b3, alpha = (float(v) for v in p4)
    dsfc1_per_h = 2.0 * b2 / omega_r * 3600.0
    theta_deg = 1.0
    out = {
        "name": path,
        "revolutions": int(len(period)),
        "duration_s": float(t[-1]),
        "rotation_rate_deg_s": omega_r / 3600.0,
        "mean_rate_deg_h": float(omega_m),
        "fit4": {
            "b0_arcsec": b0, "b1_arcsec_per_s": b1, "b2_arcsec_per_s2": b2,
            "b3_arcsec": b3, "alpha_per_s": alpha, "rms_arcsec": rms4,
            "stderr": [float(s) for s in np.sqrt(np.diag(cov4))],
        },
        "fit3": {
            "b0_arcsec": float(p3[0]), "b1_arcsec_per_s": float(p3[1]),
            "b2_arcsec_per_s2": 0.0, "b3_arcsec": float(p3[2]),
            "alpha_per_s": float(p3[3]), "rms_arcsec": rms3,
        },
        "dsfc0_ppm": b1 / omega_r * 1e6,
        "dsfc1_ppm_per_h": dsfc1_per_h * 1e6,
        "dsfc2_ppm": -alpha * b3 / omega_r * 1e6,
        "alpha_per_s": alpha,
        "thermal_delay_s": 1.0 / alpha,
        "dtheta_arcsec_per_h": dsfc1_per_h / -np.sin(np.radians(theta_deg)) * ARCSEC_PER_RAD,
        "p0": p0_4,
        "failures": failures,
        "timing_s": {
            "imports": T_IMPORTED - T_START,
            "read_csv": t_read - t0,
            "fit4": t_fit4 - t_fit0,
            "fit3": t_fit3 - t_fit4,
            "analysis_total": t_fit3 - t0,
        },
    }
    if as_json:
        json.dump(out, sys.stdout, indent=1)
        sys.stdout.write("\n")
    else:
        for k in ("revolutions", "duration_s", "mean_rate_deg_h", "alpha_per_s",
                  "thermal_delay_s", "dsfc0_ppm", "dsfc1_ppm_per_h", "dsfc2_ppm",
                  "dtheta_arcsec_per_h"):
            print(f"{k:22s} {out[k]}")
        print("fit4", out["fit4"])
        print("fit3", out["fit3"])
        print("timing_s", out["timing_s"])
        for k, v in failures.items():
            print(f"{k} FAILED: {v}")


if __name__ == "__main__":
    main(sys.argv[1:])
