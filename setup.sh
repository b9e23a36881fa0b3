#!/usr/bin/env bash
# One-step set-up on a fresh Debian/Ubuntu machine (or any machine with Python 3.11+):
#   - the system library open3d needs (libusb-1.0-0), via apt-get when it is missing;
#   - a virtual environment in .venv with rockgrasp-drake and its test tools installed;
#   - with ROCKGRASP_SNAPSHOT=1, what `rockgrasp snapshot` needs where there is no display: a
#     virtual X server (xvfb) and Mesa's software Vulkan driver (mesa-vulkan-drivers, llvmpipe).
# Safe to run again: it only does what is still missing. PYTHON=python3.11 picks the interpreter.
set -euo pipefail
cd "$(dirname "$0")"

apt_install() {  # apt_install WHY PACKAGE...
  local why=$1; shift
  if ! command -v apt-get >/dev/null 2>&1; then
    echo "setup: $* missing ($why) and apt-get is not available; install them yourself" >&2
    exit 1
  fi
  echo "setup: installing $* ($why)" >&2
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "$@" >/dev/null
}

if ! ldconfig -p 2>/dev/null | grep -q 'libusb-1.0.so.0'; then
  apt_install "needed by open3d" libusb-1.0-0
fi
if [ "${ROCKGRASP_SNAPSHOT:-0}" = 1 ] \
  && { ! command -v Xvfb >/dev/null 2>&1 || ! ls /usr/share/vulkan/icd.d/lvp_icd.*.json >/dev/null 2>&1; }; then
  apt_install "rockgrasp snapshot without a display, about 100 MB" xvfb mesa-vulkan-drivers
fi

PYTHON="${PYTHON:-python3}"
if [ ! -x .venv/bin/python ]; then
  echo "setup: creating .venv with $($PYTHON --version)" >&2
  "$PYTHON" -m venv .venv
fi
# Reinstall only when pyproject.toml changed since the last successful install.
stamp=.venv/.rockgrasp-installed
if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ]; then
  echo "setup: installing rockgrasp-drake and its dependencies into .venv (first time: a few minutes)" >&2
  .venv/bin/python -m pip install -q --upgrade pip
  .venv/bin/python -m pip install -q -e '.[test]'
  touch "$stamp"
fi
