# Independent cross-check (numpy + scipy) of the estimated initial state of
# `piezoctl compare` (sysid::validate, InitialState::Estimate) on a short record of a
# lightly damped model whose free response has not died out by the record's end.
#
# Writes tests/fixtures/lightly_damped_400.csv (time_s,u_V,y_um; 400 samples at 50 kHz)
# and prints the fit % (thesis Eq 3.13) of the model simulated from rest and from the
# least-squares initial state, and the RMS error. The initial state is fitted here in
# state-space form: y = G u + O x0 with O's rows C A^t (t = 0..N-1) of scipy's
# controllable realisation of B/F, solved by numpy.linalg.lstsq over every sample.
# Run from the repository root: python3 tests/crosscheck/initial_state.py
import warnings

import numpy as np
from scipy import signal

TS = 20e-6
N = 400
# Two modes, |p| = 0.998 and 0.996 (about 500 and 250 samples per e-fold).
f = np.convolve([1.0, -2 * 0.998 * np.cos(0.15), 0.998**2],
                [1.0, -2 * 0.996 * np.cos(0.6), 0.996**2])
bq = np.array([0.0, 0.02, -0.01, 0.015, 0.004])  # b0 = 0: one sample of delay

rng = np.random.default_rng(20261216)
u = rng.standard_normal(N)
d = np.zeros(N)
d[:4] = [3.0, -2.0, 1.0, 0.5]
y = signal.lfilter(bq, f, u) + signal.lfilter([1.0], f, d) + 0.002 * rng.standard_normal(N)


def fit(y, yhat):
    return 100 * (1 - np.linalg.norm(y - yhat) / np.linalg.norm(y - y.mean()))


y0 = signal.lfilter(bq, f, u)
# B/F in z: num z^4 .. , den z^4 ..: same coefficient lists (equal lengths).
with warnings.catch_warnings():
    warnings.simplefilter("ignore")  # the leading zero of bq (the delay) is stripped
    A, B, C, D = signal.tf2ss(bq, f)
O = np.zeros((N, A.shape[0]))
row = C.copy()
for t in range(N):
    O[t] = row[0]
    row = row @ A
x0, *_ = np.linalg.lstsq(O, y - y0, rcond=None)
yx = y0 + O @ x0
with open("tests/fixtures/lightly_damped_400.csv", "w") as fh:
    fh.write("time_s,u_V,y_um\n")
    for t in range(N):
        fh.write(f"{float(t * TS)!r},{float(u[t])!r},{float(y[t])!r}\n")
print("b =", [float(v) for v in bq])
print("f =", [float(v) for v in f])
print(f"fit zero initial state      {fit(y, y0):.10f} %")
print(f"fit estimated initial state {fit(y, yx):.10f} %")
print(f"rms error estimated         {np.sqrt(np.mean((y - yx) ** 2)):.10e} um")
print(f"fit estimated, skip 50      {fit(y[50:], (y0 + O @ np.linalg.lstsq(O[50:], (y - y0)[50:], rcond=None)[0])[50:]):.10f} %")
