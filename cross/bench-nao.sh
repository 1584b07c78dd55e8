#!/usr/bin/env bash
# Wall time of `calibrate` on the sample scene for the host build, the NAO binary natively
# and the NAO binary under qemu-x86_64 -cpu Westmere,+movbe,+rdrand: the figures of
# docs/nao-build.md. With hyperfine (apt-get install hyperfine) its table, else the median
# of RUNS runs of each.
#
#   cross/bench-nao.sh [RUNS]     (default 20; build both binaries first)
set -euo pipefail
cd "$(dirname "$0")/.."
runs="${1:-20}"
scene="samples/penalty-area/scene.toml"
host="target/release/nao-camcal calibrate $scene --json"
nao="target/nao/x86_64-unknown-linux-gnu/release/nao-camcal calibrate $scene --json"
qemu="qemu-x86_64 -cpu Westmere,+movbe,+rdrand $nao"
for b in target/release/nao-camcal target/nao/x86_64-unknown-linux-gnu/release/nao-camcal; do
    [ -x "$b" ] || {
        echo "cross/bench-nao.sh: no $b (cargo build --release; cross/build-nao.sh)" >&2
        exit 1
    }
done

if command -v hyperfine >/dev/null; then
    json="$(mktemp)"
    trap 'rm -f "$json"' EXIT
    hyperfine --warmup 3 --runs "$runs" --output=null -N --export-json "$json" \
        -n "host build, native" "$host" \
        -n "NAO binary, native" "$nao" \
        -n "NAO binary, qemu Westmere" "$qemu"
    python3 - "$json" <<'EOF'
import json, sys
for r in json.load(open(sys.argv[1]))["results"]:
    print(f"{r['command']:27} median {r['median'] * 1000:7.1f} ms  (min {r['min'] * 1000:.1f}, max {r['max'] * 1000:.1f}, {len(r['times'])} runs)")
EOF
    exit 0
fi
# median_ms CMD...: the median wall time of $runs runs, in milliseconds.
median_ms() {
    local i t0 t1
    for ((i = 0; i < runs; i++)); do
        t0=$(date +%s%N)
        "$@" >/dev/null
        t1=$(date +%s%N)
        echo $(((t1 - t0) / 1000))
    done | sort -n | awk '{ a[NR] = $1 } END { m = (NR % 2) ? a[(NR + 1) / 2] : (a[NR / 2] + a[NR / 2 + 1]) / 2; printf "%.1f ms\n", m / 1000 }'
}
# shellcheck disable=SC2086 # the commands are word lists
{
    echo "host build, native:        $(median_ms $host) (median of $runs)"
    echo "NAO binary, native:        $(median_ms $nao) (median of $runs)"
    echo "NAO binary, qemu Westmere: $(median_ms $qemu) (median of $runs)"
}
