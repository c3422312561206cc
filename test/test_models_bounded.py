"""The bounded coordinate of a generator (GeneratorConfig.limit_margin): the angle inside the range,
bending smoothly near each limit, so no output passes a limit by more than the margin."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from robogesture.models.config import Ablations, InferenceConfig
from robogesture.models.dit import Generator
from robogesture.models.inference import GeneratorStage
from robogesture.models.joints import JointSpace
from robogesture.models.synthetic import tiny_model_config

M = 0.03  # rad


def _generator(margin: float = M, lower=(-0.2, 0.0, -1.0), upper=(0.2, 1.4661, 1.0)) -> Generator:
    cfg = dataclasses.replace(tiny_model_config(num_joints=len(lower)).generator, limit_margin=margin)
    gen = Generator(cfg)
    gen.set_limits(torch.tensor(lower), torch.tensor(upper))
    return gen.eval()


def test_the_coordinate_is_the_angle_inside_and_never_passes_limit_plus_margin():
    gen = _generator()
    lo, hi = gen.joint_lower, gen.joint_upper
    u = torch.linspace(-50, 50, 20001)[:, None].expand(-1, 3)
    q = gen._to_angle(u)
    assert bool(torch.all(q >= lo - M - 1e-6)) and bool(torch.all(q <= hi + M + 1e-6))  # float32 tanh reaches 1
    assert float((q - (hi + M)).max()) > -1e-4  # far out it reaches the band's edge, not short of it
    inside = (u > lo + M) & (u < hi - M)
    assert bool(torch.all(q[inside] == u[inside]))
    # monotonic and smooth: the slope is 1 at the knees and falls off past them, no jump anywhere
    slope = torch.diff(q, dim=0) / torch.diff(u, dim=0)
    assert bool(torch.all(slope >= 0)) and float(slope.max()) <= 1.0 + 1e-4
    near = (u[1:] > lo - 0.1) & (u[1:] < hi + 0.1)  # (far out float32's tanh is exactly 1)
    assert bool(torch.all(slope[near] > 0.05))
    assert float(torch.diff(slope, dim=0).abs().max()) < 0.1  # curvature x step (0.064); a kink would jump by ~1


def test_angles_round_trip_and_a_pose_resting_on_a_limit_stays_close_to_it():
    gen = _generator()
    lo, hi = gen.joint_lower, gen.joint_upper
    q = lo + (hi - lo + 2 * M) * torch.rand(5000, 3, generator=torch.Generator().manual_seed(0)) - M * 0.999
    q = q.clamp(lo - 0.99 * M, hi + 0.99 * M)
    np.testing.assert_allclose(gen._to_angle(gen._from_angle(q)).numpy(), q.numpy(), atol=2e-5)
    on_limits = gen._from_angle(torch.stack([lo, hi]))
    np.testing.assert_allclose(on_limits[0].numpy(), (lo - 0.0986 * M).numpy(), atol=1e-4)
    np.testing.assert_allclose(on_limits[1].numpy(), (hi + 0.0986 * M).numpy(), atol=1e-4)
    past = gen._from_angle(hi + 1.0)  # a history past the band (a measured pose) maps to a finite u
    assert bool(torch.all(torch.isfinite(past)))
    # normalize / denormalize wrap it with the data stats
    gen.set_normalization(torch.tensor([0.1, 0.5, 0.0]), torch.tensor([0.2, 0.4, 0.5]))
    np.testing.assert_allclose(gen.denormalize(gen.normalize(q)).numpy(), q.numpy(), atol=3e-5)


def test_unbounded_generators_are_unchanged_and_bad_limits_are_refused():
    plain = Generator(tiny_model_config(num_joints=3).generator)
    x = torch.randn(4, 3) * 10
    assert torch.equal(plain.denormalize(x), x) and plain.angle_bounds() is None
    assert "joint_lower" not in plain.state_dict()  # v1 .. v3e checkpoints load as before
    with pytest.raises(ValueError, match="not bounded"):
        plain.set_limits(torch.zeros(3), torch.ones(3))
    with pytest.raises(ValueError, match="narrower"):
        _generator(lower=(0.0, 0.0, 0.0), upper=(0.1, 1.0, 1.0))
    with pytest.raises(ValueError, match="limit_margin"):
        dataclasses.replace(tiny_model_config().generator, limit_margin=-0.1)


def test_a_stage_with_smoothing_and_blending_stays_within_the_band():
    """A random network pushed hard against tight limits, smoothed (its local linear fit at the
    chunk's end extrapolates) and blended with the previous chunk's extrapolation: every frame stays
    within the margin, and the coupled joint follows its driver exactly."""
    lower, upper = (-0.2, 0.0, 0.0), (0.2, 1.4661, 1.693)
    base = tiny_model_config(num_joints=3).generator
    gen = Generator(dataclasses.replace(base, limit_margin=M).with_ablations(Ablations(only_dit=True)))
    gen.set_limits(torch.tensor(lower), torch.tensor(upper))
    g = torch.Generator().manual_seed(0)
    with torch.no_grad():
        for p in gen.parameters():
            p.copy_(torch.randn(p.shape, generator=g) * 0.1)
    gen.set_normalization(torch.tensor([0.0, 0.7, 0.8]), torch.full((3,), 0.6))  # outputs reach far past the limits
    joints = JointSpace.create(["a", "b", "c"], lower, upper, [False, True, True], [(2, 1, 1.155)])
    inf = InferenceConfig(steps=2, num_threads=1, runtime="torch", smooth_hz=4.0, smooth_hz_hands=4.0, blend_frames=3)
    stage = GeneratorStage(gen.eval(), joints, inf)
    stage.reset(utterance_seed=1)
    q = np.concatenate([stage.step(None).positions for _ in range(8)])
    lo, hi = np.array(lower), np.array(upper)
    assert np.all(q[:, :2] >= lo[:2] - M - 1e-6) and np.all(q[:, :2] <= hi[:2] + M + 1e-6)
    assert np.abs(q).max() > 0.1 and float(np.ptp(q[:, 0])) > 0.1  # it moves, and reaches the bends
    assert float(np.mean(np.abs(np.abs(q[:, 0]) - 0.2) < M)) > 0.05
    np.testing.assert_allclose(q[:, 2], 1.155 * q[:, 1], atol=1e-6)
    # the same network unbounded (linear coordinate) goes well past: the band is what holds it
    plain = Generator(dataclasses.replace(gen.cfg, limit_margin=0.0))
    state = {k: v for k, v in gen.state_dict().items() if k not in ("joint_lower", "joint_upper")}
    plain.load_state_dict(state)
    loose = GeneratorStage(plain.eval(), joints, inf)
    loose.reset(utterance_seed=1)
    q2 = np.concatenate([loose.step(None).positions for _ in range(8)])
    assert float(np.max(np.maximum(lo - q2, q2 - hi))) > 2 * M
