#!/usr/bin/env bash
# The main job on a fresh machine: set up what is missing, then produce the demo outputs in out/demo/.
# While the node graph is being built (see reports/README_results.md "Status"), the demo renders the robot and its
# gesture library; once scripts/graph.sh exists it runs the whole graph on bundled speech.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
./scripts/setup.sh
# shellcheck disable=SC1091
. scripts/env.sh
OUT="${ROBOGESTURE_DEMO_OUT:-$ROOT/out/demo}"
mkdir -p "$OUT"
if [ -f models/aligner/config.json ] && [ -f models/generator/config.json ]; then
  exec ./scripts/graph.sh demo --out "$OUT"
fi
echo "[demo] no trained models yet (models/aligner, models/generator): rendering only; the full graph demo needs them"
echo "[demo] rendering the robot model to $OUT"
robogesture render --pose rest --out "$OUT/rest.png"
if robogesture gestures --help >/dev/null 2>&1; then
  robogesture gestures --sheet "$OUT/gestures.png"
fi
echo "[demo] done: $(ls "$OUT" | tr '\n' ' ')"
