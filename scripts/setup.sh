#!/usr/bin/env bash
# Idempotent set-up of a fresh Debian 12 machine for RoboGesture:
#   apt packages -> project venv (.venv) with ROS 2 Jazzy wheels and Python deps -> CMake path fix
#   -> colcon build (install/). Each step is skipped when its inputs have not changed.
# Usage: ./scripts/setup.sh [--force]
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
VENV="$ROOT/.venv"
STAMPS="$ROOT/.setup-stamps"
mkdir -p "$STAMPS"
FORCE=0
[ "${1:-}" = "--force" ] && FORCE=1
PY="${ROBOGESTURE_PYTHON:-python3.11}"
log() { printf '[setup] %s\n' "$*"; }

stamp_ok() {  # stamp_ok NAME HASH -> 0 when the step already ran with these inputs
  [ "$FORCE" = 0 ] && [ -f "$STAMPS/$1" ] && [ "$(cat "$STAMPS/$1")" = "$2" ]
}

# 1. apt packages -------------------------------------------------------------------------------
APT_PKGS=(cmake g++ make git espeak-ng libespeak-ng1 libportaudio2 libsndfile1
          libegl1 libegl-mesa0 libgl1-mesa-dri libgbm1 libosmesa6
          pulseaudio pulseaudio-utils sox)
missing=()
for p in "${APT_PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  log "installing apt packages: ${missing[*]}"
  SUDO=""; [ "$(id -u)" != 0 ] && SUDO="sudo"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

# 2. venv + Python packages -----------------------------------------------------------------------
if [ ! -x "$VENV/bin/python" ]; then
  command -v "$PY" >/dev/null || PY=python3
  log "creating venv with $($PY --version)"
  "$PY" -m venv "$VENV"
fi
REQ_HASH=$(cat requirements.txt requirements-nodeps.txt | sha256sum | cut -c1-16)
if ! stamp_ok pip "$REQ_HASH"; then
  log "installing Python packages (torch pinned, ROS 2 Jazzy wheels)"
  "$VENV/bin/pip" install -q --upgrade pip wheel "setuptools<80" >/dev/null 2>&1
  pipq() { "$VENV/bin/pip" "$@" 2>&1 | grep -vE "^WARNING: Location 'file:" || true; }
  pipq install -q -r requirements.txt
  # packages whose own pins conflict with torch==2.13.0 (moshi pins torch<2.10)
  pipq install -q --no-deps -r requirements-nodeps.txt
  "$VENV/bin/python" -c "import torch, rclpy, mujoco, osqp, moshi" \
    || { log "Python package install failed"; exit 1; }
  echo "$REQ_HASH" > "$STAMPS/pip"
  rm -f "$STAMPS/cmakefix"
fi

# 3. CMake path fix: the wheels' exported targets name the wheel builder's Python ---------------------
if ! stamp_ok cmakefix "$REQ_HASH"; then
  log "rewriting Python include paths in the wheels' CMake files"
  "$VENV/bin/python" - <<'PYEOF'
import pathlib, re, sys, sysconfig
import numpy
venv = pathlib.Path(sys.prefix)
inc = sysconfig.get_paths()["include"]
npinc = numpy.get_include()
pat_np = re.compile(r"/opt/python/cp3\d+-cp3\d+/lib/python3\.\d+/site-packages/numpy/(?:_core|core)/include")
pat_py = re.compile(r"/opt/python/cp3\d+-cp3\d+/include/python3\.\d+")
n = 0
for f in (venv / "share").rglob("*.cmake"):
    try:
        text = f.read_text()
    except (UnicodeDecodeError, OSError):
        continue
    new = pat_py.sub(inc, pat_np.sub(npinc, text))
    if new != text:
        f.write_text(new)
        n += 1
print(f"[setup] patched {n} cmake files")
PYEOF
  echo "$REQ_HASH" > "$STAMPS/cmakefix"
  rm -f "$STAMPS/colcon"
fi

# 4. colcon build ------------------------------------------------------------------------------------
SRC_HASH=$( (find src colcon.meta -type f ! -name '*.pyc' -print0 | sort -z | xargs -0 sha256sum) | sha256sum | cut -c1-16)
if ! stamp_ok colcon "$SRC_HASH" || [ ! -f install/setup.bash ]; then
  log "colcon build"
  (
    # shellcheck disable=SC1091
    . "$VENV/bin/activate"
    export CMAKE_PREFIX_PATH="$VENV" AMENT_PREFIX_PATH="$VENV"
    export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
    set +e
    colcon --log-base log build --metas colcon.meta --event-handlers console_cohesion- \
      --cmake-args -DPython3_EXECUTABLE="$VENV/bin/python" -DBUILD_TESTING=OFF 2>&1 \
      | grep -vE 'local_setup|byte-compiling is disabled|^---|^--- stderr|^$'
    rc=${PIPESTATUS[0]}
    set -e
    [ "$rc" = 0 ] || { echo "[setup] colcon build failed (rc=$rc); see log/latest_build" >&2; exit 1; }
  )
  # the CLI lives in lib/robogesture_nodes/ (ament layout); env.sh puts install/bin on PATH
  mkdir -p install/bin
  ln -sf ../robogesture_nodes/lib/robogesture_nodes/robogesture install/bin/robogesture
  echo "$SRC_HASH" > "$STAMPS/colcon"
fi
log "ready: . scripts/env.sh  (venv + install/ + localhost-only DDS)"
