"""The self-collision pair set of the G1 + BrainCo model and fast signed distances over it.

Used by the MPC safety filter (distances, nearest points for the Jacobians) and the Col metric (a
frame collides when a pair's distance is below ``contact_threshold``, -0.01 m). The pair set is
built once from the MJCF:

- candidates: every pair of collision geoms (MJCF geom user part 1 body / 2 hand / 3 finger);
- excluded: pairs on the same rigid body (bodies welded without a joint count as one), pairs on
  parent/child rigid bodies, the pairs listed in robot.yaml ``collision.exclude``, pairs of two
  different non-thumb fingers of the same hand (they flex in parallel planes: their distance never
  drops below its rest value), and every pair closer than ``dist_th`` at the rest pose;
- tagged FINGER_FINGER (finger vs finger, same or other hand), FINGER_HAND (finger vs palm/wrist
  of either hand) or OTHER (everything else).

Distances come from ``mujoco.mj_geomDistance``; a vectorised bounding-sphere test skips pairs that
are certainly farther apart than ``margin`` (they report ``margin`` and NaN points).
"""

from __future__ import annotations

import enum
import re
from dataclasses import dataclass

import mujoco
import numpy as np

from robogesture.robot import MujocoRobot, RobotConfig

PART_BODY, PART_HAND, PART_FINGER = 1, 2, 3
_FINGER_RE = re.compile(r"^(left|right)_(thumb|index|middle|ring|pinky)_")


class CollisionGroup(enum.IntEnum):
    FINGER_FINGER = 0
    FINGER_HAND = 1
    OTHER = 2


@dataclass(frozen=True)
class CollisionPair:
    geom1: int
    geom2: int
    name1: str
    name2: str
    body1: int
    body2: int
    group: CollisionGroup


def _group_of(p1: int, p2: int) -> CollisionGroup:
    parts = {p1, p2}
    if parts == {PART_FINGER}:
        return CollisionGroup.FINGER_FINGER
    if parts == {PART_FINGER, PART_HAND}:
        return CollisionGroup.FINGER_HAND
    return CollisionGroup.OTHER


def _parallel_fingers(n1: str, n2: str) -> bool:
    """Two geoms on different non-thumb fingers of the same hand."""
    a, b = _FINGER_RE.match(n1), _FINGER_RE.match(n2)
    if not (a and b):
        return False
    return a[1] == b[1] and a[2] != b[2] and "thumb" not in (a[2], b[2])


class CollisionModel:
    """Pair set + distance queries on a model loaded from the committed MJCF.

    Parameters
    ----------
    cfg:
        Robot config (default: ``RobotConfig.load()``).
    robot:
        A :class:`MujocoRobot` to use (default: ``cfg.mujoco_model()``); queries use a private MjData.
    """

    def __init__(self, cfg: RobotConfig | None = None, robot: MujocoRobot | None = None) -> None:
        self.cfg = cfg or RobotConfig.load()
        self.robot = robot or self.cfg.mujoco_model()
        self.model = self.robot.model
        self.data = mujoco.MjData(self.model)
        cs = self.cfg.collision
        self.dist_th, self.margin, self.contact_threshold = cs.dist_th, cs.margin, cs.contact_threshold
        self.pairs, self.excluded = self._build_pairs()
        self.geom1 = np.array([p.geom1 for p in self.pairs], dtype=np.intp)
        self.geom2 = np.array([p.geom2 for p in self.pairs], dtype=np.intp)
        self.body1 = np.array([p.body1 for p in self.pairs], dtype=np.intp)
        self.body2 = np.array([p.body2 for p in self.pairs], dtype=np.intp)
        self.groups = np.array([int(p.group) for p in self.pairs], dtype=np.intp)
        self._rsum = self.model.geom_rbound[self.geom1] + self.model.geom_rbound[self.geom2]

    # ------------------------------------------------------------------ pair set
    def _rigid_root(self, body: int) -> int:
        """The body a body is welded to (walk up while there is no joint in between)."""
        m = self.model
        while m.body_jntnum[body] == 0 and m.body_parentid[body] != 0:
            body = int(m.body_parentid[body])
        return body

    def _build_pairs(self) -> tuple[list[CollisionPair], dict[str, int]]:
        m = self.model
        parts = m.geom_user[:, 0].astype(int) if m.nuser_geom else np.zeros(m.ngeom, int)
        geoms = [g for g in range(m.ngeom) if parts[g] in (PART_BODY, PART_HAND, PART_FINGER)]
        if not geoms:
            raise ValueError("the model has no collision geoms (geom user part codes missing?)")
        names = {g: m.geom(g).name for g in geoms}
        unknown = [n for pair in self.cfg.collision.exclude for n in pair if n not in names.values()]
        if unknown:
            raise ValueError(f"robot.yaml collision.exclude names unknown geoms: {unknown}")
        explicit = {frozenset(p) for p in self.cfg.collision.exclude}
        root = {g: self._rigid_root(int(m.geom_bodyid[g])) for g in geoms}
        parent_root = {r: self._rigid_root(int(m.body_parentid[r])) for r in set(root.values())}

        # rest-pose distances decide the rest-contact exclusions
        self.robot.set_q(self.data, self.cfg.rest)
        mujoco.mj_kinematics(self.model, self.data)
        counts = {"same_body": 0, "parent_child": 0, "config": 0, "parallel_fingers": 0, "rest_contact": 0}
        pairs = []
        for a_i, g1 in enumerate(geoms):
            for g2 in geoms[a_i + 1 :]:
                r1, r2 = root[g1], root[g2]
                if r1 == r2:
                    counts["same_body"] += 1
                elif parent_root[r1] == r2 or parent_root[r2] == r1:
                    counts["parent_child"] += 1
                elif frozenset((names[g1], names[g2])) in explicit:
                    counts["config"] += 1
                elif _parallel_fingers(names[g1], names[g2]):
                    counts["parallel_fingers"] += 1
                elif mujoco.mj_geomDistance(m, self.data, g1, g2, self.margin, None) < self.dist_th:
                    counts["rest_contact"] += 1
                else:
                    pairs.append(
                        CollisionPair(
                            g1,
                            g2,
                            names[g1],
                            names[g2],
                            int(m.geom_bodyid[g1]),
                            int(m.geom_bodyid[g2]),
                            _group_of(parts[g1], parts[g2]),
                        )
                    )
        return pairs, counts

    def __len__(self) -> int:
        return len(self.pairs)

    def group_counts(self) -> dict[str, int]:
        return {g.name: int(np.sum(self.groups == g)) for g in CollisionGroup}

    # ------------------------------------------------------------------ queries
    def forward(self, q: np.ndarray) -> mujoco.MjData:
        """Set config-order positions ``q`` on the private MjData and run kinematics (+ com for mj_jac)."""
        q = np.asarray(q, dtype=np.float64)
        if q.shape != (self.cfg.dim,) or not np.all(np.isfinite(q)):
            raise ValueError(f"q must be a finite array of shape ({self.cfg.dim},), got {q.shape}")
        self.robot.set_q(self.data, q)
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)
        return self.data

    def distances(self, data: mujoco.MjData | None = None, points: bool = True):
        """Signed distance of every pair (m), clipped at ``margin``, for ``data`` after kinematics.

        Returns
        -------
        dist : (P,) float array
        fromto : (P, 6) float array, only if ``points``: nearest point on geom1 then on geom2 (world
            frame); NaN for pairs at or beyond ``margin``.
        """
        data = self.data if data is None else data
        xpos = data.geom_xpos
        diff = xpos[self.geom1] - xpos[self.geom2]
        centre = np.sqrt(np.einsum("ij,ij->i", diff, diff))
        near = np.flatnonzero(centre - self._rsum < self.margin)
        dist = np.full(len(self.pairs), self.margin)
        fromto = np.full((len(self.pairs), 6), np.nan) if points else None
        m, margin, geom_distance = self.model, self.margin, mujoco.mj_geomDistance
        # plain-list loop, one scratch row per call: this loop is the filter's main per-frame cost
        pts = np.empty((near.size, 6)) if points else [None] * near.size
        d = np.array(
            [
                geom_distance(m, data, g1, g2, margin, pts[i])
                for i, (g1, g2) in enumerate(zip(self.geom1[near].tolist(), self.geom2[near].tolist()))
            ]
        )
        if near.size:
            hit = d < margin
            dist[near[hit]] = d[hit]
            if points:
                fromto[near[hit]] = pts[hit]
        return (dist, fromto) if points else dist

    def distances_at(self, q: np.ndarray, points: bool = False):
        return self.distances(self.forward(q), points=points)

    def min_distance(self, q: np.ndarray) -> tuple[float, int]:
        """Smallest pair distance at pose ``q`` and the index of that pair."""
        d = self.distances_at(q)
        k = int(np.argmin(d))
        return float(d[k]), k

    def group_min_distances(self, q: np.ndarray) -> dict[str, float]:
        d = self.distances_at(q)
        return {
            g.name: float(d[self.groups == g].min()) if np.any(self.groups == g) else float("nan")
            for g in CollisionGroup
        }

    def contacts(self, q: np.ndarray, threshold: float | None = None) -> list[tuple[CollisionPair, float]]:
        """Pairs closer than ``threshold`` (default: the Col metric's ``contact_threshold``)."""
        thr = self.contact_threshold if threshold is None else threshold
        d = self.distances_at(q)
        return [(self.pairs[k], float(d[k])) for k in np.flatnonzero(d < thr)]

    def in_collision(self, q: np.ndarray, threshold: float | None = None) -> bool:
        return bool(self.contacts(q, threshold))


def bench_collision(quick: bool = False) -> dict:
    """``robogesture bench`` component: all-pair distances + nearest points at random poses (ms)."""
    from robogesture.timing import time_calls

    cm = CollisionModel()
    rng = np.random.default_rng(0)
    poses = iter(rng.uniform(cm.cfg.lower, cm.cfg.upper, (10_000, cm.cfg.dim)))
    n = 100 if quick else 1000
    random_ms = time_calls(lambda: cm.distances_at(next(poses), points=True), repeats=n)
    rest_ms = time_calls(lambda: cm.distances_at(cm.cfg.rest, points=True), repeats=n)
    return {"pairs": len(cm), "groups": cm.group_counts(), "random_pose_ms": random_ms, "rest_pose_ms": rest_ms}
