#!/usr/bin/env python3
"""Cross-check of piezoctl's tuning results (issue 4) with python-control 0.10.2 / scipy.

Checks, independently of the Rust code:
- the exact ISE of a unit step (Lyapunov, control.lyap) of the unconstrained ISE-PI
  optimum (Kp -3.312, Ki 31317: docs/golden.md 4.79e-4 um^2 s) and of the constrained one that
  `piezoctl tune --method ise` reports (Kp 0, Ki 15244, piezoctl: 7.19e-4 um^2 s), and
  that scipy's Nelder-Mead from the ZN-PI reaches the same unconstrained optimum;
- max|S| and max|T| on a dense grid (1e5 points plus the lightly damped bands) of the
  Ms/Mt PI that `piezoctl tune --method ms` reports (Kp -0.239059, Ki 4799.15;
  piezoctl: Ms 1.3996, Mt 0.998, bandwidth 37.90 Hz);
- python-control's stability_margins of the ZN-PI loop (0.864 + 2894/s).
Run: python3 tests/crosscheck/tuning.py
"""
import numpy as np
import control as ct
from scipy.linalg import matrix_balance, solve_continuous_lyapunov
from scipy.optimize import minimize

s = ct.tf('s')
G = ct.tf([-307.4, -5.294e7, -1.867e11, -3.105e16], [1, 1552, 2.953e9, 1.487e12, 6.37e17])
A = ct.tf([1.374e9], [1, 51900, 1.374e9])
HP = -1 * ct.minreal(A * G, verbose=False)
HPs = ct.ss(HP)


def ise(kp, ki):
    # Closed loop r -> e with states [x_p, x_i]: u = kp e + ki x_i, e = r - C x_p.
    a, b, c, d = HPs.A, HPs.B, HPs.C, HPs.D
    n = a.shape[0]
    acl = np.zeros((n + 1, n + 1))
    acl[:n, :n] = a - kp * b @ c
    acl[:n, n:] = ki * b
    acl[n, :n] = -c
    bcl = np.vstack([kp * b, [[1.0]]])
    ce = np.hstack([-c, [[0.0]]])
    if np.max(np.linalg.eigvals(acl).real) >= 0:
        return np.inf
    # Balance and scale time (tau = w t) before the Lyapunov solve: the realisation
    # carries coefficients up to 1e29.
    ab, tm = matrix_balance(acl, permute=False)
    bb = np.linalg.solve(tm, bcl)
    cb = ce @ tm
    wmax = np.max(np.abs(np.linalg.eigvals(ab)))
    z0 = np.linalg.solve(ab, bb)
    p = solve_continuous_lyapunov((ab / wmax).T, -(cb.T @ cb))
    return (z0.T @ p @ z0).item() / wmax


print("ISE unconstrained (-3.312, 31317):", ise(-3.311974, 31316.868))
print("ISE constrained   (0, 15244):     ", ise(0.0, 15243.9966))
print("ISE ZN-PI (0.864, 2894):          ", ise(0.864, 2894.0))
r = minimize(lambda x: ise(x[0], x[1] * 1e4), [0.864, 0.2894], method='Nelder-Mead',
             options=dict(xatol=1e-9, fatol=1e-14, maxiter=4000))
print("scipy Nelder-Mead optimum:", r.x[0], r.x[1] * 1e4, r.fun)
rc = minimize(lambda x: ise(x[0], x[1] * 1e4) if x[0] >= 0 else np.inf, [0.864, 0.2894],
              method='Nelder-Mead', options=dict(xatol=1e-9, fatol=1e-14, maxiter=4000))
print("scipy Nelder-Mead, kp >= 0:", rc.x[0], rc.x[1] * 1e4, rc.fun)

C = -0.239059 + 4799.15101 / s
L = C * HP
w = np.unique(np.concatenate([np.logspace(0, 6, 100000),
                              15306.8 + 226.1 * np.linspace(-40, 40, 4001),
                              52133.0 + 549.9 * np.linspace(-40, 40, 4001)]))
Lw = L(1j * w)
S = np.abs(1 / (1 + Lw))
T = np.abs(Lw / (1 + Lw))
print("Ms design: max|S| %.5f at %.2f Hz, max|T| %.5f" % (S.max(), w[S.argmax()] / 2 / np.pi, T.max()))
print("Ms design bandwidth (Hz):", ct.bandwidth(ct.feedback(L, 1)) / 2 / np.pi)
print("Ms design closed-loop poles stable:", np.all(ct.poles(ct.feedback(L, 1)).real < 0))

Lzn = (0.864 + 2894 / s) * HP
print("ZN-PI stability_margins:", ct.stability_margins(Lzn, returnall=True))
