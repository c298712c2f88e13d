#!/usr/bin/env bash
# One-time (idempotent) set-up of everything skytrack's build, tests and examples need on a fresh
# Debian machine: system packages, the Python venv with the interop peers.
set -euo pipefail
cd "$(dirname "$0")/.."

# System packages: C toolchain pieces for the vendored AprilTag and zstd builds, iproute2 for the
# network namespaces DDS tests run in, fonts-dejavu-core for the text of the report charts.
need_apt=()
for pkg in build-essential pkg-config iproute2 python3-venv fonts-dejavu-core; do
  dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || need_apt+=("$pkg")
done
if [ ${#need_apt[@]} -gt 0 ]; then
  echo "setup: installing ${need_apt[*]}"
  SUDO=""; [ "$(id -u)" = 0 ] || SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${need_apt[@]}" >/dev/null
fi

# Python venv with the independent peer implementations (rosbags, mcap, OpenCV, AprilTag).
if [ ! -x .venv/bin/python ]; then
  echo "setup: creating .venv"
  python3 -m venv .venv
fi
# The lock (pip freeze of a working venv) pins every package, dependencies included; the stamp
# follows it, so a changed lock reinstalls.
stamp=.venv/.requirements.sha
want=$(cat scripts/requirements-test.lock scripts/requirements-test.txt | sha256sum | cut -d' ' -f1)
if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
  echo "setup: installing Python peers into .venv"
  .venv/bin/pip install -q --upgrade pip
  .venv/bin/pip install -q -r scripts/requirements-test.lock -r scripts/requirements-test.txt
  echo "$want" > "$stamp"
fi

# The ball stage loads ONNX Runtime from the onnxruntime wheel in .venv (found by skytrack itself).
if ! ls .venv/lib/python3*/site-packages/onnxruntime/capi/libonnxruntime.so.* >/dev/null 2>&1; then
  echo "setup: onnxruntime's shared library is missing from .venv" >&2
  exit 1
fi
