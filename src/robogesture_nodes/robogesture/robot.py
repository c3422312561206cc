"""The robot's one source of truth, ``config/robot.yaml``, as a validated frozen dataclass.

Every stage (filter, data pipeline, sim, bridge) reads joint names and order, limits, gains, the
rest pose, hand couplings and collision settings from :class:`RobotConfig`; :class:`JointOrder`
maps a message's joint names onto the config order. No ROS, no MuJoCo at import time
(``mujoco_model()`` imports it on demand).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from robogesture.config_files import read_yaml

if TYPE_CHECKING:  # pragma: no cover
    import mujoco

ACTION_DIM = 41  # 17 upper body + 24 hand joints (paper)
GROUPS = ("waist", "left_arm", "right_arm", "left_hand", "right_hand")
UPPER_BODY_GROUPS = ("waist", "left_arm", "right_arm")
HAND_GROUPS = ("left_hand", "right_hand")
CAP_KINDS = ("waist", "arm", "hand")  # robot.yaml caps: one entry per kind of joint


def joint_kind(group: str) -> str:
    """``waist``, ``arm`` or ``hand``: the kind of joint a group holds (caps, joint dynamics)."""
    return "waist" if group == "waist" else ("hand" if group in HAND_GROUPS else "arm")


def _caps(raw, groups: list[str]) -> tuple[list[float] | None, list[float] | None]:
    """Per-joint (velocity, acceleration) caps from robot.yaml's ``caps`` mapping (None: absent)."""
    if raw is None:
        return None, None
    if not isinstance(raw, dict) or set(raw) != set(CAP_KINDS):
        raise RobotConfigError(
            f"caps: need exactly the kinds {CAP_KINDS}, got {sorted(raw) if isinstance(raw, dict) else raw!r}"
        )
    try:
        vel = {k: float(v["velocity"]) for k, v in raw.items()}
        acc = {k: float(v["acceleration"]) for k, v in raw.items()}
    except (KeyError, TypeError, ValueError) as exc:
        raise RobotConfigError(f"caps: each kind needs numeric velocity and acceleration ({exc!r})") from exc
    kinds = [joint_kind(g) for g in groups]
    return [vel[k] for k in kinds], [acc[k] for k in kinds]


class RobotConfigError(ValueError):
    """robot.yaml is malformed or inconsistent."""


@dataclass(frozen=True)
class Coupling:
    """``joint`` follows ``ratio`` x ``of`` on the real hand."""

    joint: str
    of: str
    ratio: float


@dataclass(frozen=True)
class CollisionSettings:
    dist_th: float
    margin: float
    contact_threshold: float
    exclude: tuple[tuple[str, str], ...] = ()


def _frozen(a: Any) -> np.ndarray:
    arr = np.array(a, dtype=np.float64)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class RobotConfig:
    """Joint table and robot settings, arrays in config (action-vector) order.

    Build with :meth:`load`; the constructor validates everything and raises
    :class:`RobotConfigError` with a clear message on inconsistent input.
    """

    joint_names: tuple[str, ...]
    groups: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    vel_limit: np.ndarray
    effort: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    rest: np.ndarray
    fps: int
    chunk: int
    history: int
    couplings: tuple[Coupling, ...]
    collision: CollisionSettings
    description: dict = field(repr=False, compare=False)
    source: Path | None = field(default=None, compare=False)
    # gesture caps per joint (robot.yaml ``caps``): velocity min(cap, vel_limit), acceleration;
    # None = no caps section: the motors' velocity limits and no acceleration limit
    cap_vel: np.ndarray | None = None
    cap_acc: np.ndarray | None = None
    # robot.yaml ``ros_joint_suffix``: the names on robot-facing ROS topics are joint name + suffix
    ros_joint_suffix: str = "_joint"

    def __post_init__(self) -> None:
        n = len(self.joint_names)
        if n != ACTION_DIM:
            raise RobotConfigError(f"robot.yaml lists {n} joints; the action space needs {ACTION_DIM}")
        if len(set(self.joint_names)) != n:
            dup = sorted({j for j in self.joint_names if self.joint_names.count(j) > 1})
            raise RobotConfigError(f"duplicate joint names: {dup}")
        if len(self.groups) != n:
            raise RobotConfigError(f"{len(self.groups)} groups for {n} joints")
        bad = [(j, g) for j, g in zip(self.joint_names, self.groups) if g not in GROUPS]
        if bad:
            raise RobotConfigError(f"unknown joint group(s) {bad}; known: {GROUPS}")
        for name in ("lower", "upper", "vel_limit", "effort", "kp", "kd", "rest"):
            arr = getattr(self, name)
            object.__setattr__(self, name, _frozen(arr))
            if getattr(self, name).shape != (n,):
                raise RobotConfigError(f"{name} has shape {np.shape(arr)}, expected ({n},)")
            if not np.all(np.isfinite(getattr(self, name))):
                raise RobotConfigError(f"{name} contains NaN/Inf")
        cap_vel = np.array(self.vel_limit if self.cap_vel is None else np.minimum(self.cap_vel, self.vel_limit), float)
        cap_acc = np.full(n, np.inf) if self.cap_acc is None else np.array(self.cap_acc, float)
        if self.cap_vel is not None:  # a coupled joint moves ratio x its driver: so may its caps
            for c in self.couplings:
                if c.joint in self.joint_names and c.of in self.joint_names:
                    i, d = self.joint_names.index(c.joint), self.joint_names.index(c.of)
                    cap_vel[i] = min(self.vel_limit[i], c.ratio * cap_vel[d])
                    cap_acc[i] = c.ratio * cap_acc[d]
        for name, arr in (("cap_vel", cap_vel), ("cap_acc", cap_acc)):
            if arr.shape != (n,) or np.any(np.isnan(arr)) or np.any(arr <= 0):
                raise RobotConfigError(f"caps: {name} needs one positive number per joint")
            object.__setattr__(self, name, _frozen(arr))
        for i, j in enumerate(self.joint_names):
            if not self.lower[i] < self.upper[i]:
                raise RobotConfigError(f"{j}: lower {self.lower[i]} is not below upper {self.upper[i]}")
            if not self.lower[i] <= self.rest[i] <= self.upper[i]:
                raise RobotConfigError(f"{j}: rest {self.rest[i]} outside [{self.lower[i]}, {self.upper[i]}]")
            for name in ("vel_limit", "effort"):
                if getattr(self, name)[i] <= 0:
                    raise RobotConfigError(f"{j}: {name} must be positive")
            if self.kp[i] < 0 or self.kd[i] < 0:
                raise RobotConfigError(f"{j}: kp/kd must be non-negative")
        for c in self.couplings:
            for ref in (c.joint, c.of):
                if ref not in self.joint_names:
                    raise RobotConfigError(f"coupling {c.joint} -> {c.of}: unknown joint {ref!r}")
            if c.joint == c.of:
                raise RobotConfigError(f"coupling of {c.joint} refers to itself")
            if not np.isfinite(c.ratio) or c.ratio <= 0:
                raise RobotConfigError(f"coupling {c.joint}: ratio must be a positive number")
        drivers = {c.of for c in self.couplings}
        chained = [c.joint for c in self.couplings if c.joint in drivers]
        if chained:
            raise RobotConfigError(f"coupled joints may not drive others: {chained}")
        for key in ("fps", "chunk", "history"):
            if int(getattr(self, key)) <= 0:
                raise RobotConfigError(f"motion.{key} must be a positive integer")
        cs = self.collision
        if not (cs.dist_th >= 0 and cs.margin > cs.dist_th):
            raise RobotConfigError("collision: need 0 <= dist_th < margin")

    # ------------------------------------------------------------------ construction
    @classmethod
    def load(cls, path: str | Path | None = None) -> RobotConfig:
        """Read ``robot.yaml`` (default: ``paths.config_path("robot.yaml")``)."""
        raw, source = read_yaml(path, "robot.yaml", RobotConfigError)
        return cls.from_dict(raw, source=source)

    @classmethod
    def from_dict(cls, raw: dict, source: Path | None = None) -> RobotConfig:
        if not isinstance(raw, dict) or "joints" not in raw:
            raise RobotConfigError(f"{source or 'robot config'}: expected a mapping with 'joints'")
        joints = raw["joints"]
        required = ("name", "group", "lower", "upper", "velocity", "effort", "kp", "kd", "rest")
        for k, j in enumerate(joints):
            missing = [r for r in required if r not in j]
            if missing:
                raise RobotConfigError(f"joint #{k} ({j.get('name', '?')}): missing {missing}")

        def col(key: str) -> list[float]:
            try:
                return [float(j[key]) for j in joints]
            except (TypeError, ValueError) as exc:
                raise RobotConfigError(f"joint field {key!r} must be numeric: {exc}") from exc

        couplings = []
        for j in joints:
            c = j.get("coupling")
            if c is not None:
                if not isinstance(c, dict) or "of" not in c or "ratio" not in c:
                    raise RobotConfigError(f"{j['name']}: coupling needs 'of' and 'ratio'")
                couplings.append(Coupling(j["name"], str(c["of"]), float(c["ratio"])))
        motion = raw.get("motion", {})
        col_raw = raw.get("collision", {})
        try:
            collision = CollisionSettings(
                dist_th=float(col_raw["dist_th"]),
                margin=float(col_raw["margin"]),
                contact_threshold=float(col_raw["contact_threshold"]),
                exclude=tuple((str(a), str(b)) for a, b in col_raw.get("exclude", []) or []),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise RobotConfigError(f"collision section incomplete or malformed: {exc!r}") from exc
        cap_vel, cap_acc = _caps(raw.get("caps"), [str(j["group"]) for j in joints])
        return cls(
            joint_names=tuple(str(j["name"]) for j in joints),
            groups=tuple(str(j["group"]) for j in joints),
            lower=col("lower"),
            upper=col("upper"),
            vel_limit=col("velocity"),
            effort=col("effort"),
            kp=col("kp"),
            kd=col("kd"),
            rest=col("rest"),
            fps=int(motion.get("fps", 30)),
            chunk=int(motion.get("chunk", 30)),
            history=int(motion.get("history", 60)),
            couplings=tuple(couplings),
            collision=collision,
            description=raw.get("description", {}),
            source=source,
            cap_vel=cap_vel,
            cap_acc=cap_acc,
            ros_joint_suffix=str(raw.get("ros_joint_suffix", "_joint") or ""),
        )

    # ------------------------------------------------------------------ lookups
    @property
    def dim(self) -> int:
        return len(self.joint_names)

    @property
    def ros_joint_names(self) -> tuple[str, ...]:
        """The names on robot-facing topics (/robot/joint_cmd, /joint_states, /robot/motor_cmd):
        Unitree's G1 description names (``left_shoulder_pitch_joint``), in config order."""
        return tuple(n + self.ros_joint_suffix for n in self.joint_names)

    def index(self, name: str) -> int:
        try:
            return self.joint_names.index(name)
        except ValueError:
            raise KeyError(f"unknown joint {name!r}") from None

    def indices(self, *groups: str) -> np.ndarray:
        """Config indices of the joints in the given group(s), in config order."""
        unknown = [g for g in groups if g not in GROUPS]
        if unknown:
            raise KeyError(f"unknown group(s) {unknown}; known: {GROUPS}")
        return np.array([i for i, g in enumerate(self.groups) if g in groups], dtype=np.intp)

    @property
    def hand_indices(self) -> np.ndarray:
        return self.indices(*HAND_GROUPS)

    @property
    def upper_body_indices(self) -> np.ndarray:
        return self.indices(*UPPER_BODY_GROUPS)

    @property
    def coupled_indices(self) -> np.ndarray:
        """Indices of joints that follow another joint (the real hand does not drive them)."""
        return np.array([self.index(c.joint) for c in self.couplings], dtype=np.intp)

    # ------------------------------------------------------------------ helpers
    def clip(self, q: np.ndarray) -> np.ndarray:
        """Clip positions (..., D) to the joint limits; NaN entries are replaced by the rest pose."""
        q = np.asarray(q, dtype=np.float64)
        if q.shape[-1] != self.dim:
            raise ValueError(f"expected last dimension {self.dim}, got shape {q.shape}")
        q = np.where(np.isfinite(q), q, np.broadcast_to(self.rest, q.shape))
        return np.clip(q, self.lower, self.upper)

    def apply_coupling(self, q: np.ndarray) -> np.ndarray:
        """Copy of ``q`` (..., D) with every coupled joint set to ratio x its driver (then clipped)."""
        q = np.array(q, dtype=np.float64, copy=True)
        if q.shape[-1] != self.dim:
            raise ValueError(f"expected last dimension {self.dim}, got shape {q.shape}")
        for c in self.couplings:
            i, k = self.index(c.joint), self.index(c.of)
            q[..., i] = np.clip(c.ratio * q[..., k], self.lower[i], self.upper[i])
        return q

    def mujoco_model(self) -> MujocoRobot:
        """Load the committed MJCF and map config order to MuJoCo qpos / dof / actuator addresses."""
        import mujoco

        from robogesture.sim.description import model_path

        model = mujoco.MjModel.from_xml_path(str(model_path()))
        return MujocoRobot.from_model(model, self)


@dataclass(frozen=True)
class MujocoRobot:
    """A loaded MjModel plus index arrays in config order (``q_config[i]`` <-> ``qpos[qpos_index[i]]``)."""

    model: mujoco.MjModel
    joint_ids: np.ndarray
    qpos_index: np.ndarray
    dof_index: np.ndarray
    actuator_index: np.ndarray

    @classmethod
    def from_model(cls, model: mujoco.MjModel, cfg: RobotConfig) -> MujocoRobot:
        import mujoco

        jids, qadr, dadr, aids = [], [], [], []
        for name in cfg.joint_names:
            jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
            aid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
            if jid < 0 or aid < 0:
                raise RobotConfigError(f"MJCF has no joint/actuator named {name!r}: regenerate it")
            jids.append(jid)
            qadr.append(model.jnt_qposadr[jid])
            dadr.append(model.jnt_dofadr[jid])
            aids.append(aid)
        return cls(model, *(np.array(a, dtype=np.intp) for a in (jids, qadr, dadr, aids)))

    def set_q(self, data: mujoco.MjData, q: np.ndarray) -> None:
        """Write config-order positions into ``data.qpos`` (no kinematics run)."""
        data.qpos[self.qpos_index] = q

    def get_q(self, data: mujoco.MjData) -> np.ndarray:
        return data.qpos[self.qpos_index].copy()


class JointOrder:
    """Maps a message's joint names onto the config order; caches the mapping per name list.

    :meth:`indices` returns, for a list of names, the position in the message of each config
    joint, or raises ``ValueError`` naming the unknown and missing joints. ``aliases`` (one per
    joint, same order) are accepted in place of the names, e.g. the config names without
    robot.yaml's ``ros_joint_suffix`` on a topic that speaks Unitree's names.
    """

    def __init__(self, joint_names: Sequence[str], aliases: Sequence[str] = ()) -> None:
        self.names = tuple(joint_names)
        if aliases and len(aliases) != len(self.names):
            raise ValueError(f"{len(aliases)} aliases for {len(self.names)} joint names")
        self._canonical = {a: n for a, n in zip(aliases, self.names)} | {n: n for n in self.names}
        self._cache: dict[tuple[str, ...], np.ndarray | None] = {self.names: None}  # None: identity

    def indices(self, names: Sequence[str]) -> np.ndarray | None:
        """``perm`` such that ``values[perm]`` is in config order (``None`` when already in order)."""
        given = tuple(names)
        if given in self._cache:
            return self._cache[given]
        key = tuple(self._canonical.get(n, n) for n in given)
        unknown = sorted(set(key) - set(self.names))
        missing = [n for n in self.names if n not in set(key)]
        if unknown or missing or len(key) != len(self.names):
            dup = len(key) != len(set(key))
            raise ValueError(
                "joint names do not match the robot config"
                + (f"; unknown {unknown[:5]}{'...' if len(unknown) > 5 else ''}" if unknown else "")
                + (f"; missing {missing[:5]}{'...' if len(missing) > 5 else ''}" if missing else "")
                + ("; duplicates" if dup else "")
            )
        where = {n: i for i, n in enumerate(key)}
        perm = np.array([where[n] for n in self.names], dtype=np.intp)
        if np.array_equal(perm, np.arange(len(perm))):
            perm = None
        if len(self._cache) < 64:
            self._cache[given] = perm
        return perm

    def reorder(self, names: Sequence[str], values: Sequence[float], what: str = "values") -> np.ndarray:
        """``values`` (one per name) in config order as float64; raises ValueError when invalid."""
        a = np.asarray(values, dtype=np.float64)
        if a.shape != (len(names),):
            raise ValueError(f"{what}: {a.size} values for {len(names)} joint names")
        perm = self.indices(names)
        return a if perm is None else a[perm]
