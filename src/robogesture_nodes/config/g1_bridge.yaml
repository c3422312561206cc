# g1_bridge node parameters (robogesture_nodes/g1_bridge_node.py; docs/BRIDGE.md).
# Start: install/robogesture_nodes/lib/robogesture_nodes/g1_bridge --ros-args --params-file config/g1_bridge.yaml
# Types, ranges and defaults: robogesture/node_params.py (G1BridgeParams); all read-only (read at start)
# except the two marked run-time.
g1_bridge:
  ros__parameters:
    backend: sim              # sim: robogesture_msgs/MotorCommand on /robot/motor_cmd. unitree: LowCmd_ on DDS
                              # rt/arm_sdk + BrainCo hands; only ever used when set here or with -p backend:=unitree
    control_rate: 0.0         # Hz; 0 = backend default (sim 200, unitree 50 as Unitree's arm_sdk examples)
    interpolation: linear     # linear | cubic (Catmull-Rom) between the 30 fps command frames
    delay: 0.0333             # s: commands are sampled at now - delay (one frame: there is always a next frame)
    command_timeout: 0.2      # s without a command -> HOLD (6 frames at 30 fps)
    return_to_rest: false     # true: after a stream stops, hold hold_duration, then ramp to rest (never
                              # before the first command; the sim profiles of config/graph.yaml turn it on).
                              # false: hold the last pose until the next command
    hold_duration: 1.0        # s holding the last pose before ramping to rest (with return_to_rest)
    ramp_duration: 2.0        # s, the shortest minimum-jerk ramp to the rest pose (longer when the distance
                              # needs it within robot.yaml's caps)
    resume_duration: 0.5      # s, the shortest blend from the held pose into a (re)starting command stream
    estop_mode: hold          # hold: freeze the pose with the normal gains (the real robot's choice: damp
                              # lets the arms fall) | damp: kp 0, kd x damp_kd_scale
    damp_kd_scale: 1.0
    estop_latch_file: ""      # "" = $ROBOGESTURE_STATE_DIR (default ~/.local/state/robogesture)/estop_latched.json
    rt_priority: 0            # SCHED_FIFO priority of every bridge thread (1-99; root or CAP_SYS_NICE), so the
                              # e-stop and the tick run at once on a loaded CPU; 0 = normal scheduling.
                              # The robot profile uses 40: below the kernel's interrupt threads (50)
    vel_scale: 1.0            # (0, 1]: fraction of robot.yaml's velocity caps the bridge's limiter allows.
                              # Run-time: `ros2 param set /g1_bridge vel_scale 0.5` acts from the next tick
    gain_scale: 1.0           # (0, 1]: PD gains sent = robot.yaml kp x this, kd x its square root. Run-time too
    max_lead: 1.0             # s: commands stamped further in the future are rejected
    gravity_ff: true          # sim backend: MotorCommand.tau = gravity torque at the target (MuJoCo qfrc_bias)
    measured_timeout: 0.5     # s: older /joint_states do not count as a measured pose
    robot_config: ""          # path of robot.yaml; "" = the project's config/robot.yaml
    diagnostics_period: 1.0   # s
    unitree:
      dds_domain: 0           # Cyclone DDS domain of the robot (Unitree default 0)
      interface: lo           # network interface for Cyclone DDS; lo = loopback only
      allow_network: false    # must be true (on the robot's own network) for any interface but loopback
      takeover_duration: 3.0  # s: arm_sdk blend weight motor_cmd[29].q ramps 0 -> 1
      release_duration: 2.0   # s: and 1 -> 0 on shutdown
      hand_speed: 1.0         # BrainCo dq (1.0 = maximum speed)
      lowstate_timeout: 0.5   # s: older rt/lowstate counts as absent (no takeover without it)
      hand_state_wait: 1.0    # s after the first rt/lowstate to wait for both BrainCo states (a hand that
                              # never reported is then never commanded)
      release_on_idle: true   # hand the arms back (weight 1 -> 0) once the stream stopped and the bridge
                              # held for hold_duration; the next command takes them over from the measured pose
