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
import math
from dataclasses import dataclass, field

from robogesture.audio.chunker import MESSAGE_RATES
from robogesture.audio.tts import ENGINES as TTS_ENGINES
from robogesture.bridge.bridge import ESTOP_MODES, BridgeConfig
from robogesture.bridge.interpolation import METHODS
from robogesture.dialogue.asr import AsrConfig
from robogesture.dialogue.endpoint import EndpointConfig
from robogesture.dialogue.responder import DEFAULT_STYLES, SYSTEM_PROMPT, ChatEndpointConfig
from robogesture.dialogue.style import AMPLITUDE_RANGE, TEMPO_RANGE
from robogesture.dialogue.text_semantics import MODES as SEMANTICS
from robogesture.models.config import GUIDANCE_MODES, RUNTIMES
from robogesture.models.degrade import ORDERS
from robogesture.params import Floats, StringOrList, Strings, load_params, param
from robogesture.playout import LATE_POLICIES

__all__ = ["AlignerParams", "G1BridgeParams", "GeneratorParams", "MpcFilterParams", "UnitreeParams", "load_params"]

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
    release_on_idle: bool = param(
        True,
        "hand the arms back (weight 1 -> 0) once the stream stopped and the "
        "bridge held for hold_duration; the next command takes them over again",
    )

    def settings(self) -> dict[str, object]:
        """The UnitreeSettings fields (everything but release_on_idle, which is the node's)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "release_on_idle"}


@dataclass(frozen=True)
class G1BridgeParams:
    """g1_bridge (config/g1_bridge.yaml; docs/BRIDGE.md)."""

    backend: str = param(
        "sim",
        "sim: MotorCommand on /robot/motor_cmd | unitree: LowCmd_ on rt/arm_sdk + BrainCo "
        "hands (only when set explicitly)",
        choices=BACKENDS,
    )
    control_rate: float = param(0.0, "Hz; 0 = the backend's default (sim 200, unitree 50)", lo=0.0)
    interpolation: str = param(B.interpolation, "between the 30 fps command frames", choices=METHODS)
    delay: float = param(B.delay, "s: commands are sampled at now - delay", lo=0.0)
    command_timeout: float = param(B.command_timeout, "s without a command -> HOLD", lo=0.0, lo_open=True)
    return_to_rest: bool = param(B.return_to_rest, "after a stream stops: hold hold_duration, then ramp to rest")
    hold_duration: float = param(B.hold_duration, "s holding the last pose before ramping to rest", lo=0.0)
    ramp_duration: float = param(B.ramp_duration, "s, the shortest ramp to rest", lo=0.0, lo_open=True)
    resume_duration: float = param(B.resume_duration, "s, the shortest blend into a (re)starting stream", lo=0.0)
    estop_mode: str = param(
        B.estop_mode,
        "hold: freeze the pose with the normal gains | damp: kp 0, kd x damp_kd_scale",
        choices=ESTOP_MODES,
    )
    damp_kd_scale: float = param(B.damp_kd_scale, "kd factor of the damp e-stop", lo=0.0)
    estop_latch_file: str = param("", "'' = $ROBOGESTURE_STATE_DIR/estop_latched.json")
    rt_priority: int = param(
        0,
        "SCHED_FIFO priority (1-99) of every thread of the bridge, so the e-stop and the "
        "tick preempt the other nodes on a loaded CPU (root or CAP_SYS_NICE); 0 = normal "
        "scheduling",
        lo=0,
        hi=99,
    )
    vel_scale: float = param(
        B.vel_scale,
        "fraction of robot.yaml's velocity caps the limiter allows (from the next control tick)",
        lo=0.0,
        hi=1.0,
        lo_open=True,
        runtime=True,
    )
    gain_scale: float = param(
        B.gain_scale,
        "robot.yaml's kp x this, kd x its square root (the same damping ratio), from the next control tick",
        lo=0.0,
        hi=1.0,
        lo_open=True,
        runtime=True,
    )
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

    playout_delay: float = param(
        3.0, "s added to the audio time of every frame (the initial delay when adaptive_playout is on)", lo=0.0
    )
    adaptive_playout: bool = param(
        True,
        "set the delay from the measured chain latency (p99 + playout_margin), "
        "from the next utterance on; false = playout_delay fixed",
    )
    playout_margin: float = param(0.5, "s above the p99 of the measured need", lo=0.0)
    playout_release: int = param(
        300,
        "chunks a lower delay must be the target in a row before it is adopted "
        "(a higher one is adopted at once); 0 = follow the target down at once",
        lo=0,
    )
    playout_min: float = param(1.0, "s; the adaptive delay's floor (the chunk is 1 s)", lo=0.0)
    playout_max: float = param(5.0, "s; the adaptive delay's ceiling", lo=0.0)
    adapt_after: int = param(5, "chunks measured before the first adaptation", lo=1)
    playout_stall_s: float = param(
        1.0,
        "s above the median need: a stall, learned only if it lasts 10 s or recurs 3 times a minute",
        lo=0.0,
        lo_open=True,
    )
    ahead_min: float = param(
        0.3, "s; the floor of the delay proposed for replies ahead of real time (/pipeline/ahead_delay)", lo=0.0
    )
    ahead_margin: float = param(
        0.2, "s above the p99 need of the replies' first chunks, for the ahead delay proposed", lo=0.0
    )
    ahead_adapt_after: int = param(2, "replies ahead of real time measured before the first proposal", lo=1, hi=50)
    ahead_release: int = param(
        5, "replies a lower ahead delay must be the target in a row before it is proposed (0: at once)", lo=0
    )
    late_policy: str = param(
        "drop_late_frames",
        "drop_late_frames: skip a late chunk's past frames | drop_chunk: drop it",
        choices=LATE_POLICIES,
    )
    max_lag: float = param(
        1.0 / 30.0,
        "s: frames of an arriving chunk further past their playout time are skipped (one frame at 30 fps)",
        lo=0.0,
    )
    stale_after: float = param(0.2, "s: a due frame older than this is dropped, not published", lo=0.0)
    playout_priority: int = param(
        0, "SCHED_FIFO priority of the playout thread (1-99; CAP_SYS_NICE); 0 = normal", lo=0, hi=99
    )
    max_lead: float = param(30.0, "s: a chunk whose frame 0 would play further ahead is rejected", lo=0.0)
    reset_pose: str = param(
        "measured",
        "the filter's start at a new utterance: measured (the queued or measured pose) | rest",
        choices=RESET_POSES_FILTER,
    )
    measured_timeout: float = param(0.5, "s: older /joint_states do not count as a measured pose", lo=0.0)
    count_prevented: bool = param(True, "also run the Col metric on the raw chunk (collision_frames_prevented)")
    gil_switch_interval: float = param(0.001, "s (sys.setswitchinterval) while filtering; 0 = Python's default", lo=0.0)
    robot_config: str = param("", "path of robot.yaml; '' = the project's config/robot.yaml")
    filter_config: str = param("", "path of filter.yaml; '' = the project's config/filter.yaml")
    velocity_caps: bool = param(
        True,
        "bound each frame's step by robot.yaml's gesture caps too (the stream goes "
        "to the robot); false = filter.yaml's velocity_caps",
    )
    dist_th: float = param(
        -1.0,
        "m: the filter keeps every checked pair this far apart (from the next chunk); < 0 = filter.yaml's dist_th",
        lo=-1.0,
        runtime=True,
    )
    activation_margin: float = param(
        -1.0,
        "m: pairs closer than this are candidates for a constraint row (from "
        "the next chunk; > dist_th, <= robot.yaml collision.margin); < 0 = "
        "filter.yaml's",
        lo=-1.0,
        runtime=True,
    )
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
    guidance: str = param(
        "",
        "none | history | history_audio; '' = the checkpoint's (from the next chunk)",
        choices=("", *GUIDANCE_MODES),
        runtime=True,
    )
    history_scale: float = param(
        -1.0, "history guidance scale (from the next chunk); < 0 = the checkpoint's", lo=-1.0, runtime=True
    )
    audio_scale: float = param(
        -1.0,
        "audio guidance scale of history_audio (from the next chunk); < 0 = the checkpoint's",
        lo=-1.0,
        runtime=True,
    )
    noise_scale: float = param(0.0, "std of the initial noise; 0 = the checkpoint's", lo=0.0, hi=2.0)
    blend_frames: int = param(-1, "frames cross-faded at a chunk start; < 0 = the checkpoint's", lo=-1)
    template_blend: float = param(
        -1.0,
        "share of a running gesture template's blend weight with which the hands follow it "
        "(0 = the network alone); < 0 = the checkpoint's",
        lo=-1.0,
        hi=1.0,
    )
    seed: int = param(-1, "noise seed (chunk k of utterance u draws from seed, u, k); < 0 = the checkpoint's", lo=-1)
    noise: str = param(
        "utterance_id",
        "noise per utterance: utterance_id (a hash of the id: reproducible offline) "
        "| counter | entropy | fixed (every utterance the same, v1)",
        choices=NOISE_MODES,
    )
    threads: int = param(0, "inference threads; 0 = 1 or 2, whichever is faster here (measured at start)", lo=0, hi=16)
    runtime: str = param("", "onnx | torch; '' = config/model.yaml's inference.runtime", choices=("", *RUNTIMES))
    reset_pose: str = param("rest", "history at a new utterance: rest | last", choices=RESET_POSES_GENERATOR)
    style_topic: str = param("/dialogue/style", "gesture styles by reply id; '' = off")
    amplitude: float = param(
        1.0,
        "the upper body's motion about rest x this (and x the reply's style amplitude), "
        "from the next chunk; 0 = no upper-body gestures",
        lo=0.0,
        hi=AMPLITUDE_RANGE[1],
        runtime=True,
    )
    robot_config: str = param("", "robot.yaml path; '' = the project's")
    diagnostics_period: float = param(1.0, "s between /diagnostics reports", lo=0.0, lo_open=True)
    playout_delay: float = param(
        3.0,
        "s; the mpc_filter's initial playout delay (keep them equal; its adaptive "
        "delay then comes on /pipeline/playout_delay); 0 = never degrade",
        lo=0.0,
    )
    deadline_margin: float = param(0.25, "s the filter and transport need before a chunk's first frame", lo=0.0)
    degrade: str = param(
        "steps,passes",
        "when a deadline is in danger: steps,passes (fewer ODE steps first, then "
        "one guidance pass) | passes,steps | off",
        choices=(*ORDERS, "off"),
    )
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
        if self.template_blend >= 0:
            out["template_blend"] = self.template_blend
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


@dataclass(frozen=True)
class AlignerParams:
    """aligner (config/aligner.yaml; docs/GRAPH.md). Sizes, window and chunk length come from the
    checkpoint's config.json; every parameter is read once at start."""

    checkpoint: str = param("models/aligner", "aligner checkpoint directory (relative: from the project root)")
    threads: int = param(0, "inference threads; 0 = 1 or 2, whichever is faster here (measured at start)", lo=0, hi=16)
    runtime: str = param("", "onnx | torch; '' = config/model.yaml's inference.runtime", choices=("", *RUNTIMES))
    lookahead_s: float = param(
        -1.0,
        "s of audio after a chunk's end heard before it is emitted; < 0 = as the aligner was trained",
        lo=-1.0,
        hi=2.0,
    )
    topk: int = param(5, "number of top classes in each message", lo=1)
    tokenizer: str = param("", "expected tokenizer name; '' = from the checkpoint / config")
    labels: str = param("", "class names: corpus meta.json, or a JSON/YAML list; '' = auto")
    max_gap_s: float = param(
        1.0,
        "s of missing token frames bridged by holding the last frame; a longer gap "
        "ends the utterance and starts a new one",
        lo=0.0,
    )
    semantics: str = param(
        "audio",
        "chunk classes from: audio (the semantic head) | text (the known words' "
        "trigger phrases) | fused (both); unknown words: audio",
        choices=SEMANTICS,
    )
    text_weight: float = param(0.8, "fused: weight of the text's class distribution", lo=0.0, hi=1.0)
    text_lead_s: float = param(0.4, "s a gesture starts before its keyword (the corpus' lead)", lo=0.0, hi=2.0)
    diagnostics_period: float = param(1.0, "s between /diagnostics reports", lo=0.0, lo_open=True)


# ---------------------------------------------------------------------------------------------- audio & dialogue
# tokenizer, listener, recorder, responder, speaker (the sim's are robogesture_sim.node_params). Every
# parameter is read once at start (read-only) but responder.max_repeat_prompts.
TOKENIZER_SOURCES = ("file", "tts", "mic", "topic")
LISTENER_SOURCES = ("mic", "file", "topic")
RESPONDER_BACKENDS = ("embedded", "chat_endpoint")
STORAGES = ("mcap", "sqlite3")
DEFAULT_TOPICS = (
    "/audio/chunk",
    "/audio/tokens",
    "/gesture/features",
    "/gesture/motion_raw",
    "/robot/joint_cmd",
    "/robot/motor_cmd",
    "/joint_states",
    "/robot/estop",
    "/diagnostics",
    "/pipeline/timing",
)
__all__ += ["ListenerParams", "RecorderParams", "ResponderParams", "SpeakerParams", "TokenizerParams"]
C = ChatEndpointConfig  # its field defaults are the chat endpoint's defaults
MIC_RATES = MESSAGE_RATES  # Hz: a microphone's rate, as an AudioChunk's (the chunker resamples either)
MAX_CHUNK = "longest audio message accepted (s); longer ones and sample rates outside 8-96 kHz are dropped and counted"


@dataclass(frozen=True)
class TokenizerParams:
    """tokenizer (config/tokenizer_node.yaml; docs/GRAPH.md, docs/AUDIO.md). The backend is config/tokenizer.yaml's."""

    source: str = param(
        "topic", "file | tts | mic | topic (topic: idle until audio arrives on input_topic)", choices=TOKENIZER_SOURCES
    )
    audio_path: StringOrList = param("", "source file: a wav/flac/ogg path, or a list of paths (one utterance each)")
    text: StringOrList = param("", "source tts: a text, or a list of texts (one utterance each)")
    tts_engine: str = param("piper", "piper (bundled voice) | espeak", choices=TTS_ENGINES)
    tts_voice: str = param("", "espeak: en-us, en-gb+f3 ...; piper: path of a .onnx voice; '' = default")
    input_topic: str = param("/audio/input", "source topic: robogesture_msgs/AudioChunk to tokenize (stamps kept)")
    mic_device: str = param("", "source mic: sounddevice name or index; '' = default input")
    mic_sample_rate: int = param(16000, "source mic: Hz", lo=MIC_RATES[0], hi=MIC_RATES[1])
    mic_channels: int = param(1, "source mic: input channels (mixed to mono)", lo=1, hi=64)
    mic_block_size: int = param(320, "source mic: samples per block", lo=1)
    realtime: bool = param(
        True,
        "file/tts: release each block when the ROS clock reaches its last sample's audio "
        "time (like a microphone); false = as fast as possible",
    )
    block_s: float = param(0.02, "s per block read from a file / TTS buffer", lo=0.0, lo_open=True)
    start_delay: float = param(1.0, "s after start-up before the first utterance streams", lo=0.0)
    wait_for_subscribers: int = param(
        1, "then also wait for this many /audio/tokens subscribers (0 = do not wait)", lo=0
    )
    wait_timeout: float = param(10.0, "s: stream anyway after this (warns)", lo=0.0)
    utterance_gap: float = param(0.5, "s of audio timeline between consecutive utterances", lo=0.0)
    playback: bool = param(False, "play the audio to a speaker delayed by playout_delay (in sync with the motion)")
    playback_device: str = param("", "sounddevice output name or index; '' = default")
    playout_delay: float = param(
        3.0, "s; keep equal to mpc_filter's playout_delay (then its adaptive delay on /pipeline/playout_delay)", lo=0.0
    )
    max_chunk_s: float = param(2.0, f"source topic: {MAX_CHUNK}", lo=0.0, lo_open=True)
    tokenizer_config: str = param("", "path of tokenizer.yaml; '' = the project's config/tokenizer.yaml")
    audio_config: str = param("", "path of audio.yaml (chunker section); '' = the project's config/audio.yaml")
    diagnostics_period: float = param(1.0, "s between /diagnostics reports", lo=0.0, lo_open=True)


@dataclass(frozen=True)
class ListenerParams:
    """listener (config/listener.yaml; docs/DIALOGUE.md): source, endpointing (EndpointConfig), ASR (AsrConfig)."""

    source: str = param("mic", "mic | file | topic", choices=LISTENER_SOURCES)
    audio_path: str = param("", "source file: a wav/flac/ogg of the user speaking (several utterances are fine)")
    input_topic: str = param("/audio/mic", "source topic: robogesture_msgs/AudioChunk of the user's microphone")
    mic_device: str = param("", "source mic: sounddevice name or index; '' = default input")
    mic_sample_rate: int = param(16000, "source mic: Hz", lo=MIC_RATES[0], hi=MIC_RATES[1])
    mic_block_size: int = param(320, "source mic: samples per block", lo=1)
    realtime: bool = param(True, "file: release each block when the ROS clock reaches its last sample (like a mic)")
    block_s: float = param(0.02, "file: s per block", lo=0.0, lo_open=True)
    start_delay: float = param(0.5, "file: s after start-up before listening to the file", lo=0.0)
    wait_for_subscribers: int = param(1, "file: then wait for this many /dialogue/utterance subscribers", lo=0)
    wait_timeout: float = param(10.0, "s: listen anyway after this (warns)", lo=0.0)
    ignore_own_speech: bool = param(True, "mic/topic: do not listen while the robot's reply plays (/dialogue/speech)")
    max_chunk_s: float = param(2.0, f"topic source: {MAX_CHUNK}", lo=0.0, lo_open=True)
    idle_s: float = param(0.5, "T_idle: silence that ends an utterance (s; at least one 20 ms frame)", lo=0.02)
    onset_s: float = param(0.06, "s of voiced audio that starts an utterance", lo=0.0)
    min_speech_s: float = param(0.25, "utterances with less voiced audio (s) are dropped (clicks, coughs)", lo=0.0)
    max_utterance_s: float = param(15.0, "s: an utterance is cut here (more than min_speech_s)", lo=0.0, lo_open=True)
    preroll_s: float = param(0.2, "s of audio kept before the onset", lo=0.0)
    speculate_s: float = param(
        0.15,
        "s of silence after which the utterance so far is recognized speculatively, during T_idle "
        "(used when no voice follows before idle_s); 0 = recognize only after idle_s",
        lo=0.0,
    )
    margin_db: float = param(12.0, "dB: voiced is this far above the tracked noise floor ...", lo=0.0)
    min_dbfs: float = param(-45.0, "dBFS: ... and above this level", lo=-math.inf, hi=0.0)
    model_dir: str = param("", "whisper model folder; '' = whisper-base assembled once under $ROBOGESTURE_DATA")
    compute_type: str = param("int8", "CTranslate2 compute type of the recognizer")
    cpu_threads: int = param(2, "recognizer threads (0 = CTranslate2's default)", lo=0, hi=64)
    language: str = param("en", "'' = detect")
    beam_size: int = param(1, "recognizer beam size", lo=1)
    vad_filter: bool = param(True, "faster-whisper's bundled Silero VAD inside the utterance (rejects noise)")
    vad_threshold: float = param(0.35, "Silero VAD speech threshold inside the utterance", lo=0.0, hi=1.0)
    min_avg_logprob: float = param(
        -1.0, "mean log probability of the words below this: unintelligible (asks again)", lo=-math.inf, hi=0.0
    )
    max_no_speech_prob: float = param(0.6, "above this with a low confidence: no speech (no reply)", lo=0.0, hi=1.0)
    short_words: int = param(3, "utterances of at most this many words: judged word by word", lo=0)
    min_word_prob: float = param(0.35, "short utterances: every word's probability at least this", lo=0.0, hi=1.0)
    audio_context_s: float = param(10.0, "encoder window for short utterances (s); 0 = Whisper's 30 s", lo=0.0, hi=30.0)
    diagnostics_period: float = param(1.0, "s between /diagnostics reports", lo=0.0, lo_open=True)

    def endpoint_config(self) -> EndpointConfig:
        """The endpointer's settings (16 kHz)."""
        names = (
            "idle_s",
            "onset_s",
            "min_speech_s",
            "max_utterance_s",
            "preroll_s",
            "margin_db",
            "min_dbfs",
            "speculate_s",
        )
        return EndpointConfig(sample_rate=16000, **{n: getattr(self, n) for n in names})

    def asr_config(self) -> AsrConfig:
        """The recognizer's settings (every AsrConfig field this class has)."""
        names = {f.name for f in dataclasses.fields(AsrConfig)} & {f.name for f in dataclasses.fields(self)}
        return AsrConfig(**{n: getattr(self, n) for n in names})


@dataclass(frozen=True)
class RecorderParams:
    """recorder (config/recorder.yaml; docs/GRAPH.md)."""

    topics: StringOrList = param(DEFAULT_TOPICS, "absolute topic names, each subscribed once it has a publisher")
    output: str = param("", "bag directory (a _1, _2 ... suffix if it exists); '' = out/bags/<YYYYmmdd-HHMMSS>")
    storage: str = param("mcap", "mcap | sqlite3", choices=STORAGES)
    bag_version: int = param(9, "rosbag2 metadata version (9: Jazzy; 8: Humble/Iron readers)", lo=8, hi=9)
    depth: int = param(100, "subscription history per topic (keep_last)", lo=1)
    discovery_period: float = param(0.5, "s between checks for topics that have no publisher yet", lo=0.0, lo_open=True)
    flush_period: float = param(
        1.0, "s between MCAP chunks flushed to disk: what a killed recorder can lose (0 = only at 1 MiB chunks)", lo=0.0
    )
    split_size_mb: float = param(0.0, "MB of messages per bag before the next part starts (0 = no split)", lo=0.0)
    split_duration_s: float = param(0.0, "s per bag before the next part starts (0 = no split)", lo=0.0)
    diagnostics_period: float = param(1.0, "s between /diagnostics reports", lo=0.0, lo_open=True)


@dataclass(frozen=True)
class ResponderParams:
    """responder (config/responder.yaml; docs/DIALOGUE.md). ``max_repeat_prompts`` applies from the next utterance."""

    backend: str = param(
        "embedded", "embedded (rules + tagged templates, no service) | chat_endpoint", choices=RESPONDER_BACKENDS
    )
    seed: int = param(0, "embedded: the reply choice is deterministic for seed, turn and text", lo=0)
    max_repeat_prompts: int = param(
        2,
        "'say it again' replies to unintelligible speech in a row; then silence (from the next utterance)",
        lo=0,
        runtime=True,
    )
    endpoint_url: str = param(C.url, "chat_endpoint: base URL of an OpenAI-compatible server")
    endpoint_model: str = param(C.model, "chat_endpoint: model name")
    endpoint_api_key_env: str = param(C.api_key_env, "environment variable holding a bearer token ('' = none)")
    endpoint_timeout: float = param(C.timeout_s, "s; then the embedded reply", lo=0.0, lo_open=True)
    endpoint_max_tokens: int = param(C.max_tokens, "chat_endpoint: reply length limit (tokens)", lo=1)
    endpoint_temperature: float = param(C.temperature, "chat_endpoint: sampling temperature", lo=0.0, hi=2.0)
    history_turns: int = param(C.history_turns, "previous turns sent with each request", lo=0)
    system_prompt: str = param("", "'' = the paper's prompt (robogesture.dialogue.responder.SYSTEM_PROMPT)")
    style_tags: Strings = param(tuple(DEFAULT_STYLES), "reply tags, each with a gesture style (parallel lists)")
    style_amplitude: Floats = param(
        tuple(a for a, _ in DEFAULT_STYLES.values()),
        "motion scale per tag",
        lo=AMPLITUDE_RANGE[0],
        hi=AMPLITUDE_RANGE[1],
        lo_open=True,
    )
    style_tempo: Floats = param(
        tuple(t for _, t in DEFAULT_STYLES.values()),
        "speed factor per tag (the speaker speaks at it too)",
        lo=TEMPO_RANGE[0],
        hi=TEMPO_RANGE[1],
    )
    diagnostics_period: float = param(1.0, "s between /diagnostics reports", lo=0.0, lo_open=True)

    def endpoint_config(self) -> ChatEndpointConfig:
        return ChatEndpointConfig(
            url=self.endpoint_url,
            model=self.endpoint_model,
            system_prompt=self.system_prompt or SYSTEM_PROMPT,
            api_key_env=self.endpoint_api_key_env,
            timeout_s=self.endpoint_timeout,
            max_tokens=self.endpoint_max_tokens,
            temperature=self.endpoint_temperature,
            history_turns=self.history_turns,
        )


@dataclass(frozen=True)
class SpeakerParams:
    """speaker (config/speaker.yaml; docs/DIALOGUE.md)."""

    tts_engine: str = param("piper", "piper (bundled voice) | espeak", choices=TTS_ENGINES)
    tts_voice: str = param("", "espeak: en-us, en-gb+f3 ...; piper: path of a .onnx voice; '' = default")
    tempo_to_rate: bool = param(True, "speak at the reply tag's tempo (responder.yaml style_tempo)")
    output_topic: str = param("/audio/input", "the tokenizer's input_topic")
    block_s: float = param(0.02, "s of audio per AudioChunk", lo=0.0, lo_open=True)
    lead_s: float = param(0.1, "s a block of synthesized audio is released before its audio time", lo=0.0)
    fill_lead_s: float = param(0.1, "s before its audio time a missing next sentence starts the silence fill", lo=0.0)
    sentence_gap: float = param(0.15, "s of silence between sentences", lo=0.0)
    playout_delay: float = param(3.0, "s; keep equal to mpc_filter's and the tokenizer's (speaking_until)", lo=0.0)
    max_queue: int = param(2, "replies waiting while one is spoken (oldest dropped; 0 counts as 1)", lo=0)
    interrupt: bool = param(False, "true: a new reply cuts the one being spoken")
    seed: int = param(0, "Piper noise seed", lo=0)
    ahead_delay: float = param(
        0.0,
        "s: > 0 releases each reply's audio ahead of real time, played with this delay of its own "
        "(what the first chunk's compute needs + a margin); 0 = real-time pace and the adaptive delay",
        lo=0.0,
        hi=10.0,
    )
    ahead_min_audio_s: float = param(
        2.1,
        "s of audio made before a reply starts ahead of real time (the first chunk + lookahead, "
        "rounded up to the tokenizer's 1-s blocks)",
        lo=0.0,
    )
    ahead_max_s: float = param(
        20.0, "s a block is released at most ahead of its audio time (< mpc_filter max_lead)", lo=0.0
    )
    ahead_first_pause_max_s: float = param(
        1.0,
        "s: a first sentence shorter than ahead_min_audio_s starts the reply alone when a pause this long "
        "at most after it covers the rest (0: wait for the next sentences)",
        lo=0.0,
        hi=2.0,
    )
    diagnostics_period: float = param(1.0, "s between /diagnostics reports", lo=0.0, lo_open=True)


# ---------------------------------------------------------------------------------------------- live view
# (literal topic names: robogesture.live_view's JOINT_STATES and JOINT_CMD; test_live_view_state checks)
POSE_TOPICS = ("/joint_states", "/robot/joint_cmd")
__all__ += ["FoxgloveParams"]


@dataclass(frozen=True)
class FoxgloveParams:
    """foxglove (config/foxglove.yaml; docs/GRAPH.md "Live view (Foxglove)"). Every parameter is read
    once at start; the server's address is 127.0.0.1, deliberately not a parameter (no authentication)."""

    port: int = param(8765, "TCP port on 127.0.0.1 (0 = any free port)", lo=0, hi=65535)
    pose_topic: str = param(
        "/joint_states",
        "JointState topic the 3D pose follows (/joint_states: measured; /robot/joint_cmd: commanded)",
        choices=POSE_TOPICS,
    )
    tf_rate: float = param(30.0, "Hz, most /tf messages per second", lo=0.0, lo_open=True)
    root_frame: str = param("world", "frame the robot's root link (pelvis) hangs from")
    diagnostics_period: float = param(1.0, "s between /diagnostics reports", lo=0.0, lo_open=True)
