"""``config/filter.yaml`` as a validated frozen dataclass (the filter's one loader)."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from robogesture.config_files import read_yaml
from robogesture.robot import GROUPS, RobotConfig

SMOOTHING_TARGETS = ("extrapolated", "previous")
NONFINITE_POLICIES = ("previous", "hold")
# OSQP 1.x settings the filter lets the YAML set (anything else is rejected with a clear message)
SOLVER_KEYS = {
    "eps_abs": float,
    "eps_rel": float,
    "eps_prim_inf": float,
    "eps_dual_inf": float,
    "max_iter": int,
    "rho": float,
    "sigma": float,
    "alpha": float,
    "adaptive_rho": bool,
    "adaptive_rho_interval": int,
    "adaptive_rho_tolerance": float,
    "check_termination": int,
    "polishing": bool,
    "polish_refine_iter": int,
    "scaling": int,
    "warm_starting": bool,
    "scaled_termination": bool,
    "delta": float,
}


class FilterConfigError(ValueError):
    """filter.yaml is malformed or inconsistent."""


@dataclass(frozen=True)
class FilterConfig:
    """Settings of :class:`robogesture.safety.SafetyFilter` (see config/filter.yaml for meanings).

    ``weights`` maps ``velocity`` / ``tracking`` / ``smoothing`` to ``{group or "default": weight}``;
    :meth:`joint_weights` resolves them to per-joint arrays for a robot config.
    """

    weights: dict[str, dict[str, float]]
    smoothing_target: str = "extrapolated"
    dist_th: float = 0.005
    activation_margin: float = 0.04
    row_buffer: float = 0.01
    row_tiers: tuple[int, ...] = (12, 24, 48)
    slack_linear: float = 100.0
    slack_quadratic: float = 100.0
    corrective_below: float = 0.002
    corrective_iterations: int = 2
    accept_min_distance: float = 0.0
    line_search: tuple[float, ...] = (0.5, 0.25)
    nonfinite_reference: str = "previous"
    retry_cold: bool = True
    velocity_scale: float = 1.0
    velocity_caps: bool = False
    solver: dict[str, Any] = field(default_factory=dict)
    source: Path | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        for term in ("velocity", "tracking", "smoothing"):
            table = self.weights.get(term)
            if not isinstance(table, dict) or "default" not in table:
                raise FilterConfigError(f"weights.{term} must be a mapping with a 'default' entry")
            for group, w in table.items():
                if group != "default" and group not in GROUPS:
                    raise FilterConfigError(f"weights.{term}: unknown group {group!r}; known: {GROUPS}")
                if not (np.isfinite(w) and w >= 0):
                    raise FilterConfigError(f"weights.{term}.{group} must be a finite number >= 0")
        if not self.weights["tracking"]["default"] > 0:
            raise FilterConfigError("weights.tracking.default must be > 0")
        if self.smoothing_target not in SMOOTHING_TARGETS:
            raise FilterConfigError(f"smoothing_target must be one of {SMOOTHING_TARGETS}")
        if self.nonfinite_reference not in NONFINITE_POLICIES:
            raise FilterConfigError(f"fallback.nonfinite_reference must be one of {NONFINITE_POLICIES}")
        if not (0 <= self.dist_th < self.activation_margin):
            raise FilterConfigError("need 0 <= dist_th < activation_margin")
        if not self.row_buffer >= 0:
            raise FilterConfigError("row_buffer must be >= 0")
        if (
            not self.row_tiers
            or any(k < 1 for k in self.row_tiers)
            or list(self.row_tiers) != sorted(set(self.row_tiers))
        ):
            raise FilterConfigError("row_tiers must be a non-empty increasing list of positive row counts")
        if not (self.slack_linear >= 0 and self.slack_quadratic > 0):
            raise FilterConfigError("need slack.linear >= 0 and slack.quadratic > 0")
        if self.corrective_iterations < 0:
            raise FilterConfigError("corrective.max_iterations must be >= 0")
        if not all(0 < a < 1 for a in self.line_search):
            raise FilterConfigError("line_search fractions must lie in (0, 1)")
        if not self.velocity_scale > 0:
            raise FilterConfigError("velocity_scale must be > 0")
        unknown = sorted(set(self.solver) - set(SOLVER_KEYS))
        if unknown:
            raise FilterConfigError(f"unknown solver setting(s) {unknown}; known: {sorted(SOLVER_KEYS)}")

    # ------------------------------------------------------------------ construction
    @classmethod
    def load(cls, path: str | Path | None = None) -> FilterConfig:
        """Read ``filter.yaml`` (default: ``paths.config_path("filter.yaml")``)."""
        raw, source = read_yaml(path, "filter.yaml", FilterConfigError)
        return cls.from_dict(raw, source=source)

    @classmethod
    def from_dict(cls, raw: dict, source: Path | None = None) -> FilterConfig:
        if not isinstance(raw, dict):
            raise FilterConfigError(f"{source or 'filter config'}: expected a mapping")
        try:
            weights = {
                t: {str(g): float(w) for g, w in (raw["weights"][t] or {}).items()}
                for t in ("velocity", "tracking", "smoothing")
            }
            slack = raw.get("slack", {}) or {}
            corr = raw.get("corrective", {}) or {}
            fb = raw.get("fallback", {}) or {}
            solver = {}
            for k, v in (raw.get("solver", {}) or {}).items():
                solver[k] = SOLVER_KEYS[k](v) if k in SOLVER_KEYS else v
            return cls(
                weights=weights,
                smoothing_target=str(raw.get("smoothing_target", "extrapolated")),
                dist_th=float(raw.get("dist_th", 0.005)),
                activation_margin=float(raw.get("activation_margin", 0.04)),
                row_buffer=float(raw.get("row_buffer", 0.01)),
                row_tiers=tuple(int(k) for k in raw.get("row_tiers", (12, 24, 48)) or ()),
                slack_linear=float(slack.get("linear", 100.0)),
                slack_quadratic=float(slack.get("quadratic", 100.0)),
                corrective_below=float(corr.get("below", 0.002)),
                corrective_iterations=int(corr.get("max_iterations", 2)),
                accept_min_distance=float(raw.get("accept_min_distance", 0.0)),
                line_search=tuple(float(a) for a in raw.get("line_search", (0.5, 0.25)) or ()),
                nonfinite_reference=str(fb.get("nonfinite_reference", "previous")),
                retry_cold=bool(fb.get("retry_cold", True)),
                velocity_scale=float(raw.get("velocity_scale", 1.0)),
                velocity_caps=bool(raw.get("velocity_caps", False)),
                solver=solver,
                source=source,
            )
        except FilterConfigError:
            raise
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise FilterConfigError(f"{source or 'filter config'} malformed: {exc!r}") from exc

    def with_overrides(self, **changes: Any) -> FilterConfig:
        """A copy with some fields replaced (validated again)."""
        return replace(self, **changes)

    @property
    def max_rows(self) -> int:
        return self.row_tiers[-1]

    # ------------------------------------------------------------------ per-joint values
    def joint_weights(self, cfg: RobotConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(W1, W2, W3) as per-joint arrays in config order."""

        def resolve(term: str) -> np.ndarray:
            table = self.weights[term]
            return np.array([table.get(g, table["default"]) for g in cfg.groups], dtype=np.float64)

        return resolve("velocity"), resolve("tracking"), resolve("smoothing")

    def check_against(self, cfg: RobotConfig) -> None:
        """Consistency with robot.yaml: rows are only built from distances inside its margin."""
        if self.activation_margin > cfg.collision.margin:
            raise FilterConfigError(
                f"activation_margin {self.activation_margin} exceeds robot.yaml collision.margin "
                f"{cfg.collision.margin} (distances beyond it are not computed)"
            )
        if self.dist_th < cfg.collision.contact_threshold:
            raise FilterConfigError("dist_th is below the Col metric's contact threshold")
