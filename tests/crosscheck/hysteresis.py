# Independent cross-check (numpy, tomllib) of piezoctl's hysteresis chain
# (docs/hysteresis.md) on the synthetic actuator data/plant/thesis_hysteresis.toml:
#
# - the play operators, the creep lags (ZOH: x+ = e^(-T/tau) x + (1 - e^(-T/tau)) v,
#   output from the state before the update) and the major-loop width written here from
#   their definitions: the file's loop is 15.00 % of the output span over -50..500 V;
# - with the piezoctl binary as argument (CI: `python3 tests/crosscheck/hysteresis.py
#   target/debug/piezoctl`): `piezoctl compensate` on a 10 Hz triangle reference, its
#   voltage put through this chain, must give the reference over the loop plant's DC
#   gain one sample ahead (w_k = r_{k+1} / (H G(1))) to 1e-9 of the 550 V range with
#   `--linear-inverse dc-gain`, and with the default `zpetc` Tomizuka's ZPETC of the
#   ZOH plant H P_d written here with scipy (cont2discrete, the zeros split as
#   docs/hysteresis.md says, lfilter) to 1e-6 of the range.
import json, os, subprocess, sys, tempfile, tomllib
import numpy as np
import warnings
from scipy import signal

# np.poly of the six poles near the unit circle: scipy warns, the result is checked.
warnings.filterwarnings("ignore", category=signal.BadCoefficients)

ROOT = os.path.join(os.path.dirname(__file__), "..", "..")
with open(os.path.join(ROOT, "data/plant/thesis_hysteresis.toml"), "rb") as f:
    P = tomllib.load(f)
h, c = P["hysteresis"], P["creep"]
r, a = np.array(h["thresholds_v"]), np.array(h["weights"])
LO, HI = h["range_v"]


def chain(v, ts=None):
    """w = sum a_i F_ri[v] (+ creep at period ts), every play and lag from rest."""
    z = np.zeros_like(r)
    x = np.zeros(len(c["taus_s"]))
    p = None if ts is None else np.exp(-ts / np.array(c["taus_s"]))
    out = np.empty(len(v))
    for k, vk in enumerate(v):
        z = np.maximum(vk - r, np.minimum(vk + r, z))
        w = a @ z
        if p is not None:
            w += np.array(c["gains"]) @ x
            x = p * x + (1 - p) * vk
        out[k] = w
    return out


def loop_width(n=4096):
    leg = lambda s, e: s + (e - s) * np.arange(n + 1) / n
    v = np.concatenate([leg(0, HI), leg(HI, LO), leg(LO, HI)])
    w = chain(v)
    down, up = w[n + 1:2 * n + 2], w[2 * n + 2:][::-1]
    return (down - up).max(), max(down.max(), up.max()) - min(down.min(), up.min())


width, span = loop_width()
result = {"loop_width_pct": 100 * width / span, "chord_slope": span / (HI - LO)}
assert abs(result["loop_width_pct"] - 15.0) < 0.01, result

if len(sys.argv) > 1:
    ts = 20e-6
    act, amp, H = P["actuator"], P["amplifier"], P["sensor"]["gain"]
    K = H * (act["num"][-1] / act["den"][-1]) * (amp["num"][-1] / amp["den"][-1])
    t = np.arange(15000) * ts
    ph = (t * 10.0) % 1.0
    ref = 20.0 * np.where(ph < 0.5, 2 * ph, 2 - 2 * ph)
    with tempfile.TemporaryDirectory() as d:
        rp, vp = os.path.join(d, "scan.csv"), os.path.join(d, "v.csv")
        with open(rp, "w") as f:
            f.write("time_s,reference_um\n")
            f.writelines(f"{float(tk)!r},{float(rk)!r}\n" for tk, rk in zip(t, ref))
        volts = {}
        for li in ["dc-gain", "zpetc"]:
            out = subprocess.run([sys.argv[1], "compensate", "--reference", rp, "--plant",
                                  os.path.join(ROOT, "data/plant/thesis_hysteresis.toml"),
                                  "--linear-inverse", li, "-o", vp, "--json"],
                                 capture_output=True, text=True)
            assert out.returncode == 0, out.stderr
            rep = json.loads(out.stdout)
            volts[li] = np.loadtxt(vp, delimiter=",", skiprows=1)[:, 1]
    w = chain(volts["dc-gain"], ts)
    want = np.append(ref[1:], ref[-1]) / K
    err = np.abs(w - want).max()
    result.update({"dc_gain_um_per_v": K, "piezoctl_dc_gain_um_per_v": rep["dc_gain_um_per_v"],
                   "max_inverse_error_v": float(err)})
    assert abs(rep["dc_gain_um_per_v"] - K) < 1e-12 * abs(K), result
    assert err < 1e-9 * (HI - LO), result
    # ZPETC (Tomizuka 1987) of H P_d: P_d = K_d B_s B_u / A, F = z^d A(z^-1) /
    # (K_d B_s(z^-1)) * B_u(z) / B_u(1)^2; zeros on or outside the unit circle or in the
    # left half plane beyond radius 0.5 uncancelled.
    num = H * np.polymul(act["num"], amp["num"])
    den = np.polymul(act["den"], amp["den"])
    zc, pc, kc = signal.tf2zpk(num, den)
    zd, pd, kd, _ = signal.cont2discrete((zc, pc, kc), ts, method="zoh")
    zd = zd[np.isfinite(zd)]
    # The discrete zpk's gain in the leading-coefficient sense (z^-d form below).
    unc = [q for q in zd if abs(q) >= 1 - 1e-9 or (q.real <= 0 and abs(q) >= 0.5)]
    can = [q for q in zd if not (abs(q) >= 1 - 1e-9 or (q.real <= 0 and abs(q) >= 0.5))]
    d = len(pd) - len(zd)
    bu = np.array([1.0 + 0j])
    for q in unc:  # prod (1 - q z) / (1 - q)^2, coefficients of z^0, z^1, ...
        bu = np.convolve(bu, [1.0, -q]) / (1 - q) ** 2
    n = len(ref)
    rr = np.concatenate([ref, np.full(d + len(bu), ref[-1])])
    s_ = np.array([sum(bu[j] * rr[k + d + j] for j in range(len(bu))) for k in range(n)]) / kd
    wz = signal.lfilter(np.real(np.poly(pd)), np.real(np.poly(can)) if can else [1.0], s_.real)
    err_z = np.abs(chain(volts["zpetc"], ts) - wz).max()
    result.update({"zpetc_uncancelled_zeros": [[float(q.real), float(q.imag)] for q in unc],
                   "zpetc_max_error_v": float(err_z)})
    assert err_z < 1e-6 * (HI - LO), result
print(json.dumps(result, indent=1))
