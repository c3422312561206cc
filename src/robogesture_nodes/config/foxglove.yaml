# foxglove node parameters (robogesture_nodes/foxglove_node.py; docs/GRAPH.md "Live view (Foxglove)").
# Start: ./scripts/graph.sh up --foxglove, or on its own:
#   install/robogesture_nodes/lib/robogesture_nodes/foxglove --ros-args --params-file config/foxglove.yaml
# Serves the Foxglove WebSocket protocol on 127.0.0.1 only (not configurable: there is no authentication);
# open it in the Foxglove app with config/foxglove_layout.json.
foxglove:
  ros__parameters:
    port: 8765                # TCP port on 127.0.0.1 (0 = any free port; the one chosen is on /diagnostics)
    pose_topic: /joint_states # the pose the 3D view shows: /joint_states (measured) or /robot/joint_cmd (commanded)
    tf_rate: 30.0             # Hz, most /tf messages per second (the sim publishes /joint_states at 250 Hz)
    root_frame: world         # the frame the pelvis hangs from (at robot.yaml's pelvis position, 0.793 m up)
    diagnostics_period: 1.0   # s
