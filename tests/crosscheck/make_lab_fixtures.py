#!/usr/bin/env python3
"""Write the lab-format fixtures of tests/fixtures (lab_*) with writers that are not
piezoctl's: MATLAB MAT-files v5 by scipy.io.savemat, NumPy .npy/.npz by numpy, LabVIEW
TDMS by npTDMS. tests/e2e/lab.rs identifies each and checks that the model equals the
one identified from the MCAP original (coefficients to 1e-12).

The MCAP original, tests/fixtures/lab_ident.mcap, is a shortened record made as the
shipped data/records/ident.mcap is (data/records/README.md), with 2^12 instead of 2^19
samples so that the fixtures stay small (about 100 kB each):

    piezoctl excite --signal chirp --f0 100Hz --f1 10kHz --amplitude 6V --samples 4096 -o $T/chirp.mcap
    piezoctl simulate --input $T/chirp.mcap --plant data/plant/actuator_bj.toml --noise --seed 1 \
        --mcap-layout block -o tests/fixtures/lab_ident.mcap

This script runs those two commands when given the binary (else it reuses the committed
MCAP), reads the MCAP with the Python mcap package and writes every lab_* fixture. The
output is deterministic: savemat's header date and the zip members' times are pinned.

With --bench DIR it also writes DIR/ident.{mat,npz,npy,tdms} from the whole shipped
data/records/ident.mcap (2^19 samples) for the benchmark crates/io/benches/lab.rs:

    PIEZO_LAB_BENCH_DIR=DIR cargo bench -p piezo-io --bench lab -- --quick

Usage:
    pip install numpy==2.4.6 scipy==1.17.1 nptdms==1.14.0 mcap==1.6.0 zstandard==0.26.0
    python3 tests/crosscheck/make_lab_fixtures.py [target/release/piezoctl] [--bench DIR]
"""
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from unittest import mock

import numpy as np
import scipy.io
from mcap.reader import make_reader
from nptdms import ChannelObject, GroupObject, RootObject, TdmsWriter

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "tests" / "fixtures"
MCAP = OUT / "lab_ident.mcap"
FS_HZ = 50_000.0
# A fixed wall-clock time for headers, zip members and wf_start_time.
PINNED_S = 1_765_843_200  # 2025-12-16 00:00:00 UTC


def make_mcap(piezoctl):
    with tempfile.TemporaryDirectory() as d:
        chirp = Path(d) / "chirp.mcap"
        cmds = [
            [piezoctl, "excite", "--signal", "chirp", "--f0", "100Hz", "--f1", "10kHz",
             "--amplitude", "6V", "--samples", "4096", "-o", str(chirp)],
            [piezoctl, "simulate", "--input", str(chirp), "--plant", "data/plant/actuator_bj.toml",
             "--noise", "--seed", "1", "--mcap-layout", "block", "-o", str(MCAP)],
        ]
        for c in cmds:
            print("$", " ".join(c[1:]))
            subprocess.run(c, check=True, cwd=ROOT, capture_output=True)


def read_mcap(path):
    """piezoctl's block layout: JSON messages {t0_ns, sample_rate_hz, values} per topic."""
    out, units = {}, {}
    with open(path, "rb") as f:
        r = make_reader(f)
        for ch in r.get_summary().channels.values():
            units[ch.topic] = ch.metadata.get("unit")
        for _, ch, msg in r.iter_messages(log_time_order=True):
            b = json.loads(msg.data)
            assert b["sample_rate_hz"] == FS_HZ
            out.setdefault(ch.topic, []).extend(b["values"])
    u, y = np.array(out["/u"], dtype="<f8"), np.array(out["/y"], dtype="<f8")
    assert len(u) == len(y)
    return u, y, units["/u"], units["/y"]


def pinned(fn, *args, **kw):
    """Call a writer with the clock pinned (savemat's header date, zip member times)."""
    os.environ["TZ"] = "UTC"
    time.tzset()
    with mock.patch("time.time", return_value=float(PINNED_S)), \
            mock.patch("time.asctime", return_value="Tue Dec 16 00:00:00 2025"):
        return fn(*args, **kw)


def tdms(path, u, y, uu, yu, segments=1):
    start = np.datetime64(PINNED_S, "s")
    props = lambda unit: {"wf_increment": 1.0 / FS_HZ, "wf_start_time": start,
                          "wf_start_offset": 0.0, "unit_string": unit}
    with TdmsWriter(str(path)) as w:
        n = len(u)
        edges = np.linspace(0, n, segments + 1).astype(int)
        for k in range(segments):
            a, b = edges[k], edges[k + 1]
            w.write_segment([
                RootObject({"name": "piezoctl lab fixture"}),
                GroupObject("Measured", {"description": "actuator identification"}),
                ChannelObject("Measured", "u", u[a:b], props(uu)),
                ChannelObject("Measured", "y", y[a:b], props(yu)),
            ])


def write_all(out, u, y, uu, yu, stem, full=False):
    n = len(u)
    t = np.arange(n) / FS_HZ
    col = lambda v: v.reshape(-1, 1)
    if full:
        pinned(scipy.io.savemat, out / f"{stem}.mat", {"t": col(t), "u": col(u), "y": col(y)})
        pinned(np.savez, out / f"{stem}.npz", t=t, u=u, y=y)
        np.save(out / f"{stem}.npy", np.column_stack([u, y]))
        tdms(out / f"{stem}.tdms", u, y, uu, yu)
        return
    # (a) plain variables t, u, y (columns) and unit strings, uncompressed.
    pinned(scipy.io.savemat, out / "lab_ident.mat",
           {"t": col(t), "u": col(u), "y": col(y), "u_unit": uu, "y_unit": yu,
            "note": "piezoctl lab fixture"})
    # (b) a struct of signals with unit strings, compressed (MATLAB's default in v7).
    rec = {"time": t, "voltage": u, "position": y, "units": {"voltage": uu, "position": yu}}
    pinned(scipy.io.savemat, out / "lab_struct.mat", {"rec": rec}, do_compression=True)
    # (c) dSPACE ControlDesk's recorder layout: X (time axis), Y (struct array of signals).
    ydt = [("Name", "O"), ("Type", "O"), ("Raster", "O"), ("Data", "O"), ("Unit", "O"), ("XIndex", "O")]
    Y = np.zeros((1, 2), dtype=ydt)
    for j, (name, v, unit) in enumerate([("u", u, uu), ("y", y, yu)]):
        Y[0, j] = (name, "Value", "Periodic Task 1", v.reshape(1, -1), unit, 1.0)
    X = np.zeros((1, 1), dtype=[("Name", "O"), ("Type", "O"), ("Data", "O"), ("Unit", "O")])
    X[0, 0] = ("Time", "Time", t.reshape(1, -1), "s")
    pinned(scipy.io.savemat, out / "lab_controldesk.mat",
           {"lab_ident": {"X": X, "Y": Y, "Description": "piezoctl lab fixture"}})
    # (d) MATLAB iddata saved as a struct (struct(data) of iddata(y, u, Ts)).
    cell = lambda s: np.array([s], dtype=object)
    iddata = {"InputData": col(u), "OutputData": col(y), "Ts": 1.0 / FS_HZ, "Tstart": 0.0,
              "InputName": cell("u"), "OutputName": cell("y"),
              "InputUnit": cell(uu), "OutputUnit": cell(yu), "TimeUnit": "seconds"}
    pinned(scipy.io.savemat, out / "lab_iddata.mat", {"data": iddata})
    # (e) .npz with named arrays, stored (np.savez) and deflated (np.savez_compressed).
    pinned(np.savez, out / "lab_ident.npz", t=t, u=u, y=y, u_unit=np.array(uu), y_unit=np.array(yu))
    pinned(np.savez_compressed, out / "lab_deflated.npz", fs=np.array(FS_HZ), u=u, y=y,
           label=np.array(["not", "numeric"]))
    # (f) .npy: one 2-D array of columns u, y; C order float64 and Fortran order float32.
    np.save(out / "lab_ident.npy", np.column_stack([u, y]))
    np.save(out / "lab_f32_fortran.npy", np.asfortranarray(np.column_stack([u, y]).astype("<f4")))
    # (g) TDMS: group Measured, channels u, y with wf_increment, wf_start_time and
    # unit_string, written in two segments.
    tdms(out / "lab_ident.tdms", u, y, uu, yu, segments=2)


def main():
    args = sys.argv[1:]
    bench = None
    if "--bench" in args:
        i = args.index("--bench")
        bench = Path(args[i + 1])
        del args[i:i + 2]
    if args:
        make_mcap(args[0])
    u, y, uu, yu = read_mcap(MCAP)
    write_all(OUT, u, y, uu, yu, "lab")
    print(f"make_lab_fixtures.py: wrote the lab_* fixtures ({len(u)} samples)")
    if bench:
        bench.mkdir(parents=True, exist_ok=True)
        u, y, uu, yu = read_mcap(ROOT / "data" / "records" / "ident.mcap")
        write_all(bench, u, y, uu, yu, "ident", full=True)
        print(f"make_lab_fixtures.py: wrote {bench}/ident.* ({len(u)} samples)")


main()
