#!/usr/bin/env bash
# RoboGesture node-graph supervisor.
#
#   ./scripts/graph.sh up [--profile sim|robot|converse|bridge] [--audio FILE | --text "..."]
#                         [--run-dir DIR] [--foreground] [--set NODE:PARAM:=VALUE ...]
#   ./scripts/graph.sh down   [--run-dir DIR]
#   ./scripts/graph.sh status [--run-dir DIR]
#
# `up` starts the profile's nodes in order (config/graph.yaml), waits for each to report ready, logs
# each node to RUN_DIR/logs/<node>.log, restarts a node that dies (exponential backoff, counted in
# RUN_DIR/<node>.restarts), and on SIGINT/SIGTERM or `down` stops every node (SIGINT, then SIGTERM,
# then SIGKILL) so that no process is left behind. Without --foreground, `up` returns once the graph
# is ready and the supervisor keeps running in the background.
# Discovery is always localhost-only; ROS_DOMAIN_ID is kept if set, else chosen per run.
set -uo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"

RUN_DIR="${ROBOGESTURE_RUN_DIR:-$ROOT/out/graph}"
PROFILE=sim
FOREGROUND=0
READY_TIMEOUT="${ROBOGESTURE_READY_TIMEOUT:-60}"
MAX_RESTARTS="${ROBOGESTURE_MAX_RESTARTS:-10}"
STOP_GRACE="${ROBOGESTURE_STOP_GRACE:-5}"
EXTRA=()      # "node:param:=value" overrides

log() { printf '[graph %s] %s\n' "$(date +%H:%M:%S)" "$*" >&2; }
die() { log "error: $*"; exit 2; }

parse_args() {
  while [ $# -gt 0 ]; do
    case "$1" in
      --profile) PROFILE="$2"; shift 2 ;;
      --audio) [ -f "$2" ] || die "no such audio file: $2"
               EXTRA+=("tokenizer:source:=file" "tokenizer:audio_path:=$(realpath "$2")"); shift 2 ;;
      --text) EXTRA+=("tokenizer:source:=tts" "tokenizer:text:=$2"); shift 2 ;;
      --listen) [ -f "$2" ] || die "no such audio file: $2"
                EXTRA+=("listener:source:=file" "listener:audio_path:=$(realpath "$2")"); shift 2 ;;
      --run-dir) RUN_DIR="$(realpath -m "$2")"; shift 2 ;;
      --foreground) FOREGROUND=1; shift ;;
      --set) EXTRA+=("$2"); shift 2 ;;
      -h|--help) sed -n '2,16p' "${BASH_SOURCE[0]}"; exit 0 ;;
      *) die "unknown argument: $1 (see --help)" ;;
    esac
  done
}

ros_env() {
  set +u   # colcon's setup.bash reads unset variables
  # shellcheck disable=SC1091
  . "$ROOT/scripts/env.sh" || die "not set up: run ./scripts/setup.sh"
  set -u
  export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
  export ROBOGESTURE_READY_DIR="$RUN_DIR/ready"
  export PYTHONUNBUFFERED=1
}

# ----------------------------------------------------------------------------------------------
# supervisor (runs in the foreground of its own process)
declare -A PID RESTARTS NEXT_START CMD_OF
NAMES=()
STOPPING=0

node_cmd() {  # node_cmd NAME PACKAGE EXECUTABLE PARAMS -> prints the argv, one per line
  local name=$1 pkg=$2 exe=$3 params=$4 path="$ROOT/install/$2/lib/$2/$3"
  [ -x "$path" ] || die "executable missing: $path (rebuild with ./scripts/setup.sh)"
  [ -f "$params" ] || die "params file missing: $params"
  printf '%s\n' "$path" --ros-args --params-file "$params" -r "__node:=$name"
  local kv
  for kv in "${EXTRA[@]+"${EXTRA[@]}"}"; do
    if [ "${kv%%:*}" = "$name" ]; then printf '%s\n' -p "${kv#*:}"; fi
  done
}

start_node() {
  local name=$1
  local -a argv
  mapfile -t argv <<<"${CMD_OF[$name]}"
  rm -f "$ROBOGESTURE_READY_DIR/$name.ready"
  printf '\n===== start %s (restart %s) =====\n' "$(date -Is)" "${RESTARTS[$name]}" >>"$RUN_DIR/logs/$name.log"
  setsid "${argv[@]}" >>"$RUN_DIR/logs/$name.log" 2>&1 </dev/null &
  PID[$name]=$!
  echo "${PID[$name]}" >"$RUN_DIR/$name.pid"
  echo "${RESTARTS[$name]}" >"$RUN_DIR/$name.restarts"
  echo running >"$RUN_DIR/$name.state"
}

wait_ready() {
  local name=$1 deadline=$((SECONDS + READY_TIMEOUT))
  while [ ! -f "$ROBOGESTURE_READY_DIR/$name.ready" ]; do
    if ! kill -0 "${PID[$name]}" 2>/dev/null; then
      log "$name exited during start-up; last lines of its log:"; tail -n 15 "$RUN_DIR/logs/$name.log" >&2
      return 1
    fi
    [ $SECONDS -lt $deadline ] || { log "$name not ready after ${READY_TIMEOUT}s"; return 1; }
    sleep 0.1
  done
  log "$name ready (pid ${PID[$name]})"
}

stop_all() {
  STOPPING=1
  local i name pid pids=()
  for ((i = ${#NAMES[@]} - 1; i >= 0; i--)); do   # reverse start order
    name=${NAMES[$i]}; pid=${PID[$name]:-}
    [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null && { kill -INT -- "-$pid" 2>/dev/null; pids+=("$pid"); }
  done
  local deadline=$((SECONDS + STOP_GRACE)) left
  while :; do
    left=0
    for pid in "${pids[@]+"${pids[@]}"}"; do kill -0 "$pid" 2>/dev/null && left=1; done
    [ $left = 0 ] && break
    if [ $SECONDS -ge $deadline ]; then
      for pid in "${pids[@]}"; do kill -TERM -- "-$pid" 2>/dev/null; done
      sleep 1
      for pid in "${pids[@]}"; do kill -KILL -- "-$pid" 2>/dev/null; done
      break
    fi
    sleep 0.1
  done
  for name in "${NAMES[@]+"${NAMES[@]}"}"; do
    wait "${PID[$name]:-0}" 2>/dev/null
    echo stopped >"$RUN_DIR/$name.state"; rm -f "$RUN_DIR/$name.pid"
  done
  rm -f "$RUN_DIR/supervisor.pid"
  log "graph stopped"
}

supervise() {
  ros_env
  mkdir -p "$RUN_DIR/logs" "$ROBOGESTURE_READY_DIR"
  rm -f "$ROBOGESTURE_READY_DIR"/*.ready "$RUN_DIR"/*.state "$RUN_DIR"/*.pid "$RUN_DIR"/*.restarts "$RUN_DIR/graph.ready"
  echo $$ >"$RUN_DIR/supervisor.pid"
  echo "$PROFILE" >"$RUN_DIR/profile"
  echo "$ROS_DOMAIN_ID" >"$RUN_DIR/domain_id"
  trap 'stop_all; exit 0' INT TERM
  local spec name pkg exe params
  spec=$(python -m robogesture.graph_profiles "$PROFILE") || { rm -f "$RUN_DIR/supervisor.pid"; exit 2; }
  while read -r name pkg exe params; do
    NAMES+=("$name")
    CMD_OF[$name]=$(node_cmd "$name" "$pkg" "$exe" "$params") || { stop_all; exit 2; }
    RESTARTS[$name]=0
    NEXT_START[$name]=0
  done <<<"$spec"
  log "profile $PROFILE: ${NAMES[*]} (ROS_DOMAIN_ID=$ROS_DOMAIN_ID, localhost only, logs in $RUN_DIR/logs)"
  for name in "${NAMES[@]}"; do
    start_node "$name"
    wait_ready "$name" || { stop_all; exit 1; }
  done
  touch "$RUN_DIR/graph.ready"
  log "graph ready"
  local now delay
  while [ $STOPPING = 0 ]; do
    for name in "${NAMES[@]}"; do
      [ "$(cat "$RUN_DIR/$name.state" 2>/dev/null)" = failed ] && continue
      if ! kill -0 "${PID[$name]}" 2>/dev/null; then
        now=$(date +%s%N)
        if [ "${NEXT_START[$name]}" = 0 ]; then
          wait "${PID[$name]}" 2>/dev/null; local rc=$?
          if [ "${RESTARTS[$name]}" -ge "$MAX_RESTARTS" ]; then
            log "$name died (rc=$rc) and reached $MAX_RESTARTS restarts: giving up on it"
            echo failed >"$RUN_DIR/$name.state"; continue
          fi
          delay=$(( 500 * (1 << RESTARTS[$name]) )); [ $delay -gt 10000 ] && delay=10000
          log "$name died (rc=$rc); restart $(( RESTARTS[$name] + 1 )) in ${delay} ms"
          echo backoff >"$RUN_DIR/$name.state"
          NEXT_START[$name]=$(( now + delay * 1000000 ))
        elif [ "$now" -ge "${NEXT_START[$name]}" ]; then
          RESTARTS[$name]=$(( RESTARTS[$name] + 1 ))
          NEXT_START[$name]=0
          start_node "$name"
        fi
      fi
    done
    sleep 0.2 & wait $!
  done
}

# ----------------------------------------------------------------------------------------------
supervisor_alive() { [ -f "$RUN_DIR/supervisor.pid" ] && kill -0 "$(cat "$RUN_DIR/supervisor.pid")" 2>/dev/null; }

cmd_up() {
  parse_args "$@"
  supervisor_alive && die "a graph is already running (supervisor pid $(cat "$RUN_DIR/supervisor.pid")); ./scripts/graph.sh down first"
  mkdir -p "$RUN_DIR"
  if [ $FOREGROUND = 1 ]; then supervise; exit $?; fi
  rm -f "$RUN_DIR/graph.ready"
  local args=(_supervise --profile "$PROFILE" --run-dir "$RUN_DIR")
  local kv; for kv in "${EXTRA[@]+"${EXTRA[@]}"}"; do args+=(--set "$kv"); done
  setsid "$ROOT/scripts/graph.sh" "${args[@]}" >>"$RUN_DIR/supervisor.log" 2>&1 </dev/null &
  local sup=$! deadline=$((SECONDS + READY_TIMEOUT * 8))
  while [ ! -f "$RUN_DIR/graph.ready" ]; do
    kill -0 $sup 2>/dev/null || { log "supervisor exited; see $RUN_DIR/supervisor.log:"; tail -n 20 "$RUN_DIR/supervisor.log" >&2; exit 1; }
    [ $SECONDS -lt $deadline ] || { log "graph not ready in time"; kill -TERM $sup; exit 1; }
    sleep 0.2
  done
  log "graph up (supervisor pid $sup); ./scripts/graph.sh status | down"
}

cmd_down() {
  parse_args "$@"
  supervisor_alive || { log "no graph running"; return 0; }
  local pid; pid=$(cat "$RUN_DIR/supervisor.pid")
  kill -TERM "$pid"
  local deadline=$((SECONDS + STOP_GRACE + 10))
  while kill -0 "$pid" 2>/dev/null; do
    [ $SECONDS -lt $deadline ] || { log "supervisor did not stop; killing"; kill -KILL "$pid"; break; }
    sleep 0.1
  done
  log "down"
}

cmd_status() {
  parse_args "$@"
  if supervisor_alive; then
    echo "supervisor: running (pid $(cat "$RUN_DIR/supervisor.pid")), profile $(cat "$RUN_DIR/profile" 2>/dev/null), ROS_DOMAIN_ID $(cat "$RUN_DIR/domain_id" 2>/dev/null)"
  else
    echo "supervisor: not running"
  fi
  local f name pid state
  for f in "$RUN_DIR"/*.state; do
    [ -f "$f" ] || continue
    name=$(basename "$f" .state); state=$(cat "$f"); pid=$(cat "$RUN_DIR/$name.pid" 2>/dev/null || echo -)
    if [ "$state" = running ] && ! kill -0 "$pid" 2>/dev/null; then state=dead; fi
    printf '  %-12s %-8s pid %-8s restarts %s\n' "$name" "$state" "$pid" "$(cat "$RUN_DIR/$name.restarts" 2>/dev/null || echo 0)"
  done
  supervisor_alive
}

case "${1:-}" in
  up) shift; cmd_up "$@" ;;
  down) shift; cmd_down "$@" ;;
  status) shift; cmd_status "$@" ;;
  _supervise) shift; parse_args "$@"; supervise ;;
  *) sed -n '2,16p' "${BASH_SOURCE[0]}"; exit 2 ;;
esac
