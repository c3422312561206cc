"""Temporal blending: onset 0.4 s before the keyword (within one frame), quintic weights, labels."""

from __future__ import annotations

import numpy as np
import pytest

from robogesture.data.blending import BlendedGesture, blend, chunk_labels, onset_frame
from robogesture.gestures.generator import GestureGenerator, smoothstep5
from robogesture.gestures.library import load_library


@pytest.fixture(scope="module")
def gen():
    return GestureGenerator(load_library(), samples_per_variant=1)


def test_smoothstep5_is_fifth_order():
    s = np.linspace(0, 1, 11)
    assert np.allclose(smoothstep5(s), 6 * s**5 - 15 * s**4 + 10 * s**3)
    assert smoothstep5(-1.0) == 0.0 and smoothstep5(2.0) == 1.0
    h = 1e-5  # zero velocity and acceleration at both ends
    for x in (h, 1 - h):
        d1 = (smoothstep5(x + h) - smoothstep5(x - h)) / (2 * h)
        assert abs(d1) < 1e-3


@pytest.mark.parametrize("keyword_start", [0.62, 1.234, 2.0, 3.017])
def test_gesture_onset_is_lead_before_keyword(gen, keyword_start):
    fps, lead = gen.fps, 0.4
    inst = gen.instance("thumbs_up", np.random.default_rng(0), variant="right")
    f0 = onset_frame(keyword_start - lead, fps)
    n = f0 + len(inst) + 15
    beat = np.repeat(gen.cfg.rest[None, :], n, axis=0) + 0.01 * np.sin(np.arange(n) / 7.0)[:, None]
    Q, labels, weight = blend(beat, [BlendedGesture(inst, f0)])
    first = int(np.flatnonzero(labels)[0])
    assert abs(first / fps - (keyword_start - lead)) <= 1.0 / fps  # within one frame
    assert np.all(labels[first : first + len(inst)] == inst.class_id) and not labels[first + len(inst) :].any()
    assert weight[first] == 0.0 and weight[first + 1] > 0.0 and np.all(weight[:first] == 0.0)
    # fifth-order blend in: the weight over the preparation is the quintic smoothstep
    s = np.arange(inst.stroke_start + 1) / inst.stroke_start
    assert np.allclose(weight[first : first + inst.stroke_start + 1], smoothstep5(s))
    # outside the interval, and on joints the gesture does not own, the beat motion is untouched
    assert np.allclose(Q[:first], beat[:first]) and np.allclose(Q[first + len(inst) :], beat[first + len(inst) :])
    assert np.allclose(Q[:, ~inst.mask], beat[:, ~inst.mask])
    # at full weight the owned joints follow the gesture exactly
    k = first + inst.stroke_start
    assert np.allclose(Q[k, inst.mask], inst.q[inst.stroke_start, inst.mask])


def test_blend_rejects_overlap_and_out_of_clip(gen):
    inst = gen.instance("big", np.random.default_rng(0))
    n = 2 * len(inst)
    beat = np.repeat(gen.cfg.rest[None, :], n, axis=0)
    with pytest.raises(ValueError, match="before the previous"):
        blend(beat, [BlendedGesture(inst, 0), BlendedGesture(inst, len(inst) // 2)])
    with pytest.raises(ValueError, match="outside the clip"):
        blend(beat, [BlendedGesture(inst, n - 5)])


def test_chunk_labels():
    labels = np.zeros(90, dtype=np.int16)
    labels[20:50] = 7  # 10 frames in chunk 0, 20 in chunk 1
    labels[85:90] = 3  # 5 frames in chunk 2: too few
    assert chunk_labels(labels, 30) == [7, 7, 0]
    assert chunk_labels(labels, 30, min_frames=11) == [0, 7, 0]
