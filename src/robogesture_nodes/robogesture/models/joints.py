"""The joint space the generator predicts in: names (config order), limits, which dims are hands.

The robot config (config/robot.yaml) is the one source of truth; the training run copies its joint
names, limits and hand mask into a :class:`JointSpace` that is stored with the generator's
checkpoint, so a shipped generator always says which joint order it produces.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

# rad: raw generator output may touch a limit the data rests on; past it by more than this is an
# overshoot (the evaluation counts them, `robogesture ship` refuses a model with any)
LIMIT_TOLERANCE = 0.05


@dataclass(frozen=True)
class JointSpace:
    names: tuple[str, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    hand: tuple[bool, ...]  # True for hand (finger) joints: spatial loss weight W_s
    # (joint, driver, ratio) index triples: joint = ratio x driver on the real hand (config/robot.yaml
    # couplings); empty for joint spaces stored before couplings were recorded
    couplings: tuple[tuple[int, int, float], ...] = ()

    def __post_init__(self) -> None:
        n = len(self.names)
        if n == 0:
            raise ValueError("JointSpace needs at least one joint")
        if not (len(self.lower) == len(self.upper) == len(self.hand) == n):
            raise ValueError(
                f"JointSpace: {n} names but {len(self.lower)} lower, {len(self.upper)} upper, "
                f"{len(self.hand)} hand flags"
            )
        if len(set(self.names)) != n:
            raise ValueError("JointSpace: joint names must be unique")
        lo, hi = np.asarray(self.lower, float), np.asarray(self.upper, float)
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(lo <= hi)):
            raise ValueError("JointSpace: limits must be finite with lower <= upper")
        coupled = [c[0] for c in self.couplings]
        for j, d, r in self.couplings:
            if not (0 <= j < n and 0 <= d < n and j != d and np.isfinite(r) and r > 0):
                raise ValueError(f"JointSpace: bad coupling {(j, d, r)}")
        if len(set(coupled)) != len(coupled) or set(coupled) & {c[1] for c in self.couplings}:
            raise ValueError("JointSpace: a joint is coupled twice, or a coupled joint drives another")

    @property
    def dim(self) -> int:
        return len(self.names)

    @property
    def coupled(self) -> tuple[bool, ...]:
        """True for joints that follow a driver joint (rebuilt from it, never generated freely)."""
        out = [False] * self.dim
        for j, _, _ in self.couplings:
            out[j] = True
        return tuple(out)

    def apply_couplings(self, positions: np.ndarray) -> np.ndarray:
        """A copy of ``positions`` (..., D) with every coupled joint set to ratio x its driver."""
        q = np.array(positions, copy=True)
        for j, d, r in self.couplings:
            q[..., j] = r * q[..., d]
        return q

    @classmethod
    def create(
        cls,
        names: Sequence[str],
        lower: Sequence[float],
        upper: Sequence[float],
        hand: Sequence[bool],
        couplings: Sequence[Sequence[Any]] = (),
    ) -> JointSpace:
        return cls(
            tuple(str(n) for n in names),
            tuple(float(x) for x in lower),
            tuple(float(x) for x in upper),
            tuple(bool(h) for h in hand),
            tuple((int(j), int(d), float(r)) for j, d, r in couplings),
        )

    @classmethod
    def placeholder(cls, num_body: int = 17, num_hand: int = 24, limit: float = 3.0) -> JointSpace:
        """Generic names and symmetric limits, for random-weight benchmarks and tests only."""
        names = [f"body_{i:02d}" for i in range(num_body)] + [f"hand_{i:02d}" for i in range(num_hand)]
        n = num_body + num_hand
        return cls.create(names, [-limit] * n, [limit] * n, [False] * num_body + [True] * num_hand)

    @classmethod
    def from_robot(cls, robot: Any) -> JointSpace:
        """From a :class:`robogesture.robot.RobotConfig` (joint order, limits, hand groups)."""
        hand = set(int(i) for i in robot.hand_indices)
        index = {n: i for i, n in enumerate(robot.joint_names)}
        couplings = [(index[c.joint], index[c.of], c.ratio) for c in robot.couplings]
        return cls.create(robot.joint_names, robot.lower, robot.upper, [i in hand for i in range(robot.dim)], couplings)

    @classmethod
    def from_robot_config(cls, path: str | None = None) -> JointSpace:
        """Load config/robot.yaml (or ``path``) and build the joint space from it."""
        from robogesture.robot import RobotConfig

        return cls.from_robot(RobotConfig.load(path))

    def limit_violations(self, positions: np.ndarray, tol: float = 0.0) -> int:
        """Number of values of a (frames, D) array outside [lower - tol, upper + tol]."""
        q = np.asarray(positions, dtype=np.float64)
        lo = np.asarray(self.lower) - tol
        hi = np.asarray(self.upper) + tol
        return int(np.count_nonzero((q < lo) | (q > hi)))

    def overshoot(self, positions: np.ndarray) -> np.ndarray:
        """(frames, D) distance of each value outside [lower, upper] (0 inside)."""
        q = np.asarray(positions, dtype=np.float64)
        return np.maximum(np.maximum(np.asarray(self.lower) - q, q - np.asarray(self.upper)), 0.0)

    def to_dict(self) -> dict[str, Any]:
        return {
            "names": list(self.names),
            "lower": list(self.lower),
            "upper": list(self.upper),
            "hand": list(self.hand),
            "couplings": [list(c) for c in self.couplings],
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> JointSpace:
        try:
            return cls.create(data["names"], data["lower"], data["upper"], data["hand"], data.get("couplings", ()))
        except KeyError as exc:
            raise ValueError(f"JointSpace dict lacks {exc}") from exc
