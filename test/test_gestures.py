"""The robot-space gesture library: annotations, IK, instances (limits, velocity, collisions), CLI."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from robogesture.gestures.generator import GestureError, GestureGenerator, smoothstep5
from robogesture.gestures.hands import apply_hand, hand_channels
from robogesture.gestures.library import CATEGORIES, LibraryError, load_library
from robogesture.paths import config_dir
from robogesture.robot import RobotConfig
from robogesture.safety.metrics import min_distances

pytestmark = pytest.mark.timeout(300)


@pytest.fixture(scope="module")
def lib():
    return load_library()


@pytest.fixture(scope="module")
def gen(lib):
    # one IK sample per variant keeps the full-library check to seconds; no disk cache
    return GestureGenerator(lib, samples_per_variant=1)


def test_library_covers_the_taxonomy(lib):
    assert len(lib) >= 120
    cats = lib.by_category()
    assert set(cats) == set(CATEGORIES)
    assert all(len(v) >= 7 for v in cats.values()), {k: len(v) for k, v in cats.items()}
    for name in (
        "wave_hello",
        "point_self",
        "point_listener",
        "ok_sign",
        "thumbs_up",
        "thumbs_down",
        "victory",
        "stop_palm",
        "come_here",
        "call_me",
        "hush",
        "count_one",
        "count_five",
        "heart",
        "crossed_fingers",
        "big",
        "small",
        "tall",
        "round",
        "idea",
        "thinking",
        "on_one_hand",
        "on_other_hand",
        "weighing",
        "shrug",
        "sincere_chest_pat",
        "welcome_arms",
        "clap",
        "thank_you",
        "please_pray",
        "bow",
        "salute",
    ):
        assert name in lib
    for c in lib:
        assert c.description and c.meanings and len(c.triggers) >= 3 and c.family
        assert c.amplitude.hi >= c.amplitude.lo > 0 and c.tempo.lo > 0
    # ids: 1..N in sorted name order, 0 = none, and the meta maps them both ways
    assert lib.names == sorted(lib.names)
    assert [c.id for c in lib] == list(range(1, len(lib) + 1))
    meta = lib.meta()
    assert meta["names"][0] == "none" and meta["names"][lib.id_of("thumbs_up")] == "thumbs_up"
    # interchangeable classes share a family and a family id
    fam = lib.family_ids()
    assert fam[lib.id_of("thumbs_up")] == fam[lib.id_of("ok_sign")]
    assert fam[lib.id_of("thumbs_up")] != fam[lib.id_of("thumbs_down")]
    assert sum(1 for c in lib if len(c.handedness) == 2) >= 60  # handedness variants where they make sense


def _write_library(tmp_path: Path, cls_yaml: str) -> Path:
    d = tmp_path / "gestures"
    d.mkdir()
    shutil.copy(config_dir() / "gestures" / "hands.yaml", d / "hands.yaml")
    (d / "test.yaml").write_text("classes:\n" + cls_yaml)
    return d


_CLASS = """
  - name: probe
    category: emblem
    family: probe
    description: a probe class
    meanings: [probe]
    triggers: [alpha, beta, gamma]
    examples: ["{t} it is."]
    poses:
      a: {right: {pos: POS, palm: PALM, fingers: fwd, hand: HAND}}
    stroke: [a]
"""


@pytest.mark.parametrize(
    "pos, palm, hand, message",
    [
        ("[0.3, -0.2, 0.2]", "down", "no_such_hand", "unknown hand preset"),
        ("[0.3, -0.2, 0.2]", "fwd", "open", "not near orthogonal"),
        ("[0.3, -0.2]", "down", "open", "pos must be 3"),
        ("[3.0, -0.2, 0.2]", "down", "open", "outside the robot's reach"),
    ],
)
def test_library_rejects_bad_classes(tmp_path, pos, palm, hand, message):
    d = _write_library(tmp_path, _CLASS.replace("POS", pos).replace("PALM", palm).replace("HAND", hand))
    with pytest.raises(LibraryError, match=message):
        load_library(d)


def test_library_rejects_too_few_triggers(tmp_path):
    cls = _CLASS.replace("POS", "[0.3, -0.2, 0.2]").replace("PALM", "down").replace("HAND", "open")
    d = _write_library(tmp_path, cls.replace("[alpha, beta, gamma]", "[alpha, beta]"))
    with pytest.raises(LibraryError, match="at least 3"):
        load_library(d)


def test_unreachable_target_is_reported(tmp_path):
    cls = _CLASS.replace("POS", "[0.9, -0.2, 0.2]").replace("PALM", "down").replace("HAND", "open")
    lib = load_library(_write_library(tmp_path, cls))
    g = GestureGenerator(lib, samples_per_variant=1)
    with pytest.raises(GestureError, match="not reachable"):
        g.instance("probe", np.random.default_rng(0))
    failed = g.build_all()
    assert list(failed) == [("probe", "right")] and "not reachable" in failed[("probe", "right")]


def test_hand_presets_respect_couplings(lib):
    cfg = RobotConfig.load()
    for name, ch in lib.hand_presets.items():
        q = apply_hand(cfg, cfg.rest, "left", ch)
        assert np.allclose(cfg.apply_coupling(q), q), name
        assert np.all(q >= cfg.lower) and np.all(q <= cfg.upper)
        want = [ch[k] for k in ("thumb", "thumb_rot", "index", "middle", "ring", "pinky")]
        assert np.allclose(hand_channels(cfg, q, "left"), want, atol=1e-3)  # a closed finger is capped 0.3 mrad


def test_ik_reaches_palm_targets(gen, lib):
    ik = gen.ik
    for name in ("point_forward", "hi_raise_palm", "thumbs_up"):
        cls = lib[name]
        q = gen.key_pose(name)
        for side, target in cls.poses[gen.key_pose_name(name)].arms.items():
            pos, palm, fingers = ik.palm_state(q, side)
            assert np.linalg.norm(pos - target.pos) < 0.025, name
            if target.fingers is not None:
                assert fingers @ target.fingers > np.cos(np.radians(30)), name


def test_mirror_variant_mirrors_the_palm(gen):
    right = gen.key_pose("wave_hello", "right")
    left = gen.key_pose("wave_hello", "left")
    p_r = gen.ik.palm_state(right, "right")[0]
    p_l = gen.ik.palm_state(left, "left")[0]
    assert np.allclose(p_r * [1, -1, 1], p_l, atol=0.02)


@pytest.mark.slow  # IK for every class: ~25 s
def test_every_class_instance_is_valid(gen, lib):
    """Every class and handedness variant: joint limits, couplings, velocity limits, collision-free."""
    cfg = gen.cfg
    rng = np.random.default_rng(0)
    for cls in lib:
        for variant in cls.handedness:
            inst = gen.instance(cls.name, rng, variant=variant)
            Q = inst.standalone(cfg.rest)
            where = f"{cls.name}[{variant}]"
            assert np.all(np.isfinite(Q)), where
            assert np.all(Q >= cfg.lower - 1e-9) and np.all(Q <= cfg.upper + 1e-9), where
            assert np.allclose(cfg.apply_coupling(Q), Q, atol=1e-9), where
            vel = np.abs(np.diff(Q, axis=0)) * cfg.fps
            assert np.all(vel <= cfg.vel_limit + 1e-9), (
                where,
                cfg.joint_names[int(np.argmax((vel / cfg.vel_limit).max(0)))],
            )
            assert min_distances(Q, gen.collision).min() >= 0.0, where
            assert inst.weight[0] == 0.0 and inst.weight[-1] == 0.0 and inst.weight.max() == 1.0, where
            assert 0 < inst.stroke_start <= inst.hold_end < len(inst), where


def test_instances_vary_with_parameters(gen):
    a = gen.instance("wave_hello", np.random.default_rng(1), variant="right", tempo=0.8, repeat=3)
    b = gen.instance("wave_hello", np.random.default_rng(1), variant="right", tempo=1.25, repeat=2)
    assert len(a) > len(b)
    c = gen.instance("wave_hello", np.random.default_rng(1), variant="right", hold=1.0, tempo=1.0, repeat=2)
    d = gen.instance("wave_hello", np.random.default_rng(1), variant="right", hold=0.1, tempo=1.0, repeat=2)
    assert len(c) - len(d) == pytest.approx(0.9 * gen.fps, abs=1)
    # the preparation follows the fifth-order smoothstep
    s = np.arange(a.stroke_start + 1) / a.stroke_start
    assert np.allclose(a.weight[: a.stroke_start + 1], smoothstep5(s))


def test_unknown_class_is_an_error(gen):
    with pytest.raises(GestureError, match="unknown gesture class"):
        gen.instance("no_such_class", np.random.default_rng(0))


@pytest.mark.slow  # renders: ~8 s
def test_contact_sheet_and_render(gen, tmp_path, monkeypatch):
    import imageio.v3 as iio

    from robogesture.cli import main
    from robogesture.gestures.sheet import render_sheet

    path, errors = render_sheet(
        gen, tmp_path / "sheet.png", names=["wave_hello", "thumbs_up", "big"], tile=96, columns=2
    )
    img = iio.imread(path)
    assert errors == {} and img.shape == (192, 192, 3) and img.std() > 5
    monkeypatch.setenv("ROBOGESTURE_OUT", str(tmp_path / "out"))
    out = tmp_path / "thumbs.mp4"
    assert main(["gestures", "--render", "thumbs_up", "--out", str(out), "--seed", "3"]) == 0
    frames = iio.imread(out)
    assert frames.ndim == 4 and len(frames) > 20
    assert main(["gestures", "--render", "no_such_class", "--out", str(out)]) == 2
