"""Shipping trained gesture models: copy a stage-2 run's export into models/ and write their cards.

    robogesture ship --stage1 RUN1 --stage2 RUN2 [--eval reports/eval.json] [--out models]

A run directory is what ``robogesture train`` writes: ``train_log.json`` (configs, data summary,
the log rows), ``commands.txt`` (every invocation of the run) and the exported ``aligner/`` (+
``generator/`` for stage 2). The cards are built from those records and from an evaluation report
(``robogesture eval``) of the shipped pair, so every figure in a card was measured, and each card
states the commands that reproduce it.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from robogesture.evaluation.harness import METRIC_KEYS

from .card import write_model_card
from .checkpoint import CONFIG, WEIGHTS, file_sha256, read_config
from .joints import LIMIT_TOLERANCE

SHIPPED = ("aligner", "generator")


class RunRecord:
    """What one training run directory says about itself."""

    def __init__(self, run_dir: str | Path) -> None:
        self.dir = Path(run_dir)
        path = self.dir / "train_log.json"
        if not path.is_file():
            raise FileNotFoundError(f"{path} is missing: not a `robogesture train` run directory")
        self.log: dict[str, Any] = json.loads(path.read_text())
        cmds = self.dir / "commands.txt"
        self.commands = (
            [ln.split("  ", 1)[-1].strip() for ln in cmds.read_text().splitlines() if ln.strip()]
            if cmds.is_file()
            else []
        )

    @property
    def stage(self) -> int:
        return int(self.log["stage"])

    def rows(self, kind: str) -> list[dict[str, Any]]:
        return [r for r in self.log.get("rows", []) if r.get("kind") == kind]

    def last(self, kind: str) -> dict[str, Any]:
        rows = self.rows(kind)
        return rows[-1] if rows else {}

    def first(self, kind: str) -> dict[str, Any]:
        rows = self.rows(kind)
        return rows[0] if rows else {}

    def corpora(self) -> dict[str, dict[str, Any]]:
        return dict(self.log.get("data", {}).get("sources", {}))


def _corpus_meta(path: str) -> dict[str, Any]:
    p = Path(path) / "meta.json"
    return json.loads(p.read_text()) if p.is_file() else {}


def _fmt(x: Any, digits: int = 4) -> str:
    if isinstance(x, str):  # rows read back from train_log.csv on --resume hold strings
        try:
            x = int(x) if x.lstrip("-").isdigit() else float(x)
        except ValueError:
            return x
    if isinstance(x, bool) or x is None:
        return str(x)
    if isinstance(x, (int, float)):
        return f"{x:.{digits}g}" if isinstance(x, float) else str(x)
    return str(x)


def _row(r: dict[str, Any], keys: Sequence[str]) -> str:
    return ", ".join(f"{k} {_fmt(r[k])}" for k in keys if k in r and r[k] not in (None, ""))


def _data_section(runs: Sequence[RunRecord]) -> str:
    lines, seen = [], set()
    for run in runs:
        for name, src in run.corpora().items():
            if src["corpus"] in seen:
                continue
            seen.add(src["corpus"])
            meta = _corpus_meta(src["corpus"])
            stats = meta.get("stats", {})
            by_split = stats.get("hours_by_split", {})
            splits = " / ".join(f"{k} {_fmt(by_split[k])} h" for k in ("train", "val", "test") if k in by_split)
            held_out = "test" in by_split or "val" in by_split
            lines.append(
                f"- `{name}` corpus ({meta.get('kind', name)}-centric, seed {meta.get('seed')}): "
                f"{_fmt(stats.get('hours'))} h, {stats.get('utterances')} utterances ({splits}"
                + (
                    "; the test split's voices and prosody settings are never seen in training"
                    if held_out
                    else "; its train split only"
                )
                + f"). Made by `{meta.get('command')}`."
            )
    for run in runs:
        weights = run.log.get("train_config", {}).get("sources", {})
        if weights:
            lines.append(f"- Stage-{run.stage} source weights per batch: {weights}.")
    lines.append("- Corpora are not committed: the commands above regenerate them bit for bit.")
    return "\n".join(lines)


def _training_section(runs: Sequence[RunRecord]) -> str:
    out = []
    for run in runs:
        tc = run.log.get("train_config", {})
        lv, lt = run.last("val"), run.last("train")
        keys = ["loss", "beat_mse", "ce", "vel", "kin", "top1", "top5"]
        out.append(
            f"- Stage {run.stage}: {run.log.get('step')} steps x batch {tc.get('batch_size')}, lr {tc.get('lr')}, "
            f"warm-up {tc.get('warmup_steps')}, EMA {tc.get('ema_decay')}"
            + (f" from step {tc['ema_start']}" if tc.get("ema_start") else "")
            + "; "
            f"{_fmt(run.log.get('train_time_s', 0) / 60, 3)} min of training on 2 CPU cores "
            f"({_fmt(run.log.get('samples_per_s'), 3)} samples/s); ablations: "
            f"{[k for k, v in tc.get('ablations', {}).items() if v] or 'none'}."
        )
        if lt:
            out.append(f"  - last training log row (step {lt.get('step')}): {_row(lt, keys)}")
        if lv:
            first = run.first("val")
            out.append(
                f"  - validation (val split) at step {first.get('step')}: {_row(first, keys)}; "
                f"at step {lv.get('step')}: {_row(lv, keys)}"
            )
        cmds = run.commands or ["(not recorded)"]
        out.append("  - commands that ran this run (in order; `--resume` continues from the last checkpoint):")
        out += [f"    `{c}`" for c in cmds]
    return "\n".join(out)


def _eval_section(report: dict[str, Any] | None, keys: Sequence[str]) -> str:
    if not report:
        return "No evaluation report was given (`robogesture eval`)."
    meta = report.get("meta", {})
    lines = [
        f"From `{meta.get('command')}` ({meta.get('created')}, {meta.get('wall_s')} s), test split, "
        f"{report.get('details', {}).get('utterances')} utterances:",
        "",
    ]
    lines += ["| metric | value |", "|---|---|"]
    for k in keys:
        v = report.get(k)
        if isinstance(v, dict):
            for kk, vv in v.items():
                if kk != "classes":
                    lines.append(f"| {k}.{kk} | {_fmt(vv)} |")
        elif v is not None:
            lines.append(f"| {k} | {_fmt(v)} |")
    return "\n".join(lines)


def _number(x: Any) -> float | None:
    return float(x) if isinstance(x, int | float) and not isinstance(x, bool) else None


def shipping_problems(report: dict[str, Any]) -> list[str]:
    """What keeps an evaluated pair out of models/: the bars a shipped model must hold (issue #6).

    Zero joint-limit overshoots beyond ``LIMIT_TOLERANCE`` before the filter (raw output may touch a
    limit the data rests on; reports from before that count have only the strict count, used then),
    zero collisions after the filter, and beat consistency at least the ground truth's. A figure the
    report does not have counts as a problem.
    """
    problems = []
    lv = report.get("details", {}).get("limit_violations") or {}
    key = "raw_beyond_tolerance" if "raw_beyond_tolerance" in lv else "raw"
    raw = _number(lv.get(key))
    if raw is None or raw > 0:
        what = f"beyond {LIMIT_TOLERANCE} rad " if key != "raw" else ""
        problems.append(
            f"joint-limit violations {what}before the filter: {'not measured' if raw is None else int(raw)}"
        )
    col = _number(report.get("col_filtered"))
    if col is None or col > 0:
        problems.append(f"collisions after the filter: {'not measured' if col is None else f'{col:.4%}'}")
    bc, bc_gt = _number(report.get("bc")), _number(report.get("bc_gt"))
    if bc is None or bc_gt is None or bc < bc_gt:
        problems.append(
            f"beat consistency {_fmt(report.get('bc'))} below the ground truth's {_fmt(report.get('bc_gt'))}"
        )
    return problems


def write_cards(
    stage1: str | Path,
    stage2: str | Path,
    out: str | Path,
    eval_report: str | Path | None = None,
    reproduce: str | None = None,
    force: bool = False,
) -> list[Path]:
    """Copy ``stage2``'s exported aligner/generator into ``out`` and write their MODEL_CARD.md.

    With an ``eval_report`` the pair must pass :func:`shipping_problems` (else ValueError, nothing
    copied) unless ``force``.
    """
    r1, r2 = RunRecord(stage1), RunRecord(stage2)
    if r1.stage != 1 or r2.stage != 2:
        raise ValueError(f"--stage1 must be a stage-1 run and --stage2 a stage-2 run (got {r1.stage}, {r2.stage})")
    report = json.loads(Path(eval_report).read_text()) if eval_report else None
    problems = shipping_problems(report) if report is not None else []
    if problems and not force:
        raise ValueError(f"not shipped ({eval_report}): " + "; ".join(problems) + " (--force ships anyway)")
    out = Path(out)
    written = []
    for name in SHIPPED:
        src = r2.dir / name
        read_config(src, name)  # fails clearly on a half-written export
        dst = out / name
        dst.mkdir(parents=True, exist_ok=True)
        for f in (WEIGHTS, CONFIG):
            shutil.copy2(src / f, dst / f)
        written.append(dst)
    a_cfg, g_cfg = read_config(out / "aligner"), read_config(out / "generator")
    a_meta = a_cfg.get("meta", {})
    a_classes = len(a_meta.get("classes", {}).get("names", [])) or a_cfg["aligner"].get("num_classes")
    a_mb = (out / "aligner" / WEIGHTS).stat().st_size / 1e6
    g_mb = (out / "generator" / WEIGHTS).stat().st_size / 1e6
    params = r2.log.get("params", {})
    repro = reproduce or "scripts/train_models.sh"
    changed = [r.stage for r in (r1, r2) if len({c.replace(" --resume", "") for c in r.commands}) > 1]
    exact = (
        f" Stage {', '.join(map(str, changed))} was resumed with different settings (the commands above), so "
        "a fresh run reproduces the recipe, not these bit-exact weights."
        if changed
        else " Training is deterministic for a seed on CPU, so the commands reproduce these weights."
    )
    common_data = _data_section([r1, r2])
    training = _training_section([r1, r2])
    reproduce_text = (
        f"`{repro}` (the whole chain: corpora, stage 1, stage 2, evaluation, these cards), "
        "or the commands above." + exact
    )
    aligner_sections = [
        (
            "Model",
            "\n".join(
                [
                    f"- {params.get('aligner')} parameters, {a_mb:.1f} MB (`model.safetensors`, sha256 "
                    f"`{file_sha256(out / 'aligner' / WEIGHTS)[:16]}...`).",
                    f"- Config: {a_cfg['aligner']}.",
                    f"- Tokenizer: {a_meta.get('tokenizer', {}).get('name', 'see config/tokenizer.yaml')}; "
                    f"classes: {a_classes} "
                    "(id 0 = none).",
                ]
            ),
        ),
        ("Data", common_data),
        (
            "Training",
            "\n".join(
                [
                    "Stage 1 trains the aligner alone (lambda_beat MSE + CE); stage 2 fine-tunes it jointly with the "
                    "generator at a reduced learning rate (`aligner_lr_scale`); the shipped weights are stage 2's "
                    "(its EMA when EMA is on).",
                    training,
                ]
            ),
        ),
        ("Test-split results", "\n".join([_eval_section(report, ["semantic"]), "", _semantic_baseline_line(report)])),
        ("Reproduce", reproduce_text),
    ]
    generator_sections = [
        (
            "Model",
            "\n".join(
                [
                    f"- {params.get('generator')} parameters, {g_mb:.1f} MB (`model.safetensors`).",
                    f"- Config: {g_cfg['generator']}.",
                    f"- Inference defaults (config.json, overridable in config/model.yaml and the node params): "
                    f"{g_cfg.get('inference')}.",
                    f"- Output: {len(g_cfg['joints']['names'])} joints in config/robot.yaml order, 30 fps, 1-s chunks.",
                ]
            ),
        ),
        ("Data", common_data),
        ("Training", training),
        (
            "Test-split results (generated motion)",
            "\n".join(
                [
                    _eval_section(report, [k for k in METRIC_KEYS if k != "semantic"]),
                    "",
                    _limits_line(report),
                    "",
                    _diversity_line(report),
                    "",
                    _forced_line(report),
                ]
            ),
        ),
        ("Reproduce", reproduce_text),
    ]
    write_model_card(
        out / "aligner",
        "Semantic-acoustic aligner",
        aligner_sections,
        intro=[
            "The hierarchical aligner of the paper, trained on this project's semi-synthetic corpora. "
            "Code: `robogesture/models/aligner.py`; docs/MODELS.md. Used by the `aligner` node and "
            "`robogesture eval`/`render` through `robogesture.models.inference.AlignerStage`.",
        ],
    )
    write_model_card(
        out / "generator",
        "Streaming DiT flow-matching generator",
        generator_sections,
        intro=[
            "The paper's streaming conditional motion generator (DiT + conditional flow matching), trained on "
            "this project's semi-synthetic corpora. Code: `robogesture/models/dit.py`, `flow.py`, "
            "`inference.py`; docs/MODELS.md. Needs the aligner beside it (its sha256 is checked).",
        ],
    )
    return written


def _semantic_baseline_line(report: dict[str, Any] | None) -> str:
    """How the head compares with always answering "none" (the majority class of the chunks)."""
    sem = (report or {}).get("semantic", {})
    classes = sem.get("classes") if isinstance(sem, dict) else None
    chunks = (report or {}).get("details", {}).get("semantic", {}).get("chunks")
    top1 = sem.get("top1") if isinstance(sem, dict) else None
    if not isinstance(classes, dict) or "none" not in classes or not chunks or not isinstance(top1, float):
        return ""
    none_rate = classes["none"]["support"] / chunks
    verdict = "above" if top1 > none_rate + 0.01 else "NOT above"
    return (
        f'Always answering "none" scores top-1 {none_rate:.4f} on these {chunks} chunks; the head\'s '
        f"{top1:.4f} is {verdict} that baseline."
    )


def _diversity_line(report: dict[str, Any] | None) -> str:
    div, div_gt = (report or {}).get("div"), (report or {}).get("details", {}).get("div_gt")
    if not isinstance(div, float) or not isinstance(div_gt, float):
        return ""
    return f"Diversity (DIV) of the generated motion {div:.4f} against {div_gt:.4f} for the ground truth."


def _limits_line(report: dict[str, Any] | None) -> str:
    lim = (report or {}).get("details", {}).get("limit_violations")
    if not lim:
        return ""
    line = (
        f"Joint-limit violations of the raw generated motion (before the safety filter): {lim.get('raw')} "
        f"values at or past a limit in {lim.get('frames')} frames x {lim.get('joints')} joints"
    )
    beyond, largest = _number(lim.get("raw_beyond_tolerance")), _number(lim.get("raw_max_overshoot_rad"))
    if beyond is not None:
        line += f"; {int(beyond)} beyond {lim.get('tolerance_rad', LIMIT_TOLERANCE)} rad"
        line += f" (the largest overshoot {largest:.3f} rad)" if largest is not None else ""
    return line + ". After the filter: " + f"{lim.get('filtered')}."


def _forced_line(report: dict[str, Any] | None) -> str:
    """What a pair shipped with ``--force`` misses of the shipping bars ("" when it passes them)."""
    problems = shipping_problems(report) if report is not None else []
    return ("Shipped with `--force`, missing a shipping bar: " + "; ".join(problems) + ".") if problems else ""


__all__ = ["LIMIT_TOLERANCE", "RunRecord", "shipping_problems", "write_cards"]
