# sim node parameters (robogesture_sim/sim_node.py; docs/BRIDGE.md).
# Start: install/robogesture_sim/lib/robogesture_sim/sim --ros-args --params-file config/sim.yaml
sim:
  ros__parameters:
    timestep: 0.002          # s: physics at 500 Hz (at most 0.002)
    publish_every: 2         # physics steps per /joint_states message: 2 x 2 ms = 250 Hz
    max_catchup: 0.05        # s of physics one timer callback may run to catch up with the ROS clock
    contact_rate: 30.0       # Hz of self-contact checks (robogesture.collision, depth < -0.01 m); 0 = off
    video_path: ""           # non-empty: record the run and write this mp4 on shutdown
    video_fps: 30.0
    video_size: 640x480
    video_camera: front34    # front34 | front | side | hands
    robot_config: ""         # path of robot.yaml; "" = the project's config/robot.yaml
    diagnostics_period: 1.0  # s
