#!/usr/bin/env bash
# The whole test suite: formatting, lints, every test (GPU tests on lavapipe
# under the validation layer), a compile of every bench, and the Python
# module and Blender add-on in their hosts (scripts/test_hosts.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
export CROQUIS_TEST_TOOLS=1
. scripts/setup.sh
cargo fmt --all -- --check
cargo clippy --workspace --all-targets --locked -- -D warnings
# --release: the tests, the bench compile below and the wheel
# (scripts/test_hosts.sh) share one optimised build of every crate (see
# the workspace Cargo.toml) instead of compiling the kernel crate thrice.
# --nocapture: the tests print what they measured (errors, counts, device)
# so that the log carries the evidence, not only pass/fail.
cargo test --workspace --release --locked -- --nocapture
cargo bench --workspace --no-run --locked
# The Python module (pytest) and the Blender add-on (in Blender).
scripts/test_hosts.sh
