#!/usr/bin/env bash
# Set up t1taichi on a fresh Debian/Ubuntu machine (as root, or with sudo available):
# Debian's Vulkan CPU driver (lavapipe) for offscreen rendering, then the package with its
# test extras. Safe to run again: installed pieces are skipped quickly.
set -euo pipefail
cd "$(dirname "$0")/.."
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
if command -v apt-get >/dev/null 2>&1; then
  if ! dpkg -s mesa-vulkan-drivers libvulkan1 >/dev/null 2>&1; then
    export DEBIAN_FRONTEND=noninteractive
    $SUDO apt-get update -qq
    $SUDO apt-get install -y -qq --no-install-recommends mesa-vulkan-drivers libvulkan1 >/dev/null
  fi
else
  echo "bootstrap: no apt-get here; install a Vulkan driver yourself for GGUI rendering" >&2
fi
PY="${PYTHON:-python3}"
# PEP 668 system Pythons refuse plain pip installs; this machine-wide setup is intended.
export PIP_BREAK_SYSTEM_PACKAGES=1 PIP_DISABLE_PIP_VERSION_CHECK=1
"$PY" -m pip install -q -e ".[test]"
