"""Damped least-squares IK of the arms on the project's MJCF (MuJoCo ``mj_jacSite`` / ``mj_jac``).

Targets are palm-centre positions plus a coarse orientation (palm normal, finger direction) in the
torso frame. The waist posture is given (not solved), so a target "relative to the torso" stays
relative to it. Both arms are solved together (14 DoF) so that arm-arm and arm-body proximity can
enter as extra rows: every checked collision pair closer than ``clearance`` gets a row pushing it
apart along its nearest-point normal. A small posture term keeps the elbows in a natural range and
makes the solution unique; joint limits are enforced by clipping each step.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from robogesture.collision import CollisionModel
from robogesture.gestures.library import SIDES, ArmTarget
from robogesture.robot import RobotConfig


class IKError(ValueError):
    """A key pose could not be reached (target out of reach, or no collision-free solution)."""


@dataclass
class IKResult:
    q: np.ndarray
    pos_err: dict[str, float]  # metres, per arm
    palm_err_deg: dict[str, float]
    fingers_err_deg: dict[str, float]
    min_distance: float  # smallest checked pair distance at the solution (m)
    iterations: int

    def ok(self, pos_tol: float, ang_tol_deg: float, min_clearance: float) -> bool:
        ang = [*self.palm_err_deg.values(), *self.fingers_err_deg.values()]
        return (
            max(self.pos_err.values(), default=0.0) <= pos_tol
            and max(ang, default=0.0) <= ang_tol_deg
            and self.min_distance >= min_clearance
        )

    def describe(self) -> str:
        parts = [f"{s}: pos {1000 * e:.0f} mm" for s, e in self.pos_err.items()]
        parts += [f"{s}: palm {e:.0f} deg" for s, e in self.palm_err_deg.items()]
        parts += [f"{s}: fingers {e:.0f} deg" for s, e in self.fingers_err_deg.items()]
        parts.append(f"min pair distance {1000 * self.min_distance:.1f} mm")
        return ", ".join(parts)


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(a @ b, -1.0, 1.0))))


class ArmIK:
    """IK for palm targets in the torso frame.

    Parameters
    ----------
    cfg, collision:
        Robot config and collision model (shared MuJoCo model; the IK uses the collision model's
        private MjData).
    w_pos, w_ori, w_posture, w_collision:
        Row weights of the position error (per metre), orientation error (per radian), posture
        regularization and collision push.
    clearance:
        Pairs closer than this (m) get a push-apart row.
    """

    def __init__(
        self,
        cfg: RobotConfig | None = None,
        collision: CollisionModel | None = None,
        w_pos: float = 1.0,
        w_ori: float = 0.12,
        w_posture: float = 0.02,
        w_collision: float = 3.0,
        clearance: float = 0.02,
        damping: float = 1e-4,
    ) -> None:
        self.cfg = cfg or RobotConfig.load()
        self.col = collision or CollisionModel(self.cfg)
        self.model = self.col.model
        self.data = self.col.data
        self.robot = self.col.robot
        m = self.model
        self.torso = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "torso_link")
        self.site = {s: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"{s}_palm_center") for s in SIDES}
        if self.torso < 0 or min(self.site.values()) < 0:
            raise ValueError("the MJCF lacks torso_link or the <side>_palm_center sites")
        # hand frame (robot.yaml description): x toward the knuckles; the left palm faces -y, the right +y
        self.palm_sign = {"left": -1.0, "right": 1.0}
        self.arm_cfg = {s: self.cfg.indices(f"{s}_arm") for s in SIDES}
        self.arm_dofs = {s: self.robot.dof_index[self.arm_cfg[s]] for s in SIDES}
        self.w_pos, self.w_ori, self.w_posture, self.w_collision = w_pos, w_ori, w_posture, w_collision
        self.clearance, self.damping = clearance, damping
        self._jacp = np.zeros((3, m.nv))
        self._jacr = np.zeros((3, m.nv))
        self._jac2 = np.zeros((3, m.nv))
        # preferred arm posture: elbows bent, upper arms slightly abducted (the rest pose)
        self.posture = self.cfg.rest.copy()
        waist = self.cfg.indices("waist")
        self.waist_idx = waist

    # ------------------------------------------------------------------ frames
    def torso_frame(self) -> tuple[np.ndarray, np.ndarray]:
        return self.data.xpos[self.torso].copy(), self.data.xmat[self.torso].reshape(3, 3).copy()

    def palm_state(self, q: np.ndarray, side: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Palm centre, palm normal and finger direction of ``side`` at ``q``, in the torso frame."""
        self.col.forward(q)
        return self._palm_local(side)

    def _palm_local(self, side: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        tp, tr = self.torso_frame()
        sid = self.site[side]
        r = self.data.site_xmat[sid].reshape(3, 3)
        pos = tr.T @ (self.data.site_xpos[sid] - tp)
        return pos, tr.T @ (self.palm_sign[side] * r[:, 1]), tr.T @ r[:, 0]

    # ------------------------------------------------------------------ solve
    def solve(
        self,
        q_init: np.ndarray,
        targets: dict[str, ArmTarget],
        waist: tuple[float, float, float] | None = None,
        iterations: int = 120,
        tol: float = 1e-3,
    ) -> IKResult:
        """Move the arms of ``targets`` (other joints of ``q_init`` kept) so the palms reach them."""
        q = np.array(q_init, dtype=float, copy=True)
        if waist is not None:
            q[self.waist_idx] = waist
        sides = [s for s in SIDES if s in targets]
        if not sides:
            raise ValueError("no arm targets given")
        cfg_idx = np.concatenate([self.arm_cfg[s] for s in sides])
        dofs = np.concatenate([self.arm_dofs[s] for s in sides])
        lo, hi = self.cfg.lower[cfg_idx], self.cfg.upper[cfg_idx]
        n = len(cfg_idx)
        it = 0
        for it in range(1, iterations + 1):  # noqa: B007 - the count of iterations run is returned below
            rows, errs = self._task_rows(q, targets, sides, dofs)
            J = np.vstack(rows)
            e = np.concatenate(errs)
            # posture regularization rows (weight w_posture) toward the preferred arm posture
            H = J.T @ J + (self.w_posture**2 + self.damping) * np.eye(n)
            g = J.T @ e + self.w_posture**2 * (self.posture[cfg_idx] - q[cfg_idx])
            dq = np.linalg.solve(H, g)
            step = float(np.max(np.abs(dq)))
            if step > 0.25:
                dq *= 0.25 / step
            q[cfg_idx] = np.clip(q[cfg_idx] + dq, lo, hi)
            if step < tol:
                break
        return self.evaluate(q, targets, iterations=it)

    # fallback starting postures (left arm; mirrored for the right): shoulder pitch, roll, yaw, elbow,
    # wrist roll, pitch, yaw. Forward, raised, across the body, out to the side, hand near the face.
    SEEDS = (
        (-0.8, 0.15, 0.0, 0.6, 0.0, 0.0, 0.0),
        (-1.9, 0.35, 0.0, 1.0, 0.0, 0.0, 0.0),
        (-0.7, -0.25, 0.6, 1.4, 0.0, 0.0, 0.0),
        (-0.5, 0.9, 0.0, 0.7, 0.0, 0.0, 0.0),
        (-1.2, 0.1, -0.6, 1.8, 1.0, 0.0, 0.0),
        (-0.6, 0.1, 0.5, 1.6, -1.2, 0.0, 0.0),
    )

    def seed_pose(self, q: np.ndarray, k: int, sides) -> np.ndarray:
        """``q`` with the arms of ``sides`` set to fallback posture ``k`` (mirrored for the right arm)."""
        out = np.array(q, dtype=float, copy=True)
        left = np.asarray(self.SEEDS[k])
        mirror = np.array([1.0, -1.0, -1.0, 1.0, -1.0, 1.0, -1.0])  # roll / yaw axes flip on the right arm
        for s in sides:
            out[self.arm_cfg[s]] = left if s == "left" else left * mirror
        return self.cfg.clip(out)

    def solve_robust(
        self, q_init: np.ndarray, targets: dict[str, ArmTarget], waist=None, ok=None, iterations: int = 120
    ) -> IKResult:
        """:meth:`solve` from ``q_init``; if ``ok(result)`` fails, retry from the fallback seeds and
        return the first acceptable result (else the one with the smallest position error)."""
        best = self.solve(q_init, targets, waist, iterations)
        if ok is None or ok(best):
            return best
        for k in range(len(self.SEEDS)):
            res = self.solve(self.seed_pose(q_init, k, list(targets)), targets, waist, iterations)
            if ok(res):
                return res
            if max(res.pos_err.values()) < max(best.pos_err.values()):
                best = res
        return best

    def _task_rows(self, q, targets, sides, dofs):
        self.col.forward(q)
        tp, tr = self.torso_frame()
        rows, errs = [], []
        for s in sides:
            t = targets[s]
            sid = self.site[s]
            mujoco.mj_jacSite(self.model, self.data, self._jacp, self._jacr, sid)
            p = self.data.site_xpos[sid]
            rows.append(self.w_pos * self._jacp[:, dofs])
            errs.append(self.w_pos * (tp + tr @ t.pos - p))
            r = self.data.site_xmat[sid].reshape(3, 3)
            e_rot = np.zeros(3)
            if t.fingers is not None:
                e_rot += np.cross(r[:, 0], tr @ t.fingers)
            if t.palm is not None:
                e_rot += np.cross(self.palm_sign[s] * r[:, 1], tr @ t.palm)
            if t.fingers is not None or t.palm is not None:
                rows.append(self.w_ori * self._jacr[:, dofs])
                errs.append(self.w_ori * e_rot)
        dist, fromto = self.col.distances(self.data, points=True)
        for k in np.flatnonzero(dist < self.clearance):
            p1, p2 = fromto[k, :3], fromto[k, 3:]
            normal = p2 - p1
            norm = np.linalg.norm(normal)
            if not np.isfinite(norm) or norm < 1e-9:
                # penetrating with coincident points: push the geom centres apart
                normal = self.data.geom_xpos[self.col.geom2[k]] - self.data.geom_xpos[self.col.geom1[k]]
                norm = np.linalg.norm(normal)
                if norm < 1e-9:
                    continue
            normal = normal / norm
            if dist[k] < 0:
                normal = -normal if np.dot(normal, self.data.geom_xpos[self.col.geom2[k]] - p1) < 0 else normal
            mujoco.mj_jac(self.model, self.data, self._jacp, None, p1, int(self.col.body1[k]))
            mujoco.mj_jac(self.model, self.data, self._jac2, None, p2, int(self.col.body2[k]))
            row = normal @ (self._jac2[:, dofs] - self._jacp[:, dofs])
            if not np.any(row):
                continue
            rows.append(self.w_collision * row[None, :])
            errs.append(np.array([self.w_collision * (self.clearance - dist[k])]))
        return rows, errs

    def evaluate(self, q: np.ndarray, targets: dict[str, ArmTarget], iterations: int = 0) -> IKResult:
        self.col.forward(q)
        pos_err, palm_err, fing_err = {}, {}, {}
        for s, t in targets.items():
            pos, palm, fingers = self._palm_local(s)
            pos_err[s] = float(np.linalg.norm(pos - t.pos))
            if t.palm is not None:
                palm_err[s] = _angle_deg(palm, t.palm)
            if t.fingers is not None:
                fing_err[s] = _angle_deg(fingers, t.fingers)
        dist = self.col.distances(self.data, points=False)
        return IKResult(q, pos_err, palm_err, fing_err, float(dist.min()), iterations)
