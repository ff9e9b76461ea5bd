#!/usr/bin/env python3
"""Independent cross-check of the sampled loop's z-domain figures (issue 10 item 2).

The loop that runs at 50 kHz on the thesis rig: A(s) G(s) (Eq 5.2, Eq 3.15) under a ZOH,
the sensor reversal H = -1, and the discrete law of control::discrete::DiscretePid:

    C1(z) = kp + ki Ts / (z - 1)                 (forward-Euler integrator)
    C2(z) = kd / (Tf + Ts) (1 - z^-1) / (1 - Tf/(Tf + Ts) z^-1)   (on the measurement)

The loop is cut at the error, L = C1 H Pd / (1 + C2 H Pd) (piezoctl's default --cut).

Method, chosen to share nothing with piezoctl's (state space, expm, grids, bisection):
- H Pd(z) in closed form from the partial fractions of A G: ZOH of r / (s - p) is
  r (e^{pTs} - 1) / p / (z - e^{pTs}); poles and zeros from numpy.roots of each factor,
  residues from the factored form.
- L(e^{jwTs}) evaluated directly on a dense grid in w (2e6 linear points up to Nyquist and
  a logarithmic grid below), sign changes of ln|L| and Im L refined by scipy brentq;
  Ms and Mt by bounded scalar minimisation around the grid extremum.
- Closed-loop poles: numpy.roots of the characteristic polynomial
  Dd(z) den_C(z) + Nd(z) num_C(z).
- Critical gain: bisection on K of max |root| of Dd + K Nd (P control on H Pd) and, for
  each loop, of the characteristic polynomial with L scaled by K (the gain margin).

python-control 0.10's `margin` is not used: on this loop it falls back to an
interpolating method (about 0.3 dB off, issue 10 item 2).

Run: python3 tests/crosscheck/sampled_margins.py   (numpy, scipy). It prints the
golden values of crates/control/src/sampled/margins/tests.rs and tests/e2e/stability.rs
as JSON; with --piezoctl target/debug/piezoctl it compares them with the binary's
`analyze --controller C --json` to 1e-6 relative and exits 1 on a disagreement.
"""
import json

import numpy as np
from numpy.polynomial import polynomial as P
from scipy.optimize import brentq, minimize_scalar

TS = 20e-6
H = -1.0
A_NUM, A_DEN = [1.374e9], [1.0, 51900.0, 1.374e9]  # thesis Eq 5.2
G_NUM = [-307.4, -5.294e7, -1.867e11, -3.105e16]  # thesis Eq 3.15
G_DEN = [1.0, 1552.0, 2.953e9, 1.487e12, 6.37e17]
CONTROLLERS = {  # data/controllers/*.toml
    "zn-pi": dict(kp=0.864, ki=2894.0, kd=0.0, tf=0.0),
    "ise-pi": dict(kp=3030.85, ki=0.10, kd=0.0, tf=0.0),
    "pi-d": dict(kp=3030.85, ki=0.10, kd=0.0165, tf=0.0),
}


def zoh_plant():
    """Poles lam and residues c of H Pd(z) = sum c_i / (z - lam_i)."""
    zeros = np.roots(G_NUM)
    poles = np.concatenate([np.roots(A_DEN), np.roots(G_DEN)])
    k = A_NUM[0] * G_NUM[0]

    def num(s):
        return k * np.prod(s - zeros)

    res = []
    for i, p in enumerate(poles):
        others = np.delete(poles, i)
        res.append(num(p) / np.prod(p - others))
    res = np.array(res)
    lam = np.exp(poles * TS)
    c = H * res * (lam - 1.0) / poles
    return lam, c


LAM, CRES = zoh_plant()


def hp(z):
    z = np.asarray(z, dtype=complex)[..., None]
    return np.sum(CRES / (z - LAM), axis=-1)


def hp_poly():
    """H Pd = Nd / Dd as real polynomials in z (ascending powers)."""
    dd = P.polyfromroots(LAM)
    nd = np.zeros(len(LAM), dtype=complex)
    for i in range(len(LAM)):
        nd = P.polyadd(nd, CRES[i] * P.polyfromroots(np.delete(LAM, i)))
    return nd.real, dd.real


def law(c):
    """C1 = n1/d1, C2 = n2/d2 as polynomials in z (ascending)."""
    n1 = np.array([c["ki"] * TS - c["kp"], c["kp"]])  # kp (z - 1) + ki Ts
    d1 = np.array([-1.0, 1.0])  # z - 1
    if c["kd"] == 0.0:
        return n1, d1, None, None
    a = c["tf"] / (c["tf"] + TS)
    b = c["kd"] / (c["tf"] + TS)
    n2 = np.array([-b, b])  # b (z - 1)
    d2 = np.array([-a, 1.0])  # z - a
    return n1, d1, n2, d2


def loop_eval(c, z):
    n1, d1, n2, d2 = law(c)
    g = hp(z)
    c1 = P.polyval(z, n1) / P.polyval(z, d1)
    if n2 is None:
        return c1 * g
    c2 = P.polyval(z, n2) / P.polyval(z, d2)
    return c1 * g / (1.0 + c2 * g)


def char_poly(c, k=1.0):
    """Characteristic polynomial of 1 + k L = 0 (L cut at the error)."""
    nd, dd = hp_poly()
    n1, d1, n2, d2 = law(c)
    if n2 is None:
        return P.polyadd(P.polymul(dd, d1), k * P.polymul(nd, n1))
    # (1 + C2 HP) + k C1 HP = 0, times d1 d2 Dd.
    t = P.polymul(P.polymul(dd, d1), d2)
    t = P.polyadd(t, P.polymul(P.polymul(nd, n2), d1))
    return P.polyadd(t, k * P.polymul(P.polymul(nd, n1), d2))


def max_abs_root(poly):
    return float(np.max(np.abs(np.roots(poly[::-1]))))


def bisect_gain(f, lo, hi):
    """Gain where f (max |root|) crosses 1, f(lo) < 1 < f(hi)."""
    for _ in range(200):
        m = np.sqrt(lo * hi)
        if f(m) < 1.0:
            lo = m
        else:
            hi = m
        if hi - lo <= 1e-15 * hi:
            break
    return np.sqrt(lo * hi)


def figures(name, c):
    wn = np.pi / TS
    w = np.unique(np.concatenate([
        np.linspace(wn * 1e-7, wn * (1 - 1e-9), 2_000_001),
        np.logspace(np.log10(wn) - 9, np.log10(wn) - 1, 20001),
    ]))
    ev = lambda x: loop_eval(c, np.exp(1j * x * TS))
    L = ev(w)
    out = {"controller": name}
    # Gain crossovers.
    lm = np.log(np.abs(L))
    gc = []
    for i in np.nonzero(np.sign(lm[:-1]) != np.sign(lm[1:]))[0]:
        wc = brentq(lambda x: np.log(abs(ev(x))), w[i], w[i + 1], xtol=1e-14, rtol=1e-15)
        v = ev(wc)
        pm = np.degrees(np.angle(v)) + 180.0
        pm = (pm + 180.0) % 360.0 - 180.0
        if pm <= -180.0:
            pm += 360.0
        dm = np.radians(pm % 360.0) / wc
        gc.append({"f_hz": wc / (2 * np.pi), "phase_margin_deg": pm, "delay_margin_s": dm,
                   "delay_margin_samples": dm / TS})
    out["gain_crossovers"] = gc
    # Phase crossovers (L real < 0), Nyquist included.
    im = L.imag / np.abs(L)
    pc = []
    for i in np.nonzero(np.sign(im[:-1]) != np.sign(im[1:]))[0]:
        wp = brentq(lambda x: (lambda v: v.imag / abs(v))(ev(x)), w[i], w[i + 1],
                    xtol=1e-14, rtol=1e-15)
        v = ev(wp)
        if v.real < 0:
            pc.append({"f_hz": wp / (2 * np.pi), "gain_margin_db": -20 * np.log10(abs(v))})
    ln = loop_eval(c, -1.0 + 0j)
    if ln.real < 0:
        pc.append({"f_hz": wn / (2 * np.pi), "gain_margin_db": -20 * np.log10(abs(ln.real))})
    out["phase_crossovers"] = pc
    # Ms, Mt.
    for key, f in (("ms", lambda x: abs(1 + ev(x))), ("mt", lambda x: -abs(ev(x) / (1 + ev(x))))):
        vals = np.abs(1 + L) if key == "ms" else -np.abs(L / (1 + L))
        i = int(np.argmin(vals))
        a, b = w[max(i - 1, 0)], w[min(i + 1, len(w) - 1)]
        r = minimize_scalar(f, bounds=(a, b), method="bounded", options={"xatol": 1e-10 * b})
        best = min(r.fun, vals[i])
        out[key] = 1.0 / best if key == "ms" else -best
    # Closed-loop poles and the verdict.
    cp = char_poly(c)
    roots = np.roots(cp[::-1])
    out["max_pole_abs"] = float(np.max(np.abs(roots)))
    out["stable"] = bool(out["max_pole_abs"] < 1.0)
    # The gain margin as a factor by bisection on the loop's gain (first K > 1 or < 1
    # where the largest root reaches the unit circle, starting from the stable side).
    f = lambda k: max_abs_root(char_poly(c, k))
    if out["stable"]:
        hi = 1.0
        while f(hi) < 1.0:
            hi *= 2.0
        out["gain_margin_factor_bisected"] = bisect_gain(f, hi / 2 if hi > 1 else 1.0, hi)
    else:
        # Unstable as it stands: the largest gain factor below 1 that is stable, if any
        # (none for the PI-D: its inner loop 1 + C2 H Pd alone is unstable).
        lo = 1.0
        while f(lo) >= 1.0 and lo > 1e-12:
            lo /= 2.0
        out["stable_below_gain_factor"] = bisect_gain(f, lo, lo * 2) if f(lo) < 1.0 else None
    return out


def digital_critical():
    """Digital Ziegler-Nichols critical gain: P control on H Pd, bisection on max |z|."""
    nd, dd = hp_poly()
    f = lambda k: max_abs_root(P.polyadd(dd, k * nd))
    hi = 1e-3
    while f(hi) < 1.0:
        hi *= 2.0
    kc = bisect_gain(f, hi / 2, hi)
    roots = np.roots(P.polyadd(dd, kc * nd)[::-1])
    z = roots[np.argmax(np.abs(roots))]
    return {"gain": kc, "f_hz": abs(np.angle(z)) / TS / (2 * np.pi)}


def check(binary, res, tol=1e-6):
    """Compare `piezoctl analyze --controller C --json` with these figures; the number
    of disagreements."""
    bad = 0

    def same(what, a, b):
        nonlocal bad
        ok = abs(a - b) <= tol * abs(b)
        print(f"  {what:<40} piezoctl {a:<24.16g} script {b:<24.16g} {'ok' if ok else 'DIFFERS'}")
        bad += not ok

    for lp in res["loops"]:
        out = subprocess.run([binary, "analyze", "--controller", lp["controller"], "--json"],
                             capture_output=True, text=True)
        if out.returncode != (0 if lp["stable"] else 3):
            print(f"{lp['controller']}: exit {out.returncode}, expected {0 if lp['stable'] else 3}")
            bad += 1
        s = json.loads(out.stdout)["sampled"]
        print(lp["controller"])
        if len(s["gain_crossovers"]) != len(lp["gain_crossovers"]) or \
                len(s["phase_crossovers"]) != len(lp["phase_crossovers"]):
            print("  the number of crossovers differs")
            bad += 1
            continue
        for a, b in zip(s["gain_crossovers"], lp["gain_crossovers"]):
            for k in ("f_hz", "phase_margin_deg", "delay_margin_s", "delay_margin_samples"):
                same(f"gain crossover {k}", a[k], b[k])
        for a, b in zip(s["phase_crossovers"], lp["phase_crossovers"]):
            for k in ("f_hz", "gain_margin_db"):
                same(f"phase crossover {k}", a[k], b[k])
        same("Ms", s["ms"]["value"], lp["ms"])
        same("Mt", s["mt"]["value"], lp["mt"])
        same("largest closed-loop |z|", s["closed_loop"]["max_abs"], lp["max_pole_abs"])
        if s["closed_loop"]["stable"] != lp["stable"]:
            print("  the stability verdict differs")
            bad += 1
        same("digital critical gain", s["critical"]["gain"], res["critical"]["gain"])
        same("digital critical f_hz", s["critical"]["f_hz"], res["critical"]["f_hz"])
    return bad


if __name__ == "__main__":
    import argparse
    import subprocess
    import sys

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--piezoctl", help="compare with this piezoctl binary's analyze --json")
    args = ap.parse_args()
    res = {"source": "tests/crosscheck/sampled_margins.py", "ts_s": TS,
           "critical": digital_critical(),
           "loops": [figures(n, c) for n, c in CONTROLLERS.items()]}
    if args.piezoctl:
        bad = check(args.piezoctl, res)
        print("sampled margins: agree to 1e-6" if bad == 0 else f"{bad} disagreement(s)")
        sys.exit(1 if bad else 0)
    print(json.dumps(res, indent=1))
