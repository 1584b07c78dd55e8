#!/usr/bin/env bash
# Checks that the NAO binary (cross/build-nao.sh) runs on stock NAO OS 2.8, and that the
# checks can fail. docs/nao-build.md lists what is checked and why.
#
# 1. ELF: highest GLIBC symbol version <= 2.28, no GLIBCXX/CXXABI (no libstdc++), NEEDED
#    only glibc's libc, libm, libpthread, libdl and the x86_64 loader (the joint memory is
#    opened under /dev/shm with open(2), not shm_open, which needs librt before glibc 2.34).
#    Control: the host build (Debian's shared OpenCV, glibc 2.36) must fail the same check.
# 2. CPU: `calibrate` of the sample scene under qemu-x86_64 -cpu Westmere,+movbe,+rdrand
#    (SSE4.2, no AVX: qemu has no Silvermont model) gives the host build's offsets.
#    Control: the same crate built with -C target-cpu=haswell (AVX2) must die there with
#    SIGILL; if it does not, the CPU check proves nothing and this script fails. It is built
#    at opt-level 0, which takes a third of the time: with AVX enabled even unoptimised
#    scalar float code and copies are VEX-encoded, which a CPU without AVX cannot run.
#
#   cross/check-nao.sh [NAO_BINARY]      (default: target/nao/x86_64-unknown-linux-gnu/release/nao-camcal)
set -euo pipefail
cd "$(dirname "$0")/.."

nao_bin="${1:-target/nao/x86_64-unknown-linux-gnu/release/nao-camcal}"
host_bin="target/release/nao-camcal"
control_dir="target/nao-haswell"
control_bin="$control_dir/x86_64-unknown-linux-gnu/release/nao-camcal"
scene="samples/penalty-area/scene.toml"
qemu_cpu="Westmere,+movbe,+rdrand"
max_glibc="2.28"
# glibc's own libraries, as the issue lists them.
allowed_needed="libc.so.6 libm.so.6 libpthread.so.0 libdl.so.2 ld-linux-x86-64.so.2"
interpreter="/lib64/ld-linux-x86-64.so.2"
# Offsets must agree to 1e-4 degree (and 1e-4 mm): a hundredth of the smallest 1-sigma the
# sample gives (~0.01 degree), so any difference that matters fails, with room for what
# summation order in two OpenCV builds (gcc + AVX2 dispatch on the host, zig + SSE4.2 for
# the NAO) could move them through the fit's stopping rule (measured: nothing).
tolerance="1e-4"

for tool in readelf objdump qemu-x86_64 python3; do
    command -v "$tool" >/dev/null || {
        echo "cross/check-nao.sh: $tool not found (apt-get install binutils qemu-user python3)" >&2
        exit 1
    }
done
[ -x "$nao_bin" ] || {
    echo "cross/check-nao.sh: no NAO binary at $nao_bin (run cross/build-nao.sh first)" >&2
    exit 1
}

work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
fail=0
ok() { echo "ok   $*"; }
bad() {
    echo "FAIL $*"
    fail=1
}

# elf_problems BIN: prints one line per way BIN would not load on NAO OS 2.8; none = fine.
elf_problems() {
    local bin="$1" lib interp glibc
    readelf -hW "$bin" | grep -q 'Machine:.*X86-64' || echo "not an x86_64 ELF"
    interp="$(readelf -lW "$bin" | sed -nE 's/.*Requesting program interpreter: ([^]]*)\]/\1/p')"
    [ "$interp" = "$interpreter" ] || echo "interpreter '${interp:-none}', expected $interpreter"
    for lib in $(readelf -dW "$bin" | sed -nE 's/.*\(NEEDED\).*\[(.*)\]/\1/p'); do
        [[ " $allowed_needed " == *" $lib "* ]] || echo "NEEDED $lib (allowed: $allowed_needed)"
    done
    glibc="$(objdump -T "$bin" | grep -oE 'GLIBC_[0-9]+(\.[0-9]+)+' | sed 's/GLIBC_//' | sort -uV | tail -n 1)"
    if [ -z "$glibc" ]; then
        echo "no GLIBC symbol versions at all (not a glibc binary?)"
    elif [ "$(printf '%s\n%s\n' "$glibc" "$max_glibc" | sort -V | tail -n 1)" != "$max_glibc" ]; then
        newer="$(objdump -T "$bin" | sed -nE 's/.*[( ]GLIBC_([0-9.]+)\)?[[:space:]]+([^[:space:]]+)$/\1 \2/p' |
            awk -v max="$max_glibc" '{ n = split($1, v, "."); split(max, m, ".");
                for (i = 1; i <= 3; i++) if ((v[i] + 0) != (m[i] + 0)) { if ((v[i] + 0) > (m[i] + 0)) print $2; break } }' | sort -u)"
        echo "needs GLIBC_$glibc > GLIBC_$max_glibc: $(printf '%s\n' "$newer" | wc -l) symbols newer than $max_glibc, e.g. $(printf '%s\n' "$newer" | head -n 4 | tr '\n' ' ')"
    fi
    if readelf -VW "$bin" | grep -qE 'GLIBCXX|CXXABI'; then
        echo "needs libstdc++ ($(readelf -VW "$bin" | grep -oE '(GLIBCXX|CXXABI)_[0-9.]+' | sort -uV | tail -n 1))"
    fi
}

# offsets_of BIN OUT [qemu]: runs `calibrate SCENE --json` (under qemu if asked); exit status.
offsets_of() {
    local bin="$1" out="$2" rc=0
    if [ "${3:-}" = qemu ]; then
        # A SIGILL in the guest makes qemu dump core into the working directory: no core.
        ulimit -c 0
        qemu-x86_64 -cpu "$qemu_cpu" "$bin" calibrate "$scene" --json >"$out" 2>"$out.err" || rc=$?
    else
        "$bin" calibrate "$scene" --json >"$out" 2>"$out.err" || rc=$?
    fi
    return "$rc"
}

# same_offsets A.json B.json: the offsets agree within $tolerance, the counts exactly.
same_offsets() {
    python3 - "$1" "$2" "$tolerance" <<'EOF'
import json, sys
a, b = (json.load(open(p)) for p in sys.argv[1:3])
tol = float(sys.argv[3])
worst, problems = 0.0, []
for group in ("offsets", "sigma"):
    for k in ("yaw_deg", "pitch_deg", "roll_deg", "translation_mm"):
        x, y = a[group][k], b[group][k]
        for u, v in zip(x if isinstance(x, list) else [x], y if isinstance(y, list) else [y]):
            d = abs(u - v)
            worst = max(worst, d) if group == "offsets" else worst
            if group == "offsets" and d > tol:
                problems.append(f"{k} {u!r} vs {v!r} (differ by {d:.3g})")
for k in ("points", "views_used"):
    if a["quality"][k] != b["quality"][k]:
        problems.append(f"quality.{k} {a['quality'][k]} vs {b['quality'][k]}")
o = a["offsets"]
summary = f"yaw {o['yaw_deg']:.9f} pitch {o['pitch_deg']:.9f} roll {o['roll_deg']:.9f} deg, largest offset difference {worst:.3g}"
print("; ".join(problems) if problems else summary)
sys.exit(1 if problems else 0)
EOF
}

# avx_count BIN: instructions on ymm/zmm registers (informative: the silvermont build has a
# few in std's run-time dispatched paths that never run without AVX).
avx_count() { objdump -d --no-show-raw-insn "$1" | grep -cE '%[yz]mm[0-9]' || true; }

echo "--- ELF: $nao_bin"
problems="$(elf_problems "$nao_bin")"
if [ -z "$problems" ]; then
    ok "loads on glibc $max_glibc: max $(objdump -T "$nao_bin" | grep -oE 'GLIBC_[0-9.]+' | sort -uV | tail -n 1), no libstdc++, NEEDED $(readelf -dW "$nao_bin" | sed -nE 's/.*\(NEEDED\).*\[(.*)\]/\1/p' | tr '\n' ' ')"
else
    bad "$nao_bin would not load on NAO OS 2.8:"
    printf '       %s\n' "$problems"
fi
echo "     size $(stat -c %s "$nao_bin") bytes; ymm/zmm instructions: $(avx_count "$nao_bin") (informative)"

echo "--- host build (same scene, native)"
cargo build --release --locked --bin nao-camcal --quiet
if offsets_of "$host_bin" "$work/host.json"; then
    ok "host: $(python3 -c 'import json,sys; o=json.load(open(sys.argv[1]))["offsets"]; print(o)' "$work/host.json")"
else
    bad "host build: calibrate $scene failed: $(tail -n 1 "$work/host.json.err")"
fi

echo "--- control: the ELF check fails for the host build"
problems="$(elf_problems "$host_bin")"
if [ -n "$problems" ]; then
    ok "host build rejected as expected ($(printf '%s\n' "$problems" | wc -l) problems):"
    printf '%s\n' "$problems" | sort | sed 's/ (allowed: .*)//; s/^/       /'
else
    bad "the ELF check accepts the host build, which needs glibc 2.34 and libstdc++: the check cannot fail"
fi

echo "--- CPU: NAO binary under qemu-x86_64 -cpu $qemu_cpu"
# matches_host LABEL NAME [qemu]: runs the NAO binary (natively, or under qemu) and compares
# its offsets with the host build's.
matches_host() {
    local label="$1" out="$work/$2.json" rc=0 msg
    offsets_of "$nao_bin" "$out" "${3:-}" || rc=$?
    if [ "$rc" -ne 0 ]; then
        bad "$label exited $rc: $(tail -n 2 "$out.err" | tr '\n' ' ')"
    elif [ -s "$work/host.json" ]; then
        if msg="$(same_offsets "$out" "$work/host.json")"; then
            ok "$label: same offsets as the host build within $tolerance: $msg"
        else
            bad "$label and the host build differ: $msg"
        fi
    fi
}
matches_host "NAO binary under qemu" qemu qemu
matches_host "NAO binary natively" native

echo "--- control: an AVX2 build (-C target-cpu=haswell, opt-level 0) must die with SIGILL under the same qemu"
cross/build-nao.sh --rust-cpu haswell --opt-level 0 --target-dir "$control_dir" >"$work/control-build.log" 2>&1 || {
    tail -n 20 "$work/control-build.log"
    bad "the AVX2 control did not build"
}
if [ -x "$control_bin" ]; then
    echo "     control ymm/zmm instructions: $(avx_count "$control_bin")"
    rc=0
    offsets_of "$control_bin" "$work/control.json" qemu || rc=$?
    if [ "$rc" -eq 132 ]; then
        ok "AVX2 control killed by SIGILL (exit 132: $(grep -m1 -o 'uncaught target signal.*' "$work/control.json.err" || echo signal 4))"
        # On a build host with AVX2 the control must run: the SIGILL is the CPU model's doing.
        if grep -qw avx2 /proc/cpuinfo; then
            rc=0
            offsets_of "$control_bin" "$work/control-native.json" || rc=$?
            if [ "$rc" -ne 0 ]; then
                bad "the AVX2 control fails natively too (exit $rc), so its SIGILL proves nothing: $(tail -n 1 "$work/control-native.json.err")"
            elif [ -s "$work/host.json" ] && msg="$(same_offsets "$work/control-native.json" "$work/host.json")"; then
                ok "AVX2 control natively (this CPU has AVX2): same offsets as the host build: $msg"
            else
                bad "the AVX2 control natively gives other offsets than the host build: ${msg:-}"
            fi
        fi
    elif [ "$rc" -eq 0 ]; then
        bad "the AVX2 control ran to the end under qemu -cpu $qemu_cpu: this CPU check cannot catch AVX code"
    else
        bad "the AVX2 control exited $rc, not with SIGILL (132): $(tail -n 1 "$work/control.json.err")"
    fi
fi

if [ "$fail" -ne 0 ]; then
    echo "--- NAO build checks FAILED"
    exit 1
fi
echo "--- NAO build checks passed"
