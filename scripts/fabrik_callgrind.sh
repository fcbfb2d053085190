#!/usr/bin/env bash
# FABRIK instruction counts per chain under callgrind (repeatable where the
# shared cores' times are not): Croquis's SIMD driver (one thread, the
# build this CPU runs, the bench's batch, tolerance 0) at 0 and 10
# iterations gives its fixed and per-iteration parts; with the probe built
# (scripts/bench_fabrik_vs_probe.sh builds it), the probe's exact SoA
# AVX2 solver on a batch of the same size beside it. Not a test.
#   scripts/fabrik_callgrind.sh        # about 10 minutes
#   FAST=1 scripts/fabrik_callgrind.sh # Croquis in fast mode
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/setup.sh
chains=8192
cargo build --release --locked --workspace --example fabrik_once
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
# Instructions collected inside `pattern` while running the command.
count() {
  local pattern=$1
  shift
  valgrind --tool=callgrind --toggle-collect="$pattern" --callgrind-out-file="$out/cg" "$@" \
    2>&1 >/dev/null | sed -n 's/.*I *refs: *//p' | tr -d ,
}
probe=target/limits-probe/release/limits
for j in 4 16; do
  zero=$(count '*fabrik_simd_in*' target/release/examples/fabrik_once $chains $j 0 ${FAST:+fast})
  ten=$(count '*fabrik_simd_in*' target/release/examples/fabrik_once $chains $j 10 ${FAST:+fast})
  python3 -c "z, t, n = $zero, $ten, $chains
print(f'J={$j:2} Croquis: fixed {z / n:7.1f}  per iteration {(t - z) / n / 10:6.1f}  at 10 {t / n:7.1f} instructions per chain')"
  if [ -x "$probe" ]; then
    # The probe times its solver over several runs (its log's n=, plus one
    # warm-up each for the 1-thread and rayon rows): chains solved =
    # B x runs.
    log="$out/probe.txt"
    refs=$(LIMITS_QUICK=1 LIMITS_B=$chains LIMITS_J=$j LIMITS_VARIANTS=none \
      valgrind --tool=callgrind --toggle-collect='limits::cpu::soa_avx2' \
      --callgrind-out-file="$out/cgp" "$probe" fabrik 2>"$out/err" | tee "$log" >/dev/null
      sed -n 's/.*I *refs: *//p' "$out/err" | tr -d ,)
    runs=$(grep -E 'CPU SoA SIMD Avx2 (1T|rayon)' "$log" | sed -n 's/.* n=\([0-9]*\)\].*/\1/p' \
      | awk '{s += $1 + 1} END {print s}')
    python3 -c "print(f'J={$j:2} probe soa_avx2: at 10 {$refs / ($chains * $runs):7.1f} instructions per chain')"
  fi
done
