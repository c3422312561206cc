"""The ONNX Runtime path of the streaming stages gives the chunks the torch path gives."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from robogesture.models.aligner import Aligner
from robogesture.models.config import Ablations, InferenceConfig, default_runtime
from robogesture.models.dit import Conditioning, Generator, GeneratorInputs
from robogesture.models.flow import step_times
from robogesture.models.inference import AlignerStage, GeneratorStage
from robogesture.models.joints import JointSpace
from robogesture.models.onnx_fused import build_velocity_graph
from robogesture.models.onnx_runtime import OnnxGenerator, _example_inputs, _session, fingerprint, input_names
from robogesture.models.synthetic import tiny_model_config

torch.set_num_threads(1)
ATOL = 1e-4  # rad (chunks) / feature units: float32 rounding of a different operator order


def _randomize(module: torch.nn.Module, seed: int = 0, std: float = 0.2) -> None:
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in module.parameters():
            p.copy_(torch.randn(p.shape, generator=g) * std)


def _pair(
    tmp_path,
    ab: Ablations | None = None,
    class_input: bool = False,
    template_input: bool = False,
    beat_input: bool = False,
    limit_margin: float = 0.0,
):
    tiny = tiny_model_config()
    cfg = dataclasses.replace(
        tiny.generator,
        num_blocks=4,
        audio_dim=tiny.aligner.d_model,
        semantic_dim=tiny.aligner.semantic_dim,
        class_input=class_input,
        num_class_outputs=tiny.aligner.num_outputs if class_input else 0,
        template_input=template_input,
        template_classes=tiny.aligner.num_outputs if template_input else 0,
        template_frames=12 if template_input else 0,
        beat_input=beat_input,
        limit_margin=limit_margin,
    )
    gen = Generator(cfg.with_ablations(ab or Ablations()))
    _randomize(gen, std=0.06)  # a tame random network: not chaotic over the chunks' feedback
    if limit_margin > 0:  # limits the random motion reaches: the bends are part of the comparison
        gen.set_limits(torch.full((cfg.num_joints,), -0.15), torch.full((cfg.num_joints,), 0.15))
    if template_input:  # a bank with a 12-frame gesture for every class, both sides
        g = torch.Generator().manual_seed(3)
        with torch.no_grad():
            gen.template_pose.copy_(torch.randn(gen.template_pose.shape, generator=g) * 0.3)
            gen.template_weight.copy_(torch.rand(gen.template_weight.shape, generator=g))
            gen.template_mask.fill_(1.0)
    joints = JointSpace.from_dict(
        {
            "names": [f"j{i}" for i in range(cfg.num_joints)],
            "lower": [-3.0] * cfg.num_joints,
            "upper": [3.0] * cfg.num_joints,
            "hand": [False] * cfg.num_joints,
        }
    )
    aligner = Aligner(tiny.aligner)
    _randomize(aligner, seed=1, std=0.1)
    return tiny, gen.eval(), joints, aligner.eval()


def _chunks(stage: GeneratorStage, feats) -> np.ndarray:
    stage.reset(utterance_seed=7)
    return np.stack([stage.step(f).positions for f in feats])


@pytest.mark.parametrize("guidance", ["none", "history", "history_audio"])
# class_template: + beat input; bounded: + the bounded coordinate (limit_margin); the only_dit ablation
# in the slow tier (each case exports and runs both: ~1.5 s)
@pytest.mark.parametrize(
    "variant", ["full", "class_template", "bounded", pytest.param("only_dit", marks=pytest.mark.slow)]
)
def test_generator_stage_gives_the_same_chunks_on_both_runtimes(tmp_path, monkeypatch, guidance, variant):
    monkeypatch.setenv("ROBOGESTURE_OUT", str(tmp_path / "out"))
    ab = Ablations(only_dit=True) if variant == "only_dit" else None
    v3 = variant in ("class_template", "bounded")
    margin = 0.03 if variant == "bounded" else 0.0
    tiny, gen, joints, aligner = _pair(
        tmp_path, ab, class_input=v3, template_input=v3, beat_input=v3, limit_margin=margin
    )
    a_stage = AlignerStage(aligner, 1, runtime="torch")
    codes = np.random.default_rng(0).integers(0, tiny.aligner.codebook_size, size=(160, tiny.aligner.num_codebooks))
    feats = a_stage.push(codes) + a_stage.flush()
    assert len(feats) >= 5
    inf = InferenceConfig(steps=3, num_threads=1, guidance=guidance, history_scale=0.7, audio_scale=1.3)
    if variant == "only_dit":
        feats = [None] * len(feats)
    out = {
        rt: _chunks(GeneratorStage(gen, joints, dataclasses.replace(inf, runtime=rt)), feats)
        for rt in ("torch", "onnx")
    }
    assert np.all(np.isfinite(out["torch"]))
    assert float(np.abs(out["torch"]).max()) > 0.05  # a random network moves: the comparison is not of zeros
    if margin:
        assert float(np.abs(out["torch"]).max()) <= 0.15 + margin + 1e-6
    np.testing.assert_allclose(out["onnx"], out["torch"], atol=ATOL, rtol=0)


def test_shared_prefix_of_the_guidance_passes_is_exact():
    """The blocks before the history injection run once per audio flag: same velocities as per row."""
    tiny, gen, _, _ = _pair(None)
    g = torch.Generator().manual_seed(0)
    cfg = gen.cfg
    M = cfg.history_frames + cfg.chunk_frames
    inp = GeneratorInputs(
        torch.randn(1, cfg.history_frames, cfg.num_joints, generator=g),
        *(torch.randn(1, M, cfg.audio_dim, generator=g) for _ in range(3)),
        torch.randn(1, cfg.semantic_dim, generator=g),
    ).repeat(3)
    hist_drop, audio_drop = torch.tensor([False, True, True]), torch.tensor([False, False, True])
    groups = gen.pass_groups(audio_drop, 3)
    assert groups[0].tolist() == [0, 2] and groups[1].tolist() == [0, 0, 1]
    x = torch.randn(1, cfg.chunk_frames, cfg.num_joints, generator=g).expand(3, -1, -1)
    tau = torch.full((3,), 0.4)
    with torch.inference_mode():
        plain = gen.velocity(x, tau, gen.encode(inp, hist_drop, audio_drop))
        shared = gen.velocity(x, tau, gen.encode(inp, hist_drop, audio_drop, groups))
    assert gen.shared_blocks == 2  # the later half of the 4 blocks sees the history
    assert float(plain.abs().max()) > 0.1
    torch.testing.assert_close(shared, plain, atol=1e-5, rtol=0)


@pytest.mark.parametrize(
    "ab",
    [
        Ablations(),
        Ablations(no_film=True),
        Ablations(reversed_history_injection=True),  # the history in the first blocks: no shared prefix
        Ablations(only_dit=True),  # every block sees the history, no audio
    ],
    ids=["full", "no_film", "reversed_history", "only_dit"],
)
def test_fused_velocity_graph_computes_generator_velocity(tmp_path, ab):
    """The hand-built velocity graph (onnx_fused.py) against Generator.velocity on 3 rows in 2 groups."""
    import onnx

    _, gen, _, _ = _pair(tmp_path, ab, class_input=not ab.only_dit)
    model = build_velocity_graph(gen)
    onnx.checker.check_model(model)
    path = tmp_path / "velocity.onnx"
    onnx.save(model, str(path))
    _, vel = _example_inputs(gen)  # 3 rows in 2 groups; mods: the encode graph's at tau 0.25
    kv = [(vel[f"k{i}"], vel[f"v{i}"]) if b.has_memory else None for i, b in enumerate(gen.blocks)]
    biases = [gen._cross_bias(i) for i in range(len(gen.blocks))]
    cond = Conditioning(kv, biases, vel["x_bias"], vel.get("semantic"), (vel["firsts"], vel["rows"]))
    with torch.inference_mode():
        ref = gen.velocity(vel["x"], vel["tau"], cond).numpy()
    out = _session(path, 1).run(None, {n: vel[n].detach().numpy() for n in input_names(gen.cfg, "velocity")})[0]
    assert float(np.abs(ref).max()) > 0.05
    np.testing.assert_allclose(out, ref, atol=ATOL, rtol=0)
    assert len(model.graph.node) <= 40 * gen.cfg.num_blocks  # fused: ~30 operators per block, not ~140


def test_the_modulation_of_a_flow_time_encode_was_not_given_is_computed_on_the_spot(tmp_path):
    """encode precomputes the modulation at the chunk's flow times; another tau gives the same v."""
    _, gen, _, _ = _pair(tmp_path)
    enc, vel = _example_inputs(gen)
    onnx_gen = OnnxGenerator(gen, cache_dir=tmp_path)
    named = dict(zip(input_names(gen.cfg, "encode"), enc))
    inputs = GeneratorInputs(
        named["history"], named["first"], named["shallow"], named["deep"], named["global_semantic"]
    )
    groups = (named["firsts"], named["rows"])
    x, tau = vel["x"].numpy(), np.full(3, 0.625, np.float32)
    told = onnx_gen.encode(inputs, named["history_drop"], named["audio_drop"], groups, [0.0, 0.625])
    untold = onnx_gen.encode(inputs, named["history_drop"], named["audio_drop"], groups, [0.0])
    assert 0.625 in told["mods_at"] and 0.625 not in untold["mods_at"]
    v = onnx_gen.velocity(x, tau, told)
    assert float(np.abs(v).max()) > 0.05
    np.testing.assert_allclose(onnx_gen.velocity(x, tau, untold), v, atol=1e-5, rtol=0)
    assert step_times(4) == [0.0, 0.25, 0.5, 0.75] and step_times(2, "midpoint") == [0.0, 0.25, 0.5, 0.75]


def test_aligner_stage_gives_the_same_features_on_both_runtimes(tmp_path, monkeypatch):
    monkeypatch.setenv("ROBOGESTURE_OUT", str(tmp_path / "out"))
    tiny, _, _, aligner = _pair(tmp_path)
    stages = {rt: AlignerStage(aligner, 1, runtime=rt) for rt in ("torch", "onnx")}
    codes = np.random.default_rng(1).integers(0, tiny.aligner.codebook_size, size=(137, tiny.aligner.num_codebooks))
    feats = {}
    for rt, st in stages.items():  # in uneven pushes; the last chunk is padded (flush)
        feats[rt] = st.push(codes[:40]) + st.push(codes[40:101]) + st.push(codes[101:]) + st.flush()
    assert len(feats["torch"]) == len(feats["onnx"]) >= 5
    for a, b in zip(feats["torch"], feats["onnx"], strict=True):
        for name in ("first", "shallow", "deep", "beat", "probs", "global_semantic", "pooled"):
            np.testing.assert_allclose(getattr(b, name), getattr(a, name), atol=ATOL, rtol=0, err_msg=name)
        assert a.class_id == b.class_id and a.topk_ids.tolist() == b.topk_ids.tolist()


def test_exported_graphs_are_cached_by_the_weights(tmp_path):
    _, gen, _, _ = _pair(tmp_path)
    first = OnnxGenerator(gen, cache_dir=tmp_path)
    assert first.exported and (first.directory / "encode.onnx").is_file()
    again = OnnxGenerator(gen, cache_dir=tmp_path)
    assert not again.exported and again.directory == first.directory
    key = fingerprint(gen)
    with torch.no_grad():
        gen.out.bias.add_(0.01)
    assert fingerprint(gen) != key  # new weights, new graphs


def test_runtime_default_comes_from_model_yaml_and_bad_names_are_refused():
    assert default_runtime() == "onnx"  # config/model.yaml inference.runtime
    assert default_runtime("torch") == "torch"
    with pytest.raises(ValueError, match="runtime"):
        default_runtime("tensorrt")
    with pytest.raises(ValueError, match="runtime"):
        InferenceConfig(runtime="tvm")


def test_fastest_threads_keeps_the_faster_count(monkeypatch):
    """On a clock of its own (a loaded machine's sleep overshoots would decide otherwise): run()
    takes as long as the current thread count says."""
    from robogesture.models import inference
    from robogesture.models.inference import fastest_threads

    clock = {"t": 0.0}
    monkeypatch.setattr(inference.time, "perf_counter", lambda: clock["t"])
    current = {"n": 0}

    def timed(ms_one: float, ms_two: float):
        def run():
            clock["t"] += (ms_two if current["n"] == 2 else ms_one) / 1e3

        return run

    best, medians = fastest_threads(timed(1.0, 4.0), lambda n: current.update(n=n), (1, 2), rounds=3)
    assert best == 1 and current["n"] == 1 and medians == {1: pytest.approx(1.0), 2: pytest.approx(4.0)}
    # a second thread must be at least 20 % faster to be taken (it costs the other nodes a core)
    best, _ = fastest_threads(timed(5.0, 4.5), lambda n: current.update(n=n), (1, 2), rounds=3)
    assert best == 1 and current["n"] == 1
    best, _ = fastest_threads(timed(5.0, 2.0), lambda n: current.update(n=n), (1, 2), rounds=3)
    assert best == 2 and current["n"] == 2


@pytest.mark.slow  # times both thread counts of both stages: ~3.5 s each
@pytest.mark.parametrize("runtime", ["onnx", "torch"])
def test_thread_calibration_leaves_the_stream_as_it_was(tmp_path, monkeypatch, runtime):
    monkeypatch.setenv("ROBOGESTURE_OUT", str(tmp_path / "out"))
    tiny, gen, joints, aligner = _pair(tmp_path)
    codes = np.random.default_rng(0).integers(0, tiny.aligner.codebook_size, size=(120, tiny.aligner.num_codebooks))
    inf = InferenceConfig(steps=2, num_threads=1, guidance="history", runtime=runtime)
    plain_a, calib_a = AlignerStage(aligner, 1, runtime=runtime), AlignerStage(aligner, 1, runtime=runtime)
    plain_g, calib_g = GeneratorStage(gen, joints, inf), GeneratorStage(gen, joints, inf)
    fa, fg = plain_a.push(codes[:60]), calib_a.push(codes[:60])
    plain, calib = [plain_g.step(f).positions for f in fa], [calib_g.step(f).positions for f in fg]
    ms_a, ms_g = calib_a.calibrate_threads(rounds=2), calib_g.calibrate_threads(rounds=2)  # mid-utterance
    assert set(ms_a) == set(ms_g) == {1, 2} and all(v > 0 for v in (*ms_a.values(), *ms_g.values()))
    assert calib_a.num_threads in (1, 2) and calib_g.cfg.num_threads in (1, 2)
    plain += [plain_g.step(f).positions for f in plain_a.push(codes[60:])]
    calib += [calib_g.step(f).positions for f in calib_a.push(codes[60:])]
    assert len(plain) == len(calib) >= 3
    np.testing.assert_allclose(np.stack(calib), np.stack(plain), atol=ATOL, rtol=0)
