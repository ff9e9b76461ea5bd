# Independent cross-check (scipy 1.17.1, numpy, mcap 1.6.0) of `piezoctl scan --repetitive`
# on the thesis loop plant A(s) G(s) H (Eqs 5.2, 3.15, H = -1) at 50 kHz under the ZN-PI
# (Eq 5.6, kp 0.864, ki 2894), ideal converters, limits -50..500 V, the 1 um triangle at
# 100 Hz with 10 % turn-arounds (500 samples a period):
#
# - the repetitive controller of docs/scanning.md written out from its equations:
#   Q a sampled Gaussian (sigma = sqrt(2 ln 2) / (2 pi fc Ts), cut at 4 sigma, unit DC
#   gain), v(k) = sum_i q_i (v(k - N + i) + kr e(k - N + m + i)) over whole arrays (no
#   ring buffer), added to the error the PI sees (plug-in form, u = C (e + v));
# - the plant from scipy's ZOH discretisation (signal.cont2discrete), the PI as the
#   difference equation of tests/crosscheck/sampled_loop.py;
# - the stability condition |Q (1 - kr e^{jwm} T)| with T = C H P / (1 + C H P), the plant
#   off by -20..+20 % in gain and -20..+20 deg in phase (9 x 9), on 8192 steps of
#   [0, Nyquist] and the period's harmonics.
#
# With the piezoctl binary as argument (CI: `python3 tests/crosscheck/repetitive.py
# target/debug/piezoctl`), piezoctl's kr, lead and Q size are read from its --json, and
# its worst value and its -o trace (/repetitive/position) are compared with these.
import json, os, subprocess, sys, tempfile
import numpy as np
from scipy import signal

ts, n, periods = 20e-6, 500, 10
num = np.polymul([1.374e9], [-307.4, -5.294e7, -1.867e11, -3.105e16])
den = np.polymul([1, 51900, 1.374e9], [1, 1552, 2.953e9, 1.487e12, 6.37e17])
num = -num  # H = -1
a, b, c, d = signal.tf2ss(num, den)
ad, bd, cd, dd, _ = signal.cont2discrete((a, b, c, d), ts, method="zoh")
bz, az = signal.ss2tf(ad, bd, cd, dd)
bz = np.trim_zeros(bz[0], "f")
kp, ki = 0.864, 2894.0


def rounded_triangle(ph, rho):
    ph = ph - np.floor(ph)
    s = np.where(ph <= 0.5, ph, 1 - ph)
    tau = rho * 0.5
    v0 = 1 / (0.5 - tau + 2 * tau / np.pi)
    bend = v0 * tau / np.pi
    return np.where(s < tau / 2, bend * (1 - np.cos(np.pi * s / tau)),
                    np.where(s > 0.5 - tau / 2, 1 - bend * (1 - np.cos(np.pi * (0.5 - s) / tau)),
                             bend + v0 * (s - tau / 2)))


def gaussian(fc):
    sig = np.sqrt(2 * np.log(2)) / (2 * np.pi * fc * ts)
    h = int(np.ceil(4 * sig))
    t = np.exp(-0.5 * (np.arange(-h, h + 1) / sig) ** 2)
    return t / t.sum(), h


def q_resp(taps, h, w):
    return taps[h] + 2 * sum(taps[h + i] * np.cos(w * i) for i in range(1, h + 1))


def worst_of(kr, m, taps, h):
    ny = 0.5 / ts
    f = np.unique(np.concatenate([ny * np.arange(8193) / 8192, np.arange(1, n // 2 + 1) / (n * ts)]))
    f = np.where(f > 0, f, 1e-3)
    w = 2 * np.pi * f * ts
    z = np.exp(1j * w)
    hp = np.polyval(bz, z) / np.polyval(az, z)
    cz = (kp + (ki * ts - kp) / z) / (1 - 1 / z)
    q = np.abs(q_resp(taps, h, w))
    worst = 0.0
    for dg in np.linspace(-0.2, 0.2, 9):
        for th in np.deg2rad(np.linspace(-20, 20, 9)):
            p = hp * (1 + dg) * np.exp(1j * th)
            t = cz * p / (1 + cz * p)
            worst = max(worst, np.max(q * np.abs(1 - kr * np.exp(1j * w * m) * t)))
    return worst


def loop(kr, m, taps, h, total):
    r = rounded_triangle(np.arange(total) / n, 0.1)
    x = np.zeros(ad.shape[0])
    xi = 0.0
    e = np.zeros(total)
    v = np.zeros(total)
    y = np.zeros(total)
    for k in range(total):
        y[k] = cd[0] @ x
        e[k] = r[k] - y[k]
        acc = 0.0
        for i in range(-h, h + 1):
            jv, je = k - n + i, k - n + m + i
            acc += taps[h + i] * ((v[jv] if jv >= 0 else 0.0) + kr * (e[je] if je >= 0 else 0.0))
        v[k] = acc
        ec = e[k] + v[k]
        u = min(max(kp * ec + xi, -50.0), 500.0)
        xi += ki * ts * ec
        x = ad @ x + bd[:, 0] * u
    return r, y


def rms_per_period(r, y):
    er = (r - y).reshape(-1, n)
    return np.sqrt(np.mean(er ** 2, axis=1))


if len(sys.argv) > 1:
    binary = os.path.abspath(sys.argv[1])
    from mcap.reader import make_reader
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "rc.mcap")
        j = json.loads(subprocess.run(
            [binary, "scan", "--triangle", "1um", "--freq", "100Hz", "--repetitive",
             "--rc-periods", str(periods), "--json", "-o", out],
            check=True, capture_output=True, text=True).stdout)["repetitive"]
        pos = []
        with open(out, "rb") as f:
            for _, ch, msg in make_reader(f).iter_messages(topics=["/repetitive/position"]):
                pos.extend(json.loads(msg.data)["values"])
    kr, m = j["gain"], j["lead_samples"]
    taps, h = gaussian(1000.0)
    assert len(taps) == j["q_taps"], (len(taps), j["q_taps"])
    worst = worst_of(kr, m, taps, h)
    r, y = loop(kr, m, taps, h, n * periods)
    pos = np.array(pos)
    assert len(pos) == len(y), (len(pos), len(y))
    dy = np.max(np.abs(pos - y))
    dw = abs(j["stability_check"]["worst"] - worst)
    print(json.dumps({"kr": kr, "lead": m, "q_taps": len(taps), "worst": worst,
                      "rms_per_period_um": list(rms_per_period(r, y))}, indent=1))
    assert dw < 1e-6, (j["stability_check"]["worst"], worst)
    assert dy < 1e-8, dy
    assert rms_per_period(r, y)[-1] < 0.2 * rms_per_period(r, y)[0]
    print("piezoctl agrees: worst bound to %.2e, position over %d periods to %.2e um" % (dw, periods, dy))
else:
    taps, h = gaussian(1000.0)
    print("Q: %d taps, Q(1 kHz) = %.6f" % (len(taps), q_resp(taps, h, 2 * np.pi * 1000 * ts)))
    for m in (0, 55):
        print("kr 1, lead %d: worst %.6f" % (m, worst_of(1.0, m, taps, h)))
