"""Unit tests of the gesture models: configs, shapes, masks, delayed injection, flow, guidance, losses."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest
import torch

from robogesture.models import flow, losses
from robogesture.models.aligner import Aligner, chunk_code_window, window_resample_matrix
from robogesture.models.config import (
    Ablations,
    AlignerConfig,
    GeneratorConfig,
    InferenceConfig,
    LossConfig,
    ModelConfig,
    TrainConfig,
    apply_tokenizer_config,
    from_dict,
    load_model_config,
    read_tokenizer_fields,
)
from robogesture.models.dit import Generator, GeneratorInputs
from robogesture.models.joints import JointSpace
from robogesture.models.model import GestureModel
from robogesture.models.synthetic import SyntheticGestureData, tiny_model_config

torch.set_num_threads(1)


@pytest.fixture
def tiny() -> ModelConfig:
    return tiny_model_config()


def _randomize(module: torch.nn.Module, seed: int = 0, std: float = 0.2) -> None:
    """Give every parameter (incl. the zero-initialised adaLN gates) a non-zero random value."""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in module.parameters():
            p.copy_(torch.randn(p.shape, generator=g) * std)


def _inputs(cfg: GeneratorConfig, B: int, seed: int = 0) -> GeneratorInputs:
    g = torch.Generator().manual_seed(seed)
    M = cfg.history_frames + cfg.chunk_frames

    def r(*s):
        return torch.randn(*s, generator=g)

    return GeneratorInputs(
        r(B, cfg.history_frames, cfg.num_joints),
        r(B, M, cfg.audio_dim),
        r(B, M, cfg.audio_dim),
        r(B, M, cfg.audio_dim),
        r(B, cfg.semantic_dim),
    )


# ----- configs ------------------------------------------------------------------------------
def test_config_validation_rejects_bad_values():
    with pytest.raises(ValueError, match="divisible"):
        AlignerConfig(d_model=30, num_heads=4)
    with pytest.raises(ValueError, match="shallow_layer"):
        AlignerConfig(num_layers=2, shallow_layer=3)
    with pytest.raises(ValueError, match="solver"):
        InferenceConfig(solver="rk4")
    with pytest.raises(ValueError, match="p_history_drop"):
        TrainConfig(p_history_drop=1.5)
    with pytest.raises(ValueError, match="conv_kernel"):
        AlignerConfig(conv_layers=1, conv_kernel=4)
    with pytest.raises(ValueError, match="conv_stride"):
        AlignerConfig(conv_layers=0, conv_stride=2)
    with pytest.raises(ValueError, match="unknown key"):
        from_dict(TrainConfig, {"lr": 1e-3, "learning_rate": 1e-3})
    with pytest.raises(ValueError, match="unknown key"):
        from_dict(TrainConfig, {"ablations": {"no_flim": True}})
    cfg = from_dict(TrainConfig, {"stage": 2, "losses": {"hand_weight": 2.0}, "ablations": {"no_film": True}})
    assert cfg.losses.hand_weight == 2.0 and cfg.ablations.no_film


def test_window_frames_follow_the_tokenizer_frame_rate():
    assert AlignerConfig(frame_rate=50.0).window_frames == 150
    assert AlignerConfig(frame_rate=12.5).window_frames == 38  # Mimi: ceil(37.5)
    assert AlignerConfig(frame_rate=25.0).window_frames == 75


def test_model_yaml_overrides_merge_into_nested_sections(repo_root):
    """`robogesture train --set model.aligner.x=v`: one nested value changes, its siblings stay."""
    path = repo_root / "config" / "model.yaml"
    plain = load_model_config(path, root=repo_root)
    over = load_model_config(path, root=repo_root, overrides={"aligner": {"lookahead_s": 0.5, "semantic_bag": 0}})
    assert (over.aligner.lookahead_s, over.aligner.semantic_bag) == (0.5, 0)
    assert (
        dataclasses.replace(
            over.aligner, lookahead_s=plain.aligner.lookahead_s, semantic_bag=plain.aligner.semantic_bag
        )
        == plain.aligner
    )
    assert over.generator == plain.generator


def test_model_yaml_loads_and_tokenizer_fields_come_from_the_tokenizer_config(repo_root, tmp_path):
    cfg = load_model_config(repo_root / "config" / "model.yaml", root=repo_root)
    assert cfg.generator.audio_dim == cfg.aligner.d_model
    assert cfg.generator.num_joints == 41
    tok = tmp_path / "tok.json"
    tok.write_text('{"name": "rvq_mel", "num_codebooks": 5, "codebook_size": 512, "frame_rate": 40.0}')
    fields = read_tokenizer_fields(tok)
    a = apply_tokenizer_config(cfg.aligner, fields)
    assert (a.num_codebooks, a.codebook_size, a.frame_rate, a.window_frames) == (5, 512, 40.0, 120)
    yaml_path = tmp_path / "model.yaml"
    text = (repo_root / "config" / "model.yaml").read_text()
    yaml_path.write_text(re.sub(r"(?m)^tokenizer_config: .*$", f"tokenizer_config: {tok}", text))
    loaded = load_model_config(yaml_path)
    assert (loaded.aligner.num_codebooks, loaded.aligner.codebook_size) == (5, 512)
    # the project's tokenizer selector (config/tokenizer.yaml) gives the configured backend's geometry
    from robogesture.audio.tokenizer import tokenizer_spec

    spec = tokenizer_spec(repo_root / "config" / "tokenizer.yaml")
    assert (cfg.aligner.num_codebooks, cfg.aligner.codebook_size, cfg.aligner.frame_rate) == (
        spec.num_codebooks,
        spec.codebook_size,
        spec.frame_rate,
    )
    bad = tmp_path / "bad.json"
    bad.write_text('{"num_codebooks": 5}')
    with pytest.raises(ValueError, match="lacks"):
        read_tokenizer_fields(bad)


# ----- aligner ------------------------------------------------------------------------------
def test_resample_matrix_interpolates_linearly_and_rows_sum_to_one():
    R = window_resample_matrix(150, 50.0, 90, 30.0)
    assert R.shape == (90, 150)
    np.testing.assert_allclose(R.sum(axis=1), 1.0, atol=1e-6)
    # a linear ramp over token time is resampled to the same ramp at motion-frame times
    t_tok = -(150 - np.arange(150) - 0.5) / 50.0
    t_mot = -(90 - np.arange(90) - 0.5) / 30.0
    inside = (t_mot >= t_tok[0]) & (t_mot <= t_tok[-1])
    np.testing.assert_allclose((R @ t_tok)[inside], t_mot[inside], atol=1e-6)


def test_chunk_code_window_for_integer_and_fractional_frame_rates():
    assert chunk_code_window(AlignerConfig(frame_rate=50.0), 0) == (-100, 50, 0.0)
    assert chunk_code_window(AlignerConfig(frame_rate=50.0), 3) == (50, 200, 0.0)
    i0, i1, off = chunk_code_window(AlignerConfig(frame_rate=12.5), 0)
    assert (i0, i1) == (-25, 13) and off == pytest.approx(0.04)


def test_lookahead_moves_the_window_and_the_default_resample_matrix(tiny):
    # 0.5 s at 50 Hz = 25 frames; 0.3 s at 12.5 Hz = 3.75 -> 4 frames (rounded up)
    assert chunk_code_window(AlignerConfig(frame_rate=50.0, lookahead_s=0.5), 0) == (-75, 75, 0.5)
    i0, i1, off = chunk_code_window(AlignerConfig(frame_rate=12.5, lookahead_s=0.3), 0)
    assert (i0, i1) == (-21, 17) and off == pytest.approx(0.36)
    cfg = dataclasses.replace(tiny.aligner, lookahead_s=0.5)
    a = Aligner(cfg)
    shift = int(np.ceil(0.5 * cfg.frame_rate - 1e-9))
    assert a.default_offset == pytest.approx(shift / cfg.frame_rate)
    R = window_resample_matrix(cfg.window_frames, cfg.frame_rate, cfg.window_motion_frames, cfg.fps, a.default_offset)
    np.testing.assert_array_equal(a.default_resample.numpy(), R)
    # the last `shift` tokens are past the chunk: the chunk's last motion frame reads the token `shift`
    # (give or take the interpolation's neighbour) before the window's end
    assert abs((cfg.window_frames - 1 - int(np.argmax(R[-1]))) - shift) <= 1
    for bad in (-0.1, 2.5, float("nan")):
        with pytest.raises(ValueError, match="lookahead_s"):
            AlignerConfig(lookahead_s=bad)


@pytest.mark.parametrize("front", [(0, 1), (2, 2), (1, 3)], ids=["no-conv", "conv-stride2", "conv-stride3"])
def test_aligner_shapes_and_padding_mask(tiny, front):
    cfg = dataclasses.replace(tiny.aligner, conv_layers=front[0], conv_stride=front[1])
    a = Aligner(cfg).eval()
    B, L = 3, cfg.window_frames
    codes = torch.randint(0, cfg.codebook_size, (B, L, cfg.num_codebooks), generator=torch.Generator().manual_seed(0))
    out = a(codes)
    M, T = cfg.window_motion_frames, cfg.chunk_frames
    assert out.shallow.shape == out.deep.shape == out.first.shape == (B, M, cfg.d_model)
    assert out.beat.shape == (B, T, 2) and bool(((out.beat >= 0) & (out.beat <= 1)).all())
    assert out.logits.shape == (B, cfg.num_classes + 1)
    assert out.global_semantic.shape == (B, cfg.semantic_dim)
    # padded code frames are masked: changing their values changes nothing
    pad = torch.zeros(B, L, dtype=torch.bool)
    pad[:, :20] = True
    other = codes.clone()
    other[:, :20] = (codes[:, :20] + 7) % cfg.codebook_size
    o1, o2 = a(codes, pad), a(other, pad)
    torch.testing.assert_close(o1.logits, o2.logits)
    torch.testing.assert_close(o1.deep, o2.deep)
    # an all-padding window does not produce NaN
    assert torch.isfinite(a(codes, torch.ones(B, L, dtype=torch.bool)).logits).all()
    with pytest.raises(ValueError, match="codebooks"):
        a(codes[..., :2])
    # the subsampled tokens are interpolated back onto the token grid: token j sits at frame j * stride
    if cfg.conv_stride > 1:
        n = (L - 1) // cfg.conv_stride + 1
        U = a._upsample(L, n, torch.device("cpu"))
        torch.testing.assert_close(U.sum(dim=1), torch.ones(L))
        assert all(float(U[j * cfg.conv_stride, j]) == 1.0 for j in range(n))
        assert float(U[1, 0]) == pytest.approx(1 - 1 / cfg.conv_stride)


def test_semantic_bag_pools_the_first_codebooks_by_content(tiny):
    cfg = dataclasses.replace(tiny.aligner, semantic_bag=2)
    a = Aligner(cfg).eval()
    B, L, K, V = 2, cfg.window_frames, cfg.num_codebooks, cfg.codebook_size
    n = a.chunk_tokens
    assert n == round(cfg.chunk_frames / cfg.fps * cfg.frame_rate)
    codes = torch.randint(0, V, (B, L, K), generator=torch.Generator().manual_seed(1))
    pad = torch.zeros(B, L, dtype=torch.bool)
    pad[:, :30] = True
    bag = a._bag(codes, pad)
    SV = 2 * V
    assert bag.shape == (B, 2 * SV)
    # the two halves are histograms: each sums to the number of pooled codebooks
    torch.testing.assert_close(bag[:, :SV].sum(1), torch.full((B,), 2.0))
    torch.testing.assert_close(bag[:, SV:].sum(1), torch.full((B,), 2.0))
    assert float(bag[0, int(codes[0, -1, 0])]) > 0 and float(bag[0, SV + V + int(codes[0, -1, 1])]) > 0
    # a bag: the order of frames inside the chunk and inside the rest of the window does not matter
    perm = codes.clone()
    perm[:, -n:] = codes[:, -n:].flip(1)
    perm[:, 30:-n] = codes[:, 30:-n].flip(1)
    torch.testing.assert_close(a._bag(perm, pad), bag)
    # padding and the codebooks after the first semantic_bag do not enter it
    other = codes.clone()
    other[:, :30] = (codes[:, :30] + 5) % V
    other[..., 2:] = (codes[..., 2:] + 3) % V
    torch.testing.assert_close(a._bag(other, pad), bag)
    # a code of a pooled codebook in the chunk moves both halves; one earlier in the window only the first
    moved = codes.clone()
    moved[:, -1, 0] = (codes[:, -1, 0] + 1) % V
    d = (a._bag(moved, pad) - bag).abs()
    assert bool((d[:, :SV].amax(1) > 0).all() and (d[:, SV:].amax(1) > 0).all())
    early = codes.clone()
    early[:, 40, 1] = (codes[:, 40, 1] + 1) % V
    d = (a._bag(early, pad) - bag).abs()
    assert bool((d[:, :SV].amax(1) > 0).all()) and float(d[:, SV:].max()) == 0.0
    # the head uses it: the logits change with a pooled code, and stay finite for an all-padding window
    assert not torch.allclose(a(moved, pad).logits, a(codes, pad).logits)
    assert torch.isfinite(a(codes, torch.ones(B, L, dtype=torch.bool)).logits).all()
    with pytest.raises(ValueError, match="semantic_bag"):
        AlignerConfig(num_codebooks=4, semantic_bag=5)


# ----- generator ----------------------------------------------------------------------------
def _generator(tiny: ModelConfig, ab: Ablations | None = None, blocks: int = 4) -> Generator:
    cfg = dataclasses.replace(tiny.generator, num_blocks=blocks)
    cfg = dataclasses.replace(cfg, audio_dim=tiny.aligner.d_model, semantic_dim=tiny.aligner.semantic_dim)
    g = Generator(cfg.with_ablations(ab or Ablations()))
    _randomize(g)
    return g.eval()


def test_generator_output_shape_and_zero_init_identity(tiny):
    g = Generator(tiny.generator)  # fresh: adaLN-Zero and the output layer start at zero
    inp = _inputs(g.cfg, 2)
    x = torch.randn(2, g.cfg.chunk_frames, g.cfg.num_joints)
    with torch.no_grad():
        v = g(x, torch.rand(2), inp)
    assert v.shape == x.shape
    assert float(v.abs().max()) == 0.0
    g2 = _generator(tiny)
    with torch.no_grad():
        assert float(g2(x, torch.rand(2), _inputs(g2.cfg, 2)).abs().max()) > 0


@torch.no_grad()
def test_history_masking_removes_all_history_information(tiny):
    g = _generator(tiny)
    inp_a, inp_b = _inputs(g.cfg, 2, seed=1), _inputs(g.cfg, 2, seed=1)
    inp_b.history = torch.randn(inp_b.history.shape, generator=torch.Generator().manual_seed(9)) * 3
    x, t = torch.randn(2, g.cfg.chunk_frames, g.cfg.num_joints), torch.tensor([0.3, 0.7])
    drop = torch.tensor([True, False])
    va, vb = g(x, t, inp_a, drop), g(x, t, inp_b, drop)
    assert torch.equal(va[0], vb[0])  # masked sample: identical output whatever the history was
    assert float((va[1] - vb[1]).abs().max()) > 1e-3  # unmasked sample: the history matters


def _block_outputs(g: Generator, inp: GeneratorInputs, x: torch.Tensor, t: torch.Tensor) -> list[torch.Tensor]:
    outs = []
    hooks = [b.register_forward_hook(lambda m, i, o: outs.append(o.detach().clone())) for b in g.blocks]
    try:
        g(x, t, inp)
    finally:
        for h in hooks:
            h.remove()
    return outs


@pytest.mark.parametrize("reversed_injection", [False, True])
def test_delayed_history_injection_blocks(tiny, reversed_injection):
    g = _generator(tiny, Ablations(reversed_history_injection=reversed_injection), blocks=4)
    expected = [0, 1] if reversed_injection else [2, 3]
    assert g.cfg.blocks_with_history() == expected
    inp_a = _inputs(g.cfg, 1, seed=2)
    inp_b = _inputs(g.cfg, 1, seed=2)
    inp_b.history = inp_b.history + 1.0
    x, t = torch.randn(1, g.cfg.chunk_frames, g.cfg.num_joints), torch.tensor([0.5])
    oa, ob = _block_outputs(g, inp_a, x, t), _block_outputs(g, inp_b, x, t)
    changed = [i for i in range(4) if not torch.allclose(oa[i], ob[i])]
    # the first block that attends to the history is the first whose output changes
    assert changed[0] == expected[0]


def test_first_layer_audio_features_enter_the_first_block_and_only_dit_ignores_audio(tiny):
    g = _generator(tiny)
    inp_a, inp_b = _inputs(g.cfg, 1, seed=3), _inputs(g.cfg, 1, seed=3)
    inp_b.first = inp_b.first + 1.0
    x, t = torch.randn(1, g.cfg.chunk_frames, g.cfg.num_joints), torch.tensor([0.5])
    g.blocks[0].register_forward_pre_hook(lambda m, args: seen.append(args[0].detach().clone()))
    seen: list[torch.Tensor] = []
    g(x, t, inp_a)
    g(x, t, inp_b)
    assert not torch.allclose(seen[0], seen[1])
    only = _generator(tiny, Ablations(only_dit=True))
    assert not only.cfg.use_audio and only.cfg.blocks_with_history() == list(range(4))
    v1 = only(x, t, _inputs(only.cfg, 1, seed=3))
    other = _inputs(only.cfg, 1, seed=3)
    other.shallow, other.deep, other.first, other.global_semantic = (
        t * 0 + 5 for t in (other.shallow, other.deep, other.first, other.global_semantic)
    )
    torch.testing.assert_close(v1, only(x, t, other))


def test_no_film_makes_the_output_independent_of_the_semantic_vector(tiny):
    x, t = torch.randn(1, 30, tiny.generator.num_joints), torch.tensor([0.4])
    for no_film, expect_same in ((True, True), (False, False)):
        g = _generator(tiny, Ablations(no_film=no_film))
        a, b = _inputs(g.cfg, 1, seed=4), _inputs(g.cfg, 1, seed=4)
        b.global_semantic = b.global_semantic + 2.0
        same = torch.allclose(g(x, t, a), g(x, t, b))
        assert same == expect_same


def test_cached_conditioning_equals_the_plain_forward(tiny):
    g = _generator(tiny)
    inp = _inputs(g.cfg, 2)
    x, t = torch.randn(2, 30, g.cfg.num_joints), torch.tensor([0.1, 0.9])
    cond = g.encode(inp)
    torch.testing.assert_close(g.velocity(x, t, cond), g(x, t, inp))
    torch.testing.assert_close(g.velocity(x, t * 0.5, cond), g(x, t * 0.5, inp))


# ----- flow and guidance --------------------------------------------------------------------
def test_linear_path_and_velocity_target():
    m0, m1 = torch.randn(4, 30, 3), torch.randn(4, 30, 3)
    tau = torch.tensor([0.0, 0.25, 0.5, 1.0])
    mt = flow.interpolate(m0, m1, tau)
    torch.testing.assert_close(mt[0], m0[0])
    torch.testing.assert_close(mt[3], m1[3])
    torch.testing.assert_close(flow.predicted_clean(mt, tau, flow.velocity_target(m0, m1)), m1)


def test_ode_solvers_on_an_analytic_field():
    # dx/dtau = x  ->  x(1) = e * x(0); midpoint is second order, Euler first order
    x0 = torch.ones(1, 2, 2)

    def f(x, t):
        return x

    e4 = float(flow.integrate(f, x0, 4, "euler")[0, 0, 0])
    m4 = float(flow.integrate(f, x0, 4, "midpoint")[0, 0, 0])
    assert e4 == pytest.approx(1.25**4)
    assert abs(m4 - math.e) < abs(e4 - math.e) / 5
    # the exact field of a linear path is integrated exactly by one Euler step
    m0, m1 = torch.randn(1, 30, 3), torch.randn(1, 30, 3)
    torch.testing.assert_close(flow.integrate(lambda x, t: m1 - m0, m0, 1), m1)


@torch.no_grad()
def test_guidance_combination_and_batched_passes(tiny):
    v = torch.arange(3 * 2, dtype=torch.float32).view(3, 2, 1, 1).expand(3, 2, 1, 1).reshape(6, 1, 1)
    g = flow.Guidance("history", history_scale=2.0)
    full, nohist = v[:2], v[2:4]
    torch.testing.assert_close(g.combine(v[:4]), nohist + 2.0 * (full - nohist))
    h, a = flow.Guidance("history_audio", 1.5, 3.0).drop_flags(2)
    assert h.tolist() == [False, False, True, True, True, True] and a.tolist() == [False] * 4 + [True] * 2
    ga = flow.Guidance("history_audio", history_scale=1.5, audio_scale=3.0)
    full, nohist, null = v[:2], v[2:4], v[4:]
    torch.testing.assert_close(ga.combine(v), null + 3.0 * (nohist - null) + 1.5 * (full - nohist))
    # one batched forward of [full, no-history] equals two separate forwards
    gen = _generator(tiny)
    inp = _inputs(gen.cfg, 1)
    x, t = torch.randn(1, 30, gen.cfg.num_joints), torch.tensor([0.3])
    hd, _ = g.drop_flags(1)
    batched = gen(x.expand(2, -1, -1), t.expand(2), inp.repeat(2), hd)
    scale = float(batched.abs().max())
    torch.testing.assert_close(batched[:1], gen(x, t, inp, torch.tensor([False])), atol=1e-5 * scale, rtol=1e-4)
    torch.testing.assert_close(batched[1:], gen(x, t, inp, torch.tensor([True])), atol=1e-5 * scale, rtol=1e-4)


# ----- losses -------------------------------------------------------------------------------
def test_loss_weights_follow_the_paper():
    hand = torch.tensor([False, False, True])
    np.testing.assert_allclose(losses.spatial_weights(hand, 4.0).numpy(), [1, 1, 4])
    mask = torch.tensor([[False, True, True, False]])
    np.testing.assert_allclose(losses.temporal_weights(mask, 5.0).numpy(), [[1, 5, 5, 1]])
    v, u = torch.zeros(1, 4, 3), torch.zeros(1, 4, 3)
    v[0, 1, 2] = 1.0  # an error on a hand joint inside the semantic interval counts 4 * 5
    w_t, w_s = losses.temporal_weights(mask, 5.0), losses.spatial_weights(hand, 4.0)
    assert float(losses.velocity_loss(v, u, w_t, w_s)) == pytest.approx(20.0 / 12)
    # kinetic loss: a constant offset has no first-difference error; a step does
    m1 = torch.randn(2, 4, 3)
    assert float(losses.kinetic_loss(m1 + 1.0, m1, w_t.expand(2, -1), w_s)) == pytest.approx(0.0, abs=1e-9)
    jump = m1.clone()
    jump[:, 2:] += 1.0
    assert float(losses.kinetic_loss(jump, m1, w_t.expand(2, -1), w_s)) > 0
    # gating by tau: samples below kin_tau_min are left out
    per = losses.kinetic_loss(jump[:1], m1[:1], w_t, w_s)
    gated = losses.kinetic_loss(
        jump, torch.cat([m1[:1], jump[1:]]), w_t.expand(2, -1), w_s, tau=torch.tensor([0.5, 0.1]), tau_min=0.3
    )
    assert float(gated) == pytest.approx(float(per))
    # joint-limit hinge: 0 inside [lo, hi]; the weighted squared excess outside; gated by tau
    lo, hi = torch.tensor([-1.0, 0.0, -2.0]), torch.tensor([1.0, 0.5, 2.0])
    inside = torch.tensor([[[0.9, 0.0, -2.0], [-1.0, 0.5, 1.5]]])
    assert float(losses.limit_loss(inside, lo, hi, w_s)) == 0.0
    out = torch.tensor([[[1.5, -0.25, 0.0], [0.0, 0.5, 0.0]]])  # 0.5 above joint 0, 0.25 below joint 1
    w = torch.tensor([1.0, 4.0, 1.0])
    assert float(losses.limit_loss(out, lo, hi, w)) == pytest.approx((0.25 + 4.0 * 0.0625) / 6)
    both = torch.cat([out, inside])
    gated = losses.limit_loss(both, lo, hi, w, tau=torch.tensor([0.2, 0.9]), tau_min=0.5)
    assert float(gated) == 0.0


# ----- batch contract -----------------------------------------------------------------------
def test_gesture_batch_validation_reports_bad_input(tiny):
    joints = JointSpace.placeholder(4, 2)
    data = SyntheticGestureData(tiny.aligner, joints, utterances=2, seconds=4.0, batch_size=4)
    batch = next(data(0))
    batch.validate(tiny.aligner, 6)
    bad = dataclasses.replace(batch, motion=batch.motion.clone())
    bad.motion[0, 0, 0] = float("nan")
    with pytest.raises(ValueError, match="NaN"):
        bad.validate(tiny.aligner, 6)
    with pytest.raises(ValueError, match="codes"):
        dataclasses.replace(batch, codes=batch.codes[:, :10]).validate(tiny.aligner, 6)
    with pytest.raises(ValueError, match="class ids"):
        dataclasses.replace(batch, label=batch.label + 100).validate(tiny.aligner, 6)
    with pytest.raises(ValueError, match="motion"):
        batch.validate(tiny.aligner, 41)


def test_gesture_model_rejects_mismatched_parts(tiny):
    with pytest.raises(ValueError, match="joints"):
        GestureModel(tiny.aligner, tiny.generator, JointSpace.placeholder(4, 4))
    with pytest.raises(ValueError, match="audio_dim"):
        GestureModel(tiny.aligner, dataclasses.replace(tiny.generator, audio_dim=99), JointSpace.placeholder(4, 2))


def test_train_config_effective_ablations():
    assert TrainConfig(ablations=Ablations(no_history_mask=True)).effective_p_history_drop == 0.0
    assert TrainConfig(ablations=Ablations(no_kinetic_loss=True)).effective_lambda_kin == 0.0
    assert TrainConfig(ablations=Ablations(no_semantic_cls=True)).effective_lambda_sem == 0.0
    assert TrainConfig(losses=LossConfig(lambda_sem=0.3)).effective_lambda_sem == 0.3


# ----- v3: class input, per-DoF weights, couplings, history noise, schedule ------------------
def _class_model(tiny: ModelConfig) -> GestureModel:
    cfg = ModelConfig(
        aligner=tiny.aligner, generator=dataclasses.replace(tiny.generator, class_input=True), inference=tiny.inference
    )
    assert cfg.generator.num_class_outputs == tiny.aligner.num_outputs  # synced from the aligner
    torch.manual_seed(0)
    model = GestureModel(cfg.aligner, cfg.generator, JointSpace.placeholder(4, 2))
    _randomize(model.generator)
    return model


def test_class_input_changes_the_output_and_audio_drop_removes_it(tiny):
    model = _class_model(tiny)
    gen, cfg = model.generator, model.generator.cfg
    x, tau = torch.randn(2, cfg.chunk_frames, cfg.num_joints), torch.tensor([0.3, 0.7])
    a, b = _inputs(cfg, 2), _inputs(cfg, 2)
    C = cfg.num_class_outputs
    a.class_probs = torch.nn.functional.one_hot(torch.tensor([1, 1]), C).float()
    b.class_probs = torch.nn.functional.one_hot(torch.tensor([2, 2]), C).float()
    with torch.no_grad():
        assert not torch.allclose(gen(x, tau, a), gen(x, tau, b))
        drop = torch.tensor([True, True])
        torch.testing.assert_close(gen(x, tau, a, audio_drop=drop), gen(x, tau, b, audio_drop=drop))
    with pytest.raises(ValueError, match="class_probs"):
        gen(x, tau, _inputs(cfg, 2))
    # only_dit removes the class input with the rest of the aligner conditioning
    assert not cfg.with_ablations(Ablations(only_dit=True)).class_input


def test_class_teacher_and_topk_probabilities(tiny):
    from robogesture.models.model import topk_probs

    logits = torch.tensor([[3.0, 2.0, 1.0, 0.0, -1.0]])
    p = topk_probs(logits, 2)
    full = torch.softmax(logits, -1)
    torch.testing.assert_close(p[0, :2], full[0, :2])
    assert float(p[0, 2:].abs().sum()) == 0.0
    model = _class_model(tiny)
    out = model.aligner(torch.zeros(3, tiny.aligner.window_frames, tiny.aligner.num_codebooks, dtype=torch.long))
    labels = torch.tensor([1, 2, 3])
    onehot = torch.nn.functional.one_hot(labels, tiny.aligner.num_outputs).float()
    torch.testing.assert_close(model.class_input(out, labels, 1.0, None), onehot)
    np.testing.assert_allclose(
        model.class_input(out, labels, 0.0, None).numpy(), topk_probs(out.logits, model.CLASS_TOPK).numpy()
    )
    g = torch.Generator().manual_seed(0)
    many = model.aligner(torch.zeros(300, tiny.aligner.window_frames, tiny.aligner.num_codebooks, dtype=torch.long))
    mixed = model.class_input(many, labels.repeat(100), 0.5, g).numpy()
    share = float(np.mean(np.isclose(mixed.max(axis=1), 1.0)))
    assert 0.35 < share < 0.65  # about half the samples see the true class


def test_overshoot_is_the_distance_past_a_limit_and_agrees_with_the_count():
    joints = JointSpace.create(["a", "b"], [-1, 0], [1, 2], [False, True], [])
    q = np.array([[-1.2, 1.0], [0.5, 2.03], [1.0, -0.07]])
    np.testing.assert_allclose(joints.overshoot(q), [[0.2, 0.0], [0.0, 0.03], [0.0, 0.07]], atol=1e-12)
    assert (
        joints.limit_violations(q) == 3
        and joints.limit_violations(q, tol=0.05) == int((joints.overshoot(q) > 0.05).sum()) == 2
    )


def test_per_dof_weights_and_couplings():
    joints = JointSpace.create(["a", "b", "c", "d"], [-1] * 4, [1] * 4, [False, False, True, True], [(3, 2, 0.5)])
    assert joints.coupled == (False, False, False, True)
    q = np.array([[0.1, 0.2, 0.8, 0.0]])
    np.testing.assert_allclose(joints.apply_couplings(q), [[0.1, 0.2, 0.8, 0.4]])
    assert JointSpace.from_dict(joints.to_dict()) == joints
    old = {k: v for k, v in joints.to_dict().items() if k != "couplings"}  # a checkpoint from before couplings
    assert JointSpace.from_dict(old).couplings == ()
    with pytest.raises(ValueError, match="coupl"):
        JointSpace.create(["a", "b"], [-1, -1], [1, 1], [False, False], [(1, 1, 1.0)])
    cfg = tiny_model_config(num_joints=4)
    model = GestureModel(cfg.aligner, cfg.generator, joints)
    w = model.spatial_weights(LossConfig(hand_weight=1.0, coupled_weight=0.0))
    np.testing.assert_allclose(w.numpy(), [1, 1, 1, 0])
    np.testing.assert_allclose(model.spatial_weights(LossConfig()).numpy(), [1, 1, 4, 4])  # v1: W_s = 4 on hands
    robot = JointSpace.from_robot_config()
    assert len(robot.couplings) == 12 and sum(robot.coupled) == 12


def test_history_noise_perturbs_frames_and_their_changes(tiny):
    model = GestureModel(tiny.aligner, tiny.generator, JointSpace.placeholder(4, 2))
    hist = torch.zeros(256, tiny.generator.history_frames, 6)
    noisy = model.noisy_history(hist, 0.1, torch.Generator().manual_seed(0))
    feats = model.generator.history_features(noisy)
    D = 6
    assert float(feats[..., :D].std()) == pytest.approx(0.1, rel=0.15)
    assert float(feats[:, 1:, D:].std()) == pytest.approx(0.1 * math.sqrt(2), rel=0.15)


def test_wsd_schedule_is_unchanged_by_a_longer_run_until_its_decay():
    from robogesture.models.train import lr_factor

    short = TrainConfig(max_steps=1000, warmup_steps=100, schedule="wsd", decay_fraction=0.2, min_lr_ratio=0.1)
    long = dataclasses.replace(short, max_steps=2000)
    assert lr_factor(50, short) == pytest.approx(0.51)
    for step in (100, 500, 799):
        assert lr_factor(step, short) == lr_factor(step, long) == 1.0
    assert lr_factor(900, short) == pytest.approx(0.55)
    assert lr_factor(1000, short) == pytest.approx(0.1)
    cosine = dataclasses.replace(short, schedule="cosine")
    assert lr_factor(500, cosine) != lr_factor(500, dataclasses.replace(cosine, max_steps=2000))
    with pytest.raises(ValueError, match="schedule"):
        TrainConfig(schedule="linear")


def test_beat_input_reaches_the_output_and_audio_dropout_removes_it(tiny):
    cfg = dataclasses.replace(
        tiny.generator,
        num_blocks=2,
        audio_dim=tiny.aligner.d_model,
        semantic_dim=tiny.aligner.semantic_dim,
        beat_input=True,
    )
    g = Generator(cfg)
    _randomize(g)
    g.eval()
    inp = _inputs(cfg, 2)
    x, tau = torch.randn(2, cfg.chunk_frames, cfg.num_joints), torch.full((2,), 0.5)
    quiet = dataclasses.replace(inp, beat=torch.zeros(2, cfg.chunk_frames, 2))
    loud = dataclasses.replace(inp, beat=torch.ones(2, cfg.chunk_frames, 2))
    with torch.no_grad():
        assert (g(x, tau, quiet) - g(x, tau, loud)).abs().max() > 1e-3  # the beat changes the velocity
        drop = torch.tensor([True, True])
        torch.testing.assert_close(g(x, tau, quiet, audio_drop=drop), g(x, tau, loud, audio_drop=drop))
    with pytest.raises(ValueError, match="beat"):
        g(x, tau, dataclasses.replace(inp, beat=None))


def test_code_span_mask_hides_about_the_asked_share_in_spans_and_keeps_the_padding():
    from robogesture.models.model import code_span_mask

    g = torch.Generator().manual_seed(0)
    pad = torch.zeros(64, 150, dtype=torch.bool)
    pad[:, :20] = True  # a window that starts before its utterance
    m = code_span_mask((64, 150), 0.15, 5, pad, generator=g)
    assert m[:, :20].all()  # the padding stays padding
    share = m[:, 20:].float().mean().item()
    assert 0.08 < share < 0.2, share  # spans may overlap: a little under p
    runs = torch.diff(m[:, 20:].int(), dim=1)  # every hidden run is a span (or several), not scattered frames
    assert (runs != 0).sum().item() < m[:, 20:].sum().item()
    assert not code_span_mask((4, 150), 0.0, 5).any()


def test_stage1_masks_codes_only_while_training(tiny):
    from robogesture.models.synthetic import SyntheticGestureData

    joints = JointSpace.placeholder(4, 2)
    model = GestureModel(tiny.aligner, tiny.generator, joints)
    batch = next(iter(SyntheticGestureData(tiny.aligner, joints, utterances=4, seconds=4.0, batch_size=8)(0)))
    masked = TrainConfig(stage=1, code_mask_p=0.5, code_mask_span=8)
    model.eval()  # dropout off: only the mask can make two calls differ
    ce = [model.stage1_loss(batch, c)[1]["ce"] for c in (masked, masked, TrainConfig(stage=1))]
    assert ce[0] == ce[1] == ce[2]  # evaluation never masks
    model.train()
    for m in model.modules():  # keep dropout out of the comparison
        if isinstance(m, torch.nn.Dropout):
            m.p = 0.0
    torch.manual_seed(1)
    assert model.stage1_loss(batch, masked)[1]["ce"] != model.stage1_loss(batch, TrainConfig(stage=1))[1]["ce"]
    with pytest.raises(ValueError, match="code_mask_p"):
        TrainConfig(code_mask_p=1.0)
