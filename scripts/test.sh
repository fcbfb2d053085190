#!/usr/bin/env bash
# The whole test suite: formatting, lints, every test (GPU tests on lavapipe
# under the validation layer), and a compile of every bench.
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/setup.sh
cargo fmt --all -- --check
cargo clippy --workspace --all-targets --locked -- -D warnings
cargo test --workspace --locked
cargo bench --workspace --no-run --locked
