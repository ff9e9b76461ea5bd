#!/usr/bin/env python3
"""Independent check of `piezoctl noise REC --fit / -o` (issue 16, item 3).

A record of a sensor on a stage at rest is made here, sharing nothing with piezoctl's
code: white noise of one-sided level W (um/sqrt(Hz)), a 1/f part (the ladder of
docs/noise.md: real pole-zero pairs, two a decade from a decade below the corner to the
corner, matched z = e^{sT}, rebuilt here from the documented formula), and the floor
disturbance band of thesis 2.7 (0.1-0.5 Hz, band-limited Gaussian noise of RMS B made by
FFT). Then:

1. scipy.signal.welch (Hann, nperseg = fs / 0.05 Hz, half overlap, mean detrend,
   density, one-sided) of the record, and the same fit as the docs state (for each
   corner on the grid, the level from the ratio of sums, the corner of least squared
   log residual; the band's RMS from the power above the sensor model); compared with
   `piezoctl noise REC --fit --json`: level and band RMS to 1 %, corner to 2 %, the
   fit residual to 0.05 dB.
2. The truth: the fitted level within 3 % of W, the band within 10 % of B (the band
   holds 8 Welch bins: its estimate scatters by ~6 %).
3. The round trip: `noise REC -o plant.toml`, then the [noise] table read back and
   integrated over 0 .. fs/2 (here, from the file's keys) gives the record's RMS within
   3 %, and `piezoctl budget plant.toml` reads it (exit 0); again for a record of the
   sensor noise alone (`--floor-band none`), level (3 %) and corner (15 %: the corner
   of one seeded record scatters by ~10 %) against the truth too.

Run: python3 tests/crosscheck/noise_spectrum.py --piezoctl target/debug/piezoctl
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
from scipy.signal import lfilter, welch

FS = 500.0
DURATION_S = 400.0
W = 2e-5  # um/sqrt(Hz): 20 pm/sqrt(Hz)
CORNER_HZ = 5.0
BAND = (0.1, 0.5)
B = 0.02  # um RMS in the band
RES_HZ = 0.05
EXCLUDE = (208.0, 212.0)  # the default --freq 210Hz +- --band 2Hz


def ladder(corner, lowest=None):
    lowest = corner / 10.0 if lowest is None else lowest
    n = max(1, int(np.ceil(2.0 * np.log10(corner / lowest))))
    r = (1 + corner / lowest) ** (0.5 / n)
    poles = [2 * lowest * r ** (2 * k) for k in range(n)]
    zeros = [2 * lowest * r ** (2 * k + 1) for k in range(n)]
    return poles, zeros


def gain2(f, corner):
    if corner is None:
        return np.ones_like(f)
    p, z = ladder(corner)
    g = np.ones_like(f, dtype=float)
    for pk, zk in zip(p, z):
        g *= (f**2 + zk**2) / (f**2 + pk**2)
    return g


def record(seed=7, with_band=True):
    rng = np.random.default_rng(seed)
    n = int(FS * DURATION_S)
    p, z = ladder(CORNER_HZ)
    b = np.poly(np.exp(-2 * np.pi * np.array(z) / FS))
    a = np.poly(np.exp(-2 * np.pi * np.array(p) / FS))
    hf = abs(np.polyval(b, -1.0) / np.polyval(a, -1.0))
    sensor = lfilter(b, a, rng.standard_normal(n) * W * np.sqrt(FS / 2) / hf)
    spec = np.fft.rfft(rng.standard_normal(n))
    f = np.fft.rfftfreq(n, 1 / FS)
    spec[(f < BAND[0]) | (f > BAND[1])] = 0
    band = np.fft.irfft(spec, n)
    band *= B / band.std()
    return sensor + band if with_band else sensor


def fit(f, psd, df):
    glo, ghi = BAND[0] / 2, BAND[1] * 2  # the band's guard: an octave each side
    use = (f > 0) & ~((f >= glo) & (f <= ghi)) & ~((f >= EXCLUDE[0]) & (f <= EXCLUDE[1]))
    fu, pu = f[use], psd[use]

    def score(corner):
        g = gain2(fu, corner)
        w2 = pu.sum() / g.sum()
        return np.sum(np.log(pu / (w2 * g)) ** 2), corner, w2

    best = score(None)
    lo, hi = df, f[-1] / 10.0
    for k in range(121):
        s = score(lo * (hi / lo) ** (k / 120))
        if s[0] < best[0]:
            best = s
    cost, corner, w2 = best
    inb = (f >= glo) & (f <= ghi) & ~((f >= EXCLUDE[0]) & (f <= EXCLUDE[1]))
    excess = np.sum(psd[inb] - w2 * gain2(f[inb], corner)) * df
    resid_db = 10 / np.log(10) * np.sqrt(cost / use.sum())
    return np.sqrt(w2), corner, np.sqrt(max(excess, 0.0)), resid_db


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--piezoctl", default="target/debug/piezoctl")
    args = ap.parse_args()
    y = record()
    failures = []

    def check(name, got, want, tol):
        ok = abs(got / want - 1) <= tol
        print(f"{'ok  ' if ok else 'FAIL'} {name}: {got:.6g} vs {want:.6g} (tolerance {100 * tol:g} %)")
        if not ok:
            failures.append(name)

    with tempfile.TemporaryDirectory() as d:
        rec = os.path.join(d, "rest.csv")
        t = np.arange(len(y)) / FS
        np.savetxt(rec, np.column_stack([t, y]), delimiter=",", header="time_s,position_um", comments="")
        out = subprocess.run([args.piezoctl, "noise", rec, "--fit", "--json"], capture_output=True, text=True)
        if out.returncode != 0:
            print(out.stderr)
            return 1
        j = json.loads(out.stdout)
        nperseg = int(np.ceil(FS / RES_HZ))
        f, psd = welch(y, fs=FS, window="hann", nperseg=nperseg, noverlap=nperseg // 2, detrend="constant")
        w, corner, band, resid = fit(f, psd, f[1] - f[0])
        print(f"scipy fit: white {w * 1e6:.4f} pm/rtHz, corner {corner} Hz, band {band * 1e3:.4f} nm, residual {resid:.3f} dB")
        check("white level vs scipy", j["white_um_per_rthz"], w, 0.01)
        check("corner vs scipy", j["corner_hz"], corner, 0.02)
        check("band RMS vs scipy", j["bands"][0]["rms_nm"] * 1e-3, band, 0.01)
        check("residual (dB) vs scipy", j["residual_db"], resid, 0.05 / resid)
        check("white level vs truth", j["white_um_per_rthz"], W, 0.03)
        check("band RMS vs truth", j["bands"][0]["rms_nm"] * 1e-3, B, 0.10)

        plant = os.path.join(d, "plant.toml")
        out = subprocess.run([args.piezoctl, "noise", rec, "-o", plant], capture_output=True, text=True)
        if out.returncode != 0:
            print(out.stderr)
            return 1
        with open(plant, "rb") as fh:
            table = tomllib.load(fh)["noise"]
        fg = np.linspace(0, FS / 2, 2_000_001)
        psd_model = table["white_um_per_rthz"] ** 2 * gain2(fg, table.get("corner_hz"))
        var = np.trapezoid(psd_model, fg) + sum(b["rms_um"] ** 2 for b in table.get("band", []))
        check("round trip: the file's spectrum integrated vs the record's RMS", np.sqrt(var), y.std(), 0.03)
        out = subprocess.run([args.piezoctl, "budget", plant, "--json"], capture_output=True, text=True)
        if out.returncode != 0:
            print(out.stderr)
            failures.append("budget reads the written file")
        else:
            print(f"ok   budget of the written file: {json.loads(out.stdout)['total_rms_nm']:.4f} nm RMS")

        # The sensor noise alone (no band): its round trip is the white level and 1/f part's.
        y2 = record(seed=8, with_band=False)
        np.savetxt(rec, np.column_stack([t, y2]), delimiter=",", header="time_s,position_um", comments="")
        out = subprocess.run([args.piezoctl, "noise", rec, "--floor-band", "none", "-o", plant], capture_output=True, text=True)
        if out.returncode != 0:
            print(out.stderr)
            return 1
        with open(plant, "rb") as fh:
            table = tomllib.load(fh)["noise"]
        psd_model = table["white_um_per_rthz"] ** 2 * gain2(fg, table.get("corner_hz"))
        check("sensor noise alone: white level vs truth", table["white_um_per_rthz"], W, 0.03)
        check("sensor noise alone: corner vs truth", table["corner_hz"], CORNER_HZ, 0.15)
        check("sensor noise alone: round trip vs the record's RMS", np.sqrt(np.trapezoid(psd_model, fg)), y2.std(), 0.03)
    if failures:
        print("FAILED:", ", ".join(failures))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
