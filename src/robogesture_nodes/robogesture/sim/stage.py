"""The MuJoCo stand-in for the G1 + BrainCo hands (ROS-free; the ``sim`` node wraps it).

- the committed MJCF (``RobotConfig.mujoco_model()``): pelvis welded to the world, 41 hinge joints
  driven by torque motors, timestep 0.002 s (500 Hz physics);
- each physics step applies ``tau = kp (q* - q) + kd (dq* - dq) + tau_ff``, clipped to the effort
  limits, from the latest targets (:meth:`SimStage.set_targets`, e.g. a bridge MotorCommand); the
  targets are held between commands, as a motor driver holds its last command;
- until the first targets arrive the sim holds its initial pose with the config gains plus its own
  gravity compensation (a powered robot standing by), so a late bridge does not find the arms
  fallen;
- measured q / dq / applied torque in config order;
- self-contacts: :meth:`check_contacts` counts the collision pairs deeper than the Col metric's
  threshold (``robogesture.collision``, -0.01 m) and the frames that have any;
- optional video: :meth:`record_frame` keeps poses at ``video_fps`` of sim time and
  :meth:`write_video` renders them offscreen (``robogesture.sim.render``) to an mp4.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from robogesture.robot import RobotConfig

DEFAULT_TIMESTEP = 0.002  # s: 500 Hz physics


class SimStage:
    """MuJoCo G1 + BrainCo driven by per-joint PD targets.

    Parameters
    ----------
    cfg:
        Robot config (default: ``RobotConfig.load()``).
    timestep:
        Physics step (s); at most 0.002 (>= 500 Hz).
    initial_q:
        Initial pose (config order); default the rest pose.
    contacts:
        Build the self-collision model for :meth:`check_contacts` (costs ~0.1 s at start).
    """

    def __init__(
        self,
        cfg: RobotConfig | None = None,
        timestep: float = DEFAULT_TIMESTEP,
        initial_q: np.ndarray | None = None,
        contacts: bool = True,
    ) -> None:
        if not 0 < timestep <= DEFAULT_TIMESTEP:
            raise ValueError(f"timestep must be in (0, {DEFAULT_TIMESTEP}] s (>= 500 Hz physics), got {timestep}")
        self.cfg = cfg or RobotConfig.load()
        self.robot = self.cfg.mujoco_model()
        self.model = self.robot.model
        if np.any(self.model.jnt_type == mujoco.mjtJoint.mjJNT_FREE):
            raise ValueError("the model has a free joint: the sim expects the pelvis fixed to the world")
        self.model.opt.timestep = timestep
        self.data = mujoco.MjData(self.model)
        q0 = self.cfg.rest if initial_q is None else self.cfg.clip(initial_q)
        self.robot.set_q(self.data, q0)
        mujoco.mj_forward(self.model, self.data)
        self._qi, self._di, self._ai = self.robot.qpos_index, self.robot.dof_index, self.robot.actuator_index
        n = self.cfg.dim
        self.q_target = q0.copy()
        self.dq_target = np.zeros(n)
        self.kp = self.cfg.kp.copy()
        self.kd = self.cfg.kd.copy()
        self.tau_ff = np.zeros(n)
        self.own_gravity = True  # until the first set_targets
        self.effort = np.zeros(n)
        self.steps = 0
        self.commands = 0
        self.collision = None
        if contacts:
            from robogesture.collision import CollisionModel

            self.collision = CollisionModel(self.cfg)
        self.contact_frames = 0
        self.checked_frames = 0
        self.max_contact_pairs = 0
        self.last_contacts: list[str] = []
        self.video_fps: float | None = None
        self.video_frames: list[np.ndarray] = []
        self._next_frame_t = 0.0

    # ------------------------------------------------------------------ state
    @property
    def time(self) -> float:
        return float(self.data.time)

    @property
    def timestep(self) -> float:
        return float(self.model.opt.timestep)

    @property
    def q(self) -> np.ndarray:
        return self.data.qpos[self._qi].copy()

    @property
    def dq(self) -> np.ndarray:
        return self.data.qvel[self._di].copy()

    # ------------------------------------------------------------------ control
    def set_targets(self, q, dq, kp, kd, tau) -> None:
        """New PD targets (config order); raises ValueError (keeping the old ones) if any is invalid."""
        n = self.cfg.dim
        arrays = [np.asarray(a, dtype=np.float64) for a in (q, dq, kp, kd, tau)]
        for name, a in zip(("q", "dq", "kp", "kd", "tau"), arrays, strict=True):
            if a.shape != (n,):
                raise ValueError(f"{name} has shape {a.shape}, expected ({n},)")
            if not np.all(np.isfinite(a)):
                raise ValueError(f"{name} contains NaN/Inf")
        q, dq, kp, kd, tau = arrays
        if np.any(kp < 0) or np.any(kd < 0):
            raise ValueError("kp and kd must be non-negative")
        self.q_target, self.dq_target, self.kp, self.kd, self.tau_ff = q, dq, kp, kd, tau
        self.own_gravity = False
        self.commands += 1

    def step(self, n: int = 1) -> None:
        """Advance ``n`` physics steps with the PD law on the current targets."""
        m, d = self.model, self.data
        lim = self.cfg.effort
        for _ in range(n):
            q, dq = d.qpos[self._qi], d.qvel[self._di]
            tau = self.kp * (self.q_target - q) + self.kd * (self.dq_target - dq) + self.tau_ff
            if self.own_gravity:
                tau = tau + d.qfrc_bias[self._di]
            self.effort = np.clip(tau, -lim, lim)
            d.ctrl[self._ai] = self.effort
            mujoco.mj_step(m, d)
            self.steps += 1
            if self.video_fps is not None and d.time + 1e-9 >= self._next_frame_t:
                self.video_frames.append(d.qpos[self._qi].copy())
                self._next_frame_t += 1.0 / self.video_fps

    # ------------------------------------------------------------------ self-contacts
    def check_contacts(self) -> int:
        """Number of collision pairs deeper than the contact threshold now; counts the frame."""
        if self.collision is None:
            raise RuntimeError("SimStage was built with contacts=False")
        found = self.collision.contacts(self.q)
        self.checked_frames += 1
        if found:
            self.contact_frames += 1
        self.max_contact_pairs = max(self.max_contact_pairs, len(found))
        self.last_contacts = [f"{p.name1}|{p.name2}" for p, _ in found]
        return len(found)

    # ------------------------------------------------------------------ video
    def start_recording(self, fps: float = 30.0) -> None:
        """Keep one pose every ``1 / fps`` s of sim time from now on."""
        if not fps > 0:
            raise ValueError(f"video fps must be positive, got {fps}")
        self.video_fps = float(fps)
        self.video_frames = [self.q]
        self._next_frame_t = self.time + 1.0 / fps

    def write_video(
        self, path: str | Path, width: int = 640, height: int = 480, camera: str = "front34", progress: bool = False
    ) -> Path:
        """Render the recorded poses to an H.264 mp4 at the recording fps."""
        if self.video_fps is None or not self.video_frames:
            raise RuntimeError("nothing recorded: call start_recording() before stepping")
        from robogesture.sim.render import Renderer

        with Renderer(width, height, camera=camera, cfg=self.cfg) as r:
            return r.render_trajectory(np.array(self.video_frames), self.video_fps, path, progress=progress)


def bench_sim_bridge(quick: bool = False) -> dict:
    """``robogesture bench`` component: bridge tick (with gravity feed-forward) and sim step costs (ms)."""
    from robogesture.bridge import BridgeConfig, G1Bridge, GravityCompensation
    from robogesture.timing import time_calls

    cfg = RobotConfig.load()
    sim = SimStage(cfg, contacts=True)
    bridge = G1Bridge(cfg, BridgeConfig(), feedforward=GravityCompensation(sim.robot))
    n = 200 if quick else 2000
    t = [0.0]
    bridge.tick(0.0, sim.q)

    def tick() -> None:
        t[0] += 0.005
        if round(t[0] / 0.005) % 6 == 0:  # a 30 Hz command every 6th 200 Hz tick
            bridge.command(t[0], cfg.rest + 0.1 * np.sin(t[0]), now=t[0])
        o = bridge.tick(t[0], sim.q)
        sim.set_targets(o.q, o.dq, o.kp, o.kd, o.tau)

    return {
        "bridge_tick_ms": time_calls(tick, repeats=n),
        "physics_step_ms": time_calls(lambda: sim.step(1), repeats=n),
        "contact_check_ms": time_calls(sim.check_contacts, repeats=max(50, n // 10)),
        "physics_hz": 1.0 / sim.timestep,
        "control_hz": bridge.config.control_rate,
    }
