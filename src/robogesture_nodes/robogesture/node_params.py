"""The nodes' parameters, one dataclass per node (ROS-free).

Defaults, types, ranges and descriptions live here only: a node declares its parameters from its
class (``robogesture_nodes.params.NodeParams``), offline tools read a params file into the same
class (``load_params(G1BridgeParams, "g1_bridge")`` reads config/g1_bridge.yaml). The YAML files
carry the commented values a deployment uses. ``runtime=True`` marks the parameters a running node
applies from its next control tick or chunk, e.g. ``ros2 param set /g1_bridge vel_scale 0.5``;
every other one is read-only (read once at start).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from robogesture.bridge.bridge import ESTOP_MODES, BridgeConfig
from robogesture.bridge.interpolation import METHODS
from robogesture.dialogue.style import AMPLITUDE_RANGE
from robogesture.models.config import GUIDANCE_MODES, RUNTIMES
from robogesture.models.degrade import ORDERS
from robogesture.params import load_params, param
from robogesture.playout import LATE_POLICIES

__all__ = ["G1BridgeParams", "GeneratorParams", "MpcFilterParams", "UnitreeParams", "load_params"]

B = BridgeConfig  # its field defaults are the bridge's defaults
BACKENDS = ("sim", "unitree")
RESET_POSES_FILTER = ("measured", "rest")
RESET_POSES_GENERATOR = ("rest", "last")
NOISE_MODES = ("utterance_id", "counter", "entropy", "fixed")


@dataclass(frozen=True)
class UnitreeParams:
    """``unitree.*``: the real robot's backend (robogesture.bridge.unitree.UnitreeSettings)."""

    dds_domain: int = param(0, "Cyclone DDS domain of the robot (Unitree default 0)", lo=0, hi=232)
    interface: str = param("lo", "network interface for Cyclone DDS; lo = loopback only")
    allow_network: bool = param(False, "must be true (on the robot's own network) for any interface but lo")
    takeover_duration: float = param(3.0, "s: the arm_sdk blend weight ramps 0 -> 1", lo=0.0, lo_open=True)
    release_duration: float = param(2.0, "s: and 1 -> 0 on shutdown or release", lo=0.0, lo_open=True)
    hand_speed: float = param(1.0, "BrainCo dq (1.0 = maximum speed)", lo=0.0, hi=1.0, lo_open=True)
    lowstate_timeout: float = param(0.5, "s: older rt/lowstate counts as absent", lo=0.0, lo_open=True)
    hand_state_wait: float = param(1.0, "s after the first rt/lowstate to wait for both BrainCo states", lo=0.0)
    release_on_idle: bool = param(True, "hand the arms back (weight 1 -> 0) once the stream stopped and the "
                                  "bridge held for hold_duration; the next command takes them over again")  # fmt: skip

    def settings(self) -> dict[str, object]:
        """The UnitreeSettings fields (everything but release_on_idle, which is the node's)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "release_on_idle"}


@dataclass(frozen=True)
class G1BridgeParams:
    """g1_bridge (config/g1_bridge.yaml; docs/BRIDGE.md)."""

    backend: str = param("sim", "sim: MotorCommand on /robot/motor_cmd | unitree: LowCmd_ on rt/arm_sdk + BrainCo "
                         "hands (only when set explicitly)", choices=BACKENDS)  # fmt: skip
    control_rate: float = param(0.0, "Hz; 0 = the backend's default (sim 200, unitree 50)", lo=0.0)
    interpolation: str = param(B.interpolation, "between the 30 fps command frames", choices=METHODS)
    delay: float = param(B.delay, "s: commands are sampled at now - delay", lo=0.0)
    command_timeout: float = param(B.command_timeout, "s without a command -> HOLD", lo=0.0, lo_open=True)
    return_to_rest: bool = param(B.return_to_rest, "after a stream stops: hold hold_duration, then ramp to rest")
    hold_duration: float = param(B.hold_duration, "s holding the last pose before ramping to rest", lo=0.0)
    ramp_duration: float = param(B.ramp_duration, "s, the shortest ramp to rest", lo=0.0, lo_open=True)
    resume_duration: float = param(B.resume_duration, "s, the shortest blend into a (re)starting stream", lo=0.0)
    estop_mode: str = param(B.estop_mode, "hold: freeze the pose with the normal gains | damp: kp 0, "
                            "kd x damp_kd_scale", choices=ESTOP_MODES)  # fmt: skip
    damp_kd_scale: float = param(B.damp_kd_scale, "kd factor of the damp e-stop", lo=0.0)
    estop_latch_file: str = param("", "'' = $ROBOGESTURE_STATE_DIR/estop_latched.json")
    rt_priority: int = param(0, "SCHED_FIFO priority (1-99) of every thread of the bridge, so the e-stop and the "
                             "tick preempt the other nodes on a loaded CPU (root or CAP_SYS_NICE); 0 = normal "
                             "scheduling", lo=0, hi=99)  # fmt: skip
    vel_scale: float = param(B.vel_scale, "fraction of robot.yaml's velocity caps the limiter allows (from the "
                             "next control tick)", lo=0.0, hi=1.0, lo_open=True, runtime=True)  # fmt: skip
    gain_scale: float = param(B.gain_scale, "robot.yaml's kp x this, kd x its square root (the same damping "
                              "ratio), from the next control tick", lo=0.0, hi=1.0, lo_open=True,
                              runtime=True)  # fmt: skip
    max_lead: float = param(B.max_lead, "s: commands stamped further in the future are rejected", lo=0.0)
    gravity_ff: bool = param(True, "sim backend: MotorCommand.tau = gravity torque at the target")
    measured_timeout: float = param(0.5, "s: older /joint_states do not count as a measured pose", lo=0.0)
    robot_config: str = param("", "path of robot.yaml; '' = the project's config/robot.yaml")
    diagnostics_period: float = param(1.0, "s between /diagnostics reports", lo=0.0, lo_open=True)
    unitree: UnitreeParams = field(default_factory=UnitreeParams)

    def bridge_config(self, control_rate: float) -> BridgeConfig:
        """The stage's settings, at ``control_rate`` Hz (the backend's default when the parameter is 0)."""
        names = {f.name for f in dataclasses.fields(BridgeConfig)} - {"control_rate"}
        return BridgeConfig(control_rate=control_rate, **{n: getattr(self, n) for n in names})


@dataclass(frozen=True)
class MpcFilterParams:
    """mpc_filter (config/mpc_filter.yaml; docs/GRAPH.md). The filter's own settings are config/filter.yaml's;
    ``dist_th`` and ``activation_margin`` override two of them, also at run time."""

    playout_delay: float = param(1.5, "s added to the audio time of every frame (the initial delay when "
                                 "adaptive_playout is on)", lo=0.0)  # fmt: skip
    adaptive_playout: bool = param(True, "set the delay from the measured chain latency (p99 + playout_margin), "
                                   "from the next utterance on; false = playout_delay fixed")  # fmt: skip
    playout_margin: float = param(0.3, "s above the p99 of the measured need", lo=0.0)
    playout_release: int = param(300, "chunks a lower delay must be the target in a row before it is adopted "
                                 "(a higher one is adopted at once); 0 = follow the target down at once", lo=0)  # fmt: skip
    playout_min: float = param(1.0, "s; the adaptive delay's floor (the chunk is 1 s)", lo=0.0)
    playout_max: float = param(5.0, "s; the adaptive delay's ceiling", lo=0.0)
    adapt_after: int = param(5, "chunks measured before the first adaptation", lo=1)
    playout_stall_s: float = param(1.0, "s above the median need: a stall, learned only if it lasts 10 s or "
                                   "recurs 3 times a minute", lo=0.0, lo_open=True)  # fmt: skip
    late_policy: str = param("drop_late_frames", "drop_late_frames: skip a late chunk's past frames | "
                             "drop_chunk: drop it", choices=LATE_POLICIES)  # fmt: skip
    max_lag: float = param(1.0 / 30.0, "s: frames of an arriving chunk further past their playout time are "
                           "skipped (one frame at 30 fps)", lo=0.0)  # fmt: skip
    stale_after: float = param(0.2, "s: a due frame older than this is dropped, not published", lo=0.0)
    playout_priority: int = param(0, "SCHED_FIFO priority of the playout thread (1-99; CAP_SYS_NICE); 0 = normal",
                                  lo=0, hi=99)  # fmt: skip
    max_lead: float = param(30.0, "s: a chunk whose frame 0 would play further ahead is rejected", lo=0.0)
    reset_pose: str = param("measured", "the filter's start at a new utterance: measured (the queued or measured "
                            "pose) | rest", choices=RESET_POSES_FILTER)  # fmt: skip
    measured_timeout: float = param(0.5, "s: older /joint_states do not count as a measured pose", lo=0.0)
    count_prevented: bool = param(True, "also run the Col metric on the raw chunk (collision_frames_prevented)")
    gil_switch_interval: float = param(0.001, "s (sys.setswitchinterval) while filtering; 0 = Python's default",
                                       lo=0.0)  # fmt: skip
    robot_config: str = param("", "path of robot.yaml; '' = the project's config/robot.yaml")
    filter_config: str = param("", "path of filter.yaml; '' = the project's config/filter.yaml")
    velocity_caps: bool = param(True, "bound each frame's step by robot.yaml's gesture caps too (the stream goes "
                                "to the robot); false = filter.yaml's velocity_caps")  # fmt: skip
    dist_th: float = param(-1.0, "m: the filter keeps every checked pair this far apart (from the next chunk); "
                           "< 0 = filter.yaml's dist_th", lo=-1.0, runtime=True)  # fmt: skip
    activation_margin: float = param(-1.0, "m: pairs closer than this are candidates for a constraint row (from "
                                     "the next chunk; > dist_th, <= robot.yaml collision.margin); < 0 = "
                                     "filter.yaml's", lo=-1.0, runtime=True)  # fmt: skip
    diagnostics_period: float = param(1.0, "s between /diagnostics reports", lo=0.0, lo_open=True)

    def filter_overrides(self) -> dict[str, float]:
        """The FilterConfig fields these parameters set (the unset ones keep filter.yaml's)."""
        return {n: getattr(self, n) for n in ("dist_th", "activation_margin") if getattr(self, n) >= 0}


@dataclass(frozen=True)
class GeneratorParams:
    """generator (config/generator.yaml; docs/GRAPH.md). Inference settings default to the checkpoint's;
    the "unset" value of each (0, "", < 0) keeps it."""

    checkpoint: str = param("models/generator", "generator checkpoint directory (relative: from the project root)")
    steps: int = param(0, "ODE steps per chunk; 0 = the checkpoint's", lo=0)
    guidance: str = param("", "none | history | history_audio; '' = the checkpoint's (from the next chunk)",
                          choices=("", *GUIDANCE_MODES), runtime=True)  # fmt: skip
    history_scale: float = param(-1.0, "history guidance scale (from the next chunk); < 0 = the checkpoint's",
                                 lo=-1.0, runtime=True)  # fmt: skip
    audio_scale: float = param(-1.0, "audio guidance scale of history_audio (from the next chunk); < 0 = the "
                               "checkpoint's", lo=-1.0, runtime=True)  # fmt: skip
    noise_scale: float = param(0.0, "std of the initial noise; 0 = the checkpoint's", lo=0.0, hi=2.0)
    blend_frames: int = param(-1, "frames cross-faded at a chunk start; < 0 = the checkpoint's", lo=-1)
    seed: int = param(-1, "noise seed (chunk k of utterance u draws from seed, u, k); < 0 = the checkpoint's", lo=-1)
    noise: str = param("utterance_id", "noise per utterance: utterance_id (a hash of the id: reproducible offline) "
                       "| counter | entropy | fixed (every utterance the same, v1)", choices=NOISE_MODES)  # fmt: skip
    threads: int = param(0, "inference threads; 0 = 1 or 2, whichever is faster here (measured at start)", lo=0, hi=16)
    runtime: str = param("", "onnx | torch; '' = config/model.yaml's inference.runtime", choices=("", *RUNTIMES))
    reset_pose: str = param("rest", "history at a new utterance: rest | last", choices=RESET_POSES_GENERATOR)
    style_topic: str = param("/dialogue/style", "gesture styles by reply id; '' = off")
    amplitude: float = param(1.0, "the upper body's motion about rest x this (and x the reply's style amplitude), "
                             "from the next chunk; 0 = no upper-body gestures", lo=0.0, hi=AMPLITUDE_RANGE[1],
                             runtime=True)  # fmt: skip
    robot_config: str = param("", "robot.yaml path; '' = the project's")
    diagnostics_period: float = param(1.0, "s between /diagnostics reports", lo=0.0, lo_open=True)
    playout_delay: float = param(1.5, "s; the mpc_filter's initial playout delay (keep them equal; its adaptive "
                                 "delay then comes on /pipeline/playout_delay); 0 = never degrade", lo=0.0)  # fmt: skip
    deadline_margin: float = param(0.25, "s the filter and transport need before a chunk's first frame", lo=0.0)
    degrade: str = param("steps,passes", "when a deadline is in danger: steps,passes (fewer ODE steps first, then "
                         "one guidance pass) | passes,steps | off", choices=(*ORDERS, "off"))  # fmt: skip
    degrade_steps: int = param(2, "ODE steps of the degraded levels", lo=1)

    def inference_overrides(self) -> dict[str, object]:
        """The InferenceConfig fields these parameters set; "unset" values keep the checkpoint's."""
        out: dict[str, object] = {"num_threads": max(self.threads, 1)}
        if self.steps > 0:
            out["steps"] = self.steps
        if self.noise_scale > 0:
            out["noise_scale"] = self.noise_scale
        if self.blend_frames >= 0:
            out["blend_frames"] = self.blend_frames
        if self.seed >= 0:
            out["seed"] = self.seed
        if self.runtime:
            out["runtime"] = self.runtime
        if self.noise != "utterance_id":
            out["seed_mode"] = self.noise
        return {**out, **self.guidance_overrides()}

    def guidance_overrides(self) -> dict[str, object]:
        """The run-time part: guidance mode and scales that are set."""
        out: dict[str, object] = {"guidance": self.guidance} if self.guidance else {}
        if self.history_scale >= 0:
            out["history_scale"] = self.history_scale
        if self.audio_scale >= 0:
            out["audio_scale"] = self.audio_scale
        return out
