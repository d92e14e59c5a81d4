#!/usr/bin/env bash
# Install what is missing for building and testing: Debian packages (as root,
# via apt-get), the project venv (.venv) with pinned Python dependencies.
# Idempotent and quick when nothing is missing.
set -euo pipefail
cd "$(dirname "$0")/.."

APT_PKGS=(cmake ninja-build pkg-config libode-dev libmsgpack-dev can-utils
  gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-x86 qemu-system-arm
  busybox-static linux-image-amd64 clang libclang-rt-14-dev cppcheck iproute2
  util-linux valgrind)

missing=()
for p in "${APT_PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "bootstrap: installing Debian packages: ${missing[*]}"
  if [ "$(id -u)" != 0 ]; then
    echo "bootstrap: need root to apt-get install ${missing[*]}" >&2; exit 2
  fi
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -q >/dev/null
  apt-get install -y -q "${missing[@]}" >/dev/null
fi

PY=${PYTHON:-python3}
stamp=.venv/.lock-stamp
if [ ! -x .venv/bin/python ] || ! cmp -s requirements.lock "$stamp" 2>/dev/null; then
  echo "bootstrap: creating .venv with pinned dependencies (requirements.lock)"
  [ -x .venv/bin/python ] || "$PY" -m venv .venv
  .venv/bin/pip install -q --disable-pip-version-check -r requirements.lock
  .venv/bin/pip install -q --disable-pip-version-check --no-deps -e .
  cp requirements.lock "$stamp"
fi
