"""The filter's per-frame QP with a fixed sparsity pattern, solved by OSQP (1.x API).

Variables ``x = [dq (D), s (K)]``, one slack per collision row. Constraint rows:

- ``D`` box rows: ``dq`` between the joint-limit and velocity bounds;
- ``K`` collision rows: ``J_k dq + s_k >= lb_k``; every row is dense over the D joints so any pair
  fits any row (unused rows keep zero values, structurally present, with bounds (-inf, inf));
- ``K`` slack rows: ``s_k >= 0``.

Hard problem: the slacks' coefficients in the collision rows and their linear cost are 0 (values,
not structure), so they are decoupled and sit at 0; soft problem: coefficients 1, cost mu.

The slacks are always in the problem, so the structure never changes: the filter solves the hard
problem first and switches the slack rows on only when that fails.

The Hessian is constant (diagonal); per frame only ``q``, ``l``, ``u`` and the Jacobian block of
``A`` change, through ``OSQP.update``, and OSQP warm-starts from the previous solution.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sp

_INF = np.inf
_SOLVED = (osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE)


@dataclass(frozen=True)
class QPSolution:
    dq: np.ndarray
    slack: np.ndarray
    status: str
    iterations: int
    solved: bool  # OSQP reported solved (or solved inaccurate) and the solution is finite


class CollisionQP:
    """Fixed-structure QP: ``min dq' H dq + c' dq + mu sum(s) + rho sum(s^2)`` (H diagonal).

    Parameters
    ----------
    hess_diag:
        (D,) diagonal of the quadratic cost on ``dq`` (cost = sum hess_diag * dq^2 + linear terms).
    rows:
        Number of collision rows K.
    slack_linear, slack_quadratic:
        Penalty weights mu, rho of the slacks.
    settings:
        OSQP settings passed to ``setup``.
    """

    def __init__(
        self,
        hess_diag: np.ndarray,
        rows: int,
        slack_linear: float,
        slack_quadratic: float,
        settings: dict | None = None,
    ) -> None:
        hess_diag = np.asarray(hess_diag, dtype=np.float64)
        self.n = n = hess_diag.size
        self.rows = k = int(rows)
        self.settings = {"verbose": False, **(settings or {})}
        # OSQP minimises 1/2 x'Px + q'x
        self._P = sp.diags(np.concatenate([2 * hess_diag, np.full(k, 2 * slack_quadratic)]), format="csc")
        self._q = np.concatenate([np.zeros(n), np.full(k, slack_linear)])
        self._A, self._jac_pos, self._slack_pos = self._build_A(n, k)
        self._l = np.concatenate([np.zeros(n), np.full(k, -_INF), np.zeros(k)])
        self._u = np.concatenate([np.zeros(n), np.full(k, _INF), np.full(k, _INF)])
        self._Ax = self._A.data.copy()
        self._prob: osqp.OSQP | None = None
        self.reset()

    @staticmethod
    def _build_A(n: int, k: int) -> tuple[sp.csc_matrix, np.ndarray, np.ndarray]:
        """CSC matrix of the fixed pattern, the data positions of the Jacobian block (K, D) and of
        the slack coefficients in the collision rows (K,)."""
        indices, data, indptr = [], [], [0]
        jac_pos = np.zeros((k, n), dtype=np.intp)
        for j in range(n):  # dq_j: its box row, then all K collision rows
            start = len(indices)
            indices += [j, *range(n, n + k)]
            data += [1.0] + [0.0] * k
            jac_pos[:, j] = start + 1 + np.arange(k)
            indptr.append(len(indices))
        slack_pos = np.zeros(k, dtype=np.intp)
        for r in range(k):  # s_r: its collision row and its own non-negativity row
            slack_pos[r] = len(indices)
            indices += [n + r, n + k + r]
            data += [1.0, 1.0]
            indptr.append(len(indices))
        A = sp.csc_matrix(
            (np.array(data), np.array(indices, dtype=np.int64), np.array(indptr, dtype=np.int64)),
            shape=(n + 2 * k, n + k),
        )
        return A, jac_pos, slack_pos

    @property
    def nnz(self) -> int:
        return int(self._A.nnz)

    def reset(self) -> None:
        """Fresh OSQP solver (identical internal state every time: needed for batch == streaming)."""
        self._prob = osqp.OSQP()
        # copies: the osqp wrapper keeps the matrices it was given and writes later updates into them
        self._prob.setup(
            self._P.copy(), self._q.copy(), self._A.copy(), self._l.copy(), self._u.copy(), **self.settings
        )

    def cold_start(self) -> None:
        """Forget the warm start (next solve starts from x = 0, y = 0)."""
        self._prob.warm_start(x=np.zeros(self.n + self.rows), y=np.zeros(self.n + 2 * self.rows))

    def solve(
        self,
        c: np.ndarray,
        box_lower: np.ndarray,
        box_upper: np.ndarray,
        jac: np.ndarray,
        lower: np.ndarray,
        soft: bool = False,
    ) -> QPSolution:
        """Solve with linear cost ``c`` (D,), box bounds (D,), collision rows ``jac`` (K, D) with lower
        bounds ``lower`` (K,); rows whose bound is -inf are unused (their Jacobian must be zero).
        ``soft``: couple the slacks into the collision rows (else they are decoupled and stay 0)."""
        n, k = self.n, self.rows
        q = self._q.copy()
        q[:n] = c
        if not soft:  # decoupled slacks: no linear cost, so their multipliers stay 0 (a cost of mu
            q[n:] = 0.0  # with s >= 0 active would make ADMM build a dual of size mu: many iterations)
        lo, up = self._l.copy(), self._u.copy()
        lo[:n], up[:n] = box_lower, box_upper
        lo[n : n + k] = lower
        ax = self._Ax
        ax[self._jac_pos] = jac
        ax[self._slack_pos] = 1.0 if soft else 0.0
        try:
            self._prob.update(q=q, l=lo, u=up, Ax=ax)
            res = self._prob.solve(raise_error=False)
        except (osqp.OSQPException, ValueError) as exc:  # e.g. non-finite data: report, never raise
            return QPSolution(np.zeros(n), np.zeros(k), f"error: {exc}", 0, False)
        x = np.asarray(res.x, dtype=np.float64)
        status = res.info.status_val
        solved = status in _SOLVED and x.shape == (n + k,) and bool(np.all(np.isfinite(x)))
        return QPSolution(
            dq=x[:n].copy() if solved else np.zeros(n),
            slack=x[n:].copy() if solved else np.zeros(k),
            status=str(res.info.status),
            iterations=int(res.info.iter),
            solved=solved,
        )
