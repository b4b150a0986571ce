#!/usr/bin/env bash
# Runs every test of the project on a fresh clone: sets up what the tests need (a Python venv with
# the reference implementations), builds the CLI, then runs `cargo test` and `pytest`.
# Needs ../shared/data beside the checkout (real speech and motion); tests fail, not skip, without it.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)

if [ ! -d ../shared/data ]; then
  echo "error: ../shared/data is missing: the tests run on the real recordings in it" >&2
  exit 2
fi

# Python environment with the reference implementations (python-speech-features, librosa, parselmouth).
if [ ! -x .venv/bin/python ]; then
  python3 -m venv .venv
fi
.venv/bin/python -m pip install -q --disable-pip-version-check -r scripts/requirements-test.txt
.venv/bin/python -m pip install -q --disable-pip-version-check -e python/train

# Blender (Debian's package) for the test that imports our BVH into a real client.
command -v blender >/dev/null || (apt-get update && apt-get install -y --no-install-recommends blender)
# Blender's glTF importer (tests/blender/import_gltf.py) needs NumPy in Blender's Python (the
# system python3); Debian's blender package only recommends it.
blender -b --factory-startup -noaudio --python-exit-code 1 --python-expr "import numpy" >/dev/null 2>&1 \
  || (apt-get update && apt-get install -y --no-install-recommends python3-numpy)
# npm packages in the ignored target/node (Node.js and npm needed): the Khronos glTF validator
# for tests/python/test_gltf.py and test_vrma.py; three.js, three-vrm and three-vrm-animation for
# tests/python/test_threejs.py and test_vrma.py (run in headless Chromium). One npm command for
# all: with --no-save a later install would remove the packages of an earlier one.
command -v npm >/dev/null || (apt-get update && apt-get install -y --no-install-recommends nodejs npm)
npm_packages="gltf-validator@2.0.0-dev.3.10 three@0.180.0 @pixiv/three-vrm@3.5.5 @pixiv/three-vrm-animation@3.5.5"
for p in $npm_packages; do
  [ -d "target/node/node_modules/${p%@*}" ] || { npm install --prefix target/node --no-save \
    --no-audit --no-fund $npm_packages; break; }
done
# `gesture-cli render` encodes MP4 with ffmpeg (tests decode with ffprobe); `view` is tested in
# headless Chromium through Debian's chromedriver.
command -v ffmpeg >/dev/null || (apt-get update && apt-get install -y --no-install-recommends ffmpeg)
command -v chromium >/dev/null && command -v chromedriver >/dev/null \
  || (apt-get update && apt-get install -y --no-install-recommends chromium chromium-driver)
# `gesture-cli eval --plot` draws its labels with a TrueType font read at run time (DejaVu Sans).
if [ ! -f /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf ] && [ -z "${GESTURE_FONT:-}" ]; then
  apt-get update -q && apt-get install -y -q fonts-dejavu-core
fi

# Rust: build the CLI the Python tests drive, then the Rust tests.
cargo build -p gesture-cli
# The Python package `gesture` (python/gesture): its abi3 wheel built by maturin in this workspace's
# target/ with the profile the CLI was just built with (no second build of the dependencies), and
# installed into the venv, so that the package's tests run the code of this checkout.
rm -rf target/wheels
(cd python/gesture && ../../.venv/bin/maturin build --quiet --profile dev \
  -i ../../.venv/bin/python -o ../../target/wheels)
.venv/bin/python -m pip install -q --disable-pip-version-check --force-reinstall --no-deps \
  target/wheels/gesture-*.whl
export GESTURE_CLI="$root/target/debug/gesture-cli"
export GESTURE_SHARED="$root/../shared"
cargo test --workspace

# Python: parity tests against the references, and the training package's tests.
.venv/bin/python -m ruff check python tests/python tests/malformed
.venv/bin/python -m pytest -q tests/python python/train/tests
