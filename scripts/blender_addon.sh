#!/usr/bin/env bash
# Packages the Blender add-on with a built wheel as OUT/croquis_blender.zip,
# a Blender 4.2+ extension (blender_manifest.toml lists the wheel), staged
# in OUT/croquis_blender/.
# Usage: scripts/blender_addon.sh WHEEL OUT
set -euo pipefail
cd "$(dirname "$0")/.."
wheel=$1 out=$2
listed=$(sed -n 's|^wheels = \["./wheels/\(.*\)"\]|\1|p' hosts/blender/croquis_blender/blender_manifest.toml)
if [ "$(basename "$wheel")" != "$listed" ]; then
  echo "blender_manifest.toml lists $listed, the wheel is $(basename "$wheel")" >&2
  exit 1
fi
rm -rf "$out/croquis_blender" "$out/croquis_blender.zip"
mkdir -p "$out"
cp -r hosts/blender/croquis_blender "$out/"
find "$out/croquis_blender" -name __pycache__ -prune -exec rm -rf {} +
mkdir -p "$out/croquis_blender/wheels"
cp "$wheel" "$out/croquis_blender/wheels/"
(cd "$out/croquis_blender" && python3 -m zipfile -c ../croquis_blender.zip ./*)
echo "add-on: $out/croquis_blender, extension: $out/croquis_blender.zip"
