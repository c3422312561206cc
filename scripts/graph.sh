#!/usr/bin/env bash
# RoboGesture node-graph supervisor.
#
#   ./scripts/graph.sh up [--profile sim|robot|converse|bridge|safety] [--audio FILE | --text "..."]
#                         [--listen FILE.wav] [--run-dir DIR] [--foreground] [--set NODE:PARAM:=VALUE ...]
#                         [--no-restart NODE ...] [--remap NODE:FROM:=TO ...] [--foxglove]
#   ./scripts/graph.sh down   [--run-dir DIR]
#   ./scripts/graph.sh status [--run-dir DIR]
#   ./scripts/graph.sh restart NODE [--run-dir DIR]   (a node its profile does not restart by itself)
#   ./scripts/graph.sh demo   [--out DIR] [--text "..." | --audio FILE] [--timeout S] [--set NODE:PARAM:=VALUE ...]
#   ./scripts/graph.sh converse --listen FILE.wav [--out DIR] [--timeout S] [--set NODE:PARAM:=VALUE ...]
#   ./scripts/graph.sh faults --audio FILE.wav [--out DIR] [--only FAULT,FAULT] [--set NODE:PARAM:=VALUE ...]
#
# `up` starts the profile's nodes wave by wave (config/graph.yaml: the nodes of a wave start together,
# the next wave once all of them report ready; the audio sources come last), logs
# each node to RUN_DIR/logs/<node>.log, restarts a node that dies (exponential backoff, counted in
# RUN_DIR/<node>.restarts; a profile's no_restart nodes wait for `restart NODE`), treats a node whose
# heartbeat (its /diagnostics, RUN_DIR/ready/<node>.alive) is older than config/graph.yaml's
# supervisor.heartbeat_timeout (or $ROBOGESTURE_HEARTBEAT_TIMEOUT) as hung (SIGKILL, then as if it
# died), restarts a node that left because it could not hear the graph (exit 75 after
# supervisor.hearing_timeout s; RUN_DIR/<node>.deaf says why: robogesture/hearing.py), and on SIGINT/SIGTERM or
# `down` stops every node (SIGINT, then SIGTERM,
# then SIGKILL) so that no process is left behind. Without --foreground, `up` returns once the graph
# is ready and the supervisor keeps running in the background. `--foxglove` adds the live view to the
# profile's first wave: the foxglove node on ws://127.0.0.1:8765 (--set foxglove:port:=N), for the
# Foxglove app with config/foxglove_layout.json (docs/GRAPH.md "Live view (Foxglove)").
# Discovery is always localhost-only; ROS_DOMAIN_ID is kept if set, else chosen per run.
# `demo` speaks the text (or takes FILE), runs the `sim` profile on it with the recorder writing
# DIR/bag (MCAP), waits until the speech has been played out as motion, stops the graph and writes
# DIR/summary.json, DIR/details.json, DIR/resources.json (CPU / RSS per node) and DIR/demo.mp4.
# `converse` runs the `converse` profile on a recording (the listener hears FILE.wav, the robot
# answers and gestures), waits until every utterance is answered and played out, stops the graph and
# writes DIR/summary.json (turns, triggers, gesture hits, latency: robogesture/converse_summary.py),
# DIR/converse.mp4 (the robot, with the recording and the robot's reply on the sound track), DIR/bag.
# `faults` runs the `sim` profile with FILE looping into it and injects faults one after the other
# (every stage node killed, then hung for up to 6 s with a 4 s heartbeat timeout; an e-stop and
# re-arm; robogesture_nodes/faults.py),
# judged from outside: DIR/faults.json (per fault: detected_s, recovered_s, max_velocity and
# max_acceleration as ratios to the caps, limit_violations, held, ok; all_ok). Exit 0 when all_ok.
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
REMAPS=()     # "node:from:=to" topic remappings (--remap)
HOLD_DOWN=()  # --no-restart NODE: nodes not restarted by themselves (beside the profile's no_restart)
WITH=()       # nodes added to the profile's first wave (--foxglove; --with NODE: any node of config/graph.yaml)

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
      --remap) [[ "$2" == *:*:=* ]] || die "--remap takes NODE:FROM:=TO, got $2"; REMAPS+=("$2"); shift 2 ;;
      --no-restart) HOLD_DOWN+=("$2"); shift 2 ;;
      --foxglove) WITH+=(foxglove); shift ;;
      --with) WITH+=("$2"); shift 2 ;;
      -h|--help) sed -n '2,/^set -uo/p' "${BASH_SOURCE[0]}" | sed '$d'; exit 0 ;;
      *) die "unknown argument: $1 (see --help)" ;;
    esac
  done
}

ros_env() {
  # shellcheck disable=SC1091
  . "$ROOT/scripts/env.sh" || die "not set up: run ./scripts/setup.sh"
  export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
  export ROBOGESTURE_READY_DIR="$RUN_DIR/ready"
  export PYTHONUNBUFFERED=1
}

# ----------------------------------------------------------------------------------------------
# supervisor (runs in the foreground of its own process)
declare -A PID RESTARTS NEXT_START CMD_OF WAVE NO_RESTART NICE
NAMES=()
STOPPING=0
HEARTBEAT_TIMEOUT=10

node_cmd() {  # node_cmd NAME PACKAGE EXECUTABLE PARAMS -> prints the argv, one per line
  local name=$1 pkg=$2 exe=$3 params=$4 path="$ROOT/install/$2/lib/$2/$3"
  [ -x "$path" ] || die "executable missing: $path (rebuild with ./scripts/setup.sh)"
  [ -f "$params" ] || die "params file missing: $params"
  printf '%s\n' "$path" --ros-args --params-file "$params" -r "__node:=$name"
  local kv
  for kv in "${EXTRA[@]+"${EXTRA[@]}"}"; do
    if [ "${kv%%:*}" = "$name" ]; then printf '%s\n' -p "${kv#*:}"; fi
  done
  for kv in "${REMAPS[@]+"${REMAPS[@]}"}"; do
    if [ "${kv%%:*}" = "$name" ]; then printf '%s\n' -r "${kv#*:}"; fi
  done
}

start_node() {
  local name=$1
  local -a argv
  mapfile -t argv <<<"${CMD_OF[$name]}"
  rm -f "$ROBOGESTURE_READY_DIR/$name.ready" "$ROBOGESTURE_READY_DIR/$name.alive" "$ROBOGESTURE_READY_DIR/$name.deaf" \
    "$RUN_DIR/$name.restart_request"
  printf '\n===== start %s (restart %s) =====\n' "$(date -Is)" "${RESTARTS[$name]}" >>"$RUN_DIR/logs/$name.log"
  setsid nice -n "${NICE[$name]:-0}" "${argv[@]}" >>"$RUN_DIR/logs/$name.log" 2>&1 </dev/null &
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

# A ready node whose heartbeat (RUN_DIR/ready/<name>.alive, its mtime) is older than
# HEARTBEAT_TIMEOUT is hung: it is killed (then restarted as if it had died). When several are
# silent at once only one is killed per round: a stopped process first (/proc state T), else the one
# silent longest, and the others' silence counts again from that kill. Nodes can be silent because
# of a peer (after a node's SIGKILL every heartbeat has stalled for up to 3 s, and a 2 s timeout once
# killed the whole graph: reports/reliability.md, "Heartbeat stalls after a SIGKILL").
SILENCE_FROM_MS=0
kill_hung() {
  local name alive mtime age st culprit="" rank worst=-1 now_ms silent=0
  now_ms=$(( ${EPOCHREALTIME/./} / 1000 ))
  for name in "${NAMES[@]}"; do
    alive="$ROBOGESTURE_READY_DIR/$name.alive"
    [ -f "$ROBOGESTURE_READY_DIR/$name.ready" ] && [ -f "$alive" ] && kill -0 "${PID[$name]}" 2>/dev/null || continue
    mtime=$(stat -c %.3Y "$alive" 2>/dev/null) || continue
    mtime=${mtime/./}
    [ "$mtime" -ge "$SILENCE_FROM_MS" ] || mtime=$SILENCE_FROM_MS
    age=$(( now_ms - mtime ))
    [ "$age" -gt $(( HEARTBEAT_TIMEOUT * 1000 )) ] || continue
    silent=$(( silent + 1 ))
    st=$(sed 's/.*) //' "/proc/${PID[$name]}/stat" 2>/dev/null | cut -d' ' -f1)
    rank=$age; [ "$st" = T ] && rank=$(( age + 1000000000 ))
    if [ "$rank" -gt "$worst" ]; then worst=$rank; culprit=$name; fi
  done
  [ -n "$culprit" ] || return 0
  age=$(( worst % 1000000000 ))
  log "$culprit silent for $(( age / 1000 )).$(( age / 100 % 10 ))s (no heartbeat for more than ${HEARTBEAT_TIMEOUT}s): hung, killing it$([ $silent -gt 1 ] && echo " (first of $silent silent nodes; the others get ${HEARTBEAT_TIMEOUT}s more)")"
  rm -f "$ROBOGESTURE_READY_DIR/$culprit.alive" "$ROBOGESTURE_READY_DIR/$culprit.ready"
  echo "$EPOCHSECONDS $(( age / 1000 ))" >"$RUN_DIR/$culprit.hung"
  kill -KILL -- "-${PID[$culprit]}" 2>/dev/null
  SILENCE_FROM_MS=$now_ms
  sleep 0.05
}

supervise() {
  ros_env
  mkdir -p "$RUN_DIR/logs" "$ROBOGESTURE_READY_DIR"
  rm -f "$ROBOGESTURE_READY_DIR"/*.ready "$RUN_DIR"/*.state "$RUN_DIR"/*.pid "$RUN_DIR"/*.restarts "$RUN_DIR/graph.ready"
  echo $$ >"$RUN_DIR/supervisor.pid"
  echo "$PROFILE" >"$RUN_DIR/profile"
  echo "$ROS_DOMAIN_ID" >"$RUN_DIR/domain_id"
  trap 'stop_all; exit 0' INT TERM
  local spec name pkg exe params wave
  local -a with_args=(); for name in "${WITH[@]+"${WITH[@]}"}"; do with_args+=(--with "$name"); done
  spec=$(python -m robogesture.graph_profiles "$PROFILE" "${with_args[@]+"${with_args[@]}"}") || { rm -f "$RUN_DIR/supervisor.pid"; exit 2; }
  # profile overrides ("set NODE:PARAM:=VALUE") go before the command line's --set, which win
  local -a profile_sets=()
  mapfile -t profile_sets < <(sed -n 's/^set //p' <<<"$spec")
  EXTRA=("${profile_sets[@]+"${profile_sets[@]}"}" "${EXTRA[@]+"${EXTRA[@]}"}")
  HEARTBEAT_TIMEOUT=${ROBOGESTURE_HEARTBEAT_TIMEOUT:-$(sed -n 's/^heartbeat //p' <<<"$spec")}
  HEARTBEAT_TIMEOUT=${HEARTBEAT_TIMEOUT%.*}  # whole seconds
  export ROBOGESTURE_HEARING_TIMEOUT=${ROBOGESTURE_HEARING_TIMEOUT:-$(sed -n 's/^hearing //p' <<<"$spec")}
  for name in $(sed -n 's/^norestart //p' <<<"$spec") "${HOLD_DOWN[@]+"${HOLD_DOWN[@]}"}"; do NO_RESTART[$name]=1; done
  local level
  while read -r name level; do [ -n "$name" ] && NICE[$name]=$level; done < <(sed -n 's/^nice //p' <<<"$spec")
  while read -r name pkg exe params wave; do
    case "$name" in set|heartbeat|hearing|norestart|nice) continue ;; esac
    NAMES+=("$name")
    WAVE[$name]=$wave
    CMD_OF[$name]=$(node_cmd "$name" "$pkg" "$exe" "$params") || { stop_all; exit 2; }
    RESTARTS[$name]=0
    NEXT_START[$name]=0
  done <<<"$spec"
  log "profile $PROFILE: ${NAMES[*]} (ROS_DOMAIN_ID=$ROS_DOMAIN_ID, localhost only, logs in $RUN_DIR/logs)"
  local -a batch=()
  local i n last=$((${#NAMES[@]} - 1))
  for ((i = 0; i <= last; i++)); do
    name=${NAMES[$i]}
    start_node "$name"
    batch+=("$name")
    if ((i == last)) || [ "${WAVE[${NAMES[$((i + 1))]}]}" != "${WAVE[$name]}" ]; then  # the wave is complete
      log "wave ${WAVE[$name]}: started ${batch[*]}"
      for n in "${batch[@]}"; do wait_ready "$n" || { stop_all; exit 1; }; done
      batch=()
    fi
  done
  touch "$RUN_DIR/graph.ready"
  log "graph ready (heartbeat timeout ${HEARTBEAT_TIMEOUT}s${NO_RESTART[*]+; not restarted by themselves: ${!NO_RESTART[*]}})"
  local now delay state
  while [ $STOPPING = 0 ]; do
    kill_hung
    for name in "${NAMES[@]}"; do
      state=$(cat "$RUN_DIR/$name.state" 2>/dev/null)
      [ "$state" = failed ] && continue
      if [ "$state" = down ]; then  # a no_restart node that died: only an explicit request restarts it
        if [ -f "$RUN_DIR/$name.restart_request" ]; then
          RESTARTS[$name]=$(( RESTARTS[$name] + 1 ))
          log "$name: restart requested (restart ${RESTARTS[$name]})"
          start_node "$name"
        fi
        continue
      fi
      if ! kill -0 "${PID[$name]}" 2>/dev/null; then
        now=$(date +%s%N)
        if [ "${NEXT_START[$name]}" = 0 ]; then
          wait "${PID[$name]}" 2>/dev/null; local rc=$?
          rm -f "$ROBOGESTURE_READY_DIR/$name.ready" "$ROBOGESTURE_READY_DIR/$name.alive"  # it is not up any more
          if [ -f "$ROBOGESTURE_READY_DIR/$name.deaf" ]; then  # it left by itself: it could not hear the graph
            log "$name left the graph ($(cat "$ROBOGESTURE_READY_DIR/$name.deaf" 2>/dev/null))"
            mv -f "$ROBOGESTURE_READY_DIR/$name.deaf" "$RUN_DIR/$name.deaf"
          fi
          if [ -n "${NO_RESTART[$name]:-}" ]; then
            log "$name died (rc=$rc); its profile does not restart it: ./scripts/graph.sh restart $name --run-dir $RUN_DIR"
            echo down >"$RUN_DIR/$name.state"; continue
          fi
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
  for kv in "${REMAPS[@]+"${REMAPS[@]}"}"; do args+=(--remap "$kv"); done
  for kv in "${HOLD_DOWN[@]+"${HOLD_DOWN[@]}"}"; do args+=(--no-restart "$kv"); done
  for kv in "${WITH[@]+"${WITH[@]}"}"; do args+=(--with "$kv"); done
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

cmd_restart() {  # restart NODE: bring back a node its profile does not restart by itself
  local name=${1:-}
  [ -n "$name" ] && [ "${name#-}" = "$name" ] || die "usage: ./scripts/graph.sh restart NODE [--run-dir DIR]"
  shift
  parse_args "$@"
  supervisor_alive || die "no graph running in $RUN_DIR"
  local state; state=$(cat "$RUN_DIR/$name.state" 2>/dev/null) || die "no node $name in this graph"
  [ "$state" = down ] || die "$name is $state: only a node that died and was not restarted (state down) can be"
  touch "$RUN_DIR/$name.restart_request"
  local deadline=$((SECONDS + READY_TIMEOUT))
  until [ ! -f "$RUN_DIR/$name.restart_request" ] && [ -f "$RUN_DIR/ready/$name.ready" ]; do  # started, then ready
    [ $SECONDS -lt $deadline ] || die "$name not ready after ${READY_TIMEOUT}s (see $RUN_DIR/logs/$name.log)"
    sleep 0.1
  done
  log "$name restarted (pid $(cat "$RUN_DIR/$name.pid"))"
}

# ----------------------------------------------------------------------------------------------
DEMO_TEXT="Hello! I am a robot that moves its hands while it talks. Look over there, on the left. \
This one is big, and that one is small. Thank you for listening, goodbye!"

# One-shot runs are over when robogesture_nodes/graph_wait.py says so (from /diagnostics), or at the timeout.
wait_played_out() { python -m robogesture_nodes.graph_wait played_out "$1" "$RUN_DIR"; }  # the demo's speech
wait_conversed() { python -m robogesture_nodes.graph_wait conversed "$1" "$RUN_DIR"; }    # every reply played

checkpoint_of() {  # checkpoint_of NODE -> the checkpoint directory the demo will give NODE
  local kv dir="models/$1"
  for kv in "${EXTRA[@]+"${EXTRA[@]}"}"; do
    case "$kv" in "$1:checkpoint:="*) dir="${kv#*:=}" ;; esac
  done
  case "$dir" in /*) ;; *) dir="$ROOT/$dir" ;; esac
  printf '%s\n' "$dir"
}

prepare_one_shot() {  # prepare_one_shot OUT: the run dir under OUT, ROS env, checkpoints present, no graph there
  RUN_DIR="$1/graph"
  ros_env
  local n ck
  for n in aligner generator; do
    ck=$(checkpoint_of $n)
    [ -f "$ck/config.json" ] || die "no $n checkpoint at $ck (train one: robogesture train --stage 1 / --stage 2; or --set $n:checkpoint:=DIR)"
  done
  supervisor_alive && die "a graph is already running in $RUN_DIR; ./scripts/graph.sh down --run-dir $RUN_DIR"
}

cmd_demo() {
  local out="$ROOT/out/demo" text="$DEMO_TEXT" audio="" timeout=""
  while [ $# -gt 0 ]; do
    case "$1" in
      --out) out="$(realpath -m "$2")"; shift 2 ;;
      --text) text="$2"; shift 2 ;;
      --audio) [ -f "$2" ] || die "no such audio file: $2"; audio="$(realpath "$2")"; shift 2 ;;
      --timeout) timeout="$2"; shift 2 ;;
      --set) EXTRA+=("$2"); shift 2 ;;
      --remap) [[ "$2" == *:*:=* ]] || die "--remap takes NODE:FROM:=TO, got $2"; REMAPS+=("$2"); shift 2 ;;
      *) die "unknown demo argument: $1 (see --help)" ;;
    esac
  done
  prepare_one_shot "$out"
  mkdir -p "$out"
  rm -rf "$out/bag" "$RUN_DIR" "$out/summary.json" "$out/details.json" "$out/resources.json" "$out/demo.mp4"
  if [ -z "$audio" ]; then
    audio="$out/speech.wav"
    log "speaking the demo text into $audio"
    robogesture tts --text "$text" --out "$audio" >&2 || die "speech synthesis failed"
  fi
  local seconds
  seconds=$(python -c 'import soundfile as sf, sys; print(sf.info(sys.argv[1]).duration)' "$audio") \
    || die "cannot read $audio"
  [ -n "$timeout" ] || timeout=$(python -c "print(int(${seconds} + 60))")
  # the recorder also subscribes to /audio/tokens: wait for it AND the aligner before streaming
  local args=(up --profile sim --run-dir "$RUN_DIR" --audio "$audio" --set "recorder:output:=$out/bag"
              --set "tokenizer:wait_for_subscribers:=2")
  local kv; for kv in "${EXTRA[@]+"${EXTRA[@]}"}"; do args+=(--set "$kv"); done
  for kv in "${REMAPS[@]+"${REMAPS[@]}"}"; do args+=(--remap "$kv"); done
  trap '"$ROOT/scripts/graph.sh" down --run-dir "$RUN_DIR"; exit 130' INT TERM
  "$ROOT/scripts/graph.sh" "${args[@]}" || die "the graph did not come up; logs in $RUN_DIR/logs"
  log "graph up; streaming ${seconds} s of speech"
  local t_start=$EPOCHREALTIME
  python -m robogesture.demo_summary procs "$RUN_DIR" >"$RUN_DIR/procs_start.json"
  local played=0
  wait_played_out "$timeout" && played=1
  python -m robogesture.demo_summary procs "$RUN_DIR" >"$RUN_DIR/procs_end.json"
  local elapsed; elapsed=$(python -c "print($EPOCHREALTIME - $t_start)")
  "$ROOT/scripts/graph.sh" down --run-dir "$RUN_DIR"
  trap - INT TERM
  [ -d "$out/bag" ] || die "the recorder wrote no bag at $out/bag (see $RUN_DIR/logs/recorder.log)"
  python -m robogesture.demo_summary summary --bag "$out/bag" --out "$out" --audio "$audio" --video \
    --usage "$RUN_DIR/procs_start.json" "$RUN_DIR/procs_end.json" "$elapsed" || die "summary failed"
  [ $played = 1 ] || { log "warning: the speech was not fully played out (see $RUN_DIR/logs)"; exit 1; }
  log "demo written to $out: demo.mp4, bag/, summary.json, details.json, resources.json"
}

cmd_faults() {
  local out="$ROOT/out/faults" audio="" only=""
  while [ $# -gt 0 ]; do
    case "$1" in
      --out) out="$(realpath -m "$2")"; shift 2 ;;
      --audio) [ -f "$2" ] || die "no such audio file: $2"; audio="$(realpath "$2")"; shift 2 ;;
      --only) only="$2"; shift 2 ;;
      --set) EXTRA+=("$2"); shift 2 ;;
      --remap) [[ "$2" == *:*:=* ]] || die "--remap takes NODE:FROM:=TO, got $2"; REMAPS+=("$2"); shift 2 ;;
      *) die "unknown faults argument: $1 (see --help)" ;;
    esac
  done
  [ -n "$audio" ] || die "faults needs --audio FILE.wav (speech to loop into the graph)"
  prepare_one_shot "$out"
  mkdir -p "$out"
  rm -rf "$out/bag" "$RUN_DIR" "$out/faults.json"
  # a 4 s heartbeat timeout (10 s in normal runs): a hung node (6 s) is noticed while it hangs, and
  # the 2-3 s that every node's heartbeat can stall right after a peer's SIGKILL (Fast DDS's
  # shared memory; reports/reliability.md) is not taken for a hang
  export ROBOGESTURE_HEARTBEAT_TIMEOUT=${ROBOGESTURE_HEARTBEAT_TIMEOUT:-4}
  local args=(up --profile sim --run-dir "$RUN_DIR" --set "recorder:output:=$out/bag" --set "recorder:topics:=[/diagnostics]")
  local kv; for kv in "${EXTRA[@]+"${EXTRA[@]}"}"; do args+=(--set "$kv"); done
  for kv in "${REMAPS[@]+"${REMAPS[@]}"}"; do args+=(--remap "$kv"); done
  trap '"$ROOT/scripts/graph.sh" down --run-dir "$RUN_DIR"; exit 130' INT TERM
  "$ROOT/scripts/graph.sh" "${args[@]}" || die "the graph did not come up; logs in $RUN_DIR/logs"
  python -m robogesture_nodes.faults --run-dir "$RUN_DIR" --audio "$audio" --out "$out/faults.json" \
    ${only:+--only "$only"}
  local rc=$?
  "$ROOT/scripts/graph.sh" down --run-dir "$RUN_DIR"
  trap - INT TERM
  [ -f "$out/faults.json" ] || die "no faults.json written (see $RUN_DIR/logs)"
  log "faults written to $out/faults.json (all_ok: $([ $rc = 0 ] && echo true || echo false))"
  return $rc
}

cmd_converse() {
  local out="$ROOT/out/converse" listen="" timeout=""
  while [ $# -gt 0 ]; do
    case "$1" in
      --out) out="$(realpath -m "$2")"; shift 2 ;;
      --listen) [ -f "$2" ] || die "no such audio file: $2"; listen="$(realpath "$2")"; shift 2 ;;
      --timeout) timeout="$2"; shift 2 ;;
      --set) EXTRA+=("$2"); shift 2 ;;
      --remap) [[ "$2" == *:*:=* ]] || die "--remap takes NODE:FROM:=TO, got $2"; REMAPS+=("$2"); shift 2 ;;
      *) die "unknown converse argument: $1 (see --help)" ;;
    esac
  done
  [ -n "$listen" ] || die "converse needs --listen FILE.wav (the user's side of the conversation)"
  prepare_one_shot "$out"
  mkdir -p "$out"
  rm -rf "$out/bag" "$RUN_DIR" "$out/summary.json" "$out/converse.mp4"
  local seconds
  seconds=$(python -c 'import soundfile as sf, sys; print(sf.info(sys.argv[1]).duration)' "$listen") \
    || die "cannot read $listen"
  [ -n "$timeout" ] || timeout=$(python -c "print(int(${seconds} * 3 + 90))")
  # the listener waits for the responder AND the recorder on /dialogue/utterance before it listens
  local args=(up --profile converse --listen "$listen" --run-dir "$RUN_DIR" --set "recorder:output:=$out/bag"
              --set "listener:wait_for_subscribers:=2")
  local kv; for kv in "${EXTRA[@]+"${EXTRA[@]}"}"; do args+=(--set "$kv"); done
  for kv in "${REMAPS[@]+"${REMAPS[@]}"}"; do args+=(--remap "$kv"); done
  trap '"$ROOT/scripts/graph.sh" down --run-dir "$RUN_DIR"; exit 130' INT TERM
  "$ROOT/scripts/graph.sh" "${args[@]}" || die "the graph did not come up; logs in $RUN_DIR/logs"
  log "graph up; the listener hears ${seconds} s of $listen"
  local over=0
  wait_conversed "$timeout" && over=1
  "$ROOT/scripts/graph.sh" down --run-dir "$RUN_DIR"
  trap - INT TERM
  [ -d "$out/bag" ] || die "the recorder wrote no bag at $out/bag (see $RUN_DIR/logs/recorder.log)"
  python -m robogesture.converse_summary --bag "$out/bag" --out "$out" --listen "$listen" --video || die "summary failed"
  [ $over = 1 ] || { log "warning: the conversation was not over in ${timeout} s (see $RUN_DIR/logs)"; exit 1; }
  log "conversation written to $out: converse.mp4, bag/, summary.json"
}

case "${1:-}" in
  converse) shift; cmd_converse "$@" ;;
  faults) shift; cmd_faults "$@" ;;
  demo) shift; cmd_demo "$@" ;;
  up) shift; cmd_up "$@" ;;
  down) shift; cmd_down "$@" ;;
  status) shift; cmd_status "$@" ;;
  restart) shift; cmd_restart "$@" ;;
  _supervise) shift; parse_args "$@"; supervise ;;
  *) sed -n '2,/^set -uo/p' "${BASH_SOURCE[0]}" | sed '$d'; exit 2 ;;
esac
