#!/usr/bin/env python3
"""Independent check of the damping designs of issue 13 (tune --method notch-pi|irc-pi|ppf-pi).

piezoctl writes the law the loop runs as second-order sections, u = Cr(z) r - Cy(z) y
([discrete] of the controller file). This script takes only those sections and the
thesis rig (Eq 3.15 actuator, Eq 5.2 amplifier, H = -1, 50 kHz) and computes, sharing
nothing with piezoctl's code:

- H Pd(z): scipy.signal.cont2discrete (ZOH) of the state space of H A G(s / alpha)
  (every actuator pole and zero times alpha, the DC gain kept), alpha = 1, 0.85, 1.15;
- Cr, Cy on the unit circle from the sections (scipy.signal.sosfreqz);
- L = Cy H Pd: gain crossovers (|L| = 1) and phase crossovers (Im L = 0, Re L < 0) on a
  dense grid refined by brentq; PM = wrap(arg L + 180) of smallest magnitude, GM of
  smallest |dB|; Ms = max |1 / (1 + L)|;
- bandwidth: the first frequency where |Cr H Pd / (1 + L)| falls below 1/sqrt 2;
- stability: the eigenvalues of the closed loop of the two realisations.

Run: python3 tests/crosscheck/damping.py --piezoctl target/release/piezoctl
(numpy, scipy). For each method it runs `tune --method M -o FILE --json`, recomputes the
figures from FILE and compares them with the JSON's table (bandwidth, GM, PM, Ms to
1e-3 relative, stability exactly); exits 1 on a disagreement.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import tomllib

import numpy as np
from scipy.optimize import brentq
from scipy.signal import cont2discrete, sosfreqz, tf2ss, zpk2ss, sos2zpk

TS = 20e-6
H = -1.0
A_NUM, A_DEN = [1.374e9], [1.0, 51900.0, 1.374e9]  # thesis Eq 5.2
G_NUM = [-307.4, -5.294e7, -1.867e11, -3.105e16]  # thesis Eq 3.15
G_DEN = [1.0, 1552.0, 2.953e9, 1.487e12, 6.37e17]


def plant(alpha):
    """Discrete H A G(s/alpha) (A, B, C, D) by ZOH."""
    z = np.roots(G_NUM) * alpha
    p = np.roots(G_DEN) * alpha
    k = G_NUM[0] * alpha ** (len(p) - len(z))
    za, pa, ka = [], np.roots(A_DEN), A_NUM[0]
    a, b, c, d = zpk2ss(np.concatenate([z, za]), np.concatenate([p, pa]), H * k * ka)
    ad, bd, cd, dd, _ = cont2discrete((a, b, c, d), TS, method="zoh")
    return ad, bd, cd, dd


def eval_ss(m, zz):
    a, b, c, d = m
    n = a.shape[0]
    return np.array([(c @ np.linalg.solve(z * np.eye(n) - a, b))[0, 0] + d[0, 0] for z in zz])


def sos_resp(tab, w):
    sos = np.array(tab["sections"], dtype=float)
    _, h = sosfreqz(sos, worN=w * TS)
    return tab["gain"] * h


def sos_ss(tab):
    z, p, k = sos2zpk(np.array(tab["sections"], dtype=float))
    a, b, c, d = zpk2ss(z, p, k * tab["gain"])
    return a, b, c, d


def figures(law, alpha):
    pd = plant(alpha)
    nyq = np.pi / TS
    w = np.unique(np.concatenate([np.geomspace(2 * np.pi, nyq * (1 - 1e-7), 40000),
                                  np.linspace(1.0, nyq * (1 - 1e-7), 40000)]))
    zz = np.exp(1j * w * TS)
    hp = eval_ss(pd, zz)
    cr, cy = sos_resp(law["cr"], w), sos_resp(law["cy"], w)
    L = cy * hp
    tr = np.abs(cr * hp / (1 + L))

    def at(x):
        zx = np.exp(1j * np.array([x]) * TS)
        return sos_resp(law["cy"], np.array([x]))[0] * eval_ss(pd, zx)[0]

    def tr_at(x):
        zx = np.exp(1j * np.array([x]) * TS)
        h = eval_ss(pd, zx)[0]
        lx = sos_resp(law["cy"], np.array([x]))[0] * h
        return abs(sos_resp(law["cr"], np.array([x]))[0] * h / (1 + lx)) - 2 ** -0.5

    i = np.argmax(tr < 2 ** -0.5)
    bw = brentq(tr_at, w[i - 1], w[i]) / (2 * np.pi) if tr[i] < 2 ** -0.5 else None
    pms, gms = [], []
    m = np.abs(L) - 1
    for k in np.where(np.sign(m[:-1]) != np.sign(m[1:]))[0]:
        x = brentq(lambda v: abs(at(v)) - 1, w[k], w[k + 1])
        pms.append((np.degrees(np.angle(at(x))) + 180 + 180) % 360 - 180)
    for k in np.where(np.sign(L.imag[:-1]) != np.sign(L.imag[1:]))[0]:
        x = brentq(lambda v: at(v).imag, w[k], w[k + 1])
        if at(x).real < 0:
            gms.append(-20 * np.log10(-at(x).real))
    ms = np.max(np.abs(1 / (1 + L)))
    # Closed loop: u = -Cy y (r = 0), y = Pd u.
    ap, bp, cp, dp = pd
    ac, bc, cc, dc = sos_ss(law["cy"])
    assert abs(dp[0, 0]) == 0.0
    npl, nc = ap.shape[0], ac.shape[0]
    acl = np.block([[ap - bp @ (dc * cp), -bp @ cc], [bc @ cp, ac]])
    stable = bool(np.max(np.abs(np.linalg.eigvals(acl))) < 1)
    return dict(bw=bw, pm=min(pms, key=abs) if pms else None,
                gm=min(gms, key=abs) if gms else None, ms=ms, stable=stable)


def close(a, b, tol):
    if a is None or b is None:
        return a is None and b is None
    return abs(a - b) <= tol * max(abs(a), abs(b), 1.0)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--piezoctl", required=True)
    ap.add_argument("--methods", default="notch-pi,irc-pi,ppf-pi")
    a = ap.parse_args()
    bad = 0
    with tempfile.TemporaryDirectory() as d:
        for meth in a.methods.split(","):
            f = os.path.join(d, meth + ".toml")
            out = subprocess.run([a.piezoctl, "tune", "--method", meth, "-o", f, "--json"],
                                 capture_output=True, text=True)
            if out.returncode not in (0, 3):
                print(out.stderr)
                return 1
            j = json.loads(out.stdout)
            with open(f, "rb") as fh:
                law = tomllib.load(fh)["discrete"]
            for case in j["table"][0]["cases"]:
                mine = figures(law, case["alpha"])
                m = case["margins"]
                theirs = dict(bw=case["bandwidth_hz"], pm=m["phase_margin_deg"],
                              gm=m["gain_margin_db"], ms=m["ms"]["value"],
                              stable=m["closed_loop"]["stable"])
                ok = all(close(mine[k], theirs[k], 1e-3) for k in ("bw", "pm", "gm", "ms")) \
                    and mine["stable"] == theirs["stable"]
                bad += not ok
                print(f"{meth:9} {case['name']:12} " + " ".join(
                    f"{k} {mine[k]!s:>.8}/{theirs[k]!s:>.8}" for k in ("bw", "gm", "pm", "ms", "stable"))
                    + ("  ok" if ok else "  DISAGREE"))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
