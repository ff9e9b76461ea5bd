#!/usr/bin/env python3
"""Independent check of the budget's amplifier-noise term (issue 16, item 1).

The model (docs/noise.md, "The amplifier's noise"): continuous-time white voltage noise
of one-sided density a (V/sqrt(Hz)) at the plant's input, through the continuous plant
P(s) (amplifier dynamics and actuator), sampled at the loop period T with the position,
then acted on by the sampled loop through S(z) = 1 / (1 + G(z) C(z)). piezoctl computes
it by Van Loan's discretisation and the spectral factor of the sampled process (a Kalman
predictor); this script shares none of that. It sums the aliases of the continuous
spectrum instead:

    var = int_0^{fs/2} a^2 sum_k |H P(j 2 pi (f + k fs))|^2 |S(e^{j 2 pi f T})|^2 df

with P evaluated from the plant file's coefficients (numpy.polyval), G(z) the ZOH plant
(scipy.signal.cont2discrete) and C(z) the PI of the controller file as the sampled loop
runs it (forward Euler: kp + ki T z^-1 / (1 - z^-1), crates/control/src/discrete.rs),
on a 0.05 Hz grid with 2 x 60 aliases. Compared with `piezoctl budget --json`'s
"amplifier noise" share to 0.1 %, on the thesis rig (data/plant/thesis.toml with the
key added, ZN-PI of data/controllers/zn_pi.toml) and on the second rig of
tests/e2e/amplifier_noise.rs (its Ms PI from `piezoctl tune --method ms`). It prints
the former model's figure beside it (white at the DAC rate, held, through G S: what the
budget computed before this model), for the record.

Run: python3 tests/crosscheck/amplifier_noise.py --piezoctl target/debug/piezoctl
(numpy, scipy). Exits 1 on a disagreement.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import tomllib

import numpy as np
from scipy.signal import cont2discrete

TS = 20e-6
FS = 1.0 / TS
ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..")

RIG2 = os.path.join(ROOT, "data", "plant", "two_mode_stage.toml")


def plant(path):
    """H and the loop plant A(s) G(s) as (num, den), descending powers of s."""
    with open(path, "rb") as f:
        p = tomllib.load(f)
    num, den = np.array(p["actuator"]["num"]), np.array(p["actuator"]["den"])
    if "amplifier" in p:
        num = np.polymul(num, p["amplifier"]["num"])
        den = np.polymul(den, p["amplifier"]["den"])
    return p["sensor"]["gain"], num, den, p["noise"]["amplifier_v_per_rthz"]


def variances(path, kp, ki):
    h, num, den, a = plant(path)
    f = np.arange(0.0, FS / 2 + 1e-9, 0.05)
    f[0] = 1e-3  # the integrator makes S vanish at 0
    # Discrete loop: G(z) by ZOH, C(z) forward-Euler PI.
    bd, ad, _ = cont2discrete((h * num, den), TS, method="zoh")
    bd = np.ravel(bd)
    z = np.exp(2j * np.pi * f * TS)
    g = np.polyval(bd, z) / np.polyval(ad, z)
    c = kp + ki * TS / (z - 1.0)
    s = 1.0 / (1.0 + g * c)
    # The aliases of the continuous spectrum.
    alias = np.zeros_like(f)
    for k in range(-60, 61):
        jw = 2j * np.pi * (f + k * FS)
        alias += np.abs(h * np.polyval(num, jw) / np.polyval(den, jw)) ** 2
    new = np.trapezoid(a * a * alias * np.abs(s) ** 2, f)
    # The former model: white of variance a^2 fs / 2 on the held voltage, through G S.
    old = np.trapezoid(a * a * np.abs(g * s) ** 2, f)
    return np.sqrt(new) * 1e3, np.sqrt(old) * 1e3


def budget(exe, path, controller):
    out = subprocess.run([exe, "budget", path, "--controller", controller, "--json"], capture_output=True, text=True)
    if out.returncode != 0:
        print(out.stderr)
        sys.exit(1)
    j = json.loads(out.stdout)
    amp = [s for s in j["sources"] if s["name"].startswith("amplifier noise")]
    return amp[0]["rms_nm"], j["controller"]["kp"], j["controller"]["ki"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--piezoctl", default="target/debug/piezoctl")
    args = ap.parse_args()
    failures = []
    with tempfile.TemporaryDirectory() as d:
        thesis = open(os.path.join(ROOT, "data", "plant", "thesis.toml")).read()
        thesis = thesis.replace("d = [1.0, -0.4078]\n", "d = [1.0, -0.4078]\namplifier_v_per_rthz = 1e-4\n")
        # The thesis's converters are coarse for the white model: leave them out (the
        # amplifier's share does not depend on them).
        p1 = os.path.join(d, "thesis_amp.toml")
        open(p1, "w").write(thesis)
        p2 = RIG2
        c2 = os.path.join(d, "ms2.toml")
        out = subprocess.run([args.piezoctl, "tune", "--plant", p2, "--method", "ms", "-o", c2], capture_output=True, text=True)
        if out.returncode != 0:
            print(out.stderr)
            return 1
        for name, path, controller in [
            ("thesis rig, ZN-PI, 100 uV/rtHz", p1, os.path.join(ROOT, "data", "controllers", "zn_pi.toml")),
            ("second rig, Ms PI, 6 uV/rtHz", p2, c2),
        ]:
            got, kp, ki = budget(args.piezoctl, path, controller)
            want, old = variances(path, kp, ki)
            ok = abs(got / want - 1) <= 0.001
            print(
                f"{'ok  ' if ok else 'FAIL'} {name}: budget {got:.6g} nm vs aliasing sum {want:.6g} nm "
                f"({100 * (got / want - 1):+.3f} %; tolerance 0.1 %); former held-white model {old:.6g} nm"
            )
            if not ok:
                failures.append(name)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
