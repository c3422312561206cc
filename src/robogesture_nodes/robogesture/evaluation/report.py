"""Writers for the evaluation report: JSON, a markdown table with the paper's figures, PNG plots.

``write_report(report, json_path)`` writes ``eval.json`` (strict JSON: no NaN), ``eval.md`` beside
it and the plots ``eval_metrics.png`` / ``eval_eclipse.png``. The markdown states, per metric,
whether the project beats or trails the paper's own figure -- with the caveat that the paper
measures on BEAT / SemanticBEAT mocap retargeted to its robot, the project on its own synthetic
robot-space corpus, so the comparison is indicative only.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from robogesture.evaluation.harness import ECLIPSE_KEYS, SEMANTIC_KEYS, is_unavailable

# (paper figure, "lower" | "higher" is better ("" = a diagnostic with no better side), where the paper reports it)
PAPER: dict[str, tuple[float, str, str]] = {
    "fgd": (0.8452, "lower", "main table, BEAT"),
    "bc": (0.1866, "higher", "main table, BEAT"),
    "mse": (0.1347, "lower", "main table, BEAT"),
    "div": (0.2075, "higher", "main table, BEAT"),
    "col_raw": (0.0416, "lower", "supp. collision table, w/o filter"),
    "col_filtered": (0.0013, "lower", "supp. collision table, with filter"),
    "semantic.top1": (0.6471, "higher", "supp. semantic head, test"),
    "semantic.top5": (0.8700, "higher", "supp. semantic head, test"),
    "semantic.f1": (0.7031, "higher", "supp. semantic head, test"),
    "semantic.top1_equiv": (0.7276, "higher", "supp. semantic head, test"),
    "semantic.top5_equiv": (0.9567, "higher", "supp. semantic head, test"),
    "semantic_hit_rate": (0.790, "higher", "supp. 'reasonable ratio' (human-judged), SemanticBEAT"),
    "eclipse.audio_swap_mse": (0.0619, "", "supp. perturbation table, Full"),
    "eclipse.history_swap_mse": (0.1261, "", "supp. perturbation table, Full"),
    "eclipse.ratio": (2.04, "lower", "supp. perturbation table, Full"),
    "eclipse.normal_fgd": (0.624, "lower", "supp. audio-shuffle table, Full"),
    "eclipse.shuffle_fgd": (9.151, "", "supp. audio-shuffle table, Full (delta +8.53)"),
    "eclipse.shuffle_delta": (9.151 - 0.624, "higher", "supp. audio-shuffle table, Full: 0.624 -> 9.151"),
    "eclipse.grad_hist": (0.134, "", "supp. gradient table, Full"),
    "eclipse.grad_audio": (0.245, "higher", "supp. gradient table, Full"),
}
PERCENT = {"col_raw", "col_filtered"}
ROWS = (
    "fgd",
    "bc",
    "bc_gt",
    "div",
    "mse",
    "col_raw",
    "col_filtered",
    *(f"semantic.{k}" for k in SEMANTIC_KEYS if k != "classes"),
    "semantic_hit_rate",
    "semantic_hit_rate_oracle",
    "details.semantic_hit_rate_gt.rate",
    "details.div_gt",
    "details.div_within",
    "details.energy_ratio",
    *(f"eclipse.{k}" for k in ECLIPSE_KEYS),
    "eclipse.shuffle_delta",
)
DESCRIPTION = {
    "fgd": "Frechet distance of FGD-encoder features, generated vs real test motion",
    "bc": "beat consistency (paper form, sigma 0.1 s), generated motion",
    "bc_gt": "beat consistency of the ground-truth motion of the same clips",
    "div": "mean pairwise MAE over T x D of generated 4 s clips",
    "mse": "MSE against the paired ground-truth motion",
    "col_raw": "colliding frames before the safety filter",
    "col_filtered": "colliding frames after the safety filter",
    "semantic_hit_rate": "tagged keywords whose class (or an equivalent) the motion performs",
    "semantic_hit_rate_oracle": "the same with the generator conditioned on the true chunk classes",
    "details.div_within": "DIV of one utterance's audio generated with different seeds",
    "details.energy_ratio": "generated / ground-truth mean arm joint speed",
}
# the paper's headline claims the summary of eval.md answers (key, how the paper states it)
HEADLINE = (
    ("col_filtered", "Col 0.13 % after the filter (SemanticBEAT; 0.88 % on BEAT)"),
    ("semantic.top1", "semantic head top-1 64.71 %"),
    ("eclipse.ratio", "eclipse ratio 2.04 (history-swap / audio-swap MSE)"),
    ("eclipse.shuffle_delta", "audio-shuffle FGD delta +8.53 (0.624 -> 9.151)"),
)


def shuffle_delta(report: dict) -> Any:
    """eclipse.shuffle_fgd - eclipse.normal_fgd, or the reason it is missing (an unavailable string or None)."""
    normal, shuffled = lookup(report, "eclipse.normal_fgd"), lookup(report, "eclipse.shuffle_fgd")
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in (normal, shuffled)):
        return float(shuffled) - float(normal)
    return next((v for v in (normal, shuffled) if is_unavailable(v)), None)


def lookup(report: dict, key: str) -> Any:
    if key == "eclipse.shuffle_delta":  # derived, not stored
        return shuffle_delta(report)
    node: Any = report
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def _fmt(key: str, v: Any) -> str:
    if v is None:
        return "-"
    if is_unavailable(v):
        return "n/a"
    if isinstance(v, (int, float)):
        base = key.split(".")[-1]
        return f"{100 * v:.2f} %" if base in PERCENT else f"{v:.4g}"
    return str(v)


def verdict(key: str, value: Any) -> str:
    if key not in PAPER or not isinstance(value, (int, float)):
        return ""
    ref, better, _ = PAPER[key]
    if not better:
        return ""
    if abs(value - ref) <= 1e-12:
        return "equal"
    wins = value < ref if better == "lower" else value > ref
    return "beats" if wins else "trails"


def energy_table(report: dict, max_rows: int = 12) -> list[str]:
    """Motion energy per chunk index (details.energy): generated vs ground truth, own vs true history."""
    e = (report.get("details") or {}).get("energy")
    if not isinstance(e, dict) or not e.get("chunk_index"):
        return []
    cols = [
        ("arms_generated", "arms, generated"),
        ("arms_gt", "arms, ground truth"),
        ("arms_gt_history", "arms, from true history"),
        ("hands_generated", "hands, generated"),
        ("hands_gt", "hands, ground truth"),
        ("hands_gt_history", "hands, from true history"),
    ]
    lines = [
        "Motion energy per chunk index (mean joint speed, rad/s; 'from true history': each chunk generated "
        f"from the ground truth's past motion, {e.get('gt_history_utterances', 0)} utterances):",
        "",
        "| chunk | " + " | ".join(c[1] for c in cols) + " |",
        "|---" * (len(cols) + 1) + "|",
    ]
    for k in e["chunk_index"][:max_rows]:
        cells = []
        for key, _ in cols:
            vals = e.get(key) or []
            v = vals[k] if k < len(vals) else None
            cells.append("-" if v is None else f"{v:.3f}")
        lines.append(f"| {k} | " + " | ".join(cells) + " |")
    return lines + [""]


def write_json(report: dict, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(report, indent=2, allow_nan=False) + "\n")
    return path


def markdown(report: dict, commands: Sequence[str] = (), extra_tables: Sequence[str] = ()) -> str:
    lines = ["# Evaluation", ""]
    meta = report.get("meta", {})
    if commands or meta.get("command"):
        lines += ["Produced by:", "", "```"]
        lines += list(commands) or [str(meta.get("command"))]
        lines += ["```", ""]
    made_by = meta.get("made_by") or {}
    if made_by:
        lines += ["Its inputs were made by:", "", "```"] + [f"{v}    # {k}" for k, v in made_by.items()] + ["```", ""]
    det = report.get("details", {})
    split = det.get("protocol", {}).get("split", "?")
    lines += [
        f"Split `{split}`: {det.get('utterances', 0)} utterances, {det.get('frames', 0)} frames; "
        f"created {meta.get('created', '?')}, {meta.get('wall_s', '?')} s.",
        "",
    ]
    lines += ["| metric | ours | paper | vs paper | paper source |", "|---|---|---|---|---|"]
    missing: dict[str, list[str]] = {}  # reason -> metrics
    for key in ROWS:
        v = lookup(report, key)
        ref = PAPER.get(key)
        paper = (_fmt(key, ref[0]) + (f" ({ref[1]} better)" if ref[1] else "")) if ref else ""
        lines.append(f"| {key} | {_fmt(key, v)} | {paper} | {verdict(key, v)} | {ref[2] if ref else ''} |")
        if is_unavailable(v):
            missing.setdefault(v[len("unavailable: ") :], []).append(f"`{key}`")
    lines += ["", "Against the paper's headline figures:", "", *paper_summary(report)]
    unavailable_rows = [f"- {', '.join(keys)}: {why}" for why, keys in missing.items()]
    lines += [
        "",
        "The paper measures on BEAT / SemanticBEAT mocap retargeted to its robot; this project on its own "
        "synthetic robot-space corpus (different motion statistics and a different FGD encoder), so the "
        "comparison with the paper's figures is indicative only. Col is shown in percent of frames.",
        "",
    ]
    if unavailable_rows:
        lines += ["Not computed:", "", *unavailable_rows, ""]
    lines += energy_table(report)
    for t in extra_tables:
        lines += [t, ""]
    inputs = meta.get("inputs", {})
    if inputs:
        lines += ["Inputs:", ""] + [f"- {k}: `{v}`" for k, v in inputs.items()] + [""]
    return "\n".join(lines)


def paper_summary(report: dict) -> list[str]:
    """One bullet per headline claim of the paper: our figure, the paper's, beats / trails (from the report)."""
    fgd = lookup(report, "fgd")
    out = [
        f"- FGD: ours {_fmt('fgd', fgd)}, paper 0.8452. The values are not comparable (different data and FGD "
        "encoder); the paper's claim is a ranking -- its full model first, 0.8452 against 2.2316 for the best "
        "baseline (DiffSHEG). The project's ranking against its retrieval baseline and ablations is in "
        "reports/ablations.md (`robogesture eval --compare`)."
    ]
    for key, claim in HEADLINE:
        v = lookup(report, key)
        if not isinstance(v, (int, float)):
            out.append(f"- {claim}: ours {_fmt(key, v)} (not computed; the reason is listed below).")
            continue
        word = verdict(key, v)
        out.append(f"- {claim}: ours {_fmt(key, v)}: {word} the paper ({PAPER[key][1]} is better).")
    normal, delta = lookup(report, "eclipse.normal_fgd"), shuffle_delta(report)
    if isinstance(delta, float) and isinstance(normal, (int, float)) and normal > 0:
        paper = PAPER["eclipse.shuffle_fgd"][0] / PAPER["eclipse.normal_fgd"][0]
        ours = (normal + delta) / normal
        out.append(
            f"- Shuffle FGD relative to the normal FGD (less encoder-dependent than the delta): ours "
            f"{ours:.3g} x, paper {paper:.3g} x: {'beats' if ours > paper else 'trails'} the paper."
        )
    return out


def plot_metrics(report: dict, path: str | Path) -> Path | None:
    """Bar chart of the scalar metrics next to the paper's figures (only those that were computed)."""
    keys = [
        k
        for k in ("fgd", "bc", "bc_gt", "div", "mse", "col_raw", "col_filtered", "semantic_hit_rate")
        if isinstance(lookup(report, k), (int, float))
    ]
    return _bars(report, keys, path, "RoboGesture evaluation")


def plot_eclipse(report: dict, path: str | Path) -> Path | None:
    keys = [f"eclipse.{k}" for k in ECLIPSE_KEYS if isinstance(lookup(report, f"eclipse.{k}"), (int, float))]
    return _bars(report, keys, path, "Modality eclipse diagnostics")


def _bars(report: dict, keys: list[str], path: str | Path, title: str) -> Path | None:
    if not keys:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    ours = [float(lookup(report, k)) for k in keys]
    paper = [PAPER[k][0] if k in PAPER else np.nan for k in keys]
    x = np.arange(len(keys))
    fig, ax = plt.subplots(figsize=(max(6, 1.1 * len(keys)), 3.6))
    ax.bar(x - 0.2, ours, 0.4, label="ours")
    ax.bar(x + 0.2, paper, 0.4, label="paper", alpha=0.6)
    ax.set_xticks(x, [k.split(".")[-1] for k in keys], rotation=30, ha="right")
    ax.set_yscale("symlog", linthresh=0.01)
    ax.set_title(title)
    ax.legend()
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_report(report: dict, json_path: str | Path, commands: Sequence[str] = (), plots: bool = True) -> list[Path]:
    """eval.json + eval.md (same stem) + the PNG plots beside them; returns the written paths."""
    json_path = Path(json_path)
    written = [write_json(report, json_path)]
    md = json_path.with_suffix(".md")
    md.write_text(markdown(report, commands))
    written.append(md)
    if plots:
        for fn, suffix in ((plot_metrics, "_metrics.png"), (plot_eclipse, "_eclipse.png")):
            p = fn(report, json_path.with_name(json_path.stem + suffix))
            if p is not None:
                written.append(p)
    return written
