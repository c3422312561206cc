#!/usr/bin/env bash
# Set up what is missing, lint (ruff check + ruff format --check, ruff.toml; a few seconds), then run
# the whole test suite (what CI runs: ~13 min here). A lint finding fails the run before any test.
# Usage: ./scripts/test.sh [--fast] [pytest args...]   e.g. ./scripts/test.sh --fast -k filter -x
#   --fast: the unit tier only (-m unit: every test not marked ros or slow, pytest.ini; no ROS
#           process, no training beyond a few steps, no TTS corpus, no benchmark); what to run on
#           every change (~1.5 min here). Other tiers: ./scripts/test.sh -m ros, -m "slow and not ros".
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
./scripts/setup.sh
# shellcheck disable=SC1091
. scripts/env.sh
# localhost-only discovery and a random domain for this run (conftest.py enforces the same)
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
# (a domain of your own on a shared machine: ROBOGESTURE_TEST_DOMAIN_ID=N ./scripts/test.sh)
export ROBOGESTURE_TEST_DOMAIN_ID="${ROBOGESTURE_TEST_DOMAIN_ID:-$(( (RANDOM % 120) + 110 ))}"
export ROS_DOMAIN_ID="$ROBOGESTURE_TEST_DOMAIN_ID"
export NUMBA_CACHE_DIR="${NUMBA_CACHE_DIR:-$ROOT/.cache/numba}"
echo "[test] ROS_DOMAIN_ID=$ROS_DOMAIN_ID (localhost only)"
echo "[test] ruff check . && ruff format --check ."
ruff check --quiet . || { echo "[test] ruff check failed (ruff check --fix . fixes some)" >&2; exit 1; }
ruff format --check --quiet . || { echo "[test] ruff format --check failed: run ruff format ." >&2; exit 1; }
tier=()
if [ "${1:-}" = --fast ]; then
  shift
  tier=(-m unit)
fi
rc=0
python -m pytest test -q -ra --timeout=900 "${tier[@]+"${tier[@]}"}" "$@" || rc=$?
if [ "$rc" = 5 ]; then
  echo "[test] pytest collected no tests" >&2
fi
exit "$rc"
