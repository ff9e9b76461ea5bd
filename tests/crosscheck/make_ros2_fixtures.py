#!/usr/bin/env python3
"""Write the MCAP fixtures of tests/fixtures with writers that are not piezoctl's: ROS 2
bags by mcap-ros2-support (CDR messages and ros2msg schemas, as rosbag2's MCAP storage
plugin writes them) and JSON recordings by the plain Python `mcap` writer.

The samples are a short piezoctl-simulated identification record, made (from the
repository root, with the release binary) by

    cargo build --release -p piezoctl
    T=$(mktemp -d)
    target/release/piezoctl excite --signal chirp --samples 4096 -o $T/chirp.mcap
    target/release/piezoctl simulate --input $T/chirp.mcap \
        --plant data/plant/actuator_bj.toml --noise --seed 7 -o tests/fixtures/ident_4k.csv

(2^12 samples at 50 kHz, 82 ms: the 100 Hz -> 10 kHz, 6 V chirp driving the thesis's
Box-Jenkins actuator with innovations of seed 7; columns time_s, voltage_v, output_um).
This script runs those two commands itself when given the binary, then writes the
fixtures; everything it writes is deterministic.

Usage:
    pip install mcap mcap-ros2-support zstandard lz4 pandas numpy
    python3 tests/crosscheck/make_ros2_fixtures.py target/release/piezoctl

(it then runs make_csv_fixtures.py, the CSV dialects of other tools, too).

`cargo test` does not need Python: the fixtures and the CSV are committed
(tests/fixtures/README.md lists them; tests/e2e/records.rs uses them).
"""
import csv
import json
import math
import random
import subprocess
import sys
import tempfile
from pathlib import Path

from mcap.writer import CompressionType, IndexType
from mcap.writer import Writer as McapWriter
from mcap_ros2.writer import Writer as Ros2Writer

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "tests" / "fixtures"
CSV = OUT / "ident_4k.csv"

FS_HZ = 50_000
DT_NS = 1_000_000_000 // FS_HZ  # 20 us
# ROS log times are nanoseconds since 1970: start at a plausible wall-clock time, which
# is also not exact as f64 seconds (0.24 us apart there).
T0_NS = 1_718_000_000_123_456_789

# Message definitions as rosbag2 stores them (dependencies after a line of 80 '=').
SEP = "=" * 80 + "\n"
FLOAT64 = "float64 data\n"
FLOAT32 = "float32 data\n"
FLOAT64_MULTI_ARRAY = (
    "# Please look at the MultiArrayLayout message definition for\n"
    "# documentation on all multiarrays.\n\n"
    "MultiArrayLayout  layout        # specification of data layout\n"
    "float64[]         data          # array of data\n\n"
    + SEP
    + "MSG: std_msgs/MultiArrayLayout\n"
    "MultiArrayDimension[] dim # Array of dimension properties\n"
    "uint32 data_offset        # padding elements at front of data\n\n"
    + SEP
    + "MSG: std_msgs/MultiArrayDimension\n"
    "string label   # label of given dimension\n"
    "uint32 size    # size of given dimension (in type units)\n"
    "uint32 stride  # stride of given dimension\n"
)
LOG = (
    "byte DEBUG=10\nbyte INFO=20\nbyte WARN=30\nbyte ERROR=40\nbyte FATAL=50\n\n"
    "builtin_interfaces/Time stamp\n"
    "uint8 level\nstring name\nstring msg\nstring file\nstring function\nuint32 line\n\n"
    + SEP
    + "MSG: builtin_interfaces/Time\n"
    "int32 sec\nuint32 nanosec\n"
)


def make_csv(piezoctl):
    """Run the two documented piezoctl commands, writing CSV."""
    with tempfile.TemporaryDirectory() as d:
        chirp = Path(d) / "chirp.mcap"
        cmds = [
            [piezoctl, "excite", "--signal", "chirp", "--samples", "4096", "-o", str(chirp)],
            [piezoctl, "simulate", "--input", str(chirp), "--plant",
             "data/plant/actuator_bj.toml", "--noise", "--seed", "7", "-o", str(CSV)],
        ]
        for c in cmds:
            print("$", " ".join(c))
            subprocess.run(c, check=True, cwd=ROOT, stdout=subprocess.DEVNULL)


def read_csv():
    with open(CSV) as f:
        rows = list(csv.DictReader(f))
    u = [float(r["voltage_v"]) for r in rows]
    y = [float(r["output_um"]) for r in rows]
    assert len(u) == 4096, len(u)
    return u, y


def ros2_bag(name, topics, defs, jitter_ns=None, compression=CompressionType.ZSTD):
    """A ROS 2 bag, one message per entry: topics maps topic -> (type, [(t_ns, msg)])."""
    path = OUT / name
    with open(path, "wb") as f:
        w = Ros2Writer(f, chunk_size=256 * 1024, compression=compression)
        schemas = {t: w.register_msgdef(t, d) for t, d in defs.items()}
        # Interleave the topics in time order, as a recorder receives them.
        events = []
        for topic, (typ, msgs) in topics.items():
            for seq, (t, m) in enumerate(msgs):
                events.append((t, topic, typ, m, seq))
        events.sort(key=lambda e: (e[0], e[1]))
        for t, topic, typ, m, seq in events:
            w.write_message(topic, schemas[typ], m, log_time=t, publish_time=t, sequence=seq)
        w.finish()
    print(f"{path.relative_to(ROOT)}: {path.stat().st_size} bytes")


def per_sample(values, typ="std_msgs/msg/Float64", t0=T0_NS, times=None):
    ts = times if times is not None else [t0 + k * DT_NS for k in range(len(values))]
    return (typ, [(t, {"data": v}) for t, v in zip(ts, values)])


def json_file(name, channels, field, index_types=IndexType.ALL):
    """One JSON message per sample, `field` a function of the value; channels maps topic
    -> (metadata, values)."""
    path = OUT / name
    with open(path, "wb") as f:
        w = McapWriter(f, chunk_size=256 * 1024, compression=CompressionType.ZSTD,
                       index_types=index_types)
        w.start(profile="", library="python mcap fixture writer")
        schema = w.register_schema(
            name="sample", encoding="jsonschema",
            data=json.dumps({"type": "object"}).encode())
        ids = {t: w.register_channel(t, "json", schema, md) for t, (md, _) in channels.items()}
        n = max(len(v) for _, v in channels.values())
        for k in range(n):
            t = k * DT_NS
            for topic, (_, vals) in channels.items():
                if k < len(vals):
                    w.add_message(ids[topic], log_time=t, publish_time=t, sequence=k,
                                  data=json.dumps(field(vals[k])).encode())
        w.finish()
    print(f"{path.relative_to(ROOT)}: {path.stat().st_size} bytes")


def main():
    OUT.mkdir(exist_ok=True)
    if len(sys.argv) > 1:
        make_csv(sys.argv[1])
    u, y = read_csv()
    f64 = {"std_msgs/msg/Float64": FLOAT64}

    # (a) Float64, one message per sample, log time = sample time.
    ros2_bag("ros2_float64.mcap", {"/u": per_sample(u), "/y": per_sample(y)}, f64)
    # (b) Float32: the samples rounded to single precision by the CDR encoder.
    f32 = "std_msgs/msg/Float32"
    ros2_bag("ros2_float32.mcap",
             {"/u": per_sample(u, f32), "/y": per_sample(y, f32)}, {f32: FLOAT32})

    # (c) Float64MultiArray blocks of 256 samples, each logged at its first sample; no
    # channel metadata (rosbag2 writes none of ours), so the rate is from the log times.
    arr = "std_msgs/msg/Float64MultiArray"

    def blocks(values, n=256):
        msgs = []
        for s in range(0, len(values), n):
            block = values[s:s + n]
            layout = {"dim": [{"label": "sample", "size": len(block), "stride": len(block)}],
                      "data_offset": 0}
            msgs.append((T0_NS + s * DT_NS, {"layout": layout, "data": block}))
        return (arr, msgs)

    ros2_bag("ros2_float64_multiarray.mcap", {"/u": blocks(u), "/y": blocks(y)},
             {arr: FLOAT64_MULTI_ARRAY})

    # (d) JSON, one message per sample, units and rate in the channel metadata; and a
    # nested field read with --field data.pos, in a file whose chunks have no message
    # indexes (only chunk indexes), as some writers make them.
    md = lambda unit: {"unit": unit, "sample_rate_hz": str(FS_HZ)}
    json_file("json_value.mcap", {"/u": (md("V"), u), "/y": (md("um"), y)},
              lambda v: {"value": v})
    json_file("json_nested.mcap",
              {"/u": ({"unit": "V"}, u), "/y": ({"unit": "um"}, y)},
              lambda v: {"data": {"pos": v, "status": "ok"}},
              index_types=IndexType.CHUNK)

    # The bad or awkward ones are shorter: the first 1024 samples.
    n = 1024
    u4, y4 = u[:n], y[:n]
    # (e) a third numeric channel (a reference) and the node log, as in a real bag.
    log = "rcl_interfaces/msg/Log"
    log_msgs = [(T0_NS + k * DT_NS,
                 {"stamp": {"sec": (T0_NS + k * DT_NS) // 10**9,
                            "nanosec": (T0_NS + k * DT_NS) % 10**9},
                  "level": 20, "name": "rig", "msg": f"block {k // 256}",
                  "file": "rig.cpp", "function": "run", "line": 42})
                for k in range(0, n, 256)]
    ros2_bag("ros2_extra_channels.mcap",
             {"/u": per_sample(u4), "/y": per_sample(y4),
              "/y_ref": per_sample([0.0] * n), "/rosout": (log, log_msgs)},
             {"std_msgs/msg/Float64": FLOAT64, log: LOG})

    # (e2) the first 1024 samples again, in LZ4-compressed chunks (the other codec MCAP
    # writers offer).
    ros2_bag("ros2_lz4.mcap", {"/u": per_sample(u4), "/y": per_sample(y4)}, f64,
             compression=CompressionType.LZ4)

    # (f) non-uniform time stamps: +-0.5 us jitter throughout (accepted: steps within
    # 5 %), and 20 samples lost at sample 500 on both channels (a gap of 21 steps).
    def jittered(k):
        return T0_NS + k * DT_NS + (((k * 7919) % 3) - 1) * 500

    keep = [k for k in range(n) if not 500 <= k < 520]
    times = [jittered(k) for k in keep]
    ros2_bag("ros2_gap.mcap",
             {"/u": per_sample([u[k] for k in keep], times=times),
              "/y": per_sample([y[k] for k in keep], times=times)}, f64)

    # (g) mismatched starts and lengths: /y starts 3 samples after /u and ends 5 samples
    # before it (the reader aligns them and says so).
    ros2_bag("ros2_offset.mcap",
             {"/u": per_sample(u4),
              "/y": per_sample(y4[3:n - 5], t0=T0_NS + 3 * DT_NS)}, f64)
    # (h) clocks half a sample apart: cannot be aligned.
    ros2_bag("ros2_misaligned.mcap",
             {"/u": per_sample(u4), "/y": per_sample(y4, t0=T0_NS + DT_NS // 2)}, f64)
    # (h2) stamped as recorded: /u and /y published and logged independently, each log
    # time off its 20 us grid point by a uniform draw of +-1 % (+-200 ns) or +-5 %
    # (+-1000 ns) of a period, independent per topic (Python's random, seeded). The
    # samples are the CSV's: put on one grid by nearest sample they are its first 1024.
    for name, pct, seed in [("ros2_jitter1.mcap", 1, 11), ("ros2_jitter5.mcap", 5, 55)]:
        rng = random.Random(seed)
        span = DT_NS * pct // 100

        def stamps():
            return [T0_NS + k * DT_NS + round(rng.uniform(-span, span)) for k in range(n)]

        ros2_bag(name, {"/u": per_sample(u4, times=stamps()),
                        "/y": per_sample(y4, times=stamps())}, f64)
    # (i) a NaN output sample (a sensor dropout) at index 700.
    y_nan = list(y4)
    y_nan[700] = math.nan
    ros2_bag("ros2_nan.mcap", {"/u": per_sample(u4), "/y": per_sample(y_nan)}, f64)
    # (j) the same in JSON: Python's json module writes it as the literal NaN.
    json_file("json_nan.mcap",
              {"/u": ({"unit": "V"}, u4[600:900]), "/y": ({"unit": "um"}, y_nan[600:900])},
              lambda v: {"value": v})


if __name__ == "__main__":
    main()
    # The CSV fixtures (other tools' CSV dialects) from the same samples.
    import make_csv_fixtures

    make_csv_fixtures.main()
