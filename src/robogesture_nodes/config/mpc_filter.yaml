# mpc_filter node parameters (robogesture_nodes/mpc_filter_node.py; docs/GRAPH.md).
# Start: install/robogesture_nodes/lib/robogesture_nodes/mpc_filter --ros-args --params-file config/mpc_filter.yaml
# The filter's own settings (weights, distances, OSQP) are in config/filter.yaml; joints, limits,
# fps and the collision pairs in config/robot.yaml. Types, ranges and defaults: robogesture/node_params.py
# (MpcFilterParams); all read-only (read at start) except the two marked run-time.
mpc_filter:
  ros__parameters:
    playout_delay: 3.0        # s: frame k of a chunk stamped with audio time a is commanded at
                              # a + k / fps + playout_delay. Must exceed the chunk length (1 s: a chunk
                              # can only be generated once its audio is complete) plus what the models
                              # wait for (the shipped aligner's 0.5 s lookahead, which whisper_rvq's 1 s
                              # code blocks make 1 s) plus the processing time (tokenizer + aligner +
                              # generator + filter): the shipped pair needed 2.34 and 2.66 s at p99 in
                              # two demo runs here (reports/graph.md), + playout_margin. Speaker playback uses the same
                              # delay (tokenizer_node.yaml). With adaptive_playout: the initial one
    adaptive_playout: true    # the delay follows the measured need of the chunks (ready time - audio time of
                              # frame 0: p99 + playout_margin, within [playout_min, playout_max]), from the
                              # next utterance on; published latched on /pipeline/playout_delay for the
                              # speaker playback and the generator's deadlines. false: playout_delay fixed
    playout_margin: 0.5       # s above the p99 need: in five 30-minute soaks here single chunks came up to
                              # 0.25 s above the p99 of the 100 before them, and 0.3 left one late chunk in
                              # each of the last two (reports/reliability.md, "Soak")
    playout_release: 300      # chunks (~5 min of speech) a lower delay must be the target in a row before it is
                              # adopted; a higher one is adopted at once (fast attack, slow release). 0 = at once
    playout_min: 1.0          # s floor: a chunk exists only once its 1 s of audio is complete
    playout_max: 5.0          # s ceiling
    adapt_after: 5            # chunks measured before the first adaptation
    playout_stall_s: 1.0      # s above the median need: a stall (a hung or restarted node), not learned
                              # unless it lasts over 10 s of audio or is the 3rd within a minute
    # replies ahead of real time (speaker ahead_delay > 0) play with their own delay (in their id) and
    # are not learned above: the first chunk of each (and any late chunk) is, and with adaptive_playout
    # its p99 + ahead_margin is proposed latched on /pipeline/ahead_delay for the speaker's next replies
    ahead_margin: 0.2         # s above the p99 need of the replies' first chunks (measured p99 0.43-0.57 s
                              # with the shipped models, 0.7 s initial delay: reports/latency.md)
    ahead_min: 0.3            # s floor of that proposal (the first chunk's tokenizer + models + filter)
    ahead_adapt_after: 2      # replies measured before the first proposal
    ahead_release: 5          # replies a lower proposal must be the target in a row (higher: at once)
    late_policy: drop_late_frames   # drop_late_frames: skip the frames of a late chunk already more than
                              # max_lag past, play the rest on time | drop_chunk: drop a late chunk.
                              # Either way late chunks are reported on /diagnostics and never shifted
    max_lag: 0.0333           # s: frames of an arriving chunk more than this past their playout time are
                              # late and skipped (one frame = the g1_bridge's interpolation delay)
    stale_after: 0.2          # s: a due frame is published however late the playout thread wakes (jitter
                              # keeps its stamp) unless it is older than this (the bridge's command
                              # timeout: it would discard it); then it is dropped and counted as stale
    playout_priority: 0       # SCHED_FIFO priority of the playout thread (1-99; it sleeps between frames);
                              # 0 = normal scheduling. Needs CAP_SYS_NICE (root, or rtprio in
                              # limits.conf); without it the node warns and runs at normal priority
    max_lead: 30.0            # s: a chunk whose frame 0 would play further ahead is rejected (bad stamp)
    reset_pose: measured      # at a new utterance the filter restarts from: measured = the previous
                              # utterance's frame still queued just before the new frame 0 (a reply right
                              # after another), else /joint_states if fresh, else the last commanded
                              # frame, else rest | rest = robot.yaml rest
    measured_timeout: 0.5     # s: older /joint_states do not count as a measured pose
    count_prevented: true     # also run the Col metric on the raw chunk (~10 ms / chunk) for the
                              # collision_frames_prevented diagnostic
    gil_switch_interval: 0.001  # s (sys.setswitchinterval): lets the playout thread in within ~1 ms while
                              # a chunk is being filtered (Python default 0.005); 0 = leave the default
    robot_config: ""          # path of robot.yaml; "" = the project's config/robot.yaml
    filter_config: ""         # path of filter.yaml; "" = the project's config/filter.yaml
    velocity_caps: true       # per-frame step also within robot.yaml's gesture caps (velocity)
    dist_th: -1.0             # m the filter keeps the checked pairs apart; < 0 = filter.yaml's (0.005).
                              # Run-time: `ros2 param set /mpc_filter dist_th 0.02` acts from the next chunk
    activation_margin: -1.0   # m: closer pairs are row candidates (> dist_th, <= robot.yaml collision.margin);
                              # < 0 = filter.yaml's (0.04). Run-time too
    diagnostics_period: 1.0   # s
