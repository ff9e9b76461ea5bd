#!/usr/bin/env python3
"""Independent check of issue 11, item 1: piezoctl refuses the damaged MCAP files that
the Python `mcap` reader (mcap.dev's) refuses with CRC validation, and reads the intact
ones. The files are written here by the Python writer (per-sample JSON /u and /y, 4096
samples at 50 kHz, every CRC on), then damaged as the issue describes: a one-bit flip
in a summary Channel topic (/u -> ?u), the last chunk cut out, a bit flip in a message
of an unchunked file with a data CRC, a Header whose length field says 2^62.
Run by .ci/run; usage: damaged_mcap.py PATH_TO_PIEZOCTL."""
import json
import random
import struct
import subprocess
import sys
import tempfile
from pathlib import Path

from mcap.reader import NonSeekingReader, SeekingReader
from mcap.writer import CompressionType, Writer

exe = sys.argv[1]


def write(path, chunked):
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=4096, compression=CompressionType.NONE,
                   use_chunking=chunked, enable_crcs=True, enable_data_crcs=True)
        w.start(profile="", library="damaged_mcap.py")
        sid = w.register_schema("s", "jsonschema", b"{}")
        u = w.register_channel("/u", "json", sid, {"unit": "V"})
        y = w.register_channel("/y", "json", sid, {"unit": "um"})
        yk = 0.0
        rng = random.Random(1)
        for k in range(4096):
            uk = rng.choice((-1.0, 1.0))
            t = k * 20000
            w.add_message(u, log_time=t, publish_time=t, data=json.dumps({"value": uk}).encode())
            w.add_message(y, log_time=t, publish_time=t, data=json.dumps({"value": yk}).encode())
            yk = 0.9 * yk + 0.05 * uk + rng.gauss(0.0, 1e-3)
        w.finish()


def python_refuses(path):
    for reader in (SeekingReader, NonSeekingReader):
        try:
            with open(path, "rb") as f:
                for _ in reader(f, validate_crcs=True).iter_messages():
                    pass
        except Exception:  # noqa: BLE001 - any refusal counts
            return True
    return False


def piezoctl_refuses(path):
    r = subprocess.run([exe, "identify", str(path), "--structure", "arx", "--nk", "1",
                        "--input-channel", "/u", "--output-channel", "/y"],
                       capture_output=True, text=True)
    assert r.returncode in (0, 2), (path, r.returncode, r.stderr)
    assert "panicked" not in r.stderr, r.stderr
    return r.returncode == 2, " / ".join(r.stderr.strip().splitlines())


def summary_start(b):
    return struct.unpack_from("<Q", b, len(b) - 8 - 20)[0]


passed = failed = 0
with tempfile.TemporaryDirectory() as d:
    d = Path(d)
    write(d / "chunked.mcap", True)
    write(d / "unchunked.mcap", False)
    good = (d / "chunked.mcap").read_bytes()
    flat = (d / "unchunked.mcap").read_bytes()
    cases = {"intact chunked": good, "intact unchunked": flat}

    b = bytearray(good)
    s = summary_start(b)
    i = b.index(b"/u", s)
    b[i] ^= 0x10
    cases["summary topic /u -> ?u"] = bytes(b)

    with open(d / "chunked.mcap", "rb") as f:
        summ = SeekingReader(f).get_summary()
    last = max(summ.chunk_indexes, key=lambda c: c.chunk_start_offset)
    data_end = summary_start(good) - 13
    cases["last chunk cut out"] = good[:last.chunk_start_offset] + good[data_end:]

    b = bytearray(flat)
    i = b.index(b'{"value": ', 200) + 10
    b[i] ^= 0x01
    cases["bit flip in an unchunked message"] = bytes(b)

    b = bytearray(good)
    b[9:17] = struct.pack("<Q", 1 << 62)
    cases["Header length 2^62"] = bytes(b)

    for name, data in cases.items():
        p = d / "case.mcap"
        p.write_bytes(data)
        py = python_refuses(p)
        pz, msg = piezoctl_refuses(p)
        want = not name.startswith("intact")
        ok = pz == want and (py == pz or not py)
        print(f"{name}: python mcap {'refuses' if py else 'reads'}, piezoctl {'refuses' if pz else 'reads'}"
              + (f" ({msg})" if msg else ""))
        if ok:
            passed += 1
        else:
            failed += 1
print(f"damaged_mcap.py: {passed} passed, {failed} failed")
sys.exit(1 if failed else 0)
