# Node graph profiles for scripts/graph.sh (the bash supervisor).
# nodes: how to start each node (package, executable under install/<package>/lib/<package>/, params
# file in config/). profiles: which nodes, in start order (each waits for the previous to be ready).
nodes:
  sim:        {package: robogesture_sim,   executable: sim,        params: sim.yaml}
  g1_bridge:  {package: robogesture_nodes, executable: g1_bridge,  params: g1_bridge.yaml}
  mpc_filter: {package: robogesture_nodes, executable: mpc_filter, params: mpc_filter.yaml}
  generator:  {package: robogesture_nodes, executable: generator,  params: generator.yaml}
  aligner:    {package: robogesture_nodes, executable: aligner,    params: aligner.yaml}
  tokenizer:  {package: robogesture_nodes, executable: tokenizer,  params: tokenizer_node.yaml}
  listener:   {package: robogesture_nodes, executable: listener,   params: listener.yaml}
  responder:  {package: robogesture_nodes, executable: responder,  params: responder.yaml}
  recorder:   {package: robogesture_nodes, executable: recorder,   params: recorder.yaml}

profiles:
  sim:      [recorder, sim, g1_bridge, mpc_filter, generator, aligner, tokenizer]   # recorder first: it sees every topic from its start
  robot:    [g1_bridge, mpc_filter, generator, aligner, tokenizer]   # g1_bridge with backend:=unitree
  converse: [recorder, sim, g1_bridge, mpc_filter, generator, aligner, tokenizer, responder, listener]
  bridge:   [sim, g1_bridge]                                         # robot side only (tests, tuning)
