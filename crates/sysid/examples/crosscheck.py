"""Cross-check of examples/crosscheck.rs against scipy / numpy.

cargo run --release -p sysid --example crosscheck /tmp/sysid_xc && python3 crates/sysid/examples/crosscheck.py /tmp/sysid_xc
"""
import sys, time
import numpy as np
from scipy import signal, optimize

d = sys.argv[1] if len(sys.argv) > 1 else "/tmp/sysid_xc"
rd = lambda n: np.fromfile(f"{d}/{n}.f64")
u, y, yv = rd("u"), rd("y"), rd("yv")
rust = {}
for line in open(f"{d}/rust.txt"):
    k, *v = line.split()
    rust.setdefault(k, []).append(v)
fs = 50e3

# chirp: scipy's linear chirp with phi = -90 deg starts at 0 like ours
t = np.arange(len(u)) / fs
uc = 6 * signal.chirp(t, 100, t[-1], 10e3, method="linear", phi=-90)
print(f"chirp max |diff| vs scipy: {np.max(np.abs(uc - u)):.3e} V")

t0 = time.perf_counter()
f, puu = signal.welch(u, fs, window="hann", nperseg=8192)
_, pyy = signal.welch(y, fs, window="hann", nperseg=8192)
_, puy = signal.csd(u, y, fs, window="hann", nperseg=8192)
_, coh = signal.coherence(u, y, fs, window="hann", nperseg=8192)
tw = time.perf_counter() - t0
h = puy / puu
hr = rd("h_re") + 1j * rd("h_im")
# bins where the input has power; below 1e-14 of the peak this crate reports H = 0,
# coherence 0 (no estimate) instead of noise over noise
k = puu >= 1e-14 * puu.max()
k[0] = False
print(f"welch+csd+coherence scipy {tw:.3f} s, rust {float(rust['welch_s'][0][0])*1e3:.1f} ms")
print(f"  H1 max rel diff {np.max(np.abs(hr[k] - h[k]) / np.abs(h[k])):.3e}")
print(f"  coherence max abs diff {np.max(np.abs(rd('coh')[k] - coh[k])):.3e}")
print(f"  Puu max rel diff {np.max(np.abs(rd('puu')[k] - puu[k]) / puu[k].max()):.3e} (of max)")
band = (f > 1000) & (f < 10e3) & (coh >= 0.6)
pk, _ = signal.find_peaks(20 * np.log10(np.abs(h[band])), prominence=6)
print("  scipy find_peaks (trusted bins, 1-10 kHz):", f[band][pk])
print("  rust resonances:", [float(r[0]) for r in rust["resonance"]])

# ARX [4 4 1] by numpy lstsq
na = nb = 4; nk = 1; t0_ = max(na, nk + nb - 1); N = len(y)
Phi = np.column_stack([-y[t0_ - i:N - i] for i in range(1, na + 1)] + [u[t0_ - nk - j:N - nk - j] for j in range(nb)])
t1 = time.perf_counter()
th, *_ = np.linalg.lstsq(Phi, y[t0_:], rcond=None)
ta = time.perf_counter() - t1
ar = np.array([float(v) for v in rust["arx"][0]])
print(f"ARX [4 4 1]: numpy lstsq {ta:.3f} s, rust {float(rust['arx_s'][0][0])*1e3:.1f} ms; max rel param diff {np.max(np.abs(ar - th) / np.abs(th)):.3e}")
def fitp(y, yh):
    return 100 * (1 - np.linalg.norm(y - yh) / np.linalg.norm(y - y.mean()))
ya = signal.lfilter(np.r_[0, th[4:]], np.r_[1, th[:4]], u)
print(f"  ARX validation fit numpy {fitp(yv, ya):.3f} %, rust {float(rust['arx_fit'][0][0]):.3f} %")

# BJ by scipy least_squares on lfilter residuals, started 1 % away from the rust optimum
p_r = np.array([float(v) for v in rust["bj"][0]])
def resid(p):
    b = np.r_[0, p[0:4]]; c = np.r_[1, p[4]]; dd = np.r_[1, p[5]]; ff = np.r_[1, p[6:10]]
    w = signal.lfilter(b, ff, u)
    return signal.lfilter(dd, c, y - w)
t2 = time.perf_counter()
res = optimize.least_squares(resid, p_r * 1.001, method="lm", xtol=1e-12, ftol=1e-12)
tb = time.perf_counter() - t2
print(f"BJ: scipy least_squares {tb:.2f} s (from 0.1 % off), rust {float(rust['bj_s'][0][0]):.3f} s (from IV)")
print(f"  max rel param diff {np.max(np.abs(res.x - p_r) / np.abs(p_r)):.3e}")
print(f"  cost scipy {np.mean(res.fun**2):.12e}, rust {float(rust['bj_cost'][0][0]):.12e}, rust params in python {np.mean(resid(p_r)**2):.12e}")
yb = signal.lfilter(np.r_[0, p_r[:4]], np.r_[1, p_r[6:10]], u)
print(f"  BJ validation fit (zero init) python {fitp(yv, yb):.4f} %, rust {float(rust['bj_fit'][0][0]):.4f} %, true model rust {float(rust['true_fit'][0][0]):.4f} %")
