"""Signed pair distances and their joint-space gradients at a pose (the filter's linear model).

For a pair with nearest points p1 (on geom 1) and p2 (on geom 2) the distance changes, to first
order, as ``n . (dp2 - dp1)`` with the unit normal ``n`` pointing from geom 1 to geom 2. MuJoCo's
``fromto`` gives ``p2 - p1`` along ``n`` when the geoms are apart and against it when they penetrate,
so ``n = sign(dist) (p2 - p1) / |p2 - p1|``; when the two points (nearly) coincide the normal falls
back to the direction between the geom centres.

All joints are hinges, so the translational Jacobian column of joint j at a point p on a body below
it is ``a_j x (p - c_j)`` (world axis a_j, anchor c_j: MjData ``xaxis`` / ``xanchor`` after
``mj_kinematics``; the same as ``mujoco.mj_jac``, which the tests check). The gradient rows are
vectorised over pairs and joints; joints above both bodies move the pair rigidly and contribute
exactly zero, so they are masked out.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from robogesture.collision import CollisionModel

_MIN_POINT_GAP = 1e-7  # m: below this the fromto direction is numerically meaningless


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (N, 3) arrays (np.cross has a large fixed overhead at this size)."""
    a0, a1, a2 = a[:, 0], a[:, 1], a[:, 2]
    b0, b1, b2 = b[:, 0], b[:, 1], b[:, 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=1)


@dataclass(frozen=True)
class Linearization:
    """Distances of every pair at pose ``q`` plus what their gradients need (world frame)."""

    q: np.ndarray
    dist: np.ndarray  # (P,) signed distance, ``margin`` for pairs beyond it
    fromto: np.ndarray  # (P, 6) nearest points; NaN beyond margin
    axes: np.ndarray  # (D, 3) joint axes, config order
    anchors: np.ndarray  # (D, 3) joint anchors, config order
    axis_x_anchor: np.ndarray  # (D, 3) axes x anchors
    geom_xpos: np.ndarray  # (ngeom, 3)

    @property
    def min_dist(self) -> float:
        return float(self.dist.min()) if self.dist.size else float("inf")

    @property
    def closest_pair(self) -> int:
        return int(np.argmin(self.dist))


class CollisionLinearizer:
    """Builds :class:`Linearization` objects and gradient rows for a :class:`CollisionModel`.

    Uses its own ``MjData``, so the collision model's private data stays untouched.
    """

    def __init__(self, collision: CollisionModel) -> None:
        self.collision = collision
        self.model = collision.model
        self.data = mujoco.MjData(self.model)
        robot, cfg, m = collision.robot, collision.cfg, collision.model
        self._qpos_index = robot.qpos_index
        self._joint_ids = robot.joint_ids
        # ancestors[b, i]: config joint i moves body b
        joint_body = m.jnt_bodyid[robot.joint_ids]
        ancestors = np.zeros((m.nbody, cfg.dim), dtype=bool)
        for b in range(m.nbody):
            chain, a = set(), b
            while a > 0:
                chain.add(a)
                a = int(m.body_parentid[a])
            ancestors[b] = [jb in chain for jb in joint_body]
        a1, a2 = ancestors[collision.body1], ancestors[collision.body2]
        # joints that move only one side of the pair: +1 for geom 2's side, -1 for geom 1's
        self.only2 = (a2 & ~a1).astype(np.float64)
        self.only1 = (a1 & ~a2).astype(np.float64)
        self.support = a1 ^ a2  # (P, D) joints with a (structurally) non-zero gradient

    def at(self, q: np.ndarray) -> Linearization:
        """Kinematics at config-order pose ``q`` (finite, shape (D,)) and all pair distances."""
        d = self.data
        d.qpos[self._qpos_index] = q
        mujoco.mj_kinematics(self.model, d)
        dist, fromto = self.collision.distances(d, points=True)
        axes, anchors = d.xaxis[self._joint_ids], d.xanchor[self._joint_ids]
        return Linearization(
            q=np.array(q, dtype=np.float64),
            dist=dist,
            fromto=fromto,
            axes=axes,
            anchors=anchors,
            axis_x_anchor=_cross(axes, anchors),
            geom_xpos=d.geom_xpos.copy(),
        )

    def gradients(self, lin: Linearization, pairs: np.ndarray) -> np.ndarray:
        """d dist / d q (config order) for the given pair indices; shape (len(pairs), D).

        Pairs beyond the margin (no nearest points) get a zero row.
        """
        pairs = np.asarray(pairs, dtype=np.intp)
        k = pairs.size
        if k == 0:
            return np.zeros((0, lin.axes.shape[0]))
        ft = lin.fromto[pairs]
        gap = ft[:, 3:] - ft[:, :3]
        norm = np.sqrt(np.einsum("ij,ij->i", gap, gap))
        sign = np.where(lin.dist[pairs] < 0, -1.0, 1.0)
        if np.all(norm > _MIN_POINT_GAP):
            scale = sign / norm
        else:  # NaN (beyond margin) or coincident points: rare
            ft, scale, gap = self._robust_normals(lin, pairs, ft, norm, sign, gap)
        n = gap * scale[:, None]
        # n . (a_j x (p - c_j)) = (p x n) . a_j - n . (a_j x c_j): two small matrix products
        pn = _cross(ft.reshape(2 * k, 3), np.repeat(n, 2, axis=0)) @ lin.axes.T  # rows p1, p2, p1, ...
        ac = n @ lin.axis_x_anchor.T
        return (pn[1::2] - ac) * self.only2[pairs] - (pn[0::2] - ac) * self.only1[pairs]

    def _robust_normals(self, lin, pairs, ft, norm, sign, gap):
        """Centre-to-centre normals where the nearest points coincide; zero rows where there are none."""
        ft, gap = ft.copy(), gap.copy()
        ok = norm > _MIN_POINT_GAP
        scale = np.where(ok, sign / np.where(ok, norm, 1.0), 0.0)
        finite = np.isfinite(ft).all(axis=1)
        close = finite & ~(norm > _MIN_POINT_GAP)
        if close.any():
            c = lin.geom_xpos[self.collision.geom2[pairs[close]]] - lin.geom_xpos[self.collision.geom1[pairs[close]]]
            cn = np.sqrt(np.einsum("ij,ij->i", c, c))
            gap[close] = c
            scale[close] = np.where(cn > 0, 1.0 / np.where(cn > 0, cn, 1.0), 0.0)
        ft[~finite] = 0.0
        gap[~finite] = 0.0
        scale[~finite] = 0.0
        return ft, scale, gap
