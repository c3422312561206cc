# Node graph profiles for scripts/graph.sh (the bash supervisor).
# nodes: how to start each node (package, executable under install/<package>/lib/<package>/, params
# file in config/). profiles: which nodes in start waves, and per-profile parameter overrides. Each
# element of `nodes` is a wave (a name or a list of names): a wave's nodes start together, the next
# wave once all of them are ready (the model nodes load in parallel; the audio sources come last,
# so nothing is streamed before every stage downstream listens).
# supervisor: every node's /diagnostics publish is also its heartbeat (RUN_DIR/ready/<node>.alive); a
# node silent for heartbeat_timeout s (hung, SIGSTOPped) is killed and then treated as a node that
# died: restarted with backoff, unless its profile lists it under no_restart (then only
# `graph.sh restart NODE` brings it back).
supervisor:
  heartbeat_timeout: 10.0     # s: 10 diagnostics periods; a model step or TTS call never blocks that long
  hearing_timeout: 6.0        # s: a node that hears none of the running nodes (or not one that others hear)
                              # that long leaves the graph (exit 75) and is restarted: a restart after a
                              # SIGKILL can come back deaf (Fast DDS shared memory; robogesture/hearing.py)
nodes:
  sim:        {package: robogesture_sim,   executable: sim,        params: sim.yaml}
  g1_bridge:  {package: robogesture_nodes, executable: g1_bridge,  params: g1_bridge.yaml}
  mpc_filter: {package: robogesture_nodes, executable: mpc_filter, params: mpc_filter.yaml}
  generator:  {package: robogesture_nodes, executable: generator,  params: generator.yaml}
  aligner:    {package: robogesture_nodes, executable: aligner,    params: aligner.yaml}
  tokenizer:  {package: robogesture_nodes, executable: tokenizer,  params: tokenizer_node.yaml}
  listener:   {package: robogesture_nodes, executable: listener,   params: listener.yaml}
  responder:  {package: robogesture_nodes, executable: responder,  params: responder.yaml}
  speaker:    {package: robogesture_nodes, executable: speaker,    params: speaker.yaml}
  recorder:   {package: robogesture_nodes, executable: recorder,   params: recorder.yaml}
  foxglove:   {package: robogesture_nodes, executable: foxglove,   params: foxglove.yaml}   # up --foxglove: the live view

profiles:
  # nodes: start waves (a name, or a list of names started together); set: parameter overrides
  # NODE:PARAM:=VALUE for this profile (the command line's --set comes after them and wins).
  sim:
    nodes: [[recorder, sim, g1_bridge, mpc_filter, generator, aligner], tokenizer]  # the recorder is up before any audio
    set: ["tokenizer:wait_for_subscribers:=2",   # the aligner AND the recorder listen to /audio/tokens
          "g1_bridge:return_to_rest:=true"]      # the simulated robot returns to rest after speaking
  robot:
    nodes: [[g1_bridge, mpc_filter, generator, aligner], tokenizer]
    set: ["g1_bridge:backend:=unitree",          # the real G1 (arm_sdk + BrainCo over Cyclone DDS)
          "g1_bridge:rt_priority:=40"]           # its e-stop and tick first on a busy CPU (needs CAP_SYS_NICE)
    # a bridge that died left the arms mid-takeover (docs/BRIDGE.md): a person looks first, then
    # `./scripts/graph.sh restart g1_bridge` (it starts from the measured pose, holding)
    no_restart: [g1_bridge]
  converse:
    # the interactive loop (docs/DIALOGUE.md): listener (mic, or --listen FILE.wav) -> responder ->
    # speaker (TTS) -> the tokenizer's topic source, which also plays the reply on the speaker
    nodes: [[recorder, sim, g1_bridge, mpc_filter, generator, aligner, tokenizer, speaker, responder], listener]
    # the robot's replies go through ahead of real time with a playout delay of their own (speaker
    # ahead_delay: the first chunk's measured need here with the shipped models, p99 0.43-0.57 s,
    # + margin; then mpc_filter's proposal; reports/latency.md)
    set: ["tokenizer:wait_for_subscribers:=2", "tokenizer:playback:=true", "aligner:semantics:=fused",
          "speaker:ahead_delay:=0.7",
          "g1_bridge:return_to_rest:=true",
          "recorder:topics:=[/audio/chunk, /audio/tokens, /gesture/features, /gesture/motion_raw, /robot/joint_cmd, /robot/motor_cmd, /joint_states, /robot/estop, /diagnostics, /pipeline/timing, /pipeline/playout_delay, /pipeline/ahead_delay, /dialogue/utterance, /dialogue/reply, /dialogue/style, /dialogue/speech]"]
    # niceness 0-19 (the rest run at 0): the stand-in robot and the logger, about half a core at
    # 200-500 Hz, give way to the model nodes, whose first chunk of a reply is on the critical path
    # of the reply's latency (reports/latency.md). The bridge keeps its priority: it is the safety chain.
    nice: {sim: 10, recorder: 10}
  bridge:
    nodes: [sim, g1_bridge]                      # robot side only (tests, tuning)
    set: ["g1_bridge:return_to_rest:=true"]
  safety:
    # the safety chain without the models: feed /gesture/motion_raw yourself (tuning the filter)
    nodes: [[sim, g1_bridge], mpc_filter]
    set: ["g1_bridge:return_to_rest:=true"]
