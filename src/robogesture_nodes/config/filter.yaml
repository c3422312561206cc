# MPC collision-avoidance safety filter (robogesture.safety.SafetyFilter), read by
# robogesture.safety.config.load_filter_config(). Used by the data pipeline (cleaning), the mpc_filter
# node (online) and the evaluation. Joint limits, velocity limits, fps and the collision pair set come
# from robot.yaml; this file holds only the filter's own settings. Units: m, rad, s.
#
# Per frame the filter solves one convex QP in dq (41) plus one slack per collision row:
#   min  sum_i W1_i dq_i^2 + W2_i (q0_i + dq_i - qref_i)^2 + W3_i (q0_i + dq_i - qprev_i)^2
#        + slack.linear * sum(s) + slack.quadratic * sum(s^2)
#   s.t. dist_k(q0) + J_k dq + s_k >= dist_th      (active pairs, linearised MuJoCo distances)
#        max(lower - q0, -vmax dt) <= dq <= min(upper - q0, vmax dt),   s >= 0

# Cost weights (paper: W1 velocity, W2 tracking, W3 smoothing), per joint group; `default` applies to
# every group not listed (groups: waist, left_arm, right_arm, left_hand, right_hand).
# ours: tracking dominates so a collision-free reference passes with a lag of about
# (W1 + W3) / W2 x the per-frame step; the waist tracks harder, so arms and fingers give way first.
weights:
  velocity: {default: 0.005}
  tracking: {default: 1.0, waist: 4.0}
  smoothing: {default: 0.005}

# q_prev in the smoothing term. "extrapolated" (ours): the constant-velocity continuation of the
# filtered motion, 2 q0 - q_{-1}, so W3 penalises acceleration. "previous": the last filtered frame
# itself (= q0, so W3 then acts like W1).
smoothing_target: extrapolated

dist_th: 0.005            # m: keep every checked pair this far apart (robot.yaml collision.dist_th)
activation_margin: 0.04   # m: candidate pairs (<= robot.yaml collision.margin)
row_buffer: 0.01          # m: a candidate gets a row if it is, or after the unconstrained step would
                          #    be (linearised), closer than dist_th + row_buffer
# Collision rows: one fixed-structure QP per tier; a frame uses the smallest tier that holds its
# rows (the factorisation cost grows with the rows, used or not). More rows than the last tier: the
# closest are kept (reported as rows_truncated).
row_tiers: [12, 24, 48]

# Soft constraints: one slack per collision row, always in the problem (fixed structure) but pinned
# to 0 unless the hard QP fails (infeasible, e.g. a start in collision, or unsolved); then the QP is
# solved once more with the slacks free. The linear weight is an exact penalty (far above the
# constraints' multipliers): the slack only takes what no feasible step can provide.
slack:
  linear: 100.0      # per unit of normalised row (rows are scaled to unit gradient norm: ~ rad)
  quadratic: 100.0   # larger quadratic weights slow OSQP's convergence down a lot

# After the QP: re-linearise at the candidate and re-solve while its closest pair is below
# `below` (linearisation error on large steps), at most `max_iterations` extra solves.
corrective:
  below: 0.002
  max_iterations: 2

# A candidate frame is accepted when its closest pair is >= accept_min_distance, or no closer than at
# the current frame (climbing out of a start in collision). Otherwise the step is shortened by the
# line_search fractions, and if none is accepted the filter holds the last safe frame.
accept_min_distance: 0.0
line_search: [0.5, 0.25]

# Fallback policy
fallback:
  nonfinite_reference: previous   # NaN/Inf joints of q_ref: "previous" (track the last output) | "hold"
  retry_cold: true                # the soft retry starts cold (no warm start from the failed solve)

velocity_scale: 1.0       # scales robot.yaml velocity limits (per-frame bound vmax / fps)
# true: the per-frame bound is min(velocity_scale x limit, robot.yaml caps velocity) / fps. The
# mpc_filter node turns it on (config/mpc_filter.yaml: the stream that goes to the robot); the data
# pipeline and the evaluation keep the motors' limits (the corpus is the motion as generated). The
# acceleration caps are the bridge's: a one-frame QP has no horizon to brake within them.
velocity_caps: false

# OSQP settings (osqp 1.x names). adaptive_rho_interval is fixed (not 0 = timing-based) and there is
# no time limit, so results are deterministic: streaming and batch runs agree bit for bit.
solver:
  eps_abs: 1.0e-3
  eps_rel: 1.0e-3
  max_iter: 200
  rho: 1.0
  adaptive_rho: true
  adaptive_rho_interval: 25
  check_termination: 5
  polishing: false
  scaling: 10
  warm_starting: true
