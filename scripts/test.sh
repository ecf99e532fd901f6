#!/usr/bin/env bash
# The test suite (fast: small clouds, few epochs). Extra arguments go to pytest.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
source "$ROOT/scripts/bootstrap.sh"
cd "$ROOT"
# The real clients some tests drive: CloudCompare (tests/test_cloudcompare.py) and Chromium
# with its driver (the browser tests of tests/test_review.py). Installed when run as root
# with apt-get; elsewhere, or when the install fails, those tests skip with a message.
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    want=()
    command -v CloudCompare >/dev/null || want+=(cloudcompare)
    command -v chromium >/dev/null || want+=(chromium)
    command -v chromedriver >/dev/null || want+=(chromium-driver)
    if [ "${#want[@]}" -gt 0 ]; then
        echo "[setup] installing ${want[*]} (for the tests that drive them)" >&2
        (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${want[@]}") \
            >/dev/null 2>&1 || echo "[setup] ${want[*]} not installed; their tests will skip" >&2
    fi
fi
exec "$VENV/bin/python" -m pytest -q "$@"
