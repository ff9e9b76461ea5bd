# Independent cross-check (scipy 1.17.1, numpy) of `piezoctl scan`'s inverse feedforward
# and its ILC convergence bound on the thesis loop plant A(s) G(s) H (Eqs 5.2, 3.15,
# H = -1) at 50 kHz under the ZN-PI (Eq 5.6, kp 0.864, ki 2894), for the 1 um triangle
# at 100 Hz with 10 % turn-arounds (500 samples a period):
#
# - ZPETC (Tomizuka 1987) from scipy's own ZOH discretisation and zeros
#   (signal.cont2discrete, signal.tf2zpk): the zeros on or outside the unit circle, and
#   those with Re z <= 0 and |z| >= 0.5, left uncancelled; the feedforward of one period
#   as F(e^{jw}) times the DFT of the period (the filter's periodic steady state);
# - the worst |Q (1 - L T)| over the DFT bins (DC left out) with L = 0.5 / T,
#   Q = 1 / (1 + (f / 1 kHz)^4), T = HP / (1 + C HP), the plant off by -20..+20 % in
#   gain and -20..+20 deg in phase on a 9 x 9 grid.
#
# With the piezoctl binary as argument (CI: `python3 tests/crosscheck/zpetc.py
# target/debug/piezoctl`), its --feedforward-out and --json figures are compared: the
# feedforward to 1e-5 V, the worst value to 1e-6.
import json, os, subprocess, sys, tempfile
import numpy as np
from scipy import signal

ts, n = 20e-6, 500
num = np.polymul([1.374e9], [-307.4, -5.294e7, -1.867e11, -3.105e16])
den = np.polymul([1, 51900, 1.374e9], [1, 1552, 2.953e9, 1.487e12, 6.37e17])
num = -num  # H = -1
a, b, c, d = signal.tf2ss(num, den)
ad, bd, cd, dd, _ = signal.cont2discrete((a, b, c, d), ts, method="zoh")
bz, az = signal.ss2tf(ad, bd, cd, dd)
bz = np.trim_zeros(bz[0], "f")
z, p, k = signal.tf2zpk(bz, az)
keep = [q for q in z if abs(q) >= 1 - 1e-9 or (q.real <= 0 and abs(q) >= 0.5)]
cancel = [q for q in z if q not in keep]
rd = len(p) - len(z)


def zpetc(w):
    zz = np.exp(1j * w)
    f = zz**rd / k
    for q in p:
        f *= 1 - q / zz
    for q in cancel:
        f /= 1 - q / zz
    for q in keep:
        f *= (1 - q * zz) / (1 - q) ** 2
    return f


def hp(w):
    zz = np.exp(1j * w)
    return np.polyval(bz, zz) / np.polyval(az, zz)


def rounded_triangle(ph, rho):
    ph = ph - np.floor(ph)
    s = np.where(ph <= 0.5, ph, 1 - ph)
    tau = rho * 0.5
    v0 = 1 / (0.5 - tau + 2 * tau / np.pi)
    bend = v0 * tau / np.pi
    return np.where(s < tau / 2, bend * (1 - np.cos(np.pi * s / tau)),
                    np.where(s > 0.5 - tau / 2, 1 - bend * (1 - np.cos(np.pi * (0.5 - s) / tau)),
                             bend + v0 * (s - tau / 2)))


r = rounded_triangle(np.arange(n) / n, 0.1)
kk = np.arange(n)
w = 2 * np.pi * np.where(kk <= n / 2, kk, kk - n) / n
uff = np.real(np.fft.ifft(zpetc(w) * np.fft.fft(r)))

kp, ki = 0.864, 2894.0
half = np.arange(1, n // 2 + 1)
wh = 2 * np.pi * half / n
zz = np.exp(1j * wh)
C = (kp + (ki * ts - kp) / zz) / (1 - 1 / zz)
H = hp(wh)
T = H / (1 + C * H)
L = 0.5 / T
fh = half / (n * ts)
Q = 1 / (1 + (fh / 1000.0) ** 4)
worst = 0.0
for dg in np.linspace(-0.2, 0.2, 9):
    for th in np.deg2rad(np.linspace(-20, 20, 9)):
        Hp = H * (1 + dg) * np.exp(1j * th)
        worst = max(worst, np.max(Q * np.abs(1 - L * Hp / (1 + C * Hp))))

out = {"uncancelled_zeros": [[q.real, q.imag] for q in keep], "preview_samples": rd + len(keep),
       "feedforward_min_v": uff.min(), "feedforward_max_v": uff.max(), "worst": worst}
print(json.dumps(out, indent=1))

if len(sys.argv) > 1:
    binary = os.path.abspath(sys.argv[1])
    with tempfile.TemporaryDirectory() as tmp:
        ff = os.path.join(tmp, "ff.csv")
        j = json.loads(subprocess.run(
            [binary, "scan", "--triangle", "1um", "--freq", "100Hz", "--inverse", "--ilc", "1",
             "--json"], check=True, capture_output=True, text=True).stdout)
        subprocess.run([binary, "scan", "--triangle", "1um", "--freq", "100Hz", "--inverse",
                        "--feedforward-out", ff], check=True, capture_output=True)
        rows = np.loadtxt(ff, delimiter=",", comments="#", skiprows=5)
    assert abs(j["convergence_check"]["worst"] - worst) < 1e-6, (j["convergence_check"], worst)
    assert j["inverse"]["preview_samples"] == rd + len(keep)
    assert np.allclose(j["inverse"]["uncancelled_zeros"], out["uncancelled_zeros"], rtol=2e-5)  # scipy: polynomial roots
    assert np.max(np.abs(rows[:, 1] - uff)) < 1e-5, np.max(np.abs(rows[:, 1] - uff))
    assert np.max(np.abs(rows[:, 2] - r)) < 1e-12
    print("piezoctl agrees: feedforward to %.2e V, worst bound to %.2e"
          % (np.max(np.abs(rows[:, 1] - uff)), abs(j["convergence_check"]["worst"] - worst)))
