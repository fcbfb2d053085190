#!/usr/bin/env bash
# Installs what a fresh Debian machine lacks to build and run Croquis (and,
# with CROQUIS_TEST_TOOLS=1, the test suite's node, npm and openjd tools),
# and exports the environment for lavapipe. Source it (`. scripts/setup.sh`):
# the demo, the test script and .ci/run all do.
set -euo pipefail

packages=(mesa-vulkan-drivers libvulkan1 libvulkan-dev libshaderc-dev glslang-dev spirv-tools vulkan-validationlayers)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
# The test suite's outside tools (scripts/test.sh sets CROQUIS_TEST_TOOLS):
# python3 + venv hold openjd-cli, which runs the farm template; node + npm
# run the independent glTF checks (Khronos validator, three.js).
if [ -n "${CROQUIS_TEST_TOOLS:-}" ]; then
  if ! command -v python3 >/dev/null 2>&1 || ! python3 -c "import ensurepip, venv" >/dev/null 2>&1; then
    missing+=(python3 python3-venv)
  fi
  if ! command -v node >/dev/null 2>&1 || ! command -v npm >/dev/null 2>&1; then
    missing+=(nodejs npm)
  fi
  # The C host of the session ABI is compiled with cc and run under valgrind.
  command -v cc >/dev/null 2>&1 || missing+=(gcc libc6-dev)
  command -v valgrind >/dev/null 2>&1 || missing+=(valgrind)
  # The Blender add-on is tested in PyPI's bpy builds (headless Blender as
  # a Python 3.11 module), which link these X11/GL client libraries.
  for p in libgl1 libx11-6 libxext6 libxfixes3 libxi6 libxrender1 libxxf86vm1 libxkbcommon0 libsm6 libice6 libgomp1; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
fi
if [ ${#missing[@]} -gt 0 ]; then
  echo "croquis setup: installing ${missing[*]}" >&2
  sudo_cmd=""
  [ "$(id -u)" -eq 0 ] || sudo_cmd="sudo"
  $sudo_cmd apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo_cmd apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi
if ! command -v cargo >/dev/null 2>&1; then
  [ -f "$HOME/.cargo/env" ] && . "$HOME/.cargo/env"
fi
command -v cargo >/dev/null 2>&1 || { echo "croquis setup: cargo (Rust 1.85+) is required" >&2; exit 1; }

# Software Vulkan: force Mesa's lavapipe unless the caller chose a driver.
lvp=$(ls /usr/share/vulkan/icd.d/lvp_icd.*.json 2>/dev/null | head -n 1 || true)
if [ -z "${VK_ICD_FILENAMES:-}${VK_DRIVER_FILES:-}" ] && [ -n "$lvp" ]; then
  export VK_ICD_FILENAMES="$lvp" VK_DRIVER_FILES="$lvp"
fi
export LP_NUM_THREADS="${LP_NUM_THREADS:-2}"
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
# The Blender builds the add-on is tested in (scripts/test_blender.sh).
export CROQUIS_BLENDERS="4.2.23 4.5.18 5.0.1"
if [ -n "${CROQUIS_TEST_TOOLS:-}" ]; then
  # openjd-cli (Open Job Description) in a virtual environment of its own.
  if [ ! -x "$repo/.venv-openjd/bin/openjd" ]; then
    echo "croquis setup: openjd-cli into .venv-openjd" >&2
    python3 -m venv "$repo/.venv-openjd" >&2
    "$repo/.venv-openjd/bin/pip" install --quiet --disable-pip-version-check openjd-cli==0.8.0 >&2
  fi
  export CROQUIS_OPENJD="${CROQUIS_OPENJD:-$repo/.venv-openjd/bin/openjd}"
  # maturin builds the Python wheel; pytest runs its suite on PyPI's NumPy.
  if [ ! -x "$repo/.venv-python/bin/maturin" ] || [ ! -x "$repo/.venv-python/bin/pytest" ]; then
    echo "croquis setup: maturin, pytest and numpy into .venv-python" >&2
    python3 -m venv "$repo/.venv-python" >&2
    "$repo/.venv-python/bin/pip" install --quiet --disable-pip-version-check maturin==1.16.0 pytest==9.2.0 numpy==2.4.6 >&2
  fi
  # Blender 4.2 LTS, 4.5 LTS and 5.0 (PyPI bpy, Python 3.11), a venv each;
  # a build that fails to install fails the setup, so the run never skips it.
  for bpy_version in $CROQUIS_BLENDERS; do
    venv_dir="$repo/.venv-bpy-${bpy_version%.*}"
    if ! "$venv_dir/bin/python" -c "import bpy" >/dev/null 2>&1; then
      echo "croquis setup: bpy==$bpy_version into .venv-bpy-${bpy_version%.*}" >&2
      rm -rf "$venv_dir"
      python3 -m venv "$venv_dir" >&2
      "$venv_dir/bin/pip" install --quiet --disable-pip-version-check "bpy==$bpy_version" >&2
    fi
  done
  # The npm packages of tests/js, at the versions of its package-lock.json.
  if [ ! -d "$repo/tests/js/node_modules/three" ] || [ ! -d "$repo/tests/js/node_modules/gltf-validator" ]; then
    echo "croquis setup: npm ci in tests/js" >&2
    npm ci --prefix "$repo/tests/js" --no-audit --no-fund --loglevel=error >&2
  fi
fi
export CROQUIS_TEST_DATA="${CROQUIS_TEST_DATA:-$repo/../shared/data}"
