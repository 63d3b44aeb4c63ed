#!/usr/bin/env bash
# Installs everything the tests need on a fresh Debian machine. Idempotent: installed
# packages are skipped, pip only installs what is missing.
set -euo pipefail
cd "$(dirname "$0")/.."

APT_PACKAGES=(
  cmake pkg-config g++
  libeigen3-dev
  liborocos-kdl-dev libkdl-parser-dev liburdfdom-dev
  libopencv-dev libopencv-contrib-dev
  valgrind
  libclang-dev iproute2 xvfb xauth
  doxygen
  spacenavd libspnav-dev   # SpaceMouse daemon + client library (teleop tests)
  chromium chromium-driver  # the operator console's browser tests (Selenium, headless)
)
missing=()
for p in "${APT_PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "install-deps: apt-get install ${missing[*]}"
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

PYTHON="${PYTHON:-python3}"
"$PYTHON" -m pip install -q --disable-pip-version-check --root-user-action=ignore -r tests/requirements.txt

# cbindgen, pinned: the committed C header must equal its output (tests/python/test_c_header.py).
CBINDGEN_VERSION=0.29.0
if ! command -v cbindgen >/dev/null 2>&1 || [ "$(cbindgen --version)" != "cbindgen $CBINDGEN_VERSION" ]; then
  cargo install --quiet --locked cbindgen --version "$CBINDGEN_VERSION"
fi

# franka-sim (issue 11 reflex tests) in its own venv: it pins numpy 1.26.4 and mujoco < 3.3.
# Idempotent (kept when the pinned version is there); 14–18 s when created (measured).
"$PYTHON" tests/python/franka_sim_env.py
