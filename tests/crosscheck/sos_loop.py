#!/usr/bin/env python3
"""Independent run of a controller file's [discrete] sections in the sampled loop (issue 13).

The law a piezoctl controller file records, u_k = Cr(z) r_k - Cy(z) y_k, as second-order
sections ([discrete.cr] and [discrete.cy]: scipy sos rows b0 b1 b2 a0 a1 a2 and a gain on
the input), run by scipy.signal.sosfilt one sample at a time in a ZOH loop with the thesis
rig (A(s) G(s), Eq 5.2 and Eq 3.15, H = -1), the command clamped to -50..500 V:

    y_k = H Pd x_k             (measured before the new command; the plant has no feedthrough)
    u_k = clamp(Cr r_k - Cy y_k, -50, 500)
    x_{k+1} = Ad x_k + Bd u_k

The ZOH plant is sampled_margins.py's, shared with nothing in piezoctl: the partial
fractions of A G in closed form, H Pd(z) = sum c_i / (z - lam_i), run as a diagonal
(complex) recursion. The sections are read from the file, not recomputed.

Run:
    python3 tests/crosscheck/sos_loop.py FILE.toml [--duration 0.02]
        prints the 1 um step (every 100th sample) and the -3 dB bandwidth of r -> y;
    python3 tests/crosscheck/sos_loop.py --piezoctl target/debug/piezoctl [FILE.toml]
        takes FILE (default: a notch-PI and a PPF-PI made here, and the embedded ZN-PI)
        with its sections as `piezoctl export` writes them,
        runs `piezoctl simulate --controller ... -o trace.csv` and `analyze --json`, and
        compares the step to 1e-9 um and the bandwidth to 1e-6 relative; exits 1 on a
        disagreement.
"""
import argparse
import csv
import importlib.util
import json
import os
import subprocess
import sys
import tempfile
import tomllib

import numpy as np
from scipy.optimize import brentq
from scipy.signal import sosfilt

HERE = os.path.dirname(os.path.abspath(__file__))
spec = importlib.util.spec_from_file_location("sm", os.path.join(HERE, "sampled_margins.py"))
sm = importlib.util.module_from_spec(spec)
spec.loader.exec_module(sm)
LAM, CRES, TS = sm.LAM, sm.CRES, sm.TS

NOTCH_PI = """version = 1
name = "notch-PI (sos_loop.py)"
[[tracking]]
name = "notch 1"
kind = "notch"
f_hz = 2440.0
zeta_zero = 0.015
zeta_pole = 1.0
[[tracking]]
name = "PI"
kind = "pid"
kp = 2.0
ki = 30000.0
"""


PPF_PI = """version = 1
name = "PPF-PI (sos_loop.py)"
[[tracking]]
name = "PI"
kind = "pid"
kp = 0.5
ki = 8000.0
[inner]
name = "PPF"
feedback = "positive"
placement = "parallel"
[[inner.parts]]
name = "PPF mode 1"
kind = "second_order"
f_hz = 2440.0
zeta = 0.3
gain = 0.3
"""


def sections(table):
    sos = np.array(table["sections"], dtype=float).reshape(-1, 6)
    return table["gain"], sos


def run_loop(cr, cy, n, amplitude=1.0, limits=(-50.0, 500.0)):
    (gr, sr), (gy, sy) = sections(cr), sections(cy)
    zr = np.zeros((sr.shape[0], 2))
    zy = np.zeros((sy.shape[0], 2))
    x = np.zeros(len(LAM), dtype=complex)
    out = np.zeros(n)
    for k in range(n):
        y = np.sum(CRES * x).real
        out[k] = y
        a, zr = sosfilt(sr, [gr * amplitude], zi=zr)
        b, zy = sosfilt(sy, [gy * y], zi=zy)
        u = min(max(a[0] - b[0], limits[0]), limits[1])
        x = LAM * x + u
    return out


def sos_eval(table, z):
    g, sos = sections(table)
    q = 1.0 / z
    h = g
    for row in sos:
        h = h * (row[0] + q * (row[1] + q * row[2])) / (row[3] + q * (row[4] + q * row[5]))
    return h


def bandwidth_hz(d):
    def t(f):
        z = np.exp(1j * 2 * np.pi * f * TS)
        p = sm.hp(z)
        return abs(p * sos_eval(d["cr"], z) / (1 + p * sos_eval(d["cy"], z)))

    dc = t(1e-4)
    fs = np.geomspace(1e-2, 0.5 / TS * (1 - 1e-9), 20000)
    vals = np.array([t(f) for f in fs]) - dc / np.sqrt(2)
    i = int(np.argmax(vals < 0))
    if vals[i] >= 0:
        return None
    return brentq(lambda f: t(f) - dc / np.sqrt(2), fs[i - 1], fs[i], xtol=1e-12, rtol=1e-14)


def load(path):
    with open(path, "rb") as f:
        d = tomllib.load(f)["discrete"]
    if abs(d["ts_s"] - TS) > 1e-9 * TS:
        sys.exit(f"{path}: sections at {d['ts_s']} s, this check runs the rig at {TS} s")
    return d


def with_piezoctl(binary, path, duration):
    if path is None:
        # The two shapes of law: parts in series (notch-PI) and an inner loop (PPF-PI),
        # and a PID file (the embedded ZN-PI).
        tmp = tempfile.mkdtemp()
        codes = []
        for name, text in [("notch_pi", NOTCH_PI), ("ppf_pi", PPF_PI)]:
            p = os.path.join(tmp, name + ".toml")
            with open(p, "w") as f:
                f.write(text)
            codes.append(with_piezoctl(binary, p, duration))
        codes.append(with_piezoctl(binary, "zn-pi", duration))
        return max(codes)
    tmp = tempfile.mkdtemp()
    # The sections as piezoctl writes them (a file without [discrete] gets its table).
    src, path = path, os.path.join(tmp, "with_sections.toml")
    subprocess.run([binary, "export", src, "-o", path], check=True, capture_output=True)
    d = load(path)
    trace = os.path.join(tmp, "trace.csv")
    subprocess.run([binary, "simulate", "--step", "1um", "--controller", path,
                    "--duration", f"{duration * 1e3}ms", "-o", trace],
                   check=True, capture_output=True)
    with open(trace) as f:
        rows = list(csv.DictReader(f))
    key = next(k for k in rows[0] if k.startswith("position"))
    theirs = np.array([float(r[key]) for r in rows])
    ours = run_loop(d["cr"], d["cy"], len(theirs))
    err = np.max(np.abs(ours - theirs))
    a = json.loads(subprocess.run([binary, "analyze", "--controller", path, "--json"],
                                  check=True, capture_output=True, text=True).stdout)
    # analyze reports the bandwidth of a general law (a PID file's report has no such key).
    bw_them, bw_us = a.get("bandwidth_hz"), bandwidth_hz(d)
    bw_err = abs(bw_them - bw_us) / bw_us if bw_them is not None else 0.0
    print(json.dumps({"controller": path, "samples": len(theirs), "max_step_error_um": err,
                      "bandwidth_hz_piezoctl": bw_them, "bandwidth_hz_scipy": bw_us,
                      "bandwidth_rel_error": bw_err}, indent=1))
    if not (err <= 1e-9 and bw_err <= 1e-6):
        print("DISAGREEMENT", file=sys.stderr)
        return 1
    return 0


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("file", nargs="?")
    ap.add_argument("--piezoctl")
    ap.add_argument("--duration", type=float, default=0.02)
    a = ap.parse_args()
    if a.piezoctl:
        sys.exit(with_piezoctl(a.piezoctl, a.file, a.duration))
    if not a.file:
        ap.error("give a controller file or --piezoctl")
    d = load(a.file)
    n = int(round(a.duration / TS))
    y = run_loop(d["cr"], d["cy"], n)
    print(json.dumps({"step_um_every_100": list(y[::100]), "bandwidth_hz": bandwidth_hz(d)},
                     indent=1))


if __name__ == "__main__":
    main()
