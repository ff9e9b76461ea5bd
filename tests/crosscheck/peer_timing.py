#!/usr/bin/env python3
"""Times the Python peers on the stages of crates/bench-peers (issue 18 item 1).

The same record as crates/bench-peers and crates/sysid/benches: 2^19 samples at
Ts = 20 us of a linear chirp 100 Hz..10 kHz, 6 V (scipy.signal.chirp, phi=-90, as
sysid::signals::chirp), through the thesis's Box-Jenkins model Eq 3.12 with white noise of
SD 0.098 from piezoctl's generator (splitmix64 + Box-Muller, plant::signal::rng, seed 11,
rebuilt here in numpy: the same values up to the last bits of ln/cos/sin).

Stages (what each peer does, timed as a whole, best of a few runs):
- Welch: scipy.signal.csd + two scipy.signal.welch (nperseg 8192, Hann, 50 %, mean
  removed) -> H1 and the coherence (what piezoctl's Welch returns, with H2).
- ARX [4 4 1]: numpy.linalg.lstsq on the regressor rows t >= 4.
- OE [4 4 1]: one instrumental-variable step from the ARX model (numpy), then
  scipy.optimize.least_squares (method "lm", finite-difference Jacobian) on the
  simulation error (scipy.signal.lfilter).
- tf fit, 4 poles 3 zeros, continuous, on the Welch H1 from 100 Hz to 10 kHz with
  coherence >= 0.6: Sanathanan-Koerner iterations (numpy lstsq, frequency scaled), then
  scipy.optimize.least_squares on the relative error. python-control 0.10 has no
  frequency-domain fit.
- Simulation of Eq 3.12: scipy.signal.lfilter, scipy.signal.dlsim (state space) and
  control.forced_response (python-control 0.10.2).

Prints a table (milliseconds). Nothing is asserted on the times: it is not run by .ci/run
for its timings. `python3 tests/crosscheck/peer_timing.py [--repeat 3]`
"""
import argparse
import time

import numpy as np
import scipy
import scipy.signal as ss
from scipy.optimize import least_squares

import control

TS = 20e-6
N = 1 << 19
NPERSEG = 8192
# Eq 3.12 (plant::thesis): B, F with nk = 1; noise model C/D.
BJ_B = [-0.0199, 0.03581, -0.02098, 0.0006357]
BJ_F = [-2.895, 3.862, -2.845, 0.9694]
BJ_C = [0.5793]
BJ_D = [-0.4078]
GAMMA = np.uint64(0x9E3779B97F4A7C15)


def white_noise(n, sd, seed):
    """plant::signal::white_noise: splitmix64 from seed ^ GAMMA, Box-Muller pairs."""
    m = (n + 1) // 2
    with np.errstate(over="ignore"):
        k = np.arange(1, 2 * m + 1, dtype=np.uint64)
        z = (np.uint64(seed) ^ GAMMA) + k * GAMMA
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        z = z ^ (z >> np.uint64(31))
    uni = (z >> np.uint64(11)).astype(np.float64) / float(1 << 53)
    u1, u2 = 1.0 - uni[0::2], uni[1::2]
    r = np.sqrt(-2.0 * np.log(u1))
    out = np.empty(2 * m)
    out[0::2] = r * np.cos(2 * np.pi * u2)
    out[1::2] = r * np.sin(2 * np.pi * u2)
    return out[:n] * sd


def record():
    t = np.arange(N) * TS
    u = 6.0 * ss.chirp(t, 100.0, (N - 1) * TS, 10e3, "linear", phi=-90)
    e = white_noise(N, 0.098, 11)
    b, f = [0.0] + BJ_B, [1.0] + BJ_F
    y = ss.lfilter(b, f, u) + ss.lfilter([1.0] + BJ_C, [1.0] + BJ_D, e)
    return u, y


def welch(u, y):
    kw = dict(fs=1 / TS, window="hann", nperseg=NPERSEG, detrend="constant")
    f, puy = ss.csd(u, y, **kw)
    _, puu = ss.welch(u, **kw)
    _, pyy = ss.welch(y, **kw)
    return f, puy / puu, np.abs(puy) ** 2 / (puu * pyy)


def regressors(u, y, x=None):
    """Rows t >= 4 of [-y(t-1..4), u(t-1..4)] (x replaces y in the instruments)."""
    s = y if x is None else x
    cols = [-s[4 - i : N - i] for i in range(1, 5)] + [u[4 - i : N - i] for i in range(1, 5)]
    return np.column_stack(cols)


def arx(u, y):
    theta, *_ = np.linalg.lstsq(regressors(u, y), y[4:], rcond=None)
    return theta


def oe(u, y):
    th = arx(u, y)
    x = ss.lfilter(np.r_[0.0, th[4:]], np.r_[1.0, th[:4]], u)
    z = regressors(u, y, x)
    th = np.linalg.solve(z.T @ regressors(u, y), z.T @ y[4:])

    def resid(p):
        return y - ss.lfilter(np.r_[0.0, p[4:]], np.r_[1.0, p[:4]], u)

    return least_squares(resid, th, method="lm", x_scale="jac")


def tffit(f, h, coh):
    keep = (f >= 100.0) & (f <= 10e3) & (coh >= 0.6)
    w0 = 2 * np.pi * 10e3
    s = 1j * 2 * np.pi * f[keep] / w0
    g = h[keep]
    npo, nz = 4, 3
    sn = np.vander(s, nz + 1, increasing=True)
    sd = np.vander(s, npo, increasing=True)  # den = s^4 + d3 s^3 + .. + d0
    den = np.ones_like(s)
    for _ in range(30):
        a = np.hstack([sn, -g[:, None] * sd]) / den[:, None]
        rhs = g * s**npo / den
        a_r, rhs_r = np.vstack([a.real, a.imag]), np.r_[rhs.real, rhs.imag]
        p, *_ = np.linalg.lstsq(a_r, rhs_r, rcond=None)
        new = sd @ p[nz + 1 :] + s**npo
        if np.max(np.abs(new - den) / np.abs(new)) < 1e-10:
            break
        den = new

    def resid(p):
        r = (sn @ p[: nz + 1]) / (sd @ p[nz + 1 :] + s**npo) / g - 1.0
        return np.r_[r.real, r.imag]

    return least_squares(resid, p, method="lm")


def best_ms(fn, repeat):
    out, best = None, np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best * 1e3, out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="runs per stage (the best is shown)")
    args = ap.parse_args()
    u, y = record()
    b, f = np.r_[0.0, BJ_B], np.r_[1.0, BJ_F]
    sys_ss = ss.StateSpace(*ss.tf2ss(b, f), dt=TS)
    sys_ct = control.tf(b, f, TS)
    rows = []

    ms, (fr, h1, coh) = best_ms(lambda: welch(u, y), args.repeat)
    rows.append(("welch H1 + coherence", "scipy.signal csd + 2 welch", ms, f"{h1.size} bins"))
    ms, th = best_ms(lambda: arx(u, y), args.repeat)
    rows.append(("ARX [4 4 1]", "numpy.linalg.lstsq", ms, f"a1 {th[0]:.6f}"))
    ms, r = best_ms(lambda: oe(u, y), args.repeat)
    loss = np.mean(r.fun**2)
    rows.append(("OE [4 4 1]", "IV + scipy least_squares lm", ms, f"loss {loss:.6e}, {r.nfev} evals"))
    ms, r = best_ms(lambda: tffit(fr, h1, coh), args.repeat)
    rows.append(("tf fit 4 poles 3 zeros", "SK (numpy) + least_squares", ms, f"cost {r.cost:.3e}"))
    ms, yl = best_ms(lambda: ss.lfilter(b, f, u), args.repeat)
    rows.append(("simulate Eq 3.12", "scipy.signal.lfilter", ms, ""))
    ms, (_, yd, _) = best_ms(lambda: ss.dlsim(sys_ss, u), args.repeat)
    rows.append(("simulate Eq 3.12", "scipy.signal.dlsim", ms, f"vs lfilter {np.max(np.abs(yd[:, 0] - yl)):.1e}"))
    ms, resp = best_ms(lambda: control.forced_response(sys_ct, U=u), args.repeat)
    rows.append(("simulate Eq 3.12", "control.forced_response", ms, f"vs lfilter {np.max(np.abs(resp.y[0] - yl)):.1e}"))

    print(f"numpy {np.__version__}, scipy {scipy.__version__}, control {control.__version__}; "
          f"{N} samples, best of {args.repeat}")
    print(f"| stage | peer | ms | note |\n|---|---|---|---|")
    for stage, peer, ms, note in rows:
        print(f"| {stage} | {peer} | {ms:.1f} | {note} |")


if __name__ == "__main__":
    main()
