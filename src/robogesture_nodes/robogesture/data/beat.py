"""Beat (rhythmic) motion synthesized from the audio's prosody: the stand-in for BEAT mocap.

From the speech we take, per 30 fps frame, the onset strength (:func:`robogesture.audio.onset.
onset_strength`, the project's one onset definition), the RMS energy and a cheap pitch track
(``librosa.yin`` on a 20 ms hop) whose local rises above the utterance's running median are pitch
accents. Their weighted sum is a salience curve; its peaks inside speech, at least a random
minimum spacing apart and randomly thinned, become *stroke events*. Each event is a smooth bump of
joint displacement (a baton-like beat: the hand moves down into the stressed syllable, stops on it,
and recovers), with random amplitude, arm (dominant, other or both) and direction; the bump's
extremum -- a velocity minimum, i.e. a motion beat -- sits on the onset.

Under the strokes: a gesture-space posture (forearms raised in front) that the arms rise into
while speaking and sink from in pauses, drifting slowly; idle sway of the waist and shoulders (sums
of incommensurate low-frequency sines plus filtered noise); breathing with a wandering period; and
slow finger relaxation noise, the hands opening a little on strokes. Emotion scales amplitude and
stroke density. Nothing is periodic: event times come from the speech and every rate is jittered.
Joint and velocity limits are enforced at the end (clip, then a per-frame rate limiter).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import find_peaks

from robogesture.gestures.generator import smoothstep5
from robogesture.gestures.hands import CHANNELS, channel_joints, driver_max
from robogesture.robot import RobotConfig

# emotion -> (amplitude factor, stroke density factor, tempo factor)
EMOTION_STYLE = {
    "neutral": (1.0, 1.0, 1.0),
    "happy": (1.15, 1.1, 1.05),
    "excited": (1.4, 1.3, 1.2),
    "calm": (0.75, 0.8, 0.85),
    "sad": (0.6, 0.65, 0.8),
    "surprised": (1.2, 1.1, 1.1),
    "angry": (1.3, 1.2, 1.25),
    "sincere": (0.9, 0.9, 0.9),
}
_ARM = ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow", "wrist_roll", "wrist_pitch", "wrist_yaw")


@dataclass
class ProsodyFeatures:
    onset: np.ndarray  # (n,) in [0, 1]
    energy: np.ndarray  # (n,) in [0, 1] (dB above the utterance floor, normalized)
    accent: np.ndarray  # (n,) in [0, 1] pitch accents
    voiced: np.ndarray  # (n,) bool
    speaking: np.ndarray  # (n,) bool, speech activity with a short hangover


def prosody_features(wav: np.ndarray, sr: int, fps: int, n_frames: int) -> ProsodyFeatures:
    """Onset strength, energy, pitch accents and speech activity on the motion frame grid."""
    import librosa

    from robogesture.audio.onset import onset_strength

    x = np.asarray(wav, dtype=np.float32)
    onset = onset_strength(x, sr, fps, n_frames=n_frames)
    # RMS over each frame's span
    edges = np.minimum((np.arange(n_frames + 1) * sr / fps).astype(np.int64), x.size)
    sq = np.concatenate([[0.0], np.cumsum(x.astype(np.float64) ** 2)])
    cnt = np.maximum(edges[1:] - edges[:-1], 1)
    rms = np.sqrt((sq[edges[1:]] - sq[edges[:-1]]) / cnt)
    db = 20 * np.log10(rms + 1e-6)
    top = np.percentile(db, 95) if db.size else 0.0
    energy = np.clip((db - (top - 40.0)) / 40.0, 0.0, 1.0)
    speaking = db > top - 28.0
    # hangover: short gaps between words stay "speaking"
    hang = int(0.35 * fps)
    if hang and speaking.any():
        idx = np.flatnonzero(speaking)
        fill = np.zeros_like(speaking)
        for a, b in zip(idx[:-1], idx[1:]):
            if b - a <= hang:
                fill[a:b] = True
        speaking = speaking | fill
    # pitch: yin on a 20 ms hop, accents = rises of log f0 above its running median, voiced frames only
    hop = int(0.02 * sr)
    accent = np.zeros(n_frames)
    voiced = np.zeros(n_frames, dtype=bool)
    if x.size > 2048:
        f0 = librosa.yin(x, fmin=70.0, fmax=400.0, sr=sr, frame_length=1024, hop_length=hop)
        t_f0 = np.arange(f0.size) * hop / sr
        t_m = np.arange(n_frames) / fps
        f0m = np.interp(t_m, t_f0, f0)
        voiced = speaking & (f0m > 75.0) & (f0m < 390.0)
        if voiced.sum() > 5:
            lf = np.log(np.where(voiced, f0m, np.nan))
            med = np.nanmedian(lf)
            k = int(0.6 * fps) | 1
            pad = np.pad(np.where(voiced, lf, med), k // 2, mode="edge")
            running = np.array([np.median(pad[i : i + k]) for i in range(n_frames)])
            accent = np.where(voiced, np.clip((lf - running) / 0.15, 0.0, 1.0), 0.0)
            accent = np.nan_to_num(accent)
    return ProsodyFeatures(onset, energy, accent, voiced, speaking)


def _ou_noise(rng: np.random.Generator, n: int, dims: int, tau_frames: float, sigma: float) -> np.ndarray:
    """Ornstein-Uhlenbeck noise (n, dims): smooth, mean-reverting, stationary std ``sigma``."""
    a = np.exp(-1.0 / max(tau_frames, 1.0))
    out = np.zeros((n, dims))
    x = rng.normal(0.0, sigma, dims)
    s = sigma * np.sqrt(1.0 - a * a)
    for i in range(n):
        x = a * x + rng.normal(0.0, s, dims)
        out[i] = x
    return out


def _lowpass(x: np.ndarray, tau_frames: float) -> np.ndarray:
    """Forward-backward one-pole smoothing (zero phase)."""
    a = np.exp(-1.0 / max(tau_frames, 1.0))
    y = np.empty_like(x, dtype=float)
    acc = float(x[0]) if len(x) else 0.0
    for i, v in enumerate(x):
        acc = a * acc + (1 - a) * v
        y[i] = acc
    acc = float(y[-1]) if len(y) else 0.0
    for i in range(len(y) - 1, -1, -1):
        acc = a * acc + (1 - a) * y[i]
        y[i] = acc
    return y


def limit_velocity(cfg: RobotConfig, Q: np.ndarray, margin: float = 0.95) -> np.ndarray:
    """Clip to joint limits, then rate-limit frame to frame at ``margin`` x each joint's velocity limit."""
    Q = cfg.clip(Q)
    step = cfg.vel_limit * margin / cfg.fps
    out = Q.copy()
    for i in range(1, len(out)):
        out[i] = out[i - 1] + np.clip(Q[i] - out[i - 1], -step, step)
    return cfg.apply_coupling(out)


@dataclass
class BeatEvent:
    frame: int
    amplitude: float
    arms: tuple[str, ...]


class BeatMotion:
    """Prosody-driven beat motion for one utterance (see the module docstring)."""

    def __init__(self, cfg: RobotConfig, hand_relaxed: dict[str, float]) -> None:
        self.cfg = cfg
        self.fps = cfg.fps
        self.relaxed = np.array([hand_relaxed[c] for c in CHANNELS])
        self.arm_idx = {s: np.array([cfg.index(f"{s}_{j}") for j in _ARM]) for s in ("left", "right")}
        self.hand_idx = {s: channel_joints(cfg, s) for s in ("left", "right")}
        self.waist_idx = cfg.indices("waist")
        self.driver_max = driver_max(cfg)

    def events(self, feats: ProsodyFeatures, rng: np.random.Generator, emotion: str) -> list[BeatEvent]:
        amp_f, dens_f, _ = EMOTION_STYLE.get(emotion, EMOTION_STYLE["neutral"])
        sal = 0.6 * feats.onset + 0.25 * feats.energy + 0.15 * feats.accent
        sal = np.where(feats.speaking, sal, 0.0)
        spacing = rng.uniform(0.32, 0.6) / dens_f
        peaks, props = find_peaks(sal, distance=max(2, int(spacing * self.fps)), prominence=0.08)
        keep_p = float(np.clip(rng.uniform(0.55, 0.85) * dens_f, 0.3, 0.95))
        dominant = "right" if rng.random() < 0.7 else "left"
        out = []
        for f in peaks:
            if rng.random() > keep_p:
                continue
            u = rng.random()
            arms = (
                (dominant,)
                if u < 0.6
                else (("left", "right") if u < 0.85 else (("left" if dominant == "right" else "right"),))
            )
            a = (0.45 + 0.55 * float(np.clip(sal[f], 0, 1))) * amp_f * rng.uniform(0.7, 1.3)
            out.append(BeatEvent(int(f), float(a), arms))
        return out

    def _gesture_space(self, rng: np.random.Generator) -> dict[str, np.ndarray]:
        """Random forearms-forward posture, as offsets from the rest pose, for the two arms.

        On this model elbow 0 is a horizontal forearm and positive angles extend the arm (rest 0.95,
        hanging): the gesture space has the elbow near 0.05-0.45 and the upper arm slightly forward.
        """
        pose = {}
        pitch = rng.uniform(-0.35, -0.05)  # from the rest 0.2: absolute -0.15 .. 0.15
        elbow = rng.uniform(0.05, 0.45) - self.cfg.rest[self.arm_idx["left"][3]]
        for s in ("left", "right"):
            sign = 1.0 if s == "left" else -1.0
            pose[s] = np.array(
                [
                    pitch + rng.normal(0, 0.05),
                    sign * rng.uniform(-0.05, 0.12),
                    sign * rng.normal(-0.05, 0.12),
                    elbow + rng.normal(0, 0.06),
                    sign * rng.uniform(-0.6, 0.2),  # forearm rotation: palms in .. palms up
                    rng.normal(0.0, 0.12),
                    sign * rng.normal(0.0, 0.1),
                ]
            )
        return pose

    def synthesize(
        self, feats: ProsodyFeatures, rng: np.random.Generator, emotion: str = "neutral"
    ) -> tuple[np.ndarray, list[BeatEvent]]:
        """Beat motion (n, D) for the features of one utterance, and the stroke events used."""
        cfg, fps = self.cfg, self.fps
        n = len(feats.onset)
        amp_f, _, tempo_f = EMOTION_STYLE.get(emotion, EMOTION_STYLE["neutral"])
        t = np.arange(n) / fps
        Q = np.repeat(cfg.rest[None, :], n, axis=0)

        # gesture-space posture, entered while speaking (smoothed activity), with slow drift
        act = _lowpass(feats.speaking.astype(float), 0.45 * fps)
        act = np.clip(0.15 + 0.85 * act / max(act.max(), 1e-6), 0.0, 1.0) if act.max() > 0 else act
        act *= smoothstep5(t / 0.6)  # start from the rest pose
        space = self._gesture_space(rng)
        for s in ("left", "right"):
            drift = _ou_noise(rng, n, 7, 2.0 * fps, 0.04)
            Q[:, self.arm_idx[s]] += act[:, None] * (space[s][None, :] + drift)

        # stroke events: bumps of joint displacement with their extremum on the onset
        events = self.events(feats, rng, emotion)
        hand_open = {s: np.zeros(n) for s in ("left", "right")}
        for ev in events:
            rise = rng.uniform(0.14, 0.24) / tempo_f
            fall = rng.uniform(0.18, 0.32) / tempo_f
            bump = np.where(
                t <= t[ev.frame],
                smoothstep5((t - (t[ev.frame] - rise)) / rise),
                1.0 - smoothstep5((t - t[ev.frame]) / fall),
            )
            up = rng.random() < 0.2  # occasional upward beats
            for s in ev.arms:
                sign = 1.0 if s == "left" else -1.0
                d = np.array(
                    [
                        rng.uniform(0.04, 0.16),  # shoulder pitch: the upper arm drops a little
                        sign * rng.normal(0.0, 0.05),  # a little sideways
                        sign * rng.normal(0.0, 0.08),
                        rng.uniform(0.12, 0.32),  # elbow extends: the forearm beats down
                        sign * rng.normal(0.0, 0.12),
                        rng.normal(0.15, 0.12),  # wrist flick
                        sign * rng.normal(0.0, 0.06),
                    ]
                )
                if up:
                    d[[0, 3, 5]] *= -0.7
                Q[:, self.arm_idx[s]] += (ev.amplitude * bump)[:, None] * d[None, :] * act[:, None]
                hand_open[s] += 0.18 * ev.amplitude * bump
        # idle sway: incommensurate sines + OU noise, on the waist and shoulders
        base_f = np.array([0.071, 0.113, 0.187, 0.29]) * rng.uniform(0.85, 1.15, 4)
        phase = rng.uniform(0, 2 * np.pi, (4, 3))
        amps = np.array([0.022, 0.012, 0.014]) * (0.7 + 0.3 * amp_f)  # yaw, roll, pitch
        sway = sum(np.sin(2 * np.pi * base_f[k] * t[:, None] + phase[k]) * rng.uniform(0.4, 1.0) for k in range(4))
        sway = sway / 2.0 * amps + _ou_noise(rng, n, 3, 1.2 * fps, 0.006)
        Q[:, self.waist_idx] += sway
        if emotion == "sad":
            Q[:, self.waist_idx[2]] += 0.06  # a slight slump
        for s in ("left", "right"):
            Q[:, self.arm_idx[s][:2]] += _ou_noise(rng, n, 2, 1.5 * fps, 0.015)
        # breathing: wandering period around 3.2-4.6 s; shoulders lift a little on inhale
        f_b = (1.0 / rng.uniform(3.2, 4.6)) * (1.0 + 0.15 * _ou_noise(rng, n, 1, 3 * fps, 1.0)[:, 0])
        breath = np.sin(2 * np.pi * np.cumsum(f_b) / fps + rng.uniform(0, 2 * np.pi))
        breath *= 1.0 - 0.4 * act
        Q[:, self.waist_idx[2]] -= 0.008 * breath
        for s in ("left", "right"):
            sign = 1.0 if s == "left" else -1.0
            Q[:, self.arm_idx[s][0]] -= 0.012 * breath
            Q[:, self.arm_idx[s][1]] += sign * 0.008 * breath
        # fingers: relaxed preset + slow noise, opening on strokes
        for s in ("left", "right"):
            ch = self.relaxed[None, :] + _ou_noise(rng, n, len(CHANNELS), 1.0 * fps, 0.05)
            ch[:, 2:] -= np.clip(hand_open[s], 0, 0.3)[:, None]
            ch = np.clip(ch, 0.0, 1.0)
            idx = self.hand_idx[s]
            Q[:, idx] = np.minimum(cfg.lower[idx] + ch * (cfg.upper[idx] - cfg.lower[idx]), self.driver_max[idx])
        return limit_velocity(cfg, Q), events
