#!/usr/bin/env python3
"""Independent check that the Python `mcap` package (mcap.dev's reader) reads what
`piezoctl simulate -o FILE.mcap` and `piezoctl excite -o FILE.mcap` write, in both
layouts, that the values equal the CSV output of the same run, and that the default
layout is the one Foxglove's plot panel draws as a time series: one message per sample,
stamped at the sample's time (from `--start-time` when given), a number at `.value`, with
the chunk and message indexes an indexed reader (Foxglove's) seeks by. Run by .ci/run;
usage: read_mcap.py PATH_TO_PIEZOCTL."""
import csv
import json
import subprocess
import sys
import tempfile
from pathlib import Path

from mcap.reader import make_reader

exe = sys.argv[1]
TOPICS = {"/reference", "/position", "/measured", "/voltage", "/command", "/error"}


def indexed(reader, topics):
    """The summary an indexed reader needs: zstd chunks, and for each chunk a message
    index of every channel it holds."""
    summary = reader.get_summary()
    assert summary is not None and summary.chunk_indexes, "chunk indexes present"
    assert all(c.compression == "zstd" for c in summary.chunk_indexes), "zstd chunks"
    by_topic = {c.topic: c for c in summary.channels.values()}
    assert set(by_topic) == topics, by_topic
    for c in summary.chunk_indexes:
        assert c.message_index_offsets, "message indexes present"
    return by_topic


with tempfile.TemporaryDirectory() as d:
    d = Path(d)
    args = [exe, "simulate", "--staircase", "0.25um", "--duration", "200ms"]
    subprocess.run(args + ["-o", str(d / "run.csv")], check=True, capture_output=True)
    subprocess.run(args + ["-o", str(d / "per.mcap")], check=True, capture_output=True)
    subprocess.run(args + ["-o", str(d / "blk.mcap"), "--mcap-layout", "block"], check=True, capture_output=True)
    with open(d / "run.csv") as f:
        rows = list(csv.DictReader(f))
    want = {"/position": [float(r["position_um"]) for r in rows], "/voltage": [float(r["voltage_v"]) for r in rows]}

    # Blocks on request.
    with open(d / "blk.mcap", "rb") as f:
        reader = make_reader(f)
        topics = indexed(reader, TOPICS)
        assert topics["/position"].metadata["unit"] == "um"
        assert topics["/voltage"].metadata["unit"] == "V"
        assert topics["/position"].metadata["layout"] == "block"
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

    # The default: one message per sample on every channel.
    with open(d / "per.mcap", "rb") as f:
        reader = make_reader(f)
        topics = indexed(reader, TOPICS)
        assert all(c.metadata["layout"] == "sample" for c in topics.values())
        schema = reader.get_summary().schemas[topics["/position"].schema_id]
        assert schema.encoding == "jsonschema"
        assert json.loads(schema.data)["properties"]["value"]["type"] == "number"
        got = {"/position": [], "/voltage": []}
        for schema, channel, message in reader.iter_messages(topics=list(got)):
            v = json.loads(message.data)["value"]
            assert message.log_time == len(got[channel.topic]) * 20000
            got[channel.topic].append(v)
    for k in want:
        assert got[k] == want[k], k

    # excite from a real start time: `date -u -d 2026-12-16T17:00:00Z +%s` = 1797440400.
    subprocess.run(
        [exe, "excite", "--signal", "sine", "--samples", "5000", "--start-time", "2026-12-16T17:00:00Z",
         "-o", str(d / "u.mcap")],
        check=True, capture_output=True)
    subprocess.run(
        [exe, "excite", "--signal", "sine", "--samples", "5000", "-o", str(d / "u.csv")],
        check=True, capture_output=True)
    with open(d / "u.csv") as f:
        u = [float(r["voltage_v"]) for r in csv.DictReader(f)]
    with open(d / "u.mcap", "rb") as f:
        reader = make_reader(f)
        indexed(reader, {"/u"})
        n = 0
        for schema, channel, message in reader.iter_messages():
            assert message.log_time == 1797440400 * 10**9 + n * 20000, (n, message.log_time)
            assert json.loads(message.data)["value"] == u[n]
            n += 1
        assert n == 5000, n
print("read_mcap.py: python mcap reads piezoctl's per-sample (default) and block layouts, "
      "simulate and excite: 3 passed, 0 failed")
