# generator node parameters (robogesture_nodes/generator_node.py; docs/GRAPH.md, docs/MODELS.md).
# Start: install/robogesture_nodes/lib/robogesture_nodes/generator --ros-args --params-file config/generator.yaml
# Inference defaults (steps, guidance, noise, blending, seed) come from the checkpoint's config.json
# (config/model.yaml's `inference:` at training time); the values below override them when set.
# Types, ranges and defaults: robogesture/node_params.py (GeneratorParams); all read-only (read at
# start) except the four marked run-time.
generator:
  ros__parameters:
    checkpoint: models/generator  # checkpoint directory (config.json + model.safetensors); relative paths
                              # are taken from the project root. Use the generator exported together
                              # with the aligner the aligner node runs (its aligner_sha256 is on /diagnostics)
    steps: 0                  # ODE steps per chunk; 0 = the checkpoint's (default 4)
    guidance: ""              # none | history | history_audio; "" = the checkpoint's (default history). Run-time:
                              # `ros2 param set /generator guidance none` acts from the next chunk
    history_scale: -1.0       # v = v_nohist + s (v_full - v_nohist); < 0 = the checkpoint's (default 0.8). Run-time
    audio_scale: -1.0         # history_audio guidance scale; < 0 = the checkpoint's. Run-time
    noise_scale: 0.0          # std of the initial noise; 0 = the checkpoint's (default 1.0)
    blend_frames: -1          # first frames of a chunk cross-faded from the previous one; < 0 = the checkpoint's
    template_blend: -1.0      # [0, 1]: the hands follow a running gesture template by this share of its blend
                              # weight (0 = the network alone); < 0 = the checkpoint's (shipped 1.0; docs/MODELS.md)
    seed: -1                  # noise seed (chunk k of utterance u draws from seed, u, k); < 0 = the checkpoint's
    noise: utterance_id       # u per utterance: utterance_id (a hash of the id: every utterance its own noise,
                              # reproducible offline) | counter | entropy (fresh from the OS) | fixed (u = 0: v1)
    threads: 0                # inference threads; 0 = 1 or 2, whichever is faster here (measured at start; /diagnostics threads_choice)
    runtime: ""               # onnx | torch; "" = config/model.yaml's inference.runtime (onnx: reports/benchmarks.md)
    reset_pose: rest          # history at a new utterance: rest (the checkpoint's initial history: rest
                              # pose, or its null history) | last (the last produced pose, held)
    style_topic: /dialogue/style  # the responder's per-reply gesture style (amplitude scales the upper
                              # body about rest for that reply's speech); "" = off
    amplitude: 1.0            # [0, 3]: the upper body's motion about rest x this, on top of the style's
                              # (0 = no upper-body gestures). Run-time: `ros2 param set /generator amplitude 0.5`
    robot_config: ""          # robot.yaml (joint order, fps); "" = the project's config/robot.yaml
    diagnostics_period: 1.0   # s
    playout_delay: 3.0        # s; keep equal to mpc_filter's: a chunk's deadline = its audio start + this - deadline_margin
    deadline_margin: 0.25     # s the filter and transport need before a chunk's first frame is due
    degrade: steps,passes     # deadline in danger: fewer ODE steps, then one guidance pass | passes,steps | off
    degrade_steps: 2          # ODE steps of the degraded levels
