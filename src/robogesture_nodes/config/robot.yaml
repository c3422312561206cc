# RoboGesture robot description: the ONE source of truth for the Unitree G1 (29-DoF rev 1.0) upper body
# with BrainCo Revo2 hands, as modelled by this project. Read by robogesture.robot.RobotConfig (joint
# order, limits, gains, rest pose, couplings, collision settings) and by robogesture.sim.description
# (the MJCF generator). After editing: `python -m robogesture.sim.description --write` regenerates the
# committed MJCF; test/test_robot_model.py fails while the two disagree.
#
# Sources: kinematics, ranges, velocity and effort limits of the arms/waist and the hand joint table
# are from shared/robot/G1_BRAINCO_FACTS.md (Unitree g1_29dof_rev_1_0, BrainCo Revo2 descriptions).
# Gains: Unitree arm_sdk examples (arms kp 60 kd 1.5, waist 4x). Everything marked "ours" is a choice
# of this project (see docs/ROBOT_MODEL.md for why).
# Units: metres, radians, rad/s, Nm, Nm/rad, Nm s/rad, kg.

# Names on the robot-facing ROS topics (/robot/joint_cmd, /joint_states, /robot/motor_cmd, the
# URDF on /robot_description): joint name + this suffix, Unitree's G1 description names
# (left_shoulder_pitch_joint ...), so robot_state_publisher, RViz, Foxglove and stacks built on
# Unitree's URDF use the stream as is. Inputs accept either form.
ros_joint_suffix: _joint

motion:
  fps: 30          # motion frame rate (paper)
  chunk: 30        # frames per generated chunk, T (paper)
  history: 60      # frames of past motion, 2T (paper)

# ---------------------------------------------------------------------------------------------------
# Joints: the 41-D action space, in action-vector order (17 upper body, then 12 left-hand, 12 right-hand).
# lower/upper/velocity/effort: facts table (arms, waist). Right arm: Unitree convention (same axes),
# so roll (x) and yaw (z) ranges are mirrored ([a, b] -> [-b, -a]); pitch (y) ranges are the same.
# Hand joints: facts table ranges. velocity: ours, 6 rad/s for driven hand joints (about a full close
# in 0.25 s), distal joints 7 rad/s (>= 1.155 x 6), thumb tip 3 rad/s (= 0.5 x 6). effort/kp/kd of the
# hand: ours, sized to phalanges of 5-15 g (a 500 Hz MuJoCo PD loop tracks 30 fps targets closely).
# Positive hand angle = closing on BOTH hands (the right hand flips x/z joint axes instead of ranges).
# coupling: {of: J, ratio: r} means this joint follows r x J on the real hand (data pipeline, bridge);
# in the MJCF every joint is its own position-commanded DoF.
# rest: the rest pose (arms relaxed, elbows bent, fingers slightly curled; couplings respected).
joints:
  # name                       group        lower     upper    velocity effort  kp     kd    rest
  - {name: waist_yaw,           group: waist, lower: -2.618, upper: 2.618, velocity: 32, effort: 88, kp: 240, kd: 6.0, rest: 0.0}
  - {name: waist_roll,          group: waist, lower: -0.52,  upper: 0.52,  velocity: 30, effort: 35, kp: 240, kd: 6.0, rest: 0.0}
  - {name: waist_pitch,         group: waist, lower: -0.52,  upper: 0.52,  velocity: 30, effort: 35, kp: 240, kd: 6.0, rest: 0.0}

  - {name: left_shoulder_pitch, group: left_arm, lower: -3.0892, upper: 2.6704, velocity: 37, effort: 25, kp: 60, kd: 1.5, rest: 0.2}
  - {name: left_shoulder_roll,  group: left_arm, lower: -1.5882, upper: 2.2515, velocity: 37, effort: 25, kp: 60, kd: 1.5, rest: 0.2}
  - {name: left_shoulder_yaw,   group: left_arm, lower: -2.618,  upper: 2.618,  velocity: 37, effort: 25, kp: 60, kd: 1.5, rest: 0.0}
  - {name: left_elbow,          group: left_arm, lower: -1.0472, upper: 2.0944, velocity: 37, effort: 25, kp: 60, kd: 1.5, rest: 0.95}
  - {name: left_wrist_roll,     group: left_arm, lower: -1.97222, upper: 1.97222, velocity: 37, effort: 25, kp: 60, kd: 1.5, rest: 0.0}
  - {name: left_wrist_pitch,    group: left_arm, lower: -1.61443, upper: 1.61443, velocity: 22, effort: 5, kp: 60, kd: 1.5, rest: 0.0}
  - {name: left_wrist_yaw,      group: left_arm, lower: -1.61443, upper: 1.61443, velocity: 22, effort: 5, kp: 60, kd: 1.5, rest: 0.0}

  - {name: right_shoulder_pitch, group: right_arm, lower: -3.0892, upper: 2.6704, velocity: 37, effort: 25, kp: 60, kd: 1.5, rest: 0.2}
  - {name: right_shoulder_roll,  group: right_arm, lower: -2.2515, upper: 1.5882, velocity: 37, effort: 25, kp: 60, kd: 1.5, rest: -0.2}
  - {name: right_shoulder_yaw,   group: right_arm, lower: -2.618,  upper: 2.618,  velocity: 37, effort: 25, kp: 60, kd: 1.5, rest: 0.0}
  - {name: right_elbow,          group: right_arm, lower: -1.0472, upper: 2.0944, velocity: 37, effort: 25, kp: 60, kd: 1.5, rest: 0.95}
  - {name: right_wrist_roll,     group: right_arm, lower: -1.97222, upper: 1.97222, velocity: 37, effort: 25, kp: 60, kd: 1.5, rest: 0.0}
  - {name: right_wrist_pitch,    group: right_arm, lower: -1.61443, upper: 1.61443, velocity: 22, effort: 5, kp: 60, kd: 1.5, rest: 0.0}
  - {name: right_wrist_yaw,      group: right_arm, lower: -1.61443, upper: 1.61443, velocity: 22, effort: 5, kp: 60, kd: 1.5, rest: 0.0}

  - {name: left_thumb_metacarpal, group: left_hand, lower: 0.0, upper: 1.5184, velocity: 6, effort: 1.0, kp: 2.0, kd: 0.04, rest: 0.35}
  - {name: left_thumb_proximal,   group: left_hand, lower: 0.0, upper: 1.0472, velocity: 6, effort: 1.0, kp: 2.0, kd: 0.04, rest: 0.15}
  - {name: left_thumb_distal,     group: left_hand, lower: 0.0, upper: 1.0472, velocity: 6, effort: 0.6, kp: 2.0, kd: 0.04, rest: 0.15, coupling: {of: left_thumb_proximal, ratio: 1.0}}
  - {name: left_thumb_tip,        group: left_hand, lower: 0.0, upper: 0.5236, velocity: 3, effort: 0.3, kp: 2.0, kd: 0.04, rest: 0.075, coupling: {of: left_thumb_proximal, ratio: 0.5}}
  - {name: left_index_proximal,   group: left_hand, lower: 0.0, upper: 1.4661, velocity: 6, effort: 1.0, kp: 2.0, kd: 0.04, rest: 0.3}
  - {name: left_index_distal,     group: left_hand, lower: 0.0, upper: 1.693,  velocity: 7, effort: 0.6, kp: 2.0, kd: 0.04, rest: 0.3465, coupling: {of: left_index_proximal, ratio: 1.155}}
  - {name: left_middle_proximal,  group: left_hand, lower: 0.0, upper: 1.4661, velocity: 6, effort: 1.0, kp: 2.0, kd: 0.04, rest: 0.3}
  - {name: left_middle_distal,    group: left_hand, lower: 0.0, upper: 1.693,  velocity: 7, effort: 0.6, kp: 2.0, kd: 0.04, rest: 0.3465, coupling: {of: left_middle_proximal, ratio: 1.155}}
  - {name: left_ring_proximal,    group: left_hand, lower: 0.0, upper: 1.4661, velocity: 6, effort: 1.0, kp: 2.0, kd: 0.04, rest: 0.3}
  - {name: left_ring_distal,      group: left_hand, lower: 0.0, upper: 1.693,  velocity: 7, effort: 0.6, kp: 2.0, kd: 0.04, rest: 0.3465, coupling: {of: left_ring_proximal, ratio: 1.155}}
  - {name: left_pinky_proximal,   group: left_hand, lower: 0.0, upper: 1.4661, velocity: 6, effort: 1.0, kp: 2.0, kd: 0.04, rest: 0.3}
  - {name: left_pinky_distal,     group: left_hand, lower: 0.0, upper: 1.693,  velocity: 7, effort: 0.6, kp: 2.0, kd: 0.04, rest: 0.3465, coupling: {of: left_pinky_proximal, ratio: 1.155}}

  - {name: right_thumb_metacarpal, group: right_hand, lower: 0.0, upper: 1.5184, velocity: 6, effort: 1.0, kp: 2.0, kd: 0.04, rest: 0.35}
  - {name: right_thumb_proximal,   group: right_hand, lower: 0.0, upper: 1.0472, velocity: 6, effort: 1.0, kp: 2.0, kd: 0.04, rest: 0.15}
  - {name: right_thumb_distal,     group: right_hand, lower: 0.0, upper: 1.0472, velocity: 6, effort: 0.6, kp: 2.0, kd: 0.04, rest: 0.15, coupling: {of: right_thumb_proximal, ratio: 1.0}}
  - {name: right_thumb_tip,        group: right_hand, lower: 0.0, upper: 0.5236, velocity: 3, effort: 0.3, kp: 2.0, kd: 0.04, rest: 0.075, coupling: {of: right_thumb_proximal, ratio: 0.5}}
  - {name: right_index_proximal,   group: right_hand, lower: 0.0, upper: 1.4661, velocity: 6, effort: 1.0, kp: 2.0, kd: 0.04, rest: 0.3}
  - {name: right_index_distal,     group: right_hand, lower: 0.0, upper: 1.693,  velocity: 7, effort: 0.6, kp: 2.0, kd: 0.04, rest: 0.3465, coupling: {of: right_index_proximal, ratio: 1.155}}
  - {name: right_middle_proximal,  group: right_hand, lower: 0.0, upper: 1.4661, velocity: 6, effort: 1.0, kp: 2.0, kd: 0.04, rest: 0.3}
  - {name: right_middle_distal,    group: right_hand, lower: 0.0, upper: 1.693,  velocity: 7, effort: 0.6, kp: 2.0, kd: 0.04, rest: 0.3465, coupling: {of: right_middle_proximal, ratio: 1.155}}
  - {name: right_ring_proximal,    group: right_hand, lower: 0.0, upper: 1.4661, velocity: 6, effort: 1.0, kp: 2.0, kd: 0.04, rest: 0.3}
  - {name: right_ring_distal,      group: right_hand, lower: 0.0, upper: 1.693,  velocity: 7, effort: 0.6, kp: 2.0, kd: 0.04, rest: 0.3465, coupling: {of: right_ring_proximal, ratio: 1.155}}
  - {name: right_pinky_proximal,   group: right_hand, lower: 0.0, upper: 1.4661, velocity: 6, effort: 1.0, kp: 2.0, kd: 0.04, rest: 0.3}
  - {name: right_pinky_distal,     group: right_hand, lower: 0.0, upper: 1.693,  velocity: 7, effort: 0.6, kp: 2.0, kd: 0.04, rest: 0.3465, coupling: {of: right_pinky_proximal, ratio: 1.155}}

# ---------------------------------------------------------------------------------------------------
# Gesture caps (ours): the fastest the robot is ever commanded to move, per kind of joint, below the
# motors' own limits above (which are what the hardware survives, not what a person next to a talking
# robot should see). Enforced by g1_bridge's limiter on every command it sends (the last word, with
# any publisher on /robot/joint_cmd) and used by the MPC filter (velocity bound per frame, acceleration
# bound on its change); every blend and ramp of the bridge lasts long enough to stay within them
# (min-jerk: peak velocity 1.875 d/T, peak acceleration 5.77 d/T^2 for a distance d in time T).
# velocity rad/s, acceleration rad/s^2. The effective velocity cap of a joint is min(cap, velocity).
caps:
  # the torso carries the arms and head: co-speech sway only (a 0.3 rad lean takes >= 0.6 s)
  waist: {velocity: 1.0, acceleration: 8.0}
  # co-speech strokes peak near 2-5 rad/s at the shoulder and elbow; faster reads as a strike.
  # 60 rad/s^2 still lets a 0.5 rad stroke finish in 0.22 s (min-jerk). The synthetic corpus' arm
  # motion exceeds 5 rad/s on 0.5 % of its frames (p99 4.3 rad/s): those peaks are flattened
  arm: {velocity: 5.0, acceleration: 60.0}
  # a full finger close (1.5 rad) in >= 0.56 s: a hand shape, not a grasp reflex
  hand: {velocity: 5.0, acceleration: 80.0}

# ---------------------------------------------------------------------------------------------------
# Self-collision model (robogesture.collision.CollisionModel; used by the MPC filter and the Col metric).
collision:
  dist_th: 0.005          # ours: the filter keeps every checked pair at least 5 mm apart
  margin: 0.05            # ours: distmax for mj_geomDistance; pairs farther apart report `margin`
  contact_threshold: -0.01  # paper (Col metric): a pair with distance < -0.01 m counts as a collision
  # Geoms are tagged by `part` in the description below: finger (thumb and finger phalanges),
  # hand (palm and wrist links), body (everything else). Pair groups (paper's three groups):
  #   FINGER_FINGER: finger vs finger (same hand or across hands)
  #   FINGER_HAND:   finger vs hand (palm / wrist) of either hand
  #   OTHER:         all remaining pairs (arms vs torso/head/pelvis, hand vs torso, left vs right arm ...)
  # Excluded: same-body pairs, parent-child pairs, pairs closer than dist_th at the rest pose, the pairs
  # below, and pairs of two non-thumb fingers of the same hand (they flex in parallel planes whose
  # spacing exceeds the phalanx radii, so they can never come closer than at rest).
  exclude:
    # facts: adducting the shoulder puts the shoulder_roll housing into the torso by design
    - [left_shoulder_roll_housing, torso_chest]
    - [right_shoulder_roll_housing, torso_chest]

# ---------------------------------------------------------------------------------------------------
# Kinematic tree and primitives for the MJCF generator (robogesture.sim.description). Bodies named
# left_* are mirrored into right_*: positions y -> -y, quaternions (w, x, y, z) -> (w, -x, y, -z),
# geom fromto/pos mirrored likewise. Arm joint axes are kept (Unitree convention; ranges mirrored in
# the joint table); hand joint axes (a_x, a_y, a_z) -> (-a_x, a_y, -a_z) so positive still closes.
# right_pos overrides a mirrored position where the Unitree model is not exactly symmetric.
# Geoms: type box|capsule|cylinder|sphere; size as in MJCF (half sizes / radius, half-length);
# part finger|hand|body (collision tagging), or visual (render only, never checked); mat: material.
# mass: body mass in kg (ours, approximate link masses), spread over its collision geoms by volume.
description:
  timestep: 0.002         # 500 Hz physics
  # ours: passive joint damping (Nm s/rad) and armature (reflected rotor inertia, kg m^2) per joint
  # kind, chosen so the sim's explicit 500 Hz PD loop with the gains above is stable and well damped
  joint_dynamics:
    waist: {damping: 0.5, armature: 0.05}
    arm: {damping: 0.1, armature: 0.01}
    hand: {damping: 0.005, armature: 0.0002}
  bodies:
    - name: pelvis
      parent: world
      pos: [0, 0, 0.793]
      geoms:
        - {name: pelvis, type: box, size: [0.065, 0.11, 0.055], pos: [0, 0, -0.02], part: body, mat: white}
        # lower body for the picture only (the robot's own controller holds it; never checked)
        - {name: left_leg, type: capsule, size: [0.055], fromto: [0, 0.07, -0.09, 0.0, 0.085, -0.72], part: visual, mat: grey}
        - {name: right_leg, type: capsule, size: [0.055], fromto: [0, -0.07, -0.09, 0.0, -0.085, -0.72], part: visual, mat: grey}
        - {name: left_foot, type: box, size: [0.11, 0.045, 0.025], pos: [0.035, 0.09, -0.768], part: visual, mat: dark}
        - {name: right_foot, type: box, size: [0.11, 0.045, 0.025], pos: [0.035, -0.09, -0.768], part: visual, mat: dark}
    - name: waist_yaw_link
      parent: pelvis
      joint: waist_yaw
      pos: [0, 0, 0]
      axis: [0, 0, 1]
      mass: 0.4
      geoms:
        - {name: waist, type: cylinder, size: [0.06, 0.025], pos: [0, 0, 0.03], part: visual, mat: dark}
    - name: waist_roll_link
      parent: waist_yaw_link
      joint: waist_roll
      pos: [-0.0039635, 0, 0.044]
      axis: [1, 0, 0]
      mass: 0.2
    - name: torso_link
      parent: waist_roll_link
      joint: waist_pitch
      pos: [0, 0, 0]
      axis: [0, 1, 0]
      mass: 7.8
      geoms:
        # torso hull about 0.16 x 0.22 x 0.33 m (facts) as chest + abdomen; the chest is 0.19 m wide
        # so the hanging upper arms clear it (the 0.22 m hull includes the shoulder housings)
        - {name: torso_chest, type: box, size: [0.075, 0.095, 0.095], pos: [0, 0, 0.225], part: body, mat: white}
        - {name: torso_abdomen, type: box, size: [0.062, 0.08, 0.075], pos: [0, 0, 0.06], part: body, mat: grey}
        - {name: head, type: sphere, size: [0.068], pos: [0.01, 0, 0.435], part: body, mat: white}
        - {name: neck, type: cylinder, size: [0.032, 0.035], pos: [0, 0, 0.345], part: visual, mat: dark}
        - {name: face, type: box, size: [0.012, 0.048, 0.026], pos: [0.066, 0, 0.44], part: visual, mat: visor}
        - {name: chest_plate, type: box, size: [0.004, 0.05, 0.03], pos: [0.075, 0, 0.26], part: visual, mat: dark}
    - name: left_shoulder_pitch_link
      parent: torso_link
      joint: left_shoulder_pitch
      pos: [0.0039563, 0.10022, 0.24778]
      right_pos: [0.0039563, -0.10021, 0.24778]
      quat: [0.990264, 0.139201, 1.4e-5, -9.9e-5]
      axis: [0, 1, 0]
      mass: 0.72
      geoms:
        # facts: cylinder r 0.03, half-height 0.025 (on the pitch axis, along local y)
        - {name: left_shoulder_pitch_housing, type: cylinder, size: [0.03, 0.025], pos: [0, 0.02, 0], quat: [0.707107, -0.707107, 0, 0], part: body, mat: dark}
    - name: left_shoulder_roll_link
      parent: left_shoulder_pitch_link
      joint: left_shoulder_roll
      pos: [0, 0.038, -0.013831]
      quat: [0.990268, -0.139172, 0, 0]
      axis: [1, 0, 0]
      mass: 0.64
      geoms:
        # facts: cylinder r 0.03, half-height 0.015 (on the roll axis, along local x)
        - {name: left_shoulder_roll_housing, type: cylinder, size: [0.03, 0.015], pos: [0, 0, 0], quat: [0.707107, 0, 0.707107, 0], part: body, mat: dark}
        - {name: left_upper_arm, type: capsule, size: [0.034], fromto: [0, 0.004, -0.035, 0, 0.00624, -0.1032], part: body, mat: white}
    - name: left_shoulder_yaw_link
      parent: left_shoulder_roll_link
      joint: left_shoulder_yaw
      pos: [0, 0.00624, -0.1032]
      axis: [0, 0, 1]
      mass: 0.73
      geoms:
        - {name: left_upper_arm_lower, type: capsule, size: [0.033], fromto: [0, 0, 0, 0.015783, 0, -0.080518], part: body, mat: white}
    - name: left_elbow_link
      parent: left_shoulder_yaw_link
      joint: left_elbow
      pos: [0.015783, 0, -0.080518]
      axis: [0, 1, 0]
      mass: 0.6
      geoms:
        - {name: left_forearm, type: capsule, size: [0.03], fromto: [0, 0, 0, 0.1, 0.00188791, -0.01], part: body, mat: white}
        - {name: left_elbow_cap, type: cylinder, size: [0.036, 0.028], quat: [0.707107, -0.707107, 0, 0], part: visual, mat: dark}
    - name: left_wrist_roll_link
      parent: left_elbow_link
      joint: left_wrist_roll
      pos: [0.100, 0.00188791, -0.010]
      axis: [1, 0, 0]
      mass: 0.085
      geoms:
        - {name: left_wrist_roll, type: capsule, size: [0.027], fromto: [0, 0, 0, 0.038, 0, 0], part: hand, mat: grey}
    - name: left_wrist_pitch_link
      parent: left_wrist_roll_link
      joint: left_wrist_pitch
      pos: [0.038, 0, 0]
      axis: [0, 1, 0]
      mass: 0.48
      geoms:
        - {name: left_wrist_pitch, type: capsule, size: [0.026], fromto: [0, 0, 0, 0.046, 0, 0], part: hand, mat: dark}
    - name: left_wrist_yaw_link
      parent: left_wrist_pitch_link
      joint: left_wrist_yaw
      pos: [0.046, 0, 0]
      axis: [0, 0, 1]
      mass: 0.25
      geoms:
        - {name: left_wrist_yaw, type: capsule, size: [0.025], fromto: [0, 0, 0, 0.045, 0, 0], part: hand, mat: grey}
    # BrainCo Revo2 hand: base on wrist_yaw_link at (0.0591, 0, 0), identity orientation (facts).
    # Hand frame (left): x toward the knuckles, z toward the index/thumb side, palm facing -y.
    - name: left_hand_base
      parent: left_wrist_yaw_link
      pos: [0.0591, 0, 0]
      mass: 0.35
      geoms:
        - {name: left_palm, type: box, size: [0.066, 0.0145, 0.039], pos: [0.068, 0.0015, 0], part: hand, mat: hand}
      sites:
        - {name: left_palm_center, pos: [0.08, -0.014, 0]}
    # Thumb (ours: orientation). The metacarpal frame equals the finger frame below (local z = hand +x,
    # local y = hand -z), so its joint axis z (facts) runs along the hand's long axis: positive rotation
    # swings the thumb from the index side of the palm plane to in front of the palm (opposition).
    # The proximal frame is turned so the thumb points 40 deg above the hand x axis at zero (its local y
    # = phalanx direction, as the table's offsets (0, 0.052, 0) need) and flexes about local x toward
    # the fingers' side. Tip: a 14 mm nail segment (ours) after the facts' tip joint position.
    - name: left_thumb_metacarpal_link
      parent: left_hand_base
      joint: left_thumb_metacarpal
      pos: [0.0869, -0.0045, 0.019]
      quat: [0.5, -0.5, 0.5, -0.5]
      axis: [0, 0, 1]
      mass: 0.02
      geoms:
        - {name: left_thumb_metacarpal, type: capsule, size: [0.011], fromto: [0, 0, 0, 0, -0.0142, 0], part: finger, mat: hand}
    - name: left_thumb_proximal_link
      parent: left_thumb_metacarpal_link
      joint: left_thumb_proximal
      pos: [0, -0.0142, 0]
      quat: [0, 0, 0.422618, 0.906308]
      axis: [1, 0, 0]
      mass: 0.015
      geoms:
        - {name: left_thumb_proximal, type: capsule, size: [0.0085], fromto: [0, 0, 0, 0, 0.052, 0], part: finger, mat: hand}
    - name: left_thumb_distal_link
      parent: left_thumb_proximal_link
      joint: left_thumb_distal
      pos: [0, 0.052, 0]
      axis: [1, 0, 0]
      mass: 0.01
      geoms:
        - {name: left_thumb_distal, type: capsule, size: [0.008], fromto: [0, 0, 0, 0, 0.0265, -0.0018], part: finger, mat: hand}
    - name: left_thumb_tip_link
      parent: left_thumb_distal_link
      joint: left_thumb_tip
      pos: [0, 0.0265, -0.0018]
      axis: [1, 0, 0]      # facts: -x with zero range; ours: a real range, +x so positive closes
      mass: 0.005
      geoms:
        - {name: left_thumb_tip, type: capsule, size: [0.007], fromto: [0, 0, 0, 0, 0.007, 0], part: finger, mat: tip}
      sites:
        - {name: left_thumb_fingertip, pos: [0, 0.014, 0]}
    # Fingers (ours: orientation). Each proximal body is turned (quat 0.5,-0.5,0.5,-0.5) so its local z
    # (the phalanx direction; the table's distal/tip offsets are (0, 0, L)) points along the hand's +x
    # and its joint axis y is the hand's -z: positive flexion curls toward the palm (-y). Joint
    # positions are the facts' literally; phalanx capsules r 7 mm, ending at the fingertip site.
    - name: left_index_proximal_link
      parent: left_hand_base
      joint: left_index_proximal
      pos: [0.14, 0.0021, 0.0296]
      quat: [0.5, -0.5, 0.5, -0.5]
      axis: [0, 1, 0]
      mass: 0.012
      geoms:
        - {name: left_index_proximal, type: capsule, size: [0.007], fromto: [0, 0, 0, 0, 0, 0.032], part: finger, mat: hand}
    - name: left_index_distal_link
      parent: left_index_proximal_link
      joint: left_index_distal
      pos: [0, 0, 0.032]
      axis: [0, 1, 0]
      mass: 0.008
      geoms:
        - {name: left_index_distal, type: capsule, size: [0.007], fromto: [0, 0, 0, 0, 0, 0.0304], part: finger, mat: tip}
      sites:
        - {name: left_index_fingertip, pos: [0, 0, 0.0374]}
    - name: left_middle_proximal_link
      parent: left_hand_base
      joint: left_middle_proximal
      pos: [0.1441, 0.0046, 0.0101]
      quat: [0.5, -0.5, 0.5, -0.5]
      axis: [0, 1, 0]
      mass: 0.013
      geoms:
        - {name: left_middle_proximal, type: capsule, size: [0.007], fromto: [0, 0, 0, 0, 0, 0.037], part: finger, mat: hand}
    - name: left_middle_distal_link
      parent: left_middle_proximal_link
      joint: left_middle_distal
      pos: [0, 0, 0.037]
      axis: [0, 1, 0]
      mass: 0.009
      geoms:
        - {name: left_middle_distal, type: capsule, size: [0.007], fromto: [0, 0, 0, 0, 0, 0.0353], part: finger, mat: tip}
      sites:
        - {name: left_middle_fingertip, pos: [0, 0, 0.0423]}
    - name: left_ring_proximal_link
      parent: left_hand_base
      joint: left_ring_proximal
      pos: [0.1431, 0.0047, -0.01]
      quat: [0.5, -0.5, 0.5, -0.5]
      axis: [0, 1, 0]
      mass: 0.012
      geoms:
        - {name: left_ring_proximal, type: capsule, size: [0.007], fromto: [0, 0, 0, 0, 0, 0.035], part: finger, mat: hand}
    - name: left_ring_distal_link
      parent: left_ring_proximal_link
      joint: left_ring_distal
      pos: [0, 0, 0.035]
      axis: [0, 1, 0]
      mass: 0.008
      geoms:
        - {name: left_ring_distal, type: capsule, size: [0.007], fromto: [0, 0, 0, 0, 0, 0.0343], part: finger, mat: tip}
      sites:
        - {name: left_ring_fingertip, pos: [0, 0, 0.0413]}
    - name: left_pinky_proximal_link
      parent: left_hand_base
      joint: left_pinky_proximal
      pos: [0.1378, 0.0024, -0.0294]
      quat: [0.5, -0.5, 0.5, -0.5]
      axis: [0, 1, 0]
      mass: 0.01
      geoms:
        - {name: left_pinky_proximal, type: capsule, size: [0.007], fromto: [0, 0, 0, 0, 0, 0.029], part: finger, mat: hand}
    - name: left_pinky_distal_link
      parent: left_pinky_proximal_link
      joint: left_pinky_distal
      pos: [0, 0, 0.029]
      axis: [0, 1, 0]
      mass: 0.007
      geoms:
        - {name: left_pinky_distal, type: capsule, size: [0.007], fromto: [0, 0, 0, 0, 0, 0.0275], part: finger, mat: tip}
      sites:
        - {name: left_pinky_fingertip, pos: [0, 0, 0.0345]}
