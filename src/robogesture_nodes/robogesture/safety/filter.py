"""The MPC collision-avoidance safety filter (paper, supplementary "MPC-based collision filter").

One convex QP per frame in ``dq = q - q0`` (``q0`` = the last filtered frame):

    min  W1 ||dq||^2 + W2 ||q0 + dq - q_ref||^2 + W3 ||q0 + dq - q_prev||^2      (per-joint weights)
    s.t. dist_k(q0) + J_k dq >= dist_th      for the active pairs (linearised MuJoCo distances)
         joint limits and |dq| <= vmax / fps

solved with OSQP (fixed sparsity, warm-started; see :mod:`robogesture.safety.qp`). Rows are the pairs
that are, or after the unconstrained step would be, near contact. When no row binds at the box-only
optimum (closed form: the cost is diagonal), that optimum is the exact solution and OSQP is skipped.
If OSQP cannot solve the hard QP (infeasible: no step within the velocity bounds reaches dist_th,
e.g. a start in collision), it is solved once more with slacks on the distance rows (exact penalty,
same fixed structure): the filter then climbs out as fast as the velocity limits allow. After the
solve the candidate frame is checked with the full pair set:
if its closest pair is still below ``corrective.below`` the QP is re-linearised there and solved
again; a candidate that would end closer than ``accept_min_distance`` (and closer than the current
frame) is shortened by a line search, else the filter holds the last safe frame. NaN/Inf never leave
the filter: non-finite reference joints track the last output instead, and unsolved QPs fall back.

Streaming: ``reset(q0)``, then ``step(q_ref) -> q_safe`` per frame (``last_report`` has the
:class:`FilterReport`), or ``filter_chunk(Q)`` for several frames at once. Batch:
``filter_trajectory(Q_ref, q0)`` runs exactly the same ``step`` code, so both give identical frames.
OSQP is deterministic here (fixed rho-adaptation interval, no time limit) and ``reset`` sets its
solvers up afresh.
"""

from __future__ import annotations

import time
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from robogesture.collision import CollisionModel
from robogesture.robot import RobotConfig
from robogesture.safety.config import FilterConfig
from robogesture.safety.linearization import CollisionLinearizer, Linearization
from robogesture.safety.qp import CollisionQP, QPSolution
from robogesture.timing import summarize_ms

SLACK_TOL = 1e-6  # slack above this means the hard constraints were infeasible this frame
_ROW_TOL = 1e-6  # (rows have unit norm: ~ rad) the box-only optimum may miss a row by this much
_MIN_GRADIENT = 1e-6  # m/rad: pairs with a smaller gradient cannot be moved at first order: no row

# fallback / event tags used in FilterReport.fallbacks
NONFINITE_REF = "nonfinite_ref"
ROWS_TRUNCATED = "rows_truncated"
SOFT = "soft_constraints"
CORRECTIVE = "corrective"
LINE_SEARCH = "line_search"
RETRY_SOFT = "retry_soft"
RETRY_COLD = "retry_cold"
HOLD = "hold"
UNCONSTRAINED = "unconstrained optimum"  # solver_status when no row binds (no OSQP call needed)
# the tags that mean the filter could not simply solve the QP (the others are routine refinements)
FALLBACK_TAGS = frozenset({NONFINITE_REF, SOFT, RETRY_SOFT, RETRY_COLD, HOLD})


@dataclass(frozen=True)
class FilterReport:
    """What one ``step`` did.

    ``status``: ``ok`` (hard constraints met), ``soft`` (slack used: no feasible step existed) or
    ``hold`` (the last safe frame was repeated).
    """

    frame: int
    status: str
    solver_status: str
    qp_solves: int
    iterations: int
    active_pairs: int
    min_dist_before: float
    min_dist_after: float
    closest_pair: str
    slack_max: float
    fallbacks: tuple[str, ...]
    nonfinite_joints: int
    step_ms: float


@dataclass
class TrajectoryReport:
    """Summary of a batch run plus the per-frame reports."""

    frames: list[FilterReport] = field(default_factory=list)
    contact_threshold: float = -0.01

    @property
    def n_frames(self) -> int:
        return len(self.frames)

    @property
    def fallback_counts(self) -> dict[str, int]:
        return dict(Counter(tag for r in self.frames for tag in r.fallbacks))

    @property
    def status_counts(self) -> dict[str, int]:
        return dict(Counter(r.status for r in self.frames))

    @property
    def min_dist_after(self) -> np.ndarray:
        return np.array([r.min_dist_after for r in self.frames])

    @property
    def collision_frames_after(self) -> int:
        """Output frames whose closest pair is below the Col metric's threshold."""
        return int(np.sum(self.min_dist_after < self.contact_threshold))

    def summary(self) -> dict:
        return {
            "frames": self.n_frames,
            "status": self.status_counts,
            "fallbacks": self.fallback_counts,
            "collision_frames_after": self.collision_frames_after,
            "min_dist_after": float(self.min_dist_after.min()) if self.frames else float("nan"),
            "mean_active_pairs": float(np.mean([r.active_pairs for r in self.frames])) if self.frames else 0.0,
            "step_ms": summarize_ms(r.step_ms for r in self.frames),
        }


class SafetyFilter:
    """Per-frame OSQP collision-avoidance filter on the 41-D action vector.

    Parameters
    ----------
    config:
        Filter settings (default: ``FilterConfig.load()``, i.e. config/filter.yaml).
    collision:
        The collision model (pair set, MuJoCo model); default: ``CollisionModel()`` from robot.yaml.
        The Col metric (:func:`robogesture.safety.metrics.collision_frames`) uses the same pair set.
    """

    def __init__(self, config: FilterConfig | None = None, collision: CollisionModel | None = None) -> None:
        self.config = config or FilterConfig.load()
        self.collision = collision or CollisionModel()
        self.cfg: RobotConfig = self.collision.cfg
        self.config.check_against(self.cfg)
        c = self.config
        self.w1, self.w2, self.w3 = c.joint_weights(self.cfg)
        vmax = self.cfg.vel_limit * c.velocity_scale
        if c.velocity_caps:
            vmax = np.minimum(vmax, self.cfg.cap_vel)
        self.step_bound = vmax / self.cfg.fps  # rad per frame
        self.linearizer = CollisionLinearizer(self.collision)
        self._hess = self.w1 + self.w2 + self.w3
        # one fixed-structure QP per row tier; a frame uses the smallest that holds its active pairs
        # (the KKT factorisation cost grows with the rows, used or not)
        self.qps = [CollisionQP(self._hess, k, c.slack_linear, c.slack_quadratic, c.solver) for k in c.row_tiers]
        self.n_pairs = len(self.collision)
        self._dim = self.cfg.dim
        self._q0: np.ndarray | None = None
        self._q_before: np.ndarray | None = None  # the frame before q0 (for the extrapolated q_prev)
        self._lin0: Linearization | None = None
        self._frame = 0
        self._row_pair = np.full(c.max_rows, -1, dtype=np.intp)  # pair held by each QP row
        self.last_report: FilterReport | None = None

    # ------------------------------------------------------------------ state
    @property
    def dim(self) -> int:
        return self._dim

    @property
    def state(self) -> np.ndarray | None:
        """The last filtered frame (``q0`` of the next step), or None before the first frame."""
        return None if self._q0 is None else self._q0.copy()

    def reset(self, q0: np.ndarray | None = None) -> None:
        """Start a new trajectory from state ``q0`` (clipped to the joint limits, NaN -> rest pose).

        With ``q0=None`` the first ``step`` starts from its own (sanitised) reference.
        """
        for qp in self.qps:
            qp.reset()
        self._row_pair[:] = -1
        self._frame = 0
        self._q0 = self._q_before = self._lin0 = None
        self.last_report = None
        if q0 is not None:
            self._set_state(self._sanitize_state(q0))

    def _sanitize_state(self, q: np.ndarray) -> np.ndarray:
        q = self._check_shape(q)
        return self.cfg.clip(q)  # NaN -> rest, then clipped to the limits

    def _set_state(self, q0: np.ndarray) -> None:
        self._q0 = q0.copy()
        self._q_before = q0.copy()
        self._lin0 = self.linearizer.at(q0)

    def _check_shape(self, q) -> np.ndarray:
        q = np.asarray(q, dtype=np.float64)
        if q.shape != (self._dim,):
            raise ValueError(f"expected a joint vector of shape ({self._dim},), got {q.shape}")
        return q

    # ------------------------------------------------------------------ streaming
    def step(self, q_ref: np.ndarray) -> np.ndarray:
        """Filter one reference frame; returns the safe frame (finite, within limits and velocity)."""
        t_start = time.perf_counter()
        q_ref = self._check_shape(q_ref)
        c = self.config
        fallbacks: list[str] = []
        finite = np.isfinite(q_ref)
        n_bad = int(self._dim - finite.sum())
        if self._q0 is None:
            self._set_state(self._sanitize_state(q_ref))
        q0, lin0 = self._q0, self._lin0
        if n_bad:
            fallbacks.append(NONFINITE_REF)
            ref = q0.copy() if c.nonfinite_reference == "hold" else np.where(finite, q_ref, q0)
        else:
            ref = q_ref
        ref = np.clip(ref, self.cfg.lower, self.cfg.upper)
        prev = 2 * q0 - self._q_before if c.smoothing_target == "extrapolated" else q0
        lin_cost = 2 * (self.w2 * (q0 - ref) + self.w3 * (q0 - prev))
        lo = np.maximum(self.cfg.lower - q0, -self.step_bound)
        hi = np.minimum(self.cfg.upper - q0, self.step_bound)

        # the unconstrained optimum (diagonal cost, box bounds) predicts which pairs matter
        dq_free = np.clip(-lin_cost / (2 * self._hess), lo, hi)
        zero = np.zeros(self._dim)
        # first solve, linearised at q0
        sol, active, n_solves, iters = self._solve(lin_cost, lo, hi, lin0, zero, dq_free, fallbacks)
        dq = np.clip(sol.dq, lo, hi)
        slack_max = float(sol.slack.max()) if sol.slack.size else 0.0
        solver_status = sol.status
        cand = self._clip_step(q0, dq)
        lin = self.linearizer.at(cand) if sol.solved else lin0
        # corrective solves, re-linearised at the candidate
        for _ in range(c.corrective_iterations):
            if not sol.solved or lin.min_dist >= c.corrective_below:
                break
            if CORRECTIVE not in fallbacks:
                fallbacks.append(CORRECTIVE)
            sol2, active2, ns, it = self._solve(
                lin_cost, lo, hi, lin, dq, dq_free, fallbacks, soft_first=RETRY_SOFT in fallbacks
            )
            n_solves, iters = n_solves + ns, iters + it
            if not sol2.solved:
                break
            sol, active, solver_status = sol2, max(active, active2), sol2.status
            slack_max = float(sol2.slack.max()) if sol2.slack.size else 0.0
            dq = np.clip(sol2.dq, lo, hi)
            cand = self._clip_step(q0, dq)
            lin = self.linearizer.at(cand)

        accepted = sol.solved and self._acceptable(lin, lin0)
        if sol.solved and not accepted:
            for alpha in c.line_search:
                if LINE_SEARCH not in fallbacks:
                    fallbacks.append(LINE_SEARCH)
                cand = self._clip_step(q0, alpha * dq)
                lin = self.linearizer.at(cand)
                if self._acceptable(lin, lin0):
                    accepted = True
                    break
        if accepted:
            status = "soft" if slack_max > SLACK_TOL else "ok"
            if status == "soft":
                fallbacks.append(SOFT)
            self._q_before, self._q0, self._lin0 = q0, cand, lin
        else:
            fallbacks.append(HOLD)
            status = "hold"
            self._q_before = q0  # zero velocity from here
        out = self._q0.copy()
        self.last_report = FilterReport(
            frame=self._frame,
            status=status,
            solver_status=solver_status,
            qp_solves=n_solves,
            iterations=iters,
            active_pairs=active,
            min_dist_before=lin0.min_dist,
            min_dist_after=self._lin0.min_dist,
            closest_pair="{0.name1}/{0.name2}".format(self.collision.pairs[self._lin0.closest_pair]),
            slack_max=slack_max,
            fallbacks=tuple(fallbacks),
            nonfinite_joints=n_bad,
            step_ms=(time.perf_counter() - t_start) * 1e3,
        )
        self._frame += 1
        return out

    def _clip_step(self, q0: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """q0 + dq inside the joint limits and the per-frame velocity bound, whatever OSQP's tolerance."""
        lo = np.maximum(self.cfg.lower, q0 - self.step_bound)
        hi = np.minimum(self.cfg.upper, q0 + self.step_bound)
        return np.clip(q0 + dq, lo, hi)

    def _acceptable(self, lin: Linearization, lin0: Linearization) -> bool:
        return lin.min_dist >= min(self.config.accept_min_distance, lin0.min_dist)

    def _select_rows(
        self, lin: Linearization, dq_at: np.ndarray, dq_free: np.ndarray, fallbacks: list[str]
    ) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
        """Pick the pairs that get a constraint row and assign them to QP rows.

        Candidates are the pairs within ``activation_margin``; a candidate gets a row when it is, or
        would be after the unconstrained step ``dq_free`` (linearised), closer than
        ``dist_th + row_buffer``. Closest first if there are more than ``max_rows``; pairs that had a
        row keep it (stable rows make OSQP's warm start useful).

        Returns (tier, row indices, pair indices, gradient rows (len, D)).
        """
        c = self.config
        cand = np.flatnonzero(lin.dist < c.activation_margin)
        g = self.linearizer.gradients(lin, cand)
        d = lin.dist[cand]
        score = np.minimum(d, d + g @ (dq_free - dq_at))
        keep = np.flatnonzero(score < c.dist_th + c.row_buffer)
        if keep.size > c.max_rows:
            if ROWS_TRUNCATED not in fallbacks:
                fallbacks.append(ROWS_TRUNCATED)
            keep = np.sort(keep[np.argsort(score[keep], kind="stable")[: c.max_rows]])
        active, g = cand[keep], g[keep]
        tier = next(i for i, k in enumerate(c.row_tiers) if k >= active.size)
        is_active = np.zeros(self.n_pairs, dtype=bool)
        is_active[active] = True
        rp = self._row_pair
        held = rp >= 0
        rp[held & ~is_active[np.where(held, rp, 0)]] = -1  # release rows of pairs no longer active
        rp[c.row_tiers[tier] :] = -1  # and rows beyond the tier (those pairs are placed again)
        placed = np.zeros(self.n_pairs, dtype=bool)
        placed[rp[rp >= 0]] = True
        new = active[~placed[active]]
        free = np.flatnonzero(rp < 0)
        rp[free[: new.size]] = new
        rows = np.flatnonzero(rp >= 0)
        pairs = rp[rows]
        order = np.searchsorted(active, pairs)  # active is sorted
        return tier, rows, pairs, g[order]

    def _solve(
        self,
        lin_cost,
        lo,
        hi,
        lin: Linearization,
        dq_at: np.ndarray,
        dq_free: np.ndarray,
        fallbacks: list[str],
        soft_first: bool = False,
    ):
        """One QP with rows linearised at ``lin`` (whose pose is q0 + ``dq_at``).

        The hard problem first (unless ``soft_first``: this frame's hard problem already failed);
        if OSQP does not solve it (infeasible, iteration limit), once more with the slacks switched
        on (from a cold start if ``retry_cold``).
        Returns (solution, active rows, number of solves, OSQP iterations).
        """
        tier, rows, pairs, g = self._select_rows(lin, dq_at, dq_free, fallbacks)
        qp = self.qps[tier]
        k = qp.rows
        jac = np.zeros((k, self._dim))
        lower = np.full(k, -np.inf)
        if rows.size:
            # d(q1) + J (dq - dq1) >= th  <=>  J dq >= th - d(q1) + J dq1; rows scaled to unit norm
            # (distance per radian varies 100x between fingers and arms: OSQP converges far faster)
            norm = np.linalg.norm(g, axis=1)
            ok = norm > _MIN_GRADIENT
            rows, pairs, g, norm = rows[ok], pairs[ok], g[ok], norm[ok]
            jac[rows] = g / norm[:, None]
            lower[rows] = (self.config.dist_th - lin.dist[pairs] + g @ dq_at) / norm
        if not rows.size or np.all(jac[rows] @ dq_free >= lower[rows] - _ROW_TOL):
            # the box-only optimum (exact: separable) meets every row, so it is the QP's optimum
            return QPSolution(dq_free, np.zeros(k), UNCONSTRAINED, 0, True), int(rows.size), 0, 0
        if soft_first:
            sol = qp.solve(lin_cost, lo, hi, jac, lower, soft=True)
            return sol, int(rows.size), 1, sol.iterations
        sol = qp.solve(lin_cost, lo, hi, jac, lower, soft=False)
        n, iters = 1, sol.iterations
        if not sol.solved:
            for tag in (RETRY_SOFT, RETRY_COLD) if self.config.retry_cold else (RETRY_SOFT,):
                if tag not in fallbacks:
                    fallbacks.append(tag)
            if self.config.retry_cold:
                qp.cold_start()
            sol = qp.solve(lin_cost, lo, hi, jac, lower, soft=True)
            n, iters = 2, iters + sol.iterations
        return sol, int(rows.size), n, iters

    # ------------------------------------------------------------------ batch
    def filter_chunk(self, Q_ref: np.ndarray, progress: bool = False) -> tuple[np.ndarray, TrajectoryReport]:
        """Continue the stream with the frames of ``Q_ref`` (T, D): :meth:`step` on each, no reset."""
        Q_ref = np.asarray(Q_ref, dtype=np.float64)
        if Q_ref.ndim != 2 or Q_ref.shape[1] != self._dim:
            raise ValueError(f"expected a trajectory of shape (T, {self._dim}), got {Q_ref.shape}")
        out = np.empty_like(Q_ref)
        report = TrajectoryReport(contact_threshold=self.cfg.collision.contact_threshold)
        frames = range(len(Q_ref))
        if progress:
            from tqdm import tqdm

            frames = tqdm(frames, desc="safety filter", unit="frame")
        for t in frames:
            out[t] = self.step(Q_ref[t])
            report.frames.append(self.last_report)
        return out, report

    def filter_trajectory(
        self, Q_ref: np.ndarray, q0: np.ndarray | None = None, progress: bool = False
    ) -> tuple[np.ndarray, TrajectoryReport]:
        """Filter a whole trajectory (T, D) from state ``q0`` (None: its own first frame).

        ``reset(q0)``, then :meth:`step` on every frame: the streaming code path, so the frames are
        identical to a streaming run from the same state.
        """
        Q_ref = np.asarray(Q_ref, dtype=np.float64)
        if Q_ref.ndim != 2 or Q_ref.shape[1] != self._dim:
            raise ValueError(f"expected a trajectory of shape (T, {self._dim}), got {Q_ref.shape}")
        self.reset(q0)
        return self.filter_chunk(Q_ref, progress=progress)
