"""Training loop tests on the synthetic task: loss goes down, determinism, resume, CLI, mixture, ablations."""

from __future__ import annotations

import csv
import dataclasses
import json
import logging

import numpy as np
import pytest
import torch
import yaml

from robogesture.cli import main as cli_main
from robogesture.models.batch import GestureBatch
from robogesture.models.checkpoint import load_aligner, load_generator, read_config
from robogesture.models.config import Ablations, LossConfig, TrainConfig, to_dict
from robogesture.models.data_sources import SourceMixture
from robogesture.models.joints import JointSpace
from robogesture.models.synthetic import SyntheticGestureData, tiny_model_config
from robogesture.models.train import DataBundle, Trainer, lr_factor, train

torch.set_num_threads(1)
JOINTS = JointSpace.placeholder(4, 2)


@pytest.fixture(scope="module")
def tiny():
    return tiny_model_config()


@pytest.fixture(scope="module")
def data(tiny):
    train_data = SyntheticGestureData(tiny.aligner, JOINTS, utterances=8, seconds=5.0, batch_size=8, seed=0)
    val_data = SyntheticGestureData(tiny.aligner, JOINTS, utterances=2, seconds=5.0, batch_size=8, seed=1)
    mean, std = train_data.motion_statistics()
    return DataBundle(train_data, JOINTS, val_data, (mean, std, mean))


def _cfg(stage: int, **kw) -> TrainConfig:
    base = dict(
        stage=stage,
        max_steps=12,
        batch_size=8,
        lr=3e-3,
        warmup_steps=2,
        val_every=6,
        val_batches=1,
        ckpt_every=6,
        log_every=3,
        num_threads=1,
    )
    base.update(kw)
    return TrainConfig(**base)


def _state(module: torch.nn.Module) -> dict[str, torch.Tensor]:
    return {k: v.detach().clone() for k, v in module.state_dict().items()}


@pytest.mark.parametrize("stage", [1, 2])
def test_loss_decreases_on_a_fixed_batch(tiny, data, stage, tmp_path):
    batch = next(data.train(0))
    cfg = _cfg(stage, max_steps=40, lr=3e-3, warmup_steps=0, p_history_drop=0.0)
    trainer = Trainer(tiny, cfg, DataBundle([batch], JOINTS, None, data.normalization), tmp_path, progress=False)

    def loss_now() -> float:
        trainer.model.eval()
        with torch.no_grad():
            return float(trainer._loss(batch, torch.Generator().manual_seed(0))[0])

    before = loss_now()
    for _ in range(40):
        trainer.train_step(batch)
    after = loss_now()
    assert after < 0.7 * before, (before, after)


def test_limit_loss_pulls_the_prediction_inside_the_joint_limits(tiny, data, tmp_path):
    """lambda_limit > 0: the hinge is logged and training on it shrinks M1_hat's excess; 0: no term."""
    batch = next(data.train(0))
    narrow = JointSpace.placeholder(4, 2, limit=0.05)  # the synthetic motion leaves these limits
    off = _cfg(2, p_history_drop=0.0)
    on = _cfg(
        2,
        max_steps=40,
        lr=3e-3,
        warmup_steps=0,
        p_history_drop=0.0,
        losses=LossConfig(lambda_limit=20.0, limit_tau_min=0.0),
    )
    bundle = DataBundle([batch], narrow, None, data.normalization)
    quiet = dict(progress=False)
    assert "limit" not in Trainer(tiny, off, bundle, tmp_path / "off", **quiet)._loss(batch, torch.Generator())[1]
    trainer = Trainer(tiny, on, bundle, tmp_path / "on", **quiet)

    def excess() -> float:
        trainer.model.eval()
        with torch.no_grad():
            return trainer._loss(batch, torch.Generator().manual_seed(0))[1]["limit"]

    before = excess()
    assert before > 0
    for _ in range(40):
        trainer.train_step(batch)
    assert excess() < 0.5 * before


def test_training_is_deterministic_for_a_seed(tiny, data, tmp_path):
    runs = []
    for name in ("a", "b"):
        t = Trainer(tiny, _cfg(2, max_steps=8, seed=3), data, tmp_path / name, progress=False)
        t.run()
        runs.append((_state(t.model), [r["loss"] for r in t.rows if r["kind"] == "train"]))
    (sa, la), (sb, lb) = runs
    assert la == lb
    assert all(torch.equal(sa[k], sb[k]) for k in sa)
    t = Trainer(tiny, _cfg(2, max_steps=8, seed=4), data, tmp_path / "c", progress=False)
    t.run()
    assert not all(torch.equal(sa[k], v) for k, v in _state(t.model).items())


class _Interrupt(Exception):
    pass


def test_resume_continues_exactly_where_the_checkpoint_left_off(tiny, data, tmp_path):
    cfg = _cfg(2, max_steps=12, ckpt_every=6, ema_decay=0.9)
    full = Trainer(tiny, cfg, data, tmp_path / "full", progress=False)
    full.run()

    served = [0]

    def interrupted(epoch):
        for b in data.train(epoch):
            if served[0] == 7:
                raise _Interrupt  # dies after the step-6 checkpoint, before step 8
            served[0] += 1
            yield b

    cut = Trainer(tiny, cfg, dataclasses.replace(data, train=interrupted), tmp_path / "cut", progress=False)
    with pytest.raises(_Interrupt):
        cut.run()
    assert (tmp_path / "cut" / "checkpoints" / "latest").read_text().strip() == "step_0000006"
    resumed = Trainer(tiny, cfg, data, tmp_path / "cut", progress=False)
    result = resumed.run(resume=True)
    assert result.step == 12
    fs, rs = _state(full.model), _state(resumed.model)
    assert all(torch.equal(fs[k], rs[k]) for k in fs)
    torch.testing.assert_close(full.ema.shadow, resumed.ema.shadow, rtol=0, atol=0)
    rows = list(csv.DictReader(open(tmp_path / "cut" / "train_log.csv")))
    steps = [int(r["step"]) for r in rows if r["kind"] == "train"]
    assert steps == sorted(set(steps)) and steps[-1] == 12  # no duplicated rows after the resume
    full_rows = [r for r in csv.DictReader(open(tmp_path / "full" / "train_log.csv")) if r["kind"] == "train"]
    assert [r["loss"] for r in rows if r["kind"] == "train"] == [r["loss"] for r in full_rows]


def test_ema_turned_on_at_a_resume_starts_from_the_loaded_weights(tiny, data, tmp_path):
    """A run checkpointed without EMA and extended with it: the average starts at the checkpoint's
    weights (not at the initial ones the Trainer was built with)."""
    Trainer(tiny, _cfg(2, max_steps=6, ckpt_every=6), data, tmp_path, progress=False).run()
    resumed = Trainer(tiny, _cfg(2, max_steps=6, ckpt_every=6, ema_decay=0.9), data, tmp_path, progress=False)
    resumed.load_checkpoint(resumed.latest_checkpoint())
    trained = resumed.trained_module.state_dict()
    assert set(resumed.ema.shadow) and all(torch.equal(v, trained[k]) for k, v in resumed.ema.shadow.items())


def test_ema_start_keeps_the_average_at_the_weights_until_that_step(tiny, data, tmp_path):
    """Before ``ema_start`` the average is the weights themselves; after it, it lags them."""
    held = Trainer(tiny, _cfg(2, max_steps=3, ema_decay=0.9, ema_start=3), data, tmp_path / "held", progress=False)
    held.run()
    weights = held.trained_module.state_dict()
    assert set(held.ema.shadow) and all(torch.equal(v, weights[k]) for k, v in held.ema.shadow.items())
    plain = Trainer(tiny, _cfg(2, max_steps=3, ema_decay=0.9), data, tmp_path / "plain", progress=False)
    plain.run()
    weights = plain.trained_module.state_dict()
    assert not all(torch.equal(v, weights[k]) for k, v in plain.ema.shadow.items())
    later = Trainer(tiny, _cfg(2, max_steps=5, ema_decay=0.9, ema_start=3), data, tmp_path / "later", progress=False)
    later.run()
    weights = later.trained_module.state_dict()
    assert not all(torch.equal(v, weights[k]) for k, v in later.ema.shadow.items())


def test_outputs_logs_and_exported_stages(tiny, data, tmp_path):
    result = train(tiny, _cfg(2, max_steps=6, keep_checkpoints=1, ckpt_every=3), data, tmp_path, progress=False)
    summary = json.loads((tmp_path / "train_log.json").read_text())
    assert summary["status"] == "done" and summary["step"] == 6 and summary["samples_per_s"] > 0
    assert {r["kind"] for r in summary["rows"]} == {"train", "val"}
    assert [p.name for p in (tmp_path / "checkpoints").glob("step_*")] == ["step_0000006"]
    assert {p.name for p in result.exported} == {"aligner", "generator"}
    gen, joints, inference = load_generator(tmp_path / "generator")
    assert joints == JOINTS and inference == tiny.inference
    cfg = read_config(tmp_path / "generator", "generator")
    assert cfg["aligner_sha256"] and len(cfg["aligner_sha256"]) == 64
    np.testing.assert_allclose(gen.joint_mean.numpy(), data.normalization[0], rtol=1e-6)
    load_aligner(tmp_path / "aligner")


def test_best_metric_exports_the_best_validation_step_across_a_resume(tiny, data, tmp_path, caplog):
    caplog.set_level(logging.INFO, logger="robogesture.models.train")
    cfg = _cfg(1, max_steps=6, val_every=2, ckpt_every=2, best_metric="ce")
    train(tiny, cfg, data, tmp_path, progress=False)
    train(tiny, dataclasses.replace(cfg, max_steps=10), data, tmp_path, resume=True, progress=False)
    rows = [r for r in json.loads((tmp_path / "train_log.json").read_text())["rows"] if r["kind"] == "val"]
    assert [int(r["step"]) for r in rows] == [2, 4, 6, 8, 10]
    ce = {int(r["step"]): float(r["ce"]) for r in rows}
    best = json.loads((tmp_path / "best" / "best.json").read_text())
    assert (
        best["metric"] == "ce"
        and best["step"] == min(ce, key=ce.get)
        and best["value"] == pytest.approx(min(ce.values()))
    )
    exported = sum("best val ce so far" in m for m in caplog.messages)
    assert 1 <= exported <= 5  # once per new best (the first validation always is one)
    load_aligner(tmp_path / "best" / "aligner")
    with pytest.raises(ValueError, match="no 'nope'"):
        train(
            tiny,
            _cfg(1, max_steps=2, val_every=2, best_metric="nope"),
            data,
            tmp_path / "bad",
            progress=False,
        )


def test_lr_schedule_warmup_then_cosine():
    cfg = TrainConfig(max_steps=100, warmup_steps=10, min_lr_ratio=0.1)
    assert lr_factor(0, cfg) == pytest.approx(0.1)
    assert lr_factor(9, cfg) == pytest.approx(1.0)
    assert lr_factor(55, cfg) == pytest.approx(0.1 + 0.9 * 0.5)
    assert lr_factor(100, cfg) == pytest.approx(0.1)


@pytest.mark.parametrize("field", [f.name for f in dataclasses.fields(Ablations)])
def test_every_ablation_trains(tiny, data, tmp_path, field):
    cfg = _cfg(2, max_steps=3, val_every=100, ckpt_every=100, log_every=1, ablations=Ablations(**{field: True}))
    t = Trainer(tiny, cfg, data, tmp_path, progress=False)
    t.run()
    rows = [r for r in t.rows if r["kind"] == "train"]
    assert len(rows) == 3 and all(np.isfinite(r["loss"]) for r in rows)
    g = t.model.generator.cfg
    if field == "only_dit":
        assert not g.use_audio and not hasattr(t.model.generator, "audio_in")
    if field == "no_film":
        assert not g.use_film
    if field == "reversed_history_injection":
        assert g.blocks_with_history() == [0]
    if field == "no_kinetic_loss":
        assert "kin" not in rows[0]
    if field == "no_history_mask":
        assert all(r["hist_drop_frac"] == 0.0 for r in rows)
        assert load_generator(tmp_path / "generator")[2].guidance == "none"


def test_stage2_freezes_or_slows_the_aligner(tiny, data, tmp_path):
    frozen = Trainer(tiny, _cfg(2, max_steps=3, freeze_aligner=True), data, tmp_path / "f", progress=False)
    before = _state(frozen.model.aligner)
    frozen.run()
    after = _state(frozen.model.aligner)
    assert all(torch.equal(before[k], after[k]) for k in before)
    slow = Trainer(tiny, _cfg(2, max_steps=3, aligner_lr_scale=0.1), data, tmp_path / "s", progress=False)
    lrs = sorted({g["lr"] for g in slow.optimizer.param_groups})
    assert lrs[0] == pytest.approx(lrs[-1] * 0.1)


def test_source_mixture_upsamples_by_weight(tiny):
    def source(tag: int, n: int):
        class Src:
            def __len__(self):
                return n

            def __call__(self, epoch):
                for i in range(n):
                    yield GestureBatch(
                        codes=torch.zeros(1),
                        motion=torch.zeros(1),
                        beat=torch.zeros(1),
                        frame_class=torch.zeros(1),
                        semantic_mask=torch.zeros(1),
                        label=torch.tensor([tag * 100 + i]),
                    )

        return Src()

    mix = SourceMixture({"semantic": source(1, 10), "beat": source(2, 4)}, {"semantic": 1.0, "beat": 3.0}, seed=0)
    assert mix.counts() == {"semantic": 10, "beat": 12} and len(mix) == 22
    labels = [int(b.label[0]) for b in mix(0)]
    assert sorted(lab for lab in labels if lab < 200) == list(range(100, 110))
    beat = [lab for lab in labels if lab >= 200]
    assert len(beat) == 12 and sorted(set(beat)) == [200, 201, 202, 203]  # each beat batch three times
    assert labels == [int(b.label[0]) for b in mix(0)] and labels != [int(b.label[0]) for b in mix(1)]
    with pytest.raises(ValueError, match="unknown sources"):
        SourceMixture({"semantic": source(1, 2)}, {"beat": 1.0})


def test_cli_trains_both_stages_and_resumes(tiny, tmp_path, repo_root, capsys):
    model_yaml = tmp_path / "model.yaml"
    model_yaml.write_text(
        yaml.safe_dump(
            {
                "tokenizer_config": None,
                "aligner": to_dict(tiny.aligner),
                "generator": {k: v for k, v in to_dict(tiny.generator).items()},
                "inference": to_dict(tiny.inference),
            }
        )
    )
    common = [
        "--synthetic",
        "--no-progress",
        "--model-config",
        str(model_yaml),
        "--set",
        "data.synthetic_options={utterances: 4, val_utterances: 1, seconds: 4.0}",
        "--set",
        "train.batch_size=4",
        "--set",
        "train.val_every=2",
        "--set",
        "train.ckpt_every=2",
        "--set",
        "train.log_every=1",
        "--set",
        "train.warmup_steps=1",
        "--set",
        "train.num_threads=1",
    ]
    s1 = tmp_path / "stage1"
    assert cli_main(["train", "--stage", "1", "--out", str(s1), "--max-steps", "3", *common]) == 0
    assert (s1 / "aligner" / "model.safetensors").is_file()
    rows = list(csv.DictReader(open(s1 / "train_log.csv")))
    assert [int(r["step"]) for r in rows if r["kind"] == "train"] == [1, 2, 3] and "top5" in rows[0]
    s2 = tmp_path / "stage2"
    args2 = [
        "train",
        "--stage",
        "2",
        "--out",
        str(s2),
        *common,
        "--set",
        f"train.init_aligner={s1 / 'aligner'}",
        "--set",
        "train.ablations.no_film=true",
    ]
    assert cli_main([*args2, "--max-steps", "2"]) == 0
    assert json.loads((s2 / "train_log.json").read_text())["step"] == 2
    assert cli_main([*args2, "--max-steps", "4", "--resume"]) == 0
    summary = json.loads((s2 / "train_log.json").read_text())
    assert summary["step"] == 4 and summary["train_config"]["ablations"]["no_film"] is True
    assert (s2 / "generator" / "model.safetensors").is_file()
    # every invocation of the run directory is recorded, and ship turns the runs into model cards
    cmds = [ln.split("  ", 1)[1] for ln in (s2 / "commands.txt").read_text().splitlines()]
    assert len(cmds) == 2 and cmds[0].startswith("robogesture train --stage 2") and cmds[1].endswith("--resume")
    assert json.loads((s2 / "generator" / "config.json").read_text())["meta"]["command"] == cmds[1]
    shipped = tmp_path / "models"
    assert cli_main(["ship", "--stage1", str(s1), "--stage2", str(s2), "--out", str(shipped)]) == 0
    card = (shipped / "generator" / "MODEL_CARD.md").read_text()
    assert "Stage 2: 4 steps x batch 4" in card and f"`{cmds[1]}`" in card and "Stage 1: 3 steps" in card
    assert "Stage 1: 3 steps" in (shipped / "aligner" / "MODEL_CARD.md").read_text()
    g1, g2 = load_generator(s2 / "generator")[0], load_generator(shipped / "generator")[0]
    assert all(torch.equal(v, g2.state_dict()[k]) for k, v in g1.state_dict().items())
    assert cli_main(["ship", "--stage1", str(s2), "--stage2", str(s1), "--out", str(shipped)]) == 2
    assert "stage-1 run" in capsys.readouterr().err
    # with an evaluation report, a pair that leaves the joint limits before the filter is refused
    report = {"bc": 0.50, "bc_gt": 0.48, "col_filtered": 0.0, "details": {"limit_violations": {"raw": 3}}}
    (tmp_path / "eval.json").write_text(json.dumps(report))
    gated = tmp_path / "gated"
    ship = [
        "ship",
        "--stage1",
        str(s1),
        "--stage2",
        str(s2),
        "--out",
        str(gated),
        "--eval",
        str(tmp_path / "eval.json"),
    ]
    assert cli_main(ship) == 2
    assert "joint-limit violations before the filter: 3" in capsys.readouterr().err and not gated.exists()
    assert cli_main([*ship, "--force"]) == 0 and (gated / "generator" / "model.safetensors").is_file()
    report["details"]["limit_violations"]["raw"] = 0
    report["bc"] = 0.47  # below the ground truth's beat consistency
    (tmp_path / "eval.json").write_text(json.dumps(report))
    assert cli_main(ship) == 2 and "beat consistency 0.47 below" in capsys.readouterr().err
    report["bc"] = 0.5
    (tmp_path / "eval.json").write_text(json.dumps(report))
    assert cli_main(ship) == 0
    # the stage-2 run started from the stage-1 aligner (frozen aligner => identical)
    assert (
        cli_main(
            [
                "train",
                "--stage",
                "2",
                "--out",
                str(tmp_path / "s2f"),
                *common,
                "--max-steps",
                "1",
                "--set",
                f"train.init_aligner={s1 / 'aligner'}",
                "--set",
                "train.freeze_aligner=true",
            ]
        )
        == 0
    )
    a1, a2 = load_aligner(s1 / "aligner"), load_aligner(tmp_path / "s2f" / "aligner")
    assert all(torch.equal(v, a2.state_dict()[k]) for k, v in a1.state_dict().items())
    # bad input: a clear message and exit code 2, no traceback
    assert cli_main(["train", "--stage", "1", *common, "--set", "train.lr=-1"]) == 2
    assert "lr" in capsys.readouterr().err
    assert cli_main(["train", "--stage", "2", "--config", str(repo_root / "config" / "train_stage1.yaml")]) == 2


def test_stage1_metrics_and_losses_config(tiny, data, tmp_path):
    cfg = _cfg(1, max_steps=4, losses=LossConfig(lambda_beat=2.0))
    t = Trainer(tiny, cfg, data, tmp_path, progress=False)
    t.run()
    val = t.last_val
    assert {"loss", "beat_mse", "ce", "top1", "top5"} <= set(val)
    assert 0.0 <= val["top1"] <= val["top5"] <= 1.0


def test_shipping_bars_count_raw_overshoots_beyond_the_tolerance_only():
    from robogesture.models.ship import LIMIT_TOLERANCE, shipping_problems

    ok = {"bc": 0.50, "bc_gt": 0.48, "col_filtered": 0.0}
    touches = {**ok, "details": {"limit_violations": {"raw": 71, "raw_beyond_tolerance": 0}}}
    assert shipping_problems(touches) == []  # raw output touching a limit the data rests on ships
    over = {**ok, "details": {"limit_violations": {"raw": 71, "raw_beyond_tolerance": 2}}}
    assert shipping_problems(over) == [f"joint-limit violations beyond {LIMIT_TOLERANCE} rad before the filter: 2"]
    old = {**ok, "details": {"limit_violations": {"raw": 3}}}  # a report from before the tolerance count
    assert shipping_problems(old) == ["joint-limit violations before the filter: 3"]
