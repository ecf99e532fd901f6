#!/usr/bin/env bash
# The main job: a full completion demo on generated data (no download, no ../shared).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
source "$ROOT/scripts/bootstrap.sh"
cd "$ROOT"
exec "$VENV/bin/python" samples/demo.py "$@"
