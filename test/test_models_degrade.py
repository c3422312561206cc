"""Graceful degradation: the generator drops quality before a chunk would be late, and recovers."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from robogesture.models.config import InferenceConfig
from robogesture.models.degrade import Degrader, Level, ladder
from robogesture.models.dit import Generator
from robogesture.models.inference import AlignerStage, GeneratorStage
from robogesture.models.joints import JointSpace
from robogesture.models.synthetic import tiny_model_config

torch.set_num_threads(1)


def test_ladder_cuts_steps_then_passes_or_the_other_way():
    assert ladder(4, "history", 2) == [Level(4, "history", 2), Level(2, "history", 2), Level(2, "none", 1)]
    assert ladder(4, "history", 2, order="passes,steps") == [
        Level(4, "history", 2),
        Level(4, "none", 1),
        Level(2, "none", 1),
    ]
    assert ladder(2, "none", 1) == [Level(2, "none", 1)]  # nothing to cut
    with pytest.raises(ValueError, match="order"):
        ladder(4, "history", 2, order="random")


def test_degrades_as_far_as_needed_at_once_and_recovers_one_level_at_a_time():
    d = Degrader(ladder(4, "history", 2), safety=1.25, recover_after=3)
    assert d.choose(500.0) == 0  # nothing measured yet: full quality
    d.record(0, 90.0)  # the full chunk (8 evaluations + the encode) costs 90 ms here
    assert d.choose(200.0) == 0
    assert d.estimate(1) == pytest.approx(50.0) and d.estimate(2) == pytest.approx(30.0)
    assert d.choose(70.0) == 1  # 112.5 ms does not fit, 62.5 does
    assert d.choose(20.0) == 2  # even the cheapest does not fit: the cheapest it is
    d.record(2, 60.0)  # slower now: every estimate follows at once
    assert d.estimate(0) == pytest.approx(180.0)
    d.record(2, 30.0)  # faster again: followed gradually
    assert 90.0 < d.estimate(0) < 180.0
    d.ms_per_unit = 10.0
    for _ in range(2):
        assert d.choose(500.0) == 2  # margin back, but not yet for recover_after chunks
    assert d.choose(500.0) == 1
    assert [d.choose(500.0) for _ in range(3)] == [1, 1, 0]
    assert d.counts == [3, 4, 3] and d.degraded == 7 and d.changes == 4


def test_on_a_simulated_clock_degradation_keeps_every_chunk_in_time():
    """A stream of 1-s chunks whose features arrive 1.1 s after the chunk start; deadline = start +
    1.5 s - 0.25 s. The CPU is slow for a while (the full chunk takes 220 ms instead of 60)."""

    def run(levels) -> tuple[int, Degrader]:
        d = Degrader(levels, safety=1.25, recover_after=3)
        late = 0
        for k in range(40):
            slow = 10 <= k < 25
            arrival, deadline = k + 1.1, k + 1.25
            level = d.choose((deadline - arrival) * 1e3)
            cost = (0.22 if slow else 0.06) * (d.levels[level].evaluations + 1) / (d.levels[0].evaluations + 1)
            d.record(level, cost * 1e3)
            late += int(arrival + cost > deadline)
        return late, d

    late_fixed, _ = run(ladder(4, "history", 2)[:1])
    late, d = run(ladder(4, "history", 2))
    assert late_fixed >= 14  # without degradation every slow chunk misses its deadline
    assert late <= 1  # the first slow chunk is measured before the degrader can know
    assert d.degraded >= 14 and d.level == 0  # and it came back to full quality afterwards


def test_a_stage_step_with_fewer_steps_and_one_pass_equals_a_stage_configured_so():
    tiny = tiny_model_config()
    cfg = dataclasses.replace(
        tiny.generator, num_blocks=4, audio_dim=tiny.aligner.d_model, semantic_dim=tiny.aligner.semantic_dim
    )
    gen = Generator(cfg)
    g = torch.Generator().manual_seed(0)
    with torch.no_grad():
        for p in gen.parameters():
            p.copy_(torch.randn(p.shape, generator=g) * 0.06)
    gen.eval()
    joints = JointSpace.from_dict(
        {
            "names": [f"j{i}" for i in range(cfg.num_joints)],
            "lower": [-3.0] * cfg.num_joints,
            "upper": [3.0] * cfg.num_joints,
            "hand": [False] * cfg.num_joints,
        }
    )
    from robogesture.models.aligner import Aligner

    aligner = Aligner(tiny.aligner).eval()
    codes = np.random.default_rng(0).integers(0, tiny.aligner.codebook_size, size=(100, tiny.aligner.num_codebooks))
    feats = AlignerStage(aligner, 1, runtime="torch").push(codes)
    full = InferenceConfig(steps=4, num_threads=1, guidance="history", runtime="torch")
    a, b = (
        GeneratorStage(gen, joints, full),
        GeneratorStage(gen, joints, dataclasses.replace(full, steps=2, guidance="none")),
    )
    a.reset(utterance_seed=3)
    b.reset(utterance_seed=3)
    for f in feats:
        np.testing.assert_allclose(a.step(f, steps=2, guidance="none").positions, b.step(f).positions, atol=1e-6)
