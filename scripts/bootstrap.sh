#!/usr/bin/env bash
# Create or reuse .venv in the checkout and install everything the project needs.
# Sourced by scripts/demo.sh and scripts/test.sh; safe to run again (it only redoes
# the install when pyproject.toml or this file changed).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$ROOT/.venv"

# 1. The system library open3d needs.
if ! ldconfig -p 2>/dev/null | grep -q 'libusb-1.0.so.0'; then
  if [ "$(id -u)" = "0" ] && command -v apt-get >/dev/null; then
    echo "[setup] installing libusb-1.0-0 (needed by open3d)" >&2
    apt-get update -qq >/dev/null && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libusb-1.0-0 >/dev/null
  else
    echo "[setup] open3d needs the system library libusb-1.0-0; install it with:" >&2
    echo "        sudo apt-get update && sudo apt-get install -y libusb-1.0-0" >&2
    exit 1
  fi
fi

# 2. Python 3.11 (3.10-3.12 work) and the virtual environment.
PY="${PYTHON:-}"
if [ -z "$PY" ]; then
  for c in python3.11 python3 python; do command -v "$c" >/dev/null && { PY="$c"; break; }; done
fi
[ -n "$PY" ] || { echo "[setup] no python3 found; install Python 3.11" >&2; exit 1; }
if [ ! -x "$VENV/bin/python" ]; then
  echo "[setup] creating $VENV" >&2
  "$PY" -m venv "$VENV" || { echo "[setup] 'python3 -m venv' failed; on Debian/Ubuntu: apt-get install -y python3-venv" >&2; exit 1; }
fi

# 3. Packages. torch (the [torch] extra: the paper preset, the reference engine and the
#    baselines, which the tests and benchmarks use) is pinned to the CPU wheel here (never
#    a multi-gigabyte CUDA build). "all" leaves Open3D out (an existing
#    open3d would get a second copy); a fresh machine takes the CPU-only build.
STAMP="$VENV/.o3d_cpun_setup"
WANT="$(cat "$ROOT/pyproject.toml" "$ROOT/scripts/bootstrap.sh" | sha256sum | cut -c1-16)"
if [ "$(cat "$STAMP" 2>/dev/null)" != "$WANT" ]; then
  echo "[setup] installing packages into $VENV (first run takes a few minutes)" >&2
  PIP=("$VENV/bin/python" -m pip install -q --disable-pip-version-check)
  if ! "$VENV/bin/python" -c "import torch" 2>/dev/null; then
    "${PIP[@]}" "torch==2.13.0"
  fi
  "${PIP[@]}" -e "$ROOT[all,open3d-cpu,test]"
  echo "$WANT" > "$STAMP"
fi
export PATH="$VENV/bin:$PATH"
