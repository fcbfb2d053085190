#!/usr/bin/env bash
# The main job on the built-in demo character; writes into DIR (default
# ./croquis-demo). Existing files there are never overwritten.
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/setup.sh
out="${1:-croquis-demo/$(date +%Y%m%d-%H%M%S)}"
cargo run --release --locked -q -p croquis-cli -- demo --out "$out"
