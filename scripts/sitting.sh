#!/usr/bin/env bash
# One benchmark sitting for the stages of issue 18: the same criterion benches run on a
# "before" tree and on this tree one after the other, then the end-to-end commands, then
# the peers (dsmc in crates/bench-peers; numpy/scipy/python-control in
# tests/crosscheck/peer_timing.py). Run it on a machine with nothing else running.
#
#   scripts/sitting.sh BEFORE_TREE OUT_DIR [MEASUREMENT_SECONDS]
#
# BEFORE_TREE is a checkout of an older commit with its own target/ (e.g.
# `git worktree add --detach ../before dd8dc9e`). Everything is written under OUT_DIR;
# OUT_DIR/summary.md is the table. Benches missing from the before tree are skipped there.
set -euo pipefail
before=$(cd "$1" && pwd)
after=$(cd "$(dirname "$0")/.." && pwd)
out=$2
secs=${3:-4}
mkdir -p "$out"
crit=(-- --warm-up-time 1 --measurement-time "$secs")

machine() {
    echo "date: $(date -u +%FT%TZ)"
    echo "cpu: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ *//') x $(nproc)"
    echo "load: $(cut -d' ' -f1-3 /proc/loadavg)"
}

bench() { # tree label package bench [filter]
    local tree=$1 label=$2 pkg=$3 name=$4 filter=${5:-}
    local dir=$pkg
    [ "$pkg" = piezo-io ] && dir=io
    if [ ! -f "$tree/crates/$dir/benches/$name.rs" ]; then
        echo "skip $label $pkg/$name (not in this tree)"
        return
    fi
    if [ "$mode" = build ]; then
        (cd "$tree" && cargo bench -q -p "$pkg" --bench "$name" --no-run)
        return
    fi
    (cd "$tree" && cargo bench -q -p "$pkg" --bench "$name" "${crit[@]}" ${filter:+"$filter"}) \
        >"$out/$label.$pkg.$name.txt" 2>&1 || echo "FAILED $label $pkg/$name"
}

end_to_end() { # tree label
    local tree=$1 label=$2 bin=$1/target/release/piezoctl
    : >"$out/$label.identify.txt"
    for _ in 1 2 3 4 5; do
        /usr/bin/time -f "%e s wall %U s user %S s sys" "$bin" identify \
            "$after/data/records/ident.mcap" --validate "$after/data/records/valid.mcap" \
            >/dev/null 2>>"$out/$label.identify.txt"
    done
}

stages() { # tree label
    bench "$1" "$2" sysid sysid "19 samples"
    bench "$1" "$2" control scan
    bench "$1" "$2" piezo-io per_sample
    bench "$1" "$2" piezo-io identify
}

# Everything is built before anything is timed.
mode=build
for tree in "$before" "$after"; do
    (cd "$tree" && cargo build -q --release -p piezoctl)
    stages "$tree" build
done
bench "$after" after bench-peers peers
mode=run
machine >"$out/machine.txt"
stages "$before" before
end_to_end "$before" before
stages "$after" after
end_to_end "$after" after
bench "$after" after bench-peers peers
python3 "$after/tests/crosscheck/peer_timing.py" --repeat 3 >"$out/peers.python.txt" 2>&1 ||
    echo "FAILED peer_timing.py"
machine >>"$out/machine.txt"
python3 - "$out" <<'PY'
import pathlib, re, sys
out = pathlib.Path(sys.argv[1])
rows = {}
for f in sorted(out.glob("*.txt")):
    parts = f.name.split(".")
    if len(parts) < 4:
        continue
    side = parts[0]
    name = None
    for line in f.read_text().splitlines():
        m = re.search(r"time:\s+\[(\S+ \S+) (\S+ \S+) (\S+ \S+)\]", line)
        if m and name:
            rows.setdefault(name, {})[side] = m.group(2)
        elif line.strip() and not line.startswith(" ") and "time:" not in line:
            name = line.strip().split("  ")[0]
        if "time:" in line and not line.lstrip().startswith("time:"):
            name = line.split("time:")[0].strip()
            m = re.search(r"time:\s+\[(\S+ \S+) (\S+ \S+) (\S+ \S+)\]", line)
            if m:
                rows.setdefault(name, {})[side] = m.group(2)
lines = ["| bench | before | after |", "|---|---|---|"]
for name, v in rows.items():
    lines.append(f"| {name} | {v.get('before', '-')} | {v.get('after', '-')} |")
for side in ("before", "after"):
    f = out / f"{side}.identify.txt"
    if f.exists():
        lines.append(f"\nidentify of the shipped records, {side}: " + "; ".join(f.read_text().split("\n")[:-1]))
lines.append("\n" + (out / "machine.txt").read_text())
(out / "summary.md").write_text("\n".join(lines) + "\n")
print("\n".join(lines))
PY
