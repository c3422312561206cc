"""Gesture templates (robogesture.models.templates): the bank from the real library, the training
track of an utterance, the streaming tracker, and the template input of the generator."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from robogesture.gestures.library import load_library
from robogesture.models.checkpoint import load_generator, save_generator
from robogesture.models.config import Ablations, ModelConfig
from robogesture.models.dit import Generator, GeneratorInputs
from robogesture.models.inference import AlignerFeatures, GeneratorStage
from robogesture.models.joints import JointSpace
from robogesture.models.synthetic import tiny_model_config
from robogesture.models.templates import TemplateBank, TemplateTracker, build_template_bank, utterance_track
from robogesture.robot import RobotConfig

torch.set_num_threads(1)


def _classes() -> list[str]:
    """A few classes of each handedness kind (solving the whole library's IK takes minutes)."""
    lib = load_library()
    kinds = [["right", "left"], ["both"], ["right"], ["left"]]
    return [next(c.name for c in lib if list(c.handedness) == k) for k in kinds] + [
        lib.classes[0].name,
        lib.classes[-1].name,
    ]


@pytest.fixture(scope="module")
def ik_cache(tmp_path_factory):
    return tmp_path_factory.mktemp("ik")


@pytest.fixture(scope="module")
def bank(ik_cache) -> TemplateBank:
    lib = load_library()
    return build_template_bank(len(lib) + 1, cache_dir=ik_cache, classes=_classes())


def test_the_bank_holds_one_canonical_instance_per_class_and_variant(bank, ik_cache):
    lib, robot = load_library(), RobotConfig.load()
    C, V, L, D = bank.pose.shape
    assert (C, V, D) == (len(lib) + 1, 2, robot.dim) and bank.weight.shape == (C, V, L)
    assert not bank.weight[0].any() and not bank.mask[0].any()  # class 0: no gesture
    lengths = bank.lengths()
    ids = [lib.id_of(n) for n in _classes()]
    others = np.setdiff1d(np.arange(C), ids)
    assert np.all(lengths[ids] > 10) and np.all(lengths < L)  # every class moves; the last frame is past all
    assert not bank.weight[others].any()  # the classes left out have none
    assert np.all(bank.weight[:, :, -1] == 0)
    cls = next(c for c in lib if list(c.handedness) == ["right", "left"])
    wave = cls.id
    assert bank.variants[wave] == list(cls.handedness[:2]) and bank.slot(wave, cls.handedness[1]) == 1
    assert bank.slot(wave, "no such variant") == 0
    # outside the joints a class owns the template is the rest pose; inside it moves away from it
    for c in (wave, 1, C - 1):  # (the library's first and last classes are among _classes)
        m = bank.mask[c, 0]
        np.testing.assert_allclose(
            bank.pose[c, 0][:, ~m], np.broadcast_to(robot.rest[~m], (L, int((~m).sum()))), atol=1e-6
        )
        n = lengths[c, 0]
        assert np.abs(bank.pose[c, 0, :n][:, m] - robot.rest[m]).max() > 0.1
        assert bank.weight[c, 0, :n].max() == pytest.approx(1.0) and bank.weight[c, 0, 0] < 0.05
    # the two variants of a two-handed-choice class move different arms
    assert not np.array_equal(bank.mask[wave, 0], bank.mask[wave, 1])
    # read back from the IK cache: the same templates as solved
    assert list(ik_cache.glob("gesture_keyposes_*.json"))
    again = build_template_bank(C, cache_dir=ik_cache, classes=_classes())
    np.testing.assert_array_equal(again.pose, bank.pose)
    np.testing.assert_array_equal(again.weight, bank.weight)


def test_utterance_track_follows_the_latest_gesture(bank):
    lib = load_library()
    two, one = (lib.id_of(n) for n in _classes()[:2])  # [right, left] and [both]
    semantic = [
        {"class_id": two, "start_frame": 40, "variant": "left"},
        {"class_id": one, "start_frame": 10, "params": {"variant": "both"}},
    ]
    t = utterance_track(semantic, 90, bank)
    assert t.shape == (90, 3) and t.dtype == np.int32
    assert np.all(t[:10] == 0)
    assert np.all(t[10:40, 0] == one) and np.array_equal(t[10:40, 2], np.arange(30)) and np.all(t[10:40, 1] == 0)
    assert np.all(t[40:, 0] == two) and np.array_equal(t[40:, 2], np.arange(50)) and np.all(t[40:, 1] == 1)
    # a gesture that starts before the clip (negative frame) keeps its index; one past the end is ignored
    t2 = utterance_track([{"class_id": 5, "start_frame": -4}, {"class_id": 6, "start_frame": 95}], 60, bank)
    assert t2[0, 0] == 5 and t2[0, 2] == 4 and np.all(t2[:, 0] == 5)
    # unknown classes are ignored
    assert not utterance_track([{"class_id": 10_000, "start_frame": 0}], 30, bank).any()


def test_tracker_starts_once_per_gesture_and_lets_it_finish():
    lengths = np.array([[0, 0], [45, 45], [20, 20]])
    tr = TemplateTracker(lengths, chunk_frames=30, min_confidence=0.5)
    a = tr.step(0, 0.9)  # nothing named
    assert not a.any()
    b = tr.step(1, 0.9)  # class 1 named in chunk 1: starts at its first frame (30)
    assert np.all(b[:, 0] == 1) and np.array_equal(b[:, 2], np.arange(30))
    c = tr.step(2, 0.9)  # another class while class 1 still runs (45 frames): class 1 goes on
    assert np.all(c[:, 0] == 1) and np.array_equal(c[:, 2], np.arange(30, 60)) and tr.active == 1
    d = tr.step(2, 0.9)  # class 1 is over, but class 2 was named for the chunk before: no restart
    assert np.all(d[:, 0] == 1) and d[0, 2] == 60  # (past the template: weight 0 in the generator)
    assert tr.active == 0  # ... so no template runs in this chunk
    tr.step(0, 0.9)
    e = tr.step(2, 0.4)  # below min_confidence: not named
    assert e[0, 0] == 1
    f = tr.step(2, 0.6)
    assert np.all(f[:, 0] == 2) and f[0, 2] == 0
    assert tr.started == [(1, 30), (2, 180)]
    g = tr.step(2, 0.9, chunk_index=10)  # an explicit chunk index sets the frame
    assert g[0, 2] == 300 - 180
    tr.reset()
    assert tr.started == [] and not tr.step(0, 1.0).any()


def test_tracker_onset_offset_and_variant_draws():
    lengths = np.array([[0, 0], [45, 45], [20, 20]])
    two = np.array([False, True, False])
    tr = TemplateTracker(lengths, chunk_frames=30, two_variants=two, variant="random", onset_frames=5)
    tr.step(0, 0.9)
    b = tr.step(1, 0.9)  # named in chunk 1: begins 5 frames into it; the frames before are not inside it
    assert tr.started == [(1, 35)] and np.array_equal(b[:, 2], np.arange(30) - 5) and tr.active == 1
    c = tr.step(1, 0.9)  # the same gesture goes on: 45 frames from frame 35 reach into chunk 2
    assert np.array_equal(c[:, 2], np.arange(25, 55)) and tr.active == 1

    def slots(seed: int, cls: int) -> list[int]:
        out = []
        tr.reset(seed)
        for _ in range(40):  # 40 gestures: named, then a pause long enough for the template to end
            out.append(int(tr.step(cls, 0.9)[0, 1]))
            tr.step(0, 0.9), tr.step(0, 0.9)
        return out

    a = slots(3, 1)
    assert a == slots(3, 1)  # the same seed draws the same slots
    assert 8 <= sum(a) <= 32 and a != slots(4, 1)  # both variants of a two-variant class, seeded
    assert set(slots(3, 2)) == {0}  # a one-variant class keeps slot 0
    first = TemplateTracker(lengths, chunk_frames=30, two_variants=two, variant="first")
    first.step(1, 0.9)
    assert first.slot == 0 and first.started == [(1, 0)]  # the old behaviour, kept as a choice
    with pytest.raises(ValueError, match="onset_frames"):
        TemplateTracker(lengths, chunk_frames=30, onset_frames=30)
    with pytest.raises(ValueError, match="variant"):
        TemplateTracker(lengths, chunk_frames=30, variant="left")


def test_bank_two_variants():
    pose = np.zeros((3, 2, 4, 2), np.float32)
    weight = np.ones((3, 2, 4), np.float32)
    pose[1, 1, 2, 0] = 0.3  # class 1: the second slot differs
    bank = TemplateBank(pose, weight, np.ones((3, 2, 2), bool), [[], ["right", "left"], ["both", "both"]])
    assert bank.two_variants().tolist() == [False, True, False]


def _template_generator(tiny: ModelConfig, seed: int = 0) -> tuple[Generator, TemplateBank]:
    cfg = ModelConfig(
        aligner=tiny.aligner,
        generator=dataclasses.replace(tiny.generator, template_input=True),
        inference=tiny.inference,
    )
    C, D, L = tiny.aligner.num_outputs, cfg.generator.num_joints, 40
    assert cfg.generator.template_classes == C  # synced from the aligner
    with pytest.raises(ValueError, match="template_frames"):
        Generator(cfg.generator)
    rng = np.random.default_rng(seed)
    weight = np.zeros((C, 2, L), np.float32)
    weight[1:, :, :30] = np.sin(np.linspace(0, np.pi, 30))
    mask = np.zeros((C, 2, D), bool)
    mask[1:, :, : D // 2] = True
    bank = TemplateBank(rng.normal(0, 0.5, (C, 2, L, D)).astype(np.float32), weight, mask, [[]] * C)
    torch.manual_seed(seed)
    gen = Generator(dataclasses.replace(cfg.generator, template_frames=L))
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in gen.parameters():
            p.copy_(torch.randn(p.shape, generator=g) * 0.2)
    gen.set_templates(bank)
    return gen.eval(), bank


def _inputs(cfg, B: int, template=None) -> GeneratorInputs:
    g = torch.Generator().manual_seed(1)
    M = cfg.history_frames + cfg.chunk_frames

    def r(*s):
        return torch.randn(*s, generator=g)

    return GeneratorInputs(
        r(B, cfg.history_frames, cfg.num_joints),
        r(B, M, cfg.audio_dim),
        r(B, M, cfg.audio_dim),
        r(B, M, cfg.audio_dim),
        r(B, cfg.semantic_dim),
        template=template,
    )


def test_template_input_changes_the_output_and_no_template_means_none():
    tiny = tiny_model_config()
    gen, bank = _template_generator(tiny)
    cfg = gen.cfg
    T = cfg.chunk_frames

    def track(c, start):
        return torch.tensor([[[c, 0, i - start] for i in range(T)]] * 2)

    feats = gen.template_features(track(2, 5))
    assert feats.shape == (2, T, 2 * cfg.num_joints)
    assert float(feats[:, :5].abs().sum()) == 0.0 and float(feats[:, 6:].abs().sum()) > 0  # before the onset: nothing
    w = torch.as_tensor(bank.weight[2, 0, : T - 5])
    torch.testing.assert_close(feats[0, 5:, cfg.num_joints], w)  # the weight of the first (owned) joint
    assert float(feats[..., cfg.num_joints + cfg.num_joints // 2 :].abs().sum()) == 0.0  # joints it does not own
    x, tau = torch.randn(2, T, cfg.num_joints), torch.tensor([0.3, 0.7])
    with torch.no_grad():
        none = gen(x, tau, _inputs(cfg, 2))
        torch.testing.assert_close(gen(x, tau, _inputs(cfg, 2, track(0, 0))), none)  # class 0 == no template
        torch.testing.assert_close(gen(x, tau, _inputs(cfg, 2, track(3, -100))), none)  # long over
        a, b = gen(x, tau, _inputs(cfg, 2, track(1, 0))), gen(x, tau, _inputs(cfg, 2, track(2, 0)))
        assert not torch.allclose(a, b) and not torch.allclose(a, none)
        drop = torch.tensor([True, True])
        torch.testing.assert_close(
            gen(x, tau, _inputs(cfg, 2, track(1, 0)), audio_drop=drop), gen(x, tau, _inputs(cfg, 2), audio_drop=drop)
        )
    assert not cfg.with_ablations(Ablations(only_dit=True)).template_input
    with pytest.raises(ValueError, match="shape"):
        gen.set_templates(TemplateBank(bank.pose[:, :, :10], bank.weight[:, :, :10], bank.mask, []))


def test_the_stage_tracks_templates_and_the_checkpoint_keeps_the_bank(tmp_path):
    tiny = tiny_model_config()
    gen, bank = _template_generator(tiny)
    cfg = gen.cfg
    joints = JointSpace.placeholder(4, 2)
    save_generator(tmp_path / "gen", gen, joints, tiny.inference)
    loaded, _, inference = load_generator(tmp_path / "gen")
    for name in ("template_pose", "template_weight", "template_mask"):
        torch.testing.assert_close(getattr(loaded, name), getattr(gen, name))
    stage = GeneratorStage(loaded, joints, dataclasses.replace(inference, template_onset_frames=0))
    M = cfg.history_frames + cfg.chunk_frames
    rng = np.random.default_rng(0)

    def feats(k: int, cls: int) -> AlignerFeatures:
        def a(*s):
            return rng.normal(size=s).astype(np.float32)

        return AlignerFeatures(
            k,
            a(M, cfg.audio_dim),
            a(M, cfg.audio_dim),
            a(M, cfg.audio_dim),
            a(cfg.chunk_frames, 2),
            np.zeros(0, np.float32),
            a(cfg.semantic_dim),
            class_id=cls,
            confidence=0.9,
        )

    stage.reset(utterance_seed=5)
    chunks = [stage.step(feats(k, c)) for k, c in enumerate([0, 2, 2, 0])]
    assert stage.templates.started == [(2, cfg.chunk_frames)]
    assert [c.template_class for c in chunks] == [0, 2, 0, 0]  # a 30-frame template: one chunk
    stage.reset(utterance_seed=5)
    assert stage.templates.started == []


def test_the_template_blend_draws_the_owned_joints_to_the_running_template():
    tiny = tiny_model_config()
    gen, bank = _template_generator(tiny)
    cfg = gen.cfg
    joints = JointSpace.placeholder(4, 2)  # 6 joints: 4 body, then 2 hands
    with torch.no_grad():
        gen.template_mask[1:, :, 4] = 1.0  # the templates own body joints 0-2 and hand joint 4
    base = dataclasses.replace(
        tiny.inference,
        template_onset_frames=0,
        template_variant="first",
        smooth_hz=0.0,
        smooth_hz_hands=0.0,
        blend_frames=0,
        runtime="torch",
    )
    M = cfg.history_frames + cfg.chunk_frames
    rng = np.random.default_rng(0)
    a = [rng.normal(size=(M, cfg.audio_dim)).astype(np.float32) for _ in range(3)]
    beat = rng.normal(size=(cfg.chunk_frames, 2)).astype(np.float32)
    sem = rng.normal(size=cfg.semantic_dim).astype(np.float32)

    def run(**kw) -> list[np.ndarray]:
        stage = GeneratorStage(gen, joints, dataclasses.replace(base, **kw))
        stage.reset(utterance_seed=3)
        return [
            stage.step(AlignerFeatures(k, *a, beat, np.zeros(0, np.float32), sem, class_id=c, confidence=0.9)).positions
            for k, c in enumerate([0, 2, 0])
        ]

    off, hands, owned = run(), run(template_blend=1.0), run(template_blend=1.0, template_blend_joints="owned")
    np.testing.assert_array_equal(hands[0], off[0])  # no template runs in chunk 0: no blend
    np.testing.assert_array_equal(owned[0], off[0])
    w = bank.weight[2, 0, : cfg.chunk_frames, None]  # class 2's template runs through chunk 1
    target = bank.pose[2, 0, : cfg.chunk_frames]
    expect = off[1] + w * (target - off[1])
    np.testing.assert_allclose(hands[1][:, 4], expect[:, 4], atol=1e-5)  # the hand joint the template owns
    np.testing.assert_array_equal(hands[1][:, [0, 1, 2, 3, 5]], off[1][:, [0, 1, 2, 3, 5]])  # the rest: the network's
    np.testing.assert_allclose(owned[1][:, [0, 1, 2, 4]], expect[:, [0, 1, 2, 4]], atol=1e-5)
    np.testing.assert_array_equal(owned[1][:, [3, 5]], off[1][:, [3, 5]])
    peak = int(np.argmax(w))
    assert abs(owned[1][peak, 0] - target[peak, 0]) < 0.02 < abs(off[1][peak, 0] - target[peak, 0])
    assert not np.allclose(hands[2], off[2])  # the blended frames are the next chunk's history
    with pytest.raises(ValueError, match="template_blend must be"):
        dataclasses.replace(base, template_blend=1.5)
    with pytest.raises(ValueError, match="template_blend_joints"):
        dataclasses.replace(base, template_blend_joints="feet")
