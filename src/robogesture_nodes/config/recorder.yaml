# recorder node parameters (robogesture_nodes/recorder_node.py; docs/GRAPH.md).
# Start: install/robogesture_nodes/lib/robogesture_nodes/recorder --ros-args --params-file config/recorder.yaml
# Writes a rosbag2 with the rosbags library: raw CDR as received, full message definitions in the bag.
recorder:
  ros__parameters:
    topics:                   # each is subscribed once it has a publisher (type and QoS from the graph)
      - /audio/chunk
      - /audio/tokens
      - /gesture/features
      - /gesture/motion_raw
      - /robot/joint_cmd
      - /robot/motor_cmd
      - /joint_states
      - /robot/estop
      - /diagnostics
      - /pipeline/timing
    output: ""                # bag directory (must not exist: a _1, _2 ... suffix is added if it does);
                              # "" = out/bags/<YYYYmmdd-HHMMSS>
    storage: mcap             # mcap | sqlite3
    bag_version: 9            # rosbag2 metadata version (9: Jazzy; 8: Humble/Iron readers)
    depth: 100                # subscription history per topic (keep_last)
    discovery_period: 0.5     # s between checks for topics that have no publisher yet
    flush_period: 1.0         # s between MCAP chunks flushed to disk: what a killed recorder can lose
                              # (its file lacks the summary: `robogesture bag recover DIR` completes it)
    split_size_mb: 0.0        # MB of messages per bag, then the next part <output>_part1, _part2 ... (0 = off)
    split_duration_s: 0.0     # s per bag, likewise (0 = off); each part is a complete rosbag2 and starts
                              # with the last message of every latched topic (the e-stop state)
    diagnostics_period: 1.0   # s
