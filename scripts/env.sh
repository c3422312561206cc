# Source me: puts the project venv and the colcon install space on the environment, pins DDS to
# localhost and picks a ROS_DOMAIN_ID (kept if already set). Usage: . scripts/env.sh
_rg_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
if [ ! -x "$_rg_root/.venv/bin/python" ] || [ ! -f "$_rg_root/install/setup.bash" ]; then
  echo "robogesture: not set up yet; run $_rg_root/scripts/setup.sh" >&2
  return 1 2>/dev/null || exit 1
fi
export VIRTUAL_ENV="$_rg_root/.venv"
export PATH="$VIRTUAL_ENV/bin:$PATH"
export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export CMAKE_PREFIX_PATH="$VIRTUAL_ENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
# colcon's setup.bash reads unset variables: allow that even when the caller runs with `set -u`
case $- in *u*) _rg_nounset=1; set +u ;; *) _rg_nounset= ;; esac
# shellcheck disable=SC1091
. "$_rg_root/install/setup.bash"
[ -n "$_rg_nounset" ] && set -u
export ROBOGESTURE_ROOT="$_rg_root"
export PATH="$_rg_root/install/bin:$PATH"   # the robogesture CLI
# Never discover over the network: localhost only, and a domain of our own.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( (RANDOM % 100) + 101 ))}"
export MUJOCO_GL="${MUJOCO_GL:-egl}"
export PYOPENGL_PLATFORM="${PYOPENGL_PLATFORM:-$MUJOCO_GL}"
export OMP_NUM_THREADS="${OMP_NUM_THREADS:-2}"
unset _rg_root _rg_nounset
