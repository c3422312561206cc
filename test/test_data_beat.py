"""Prosody-driven beat motion on real (espeak-ng) speech: limits, strokes on onsets, not periodic."""

from __future__ import annotations

import numpy as np
import pytest

from robogesture.audio.resample import resample
from robogesture.audio.tts import synthesize
from robogesture.data.beat import BeatMotion, limit_velocity, prosody_features
from robogesture.gestures.library import load_library
from robogesture.robot import RobotConfig

SR = 16000


@pytest.fixture(scope="module")
def speech():
    utt = synthesize(
        "Well, I went to the market this morning, and the bakery had fresh bread again. "
        "Then we walked to the old harbour and talked for hours.",
        engine="espeak",
        voice="en-us",
        seed=0,
    )
    x = resample(utt.samples, utt.sample_rate, SR)
    pad = np.zeros(int(0.7 * SR), np.float32)
    return np.concatenate([pad, x, pad])


@pytest.fixture(scope="module")
def beat():
    return BeatMotion(RobotConfig.load(), load_library().hand_presets["relaxed"])


def test_beat_motion_limits_and_strokes(speech, beat):
    cfg = beat.cfg
    n = int(np.ceil(len(speech) / SR * cfg.fps))
    feats = prosody_features(speech, SR, cfg.fps, n)
    assert feats.speaking[: int(0.5 * cfg.fps)].sum() == 0 and feats.speaking.mean() > 0.5
    Q, events = beat.synthesize(feats, np.random.default_rng(0), "neutral")
    assert Q.shape == (n, cfg.dim) and np.all(np.isfinite(Q))
    assert np.all(Q >= cfg.lower - 1e-9) and np.all(Q <= cfg.upper + 1e-9)
    assert np.all(np.abs(np.diff(Q, axis=0)) * cfg.fps <= cfg.vel_limit + 1e-9)
    assert np.allclose(cfg.apply_coupling(Q), Q)
    # strokes happen during speech, on salient onsets
    assert len(events) >= 5
    assert all(feats.speaking[e.frame] for e in events)
    assert np.mean([feats.onset[e.frame] for e in events]) > feats.onset[feats.speaking].mean()
    # the arms move: a visible range on the shoulders/elbows while speaking
    arm = cfg.indices("right_arm", "left_arm")
    assert np.ptp(Q[feats.speaking][:, arm], axis=0).max() > 0.2


def test_beat_motion_is_not_periodic(speech, beat):
    cfg = beat.cfg
    n = int(np.ceil(len(speech) / SR * cfg.fps))
    feats = prosody_features(speech, SR, cfg.fps, n)
    Q, events = beat.synthesize(feats, np.random.default_rng(1), "neutral")
    gaps = np.diff([e.frame for e in events])
    assert gaps.std() / gaps.mean() > 0.2  # irregular stroke timing
    speed = np.linalg.norm(np.diff(Q[:, cfg.indices("right_arm", "left_arm")], axis=0), axis=1)
    speed = speed - speed.mean()
    ac = np.correlate(speed, speed, "full")[len(speed) - 1 :]
    ac = ac / ac[0]
    lag0 = int(0.3 * cfg.fps)
    assert ac[lag0 : len(ac) // 2].max() < 0.6
    # different seeds on the same speech give different motion
    Q2, _ = beat.synthesize(feats, np.random.default_rng(2), "neutral")
    assert np.abs(Q2 - Q).max() > 0.05


def test_emotion_scales_energy(speech, beat):
    cfg = beat.cfg
    n = int(np.ceil(len(speech) / SR * cfg.fps))
    feats = prosody_features(speech, SR, cfg.fps, n)
    arm = cfg.indices("right_arm", "left_arm")
    energy = {}
    for emo in ("sad", "excited"):
        vals = []
        for seed in range(4):
            Q, _ = beat.synthesize(feats, np.random.default_rng(seed), emo)
            vals.append(np.abs(np.diff(Q[:, arm], axis=0)).sum())
        energy[emo] = np.mean(vals)
    assert energy["excited"] > 1.3 * energy["sad"]


def test_limit_velocity_clips():
    cfg = RobotConfig.load()
    Q = np.repeat(cfg.rest[None, :], 5, axis=0)
    Q[2] = cfg.upper
    out = limit_velocity(cfg, Q)
    assert np.all(np.abs(np.diff(out, axis=0)) * cfg.fps <= cfg.vel_limit + 1e-9)
    assert np.all(out <= cfg.upper) and np.all(out >= cfg.lower)
