#!/usr/bin/env bash
# Batch throughput, from one run: N trajectory jobs over the CMU clips as
# one `croquis batch` on the CPU, on Vulkan, and as N `croquis trajectory`
# processes (what a user scripts without batch). Prints jobs/s, the ratios
# and where the batch's time goes (its stage table).
#
#   benches/batch/run.sh [N]        (default 200; release build)
set -euo pipefail
cd "$(dirname "$0")/../.."
export CROQUIS_TEST_TOOLS=1  # python3 writes the manifest
. scripts/setup.sh
n="${1:-200}"
cargo build --release --locked -p croquis-cli >&2
bin="$PWD/target/release/croquis"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
python3 benches/batch/make_manifest.py "$CROQUIS_TEST_DATA" "$n" "$work/jobs.json" "$work/args.txt"
now() { date +%s.%N; }
rate() { python3 -c "import sys; n, a, b = map(float, sys.argv[1:]); print(f'{n / (b - a):.1f}')" "$n" "$1" "$2"; }

t0=$(now); "$bin" --backend cpu batch "$work/jobs.json" --out "$work/cpu" --progress none > "$work/cpu.txt"; t1=$(now)
cpu=$(rate "$t0" "$t1")
t0=$(now); "$bin" --backend vulkan batch "$work/jobs.json" --out "$work/vk" --progress none > "$work/vk.txt"; t1=$(now)
vk=$(rate "$t0" "$t1")
t0=$(now)
k=0
while read -r line; do
  k=$((k + 1))
  # shellcheck disable=SC2086
  "$bin" --backend cpu trajectory $line --out "$work/loop/$k" > /dev/null
done < "$work/args.txt"
t1=$(now)
loop=$(rate "$t0" "$t1")
python3 - "$n" "$cpu" "$vk" "$loop" <<'PY'
import sys
n, cpu, vk, loop = sys.argv[1], *map(float, sys.argv[2:])
print(f"{n} jobs: batch cpu {cpu} jobs/s ({cpu / loop:.1f}x the loop), batch vulkan {vk} jobs/s ({vk / loop:.1f}x), per-process loop {loop} jobs/s")
PY
echo "batch cpu stages:"; cat "$work/cpu.txt"
echo "batch vulkan stages:"; cat "$work/vk.txt"
