#!/usr/bin/env bash
# The Python module and the Blender add-on in their real hosts: builds the
# wheel with maturin, runs the pytest suite in .venv-python (PyPI NumPy),
# then the add-on test in each Blender of $CROQUIS_BLENDERS
# (scripts/test_blender.sh).
# Run by scripts/test.sh after `. scripts/setup.sh` with CROQUIS_TEST_TOOLS.
set -euo pipefail
cd "$(dirname "$0")/.."
venv=.venv-python
wheels=target/wheels
rm -rf "$wheels"
"$venv/bin/maturin" build --quiet --locked --release -m hosts/python/Cargo.toml -o "$wheels" --skip-auditwheel
wheel=$(ls "$wheels"/croquis-*.whl)
echo "wheel: $wheel"
"$venv/bin/pip" install --quiet --disable-pip-version-check --force-reinstall --no-deps "$wheel"
"$venv/bin/python" -m pytest -q -rA -s hosts/python/tests

scripts/test_blender.sh "$wheel"
