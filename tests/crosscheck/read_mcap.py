#!/usr/bin/env python3
"""Independent check that the Python `mcap` package (mcap.dev's reader) reads what
`piezoctl simulate -o FILE.mcap` writes, in both layouts, and that the values equal the
CSV output of the same run. Run by .ci/run; usage: read_mcap.py PATH_TO_PIEZOCTL."""
import csv
import json
import subprocess
import sys
import tempfile
from pathlib import Path

from mcap.reader import make_reader

exe = sys.argv[1]
with tempfile.TemporaryDirectory() as d:
    d = Path(d)
    args = [exe, "simulate", "--staircase", "0.25um", "--duration", "200ms"]
    subprocess.run(args + ["-o", str(d / "run.csv")], check=True, capture_output=True)
    subprocess.run(args + ["-o", str(d / "run.mcap")], check=True, capture_output=True)
    subprocess.run(args + ["-o", str(d / "per.mcap"), "--mcap-per-sample"], check=True, capture_output=True)
    with open(d / "run.csv") as f:
        rows = list(csv.DictReader(f))
    want = {"/position": [float(r["position_um"]) for r in rows], "/voltage": [float(r["voltage_v"]) for r in rows]}

    with open(d / "run.mcap", "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.chunk_indexes, "chunk indexes present"
        assert all(c.compression == "zstd" for c in summary.chunk_indexes), "zstd chunks"
        topics = {c.topic: c for c in summary.channels.values()}
        assert set(topics) == {"/reference", "/position", "/measured", "/voltage", "/command", "/error"}, topics
        assert topics["/position"].metadata["unit"] == "um"
        assert topics["/voltage"].metadata["unit"] == "V"
        assert float(topics["/position"].metadata["sample_rate_hz"]) == 50000.0
        got = {"/position": [], "/voltage": []}
        last = -1
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            assert schema.encoding == "jsonschema"
            assert message.log_time >= last, "messages in time order"
            last = message.log_time
            if channel.topic in got:
                block = json.loads(message.data)
                assert block["t0_ns"] == message.log_time
                assert block["sample_rate_hz"] == 50000.0
                got[channel.topic].extend(block["values"])
    for k in want:
        assert len(got[k]) == len(want[k]) == 10000, (k, len(got[k]))
        assert max(abs(a - b) for a, b in zip(got[k], want[k])) == 0.0, k

    with open(d / "per.mcap", "rb") as f:
        reader = make_reader(f)
        n = 0
        for schema, channel, message in reader.iter_messages(topics=["/position"]):
            v = json.loads(message.data)["value"]
            assert v == want["/position"][n]
            assert message.log_time == n * 20000
            n += 1
        assert n == 10000, n
print("read_mcap.py: python mcap reads piezoctl's block and per-sample layouts: 2 passed, 0 failed")
