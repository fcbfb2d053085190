#!/usr/bin/env bash
# The Blender add-on in each Blender of $CROQUIS_BLENDERS (set by
# scripts/setup.sh; PyPI bpy builds in .venv-bpy-X.Y): packages the
# extension zip with WHEEL, then runs tests/blender/run.py in each,
# with a fresh user folder, so that the zip goes through Blender's own
# installer every time. Any Blender that is missing or fails fails the run.
# Usage: scripts/test_blender.sh WHEEL
set -euo pipefail
cd "$(dirname "$0")/.."
wheel=$1
stage=$(mktemp -d)
trap 'rm -rf "$stage"' EXIT
scripts/blender_addon.sh "$wheel" "$stage"
failed=()
for version in ${CROQUIS_BLENDERS:?source scripts/setup.sh first}; do
  line=${version%.*}
  python=.venv-bpy-$line/bin/python
  echo "== Blender $version ($python)"
  if [ ! -x "$python" ]; then
    echo "Blender $version is not installed: $python is missing" >&2
    failed+=("$version")
    continue
  fi
  mkdir -p "$stage/user-$line"
  BLENDER_USER_RESOURCES="$stage/user-$line" "$python" tests/blender/run.py "$stage/croquis_blender.zip" \
    || failed+=("$version")
done
if [ ${#failed[@]} -gt 0 ]; then
  echo "the Blender add-on test failed in: ${failed[*]}" >&2
  exit 1
fi
