#!/usr/bin/env bash
# Set up what is missing, then run the whole test suite.
# Usage: ./scripts/test.sh [pytest args...]   e.g. ./scripts/test.sh -k filter -x
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
./scripts/setup.sh
# shellcheck disable=SC1091
. scripts/env.sh
# localhost-only discovery and a random domain for this run (conftest.py enforces the same)
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROBOGESTURE_TEST_DOMAIN_ID="$(( (RANDOM % 120) + 110 ))"
export ROS_DOMAIN_ID="$ROBOGESTURE_TEST_DOMAIN_ID"
export NUMBA_CACHE_DIR="${NUMBA_CACHE_DIR:-$ROOT/.cache/numba}"
echo "[test] ROS_DOMAIN_ID=$ROS_DOMAIN_ID (localhost only)"
rc=0
python -m pytest test -q -ra --timeout=900 "$@" || rc=$?
if [ "$rc" = 5 ]; then
  echo "[test] pytest collected no tests" >&2
fi
exit "$rc"
