#!/usr/bin/env bash
# FABRIK side by side with ../shared/tools/limits-probe, in one sitting:
# builds and runs the probe, then Croquis's FABRIK bench at the same sizes
# (B = 240 × 64 and 100 000, J = 4 and 16, 10 iterations), and prints
# Croquis ÷ probe for each backend. Absolute figures drift between
# machines and runs; the ratio is the figure to compare. A benchmark, not
# a test: nothing here runs in the test suite.
#   scripts/bench_fabrik_vs_probe.sh            # about 13 minutes on 2 cores
#   BENCH_OUT=dir scripts/bench_fabrik_vs_probe.sh   # where the logs go
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/setup.sh
probe=../shared/tools/limits-probe
out=${BENCH_OUT:-target/bench-vs-probe}
mkdir -p "$out"

cargo build --release --locked --manifest-path "$probe/Cargo.toml" --target-dir target/limits-probe
# --workspace, not -p: the same feature set as the test build, so nothing
# is rebuilt (-p re-resolves features and recompiles every crate).
cargo bench --locked --workspace --bench kernels --no-run
# The probe's four-chains-per-invocation shader layouts beside its plain
# AoS one: the lavapipe ratio is to the best of them at each size.
probe_run() {
  LIMITS_B=15360,100000 LIMITS_J=4,16 \
    LIMITS_VARIANTS="AoS,AoS x4,AoS4 x4,AoS x4+constN,AoS4 x4+constN" \
    target/limits-probe/release/limits fabrik | tee "$out/probe-$1.txt"
}
# The probe runs before and after Croquis, and its better figure of the
# two is the one compared: these shared cores drift by 1.5x within minutes,
# and the ratio must not flatter Croquis.
probe_run before
cargo bench --locked --workspace --bench kernels -- --output-format bencher '^fabrik/' \
  | tee "$out/croquis.txt"
probe_run after

python3 - "$out/probe-before.txt" "$out/probe-after.txt" "$out/croquis.txt" <<'EOF'
"""Croquis ÷ probe (its better run), per size and backend, from the logs."""
import re
import sys

probe_log = open(sys.argv[1]).read() + open(sys.argv[2]).read()
croquis_log = open(sys.argv[3]).read()
ITERATIONS = 10
SIZES = {15360: "240x64", 100000: "100000"}

# Probe lines: `B=100000 J= 4 <variant>   <time>   567.00 Mci/s ...`.
probe = {}
for b, j, name, rate in re.findall(
    r"^B=\s*(\d+) J=\s*(\d+) (.+?)\s{2,}\S+\s+([\d.]+) Mci/s", probe_log, re.M
):
    key = (int(b), int(j), name.strip())
    probe[key] = max(probe.get(key, 0.0), float(rate))
# Criterion's bencher lines: `test fabrik/<backend>/<size>/J<j> ... bench: N ns/iter`.
croquis = {}
for backend, size, j, ns in re.findall(
    r"^test fabrik/([\w-]+)/(\w+)/J(\d+)\s+\.\.\. bench:\s+([\d,]+) ns/iter", croquis_log, re.M
):
    croquis[(backend, size, int(j))] = float(ns.replace(",", ""))


def best(b, j, pattern):
    rates = [r for (pb, pj, n), r in probe.items() if pb == b and pj == j and re.search(pattern, n)]
    return max(rates) if rates else None


rows = [
    ("CPU exact, SIMD + rayon", "cpu-simd-rayon", r"^CPU SoA SIMD Avx(2|512) rayon$"),
    ("CPU exact, SIMD 1 thread", "cpu-simd", r"^CPU SoA SIMD Avx(2|512) 1T$"),
    ("CPU fast (rsqrt), SIMD + rayon", "cpu-simd-rayon-fast", r"rsqrt\+NR .* rayon$"),
    ("Vulkan kernel (timestamps)", "vulkan-kernel", r"^lavapipe .* kernel \(timestamps\)$"),
    ("Vulkan kernel, fast", "vulkan-kernel-fast", r"^lavapipe .* kernel \(timestamps\)$"),
    ("CPU scalar, 1 thread", "cpu-seq", r"^CPU scalar AoS 1T"),
]
print(f"\n{'size':>8} {'J':>3}  {'backend':32} {'Croquis':>9} {'probe':>9}  Croquis ÷ probe  (M chain-iterations/s)")
for b, size in SIZES.items():
    for j in (4, 16):
        for label, backend, pattern in rows:
            ns = croquis.get((backend, size, j))
            ref = best(b, j, pattern)
            if ns is None or ref is None:
                continue
            rate = b * ITERATIONS / ns * 1e3
            print(f"{size:>8} {j:>3}  {label:32} {rate:9.1f} {ref:9.1f}  {rate / ref:6.2f}")
EOF
