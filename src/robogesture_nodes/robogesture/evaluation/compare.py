"""Side-by-side table of several ``robogesture eval`` reports (ablations, baselines).

    robogesture eval --compare reports/ablations/full.json reports/ablations/only_dit.json ... \\
        --out reports/ablations.md                     # + reports/ablations.json beside it

One row per report (its ``meta.name`` when set, else the file stem), one column per headline figure
(:data:`COLUMNS`); a figure a report does not have -- unavailable, missing key, unreadable file --
shows as ``n/a`` and its reason goes into the JSON. The ground truth's BC is the same for every
report scored on the same clips, so it is stated once above the table (or per report when they
differ). The paper's Full model is the last row for reference: its figures come from BEAT mocap and
its own FGD encoder, so only the ranking of the rows, not the FGD values, compares across the two.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from robogesture.evaluation.harness import is_unavailable
from robogesture.evaluation.report import PAPER, lookup

# (key in the table, header, "lower" | "higher" | "" better)
COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("fgd", "FGD", "lower"),
    ("bc", "BC", "higher"),
    ("div", "DIV", "higher"),
    ("mse", "MSE", "lower"),
    ("col_raw", "Col raw", "lower"),
    ("col_filtered", "Col filtered", "lower"),
    ("semantic.top1", "top-1", "higher"),
    ("semantic.top5", "top-5", "higher"),
    ("semantic_hit_rate", "hit rate", "higher"),
    ("semantic_hit_rate_oracle", "oracle hit rate", "higher"),
    ("details.energy_ratio", "energy ratio", ""),
    ("details.div_within", "DIV within", "higher"),
    ("eclipse.ratio", "eclipse ratio", "lower"),
    ("eclipse.shuffle_delta", "shuffle delta", "higher"),
)
PERCENT = {"col_raw", "col_filtered", "semantic.top1", "semantic.top5", "semantic_hit_rate", "semantic_hit_rate_oracle"}


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(float(v))


def value(report: dict, key: str) -> Any:
    """The figure ``key`` of a report: a float, or an ``unavailable: ...`` string (never None)."""
    v = lookup(report, key)
    if _is_number(v):
        return float(v)
    if is_unavailable(v):
        return v
    if v is None and key == "eclipse.shuffle_delta":
        return "unavailable: no eclipse.normal_fgd / eclipse.shuffle_fgd in the report"
    return f"unavailable: no {key} in the report" if v is None else f"unavailable: {key} is not a number ({v!r})"


def _fmt(key: str, v: Any) -> str:
    if not _is_number(v):
        return "n/a"
    return f"{100 * v:.2f} %" if key in PERCENT else f"{v:.4g}"


def load_rows(paths: Sequence[str | Path]) -> list[dict]:
    """One row per path: name, path, command, values (key -> float or reason), error (unreadable file)."""
    rows = []
    for p in paths:
        p = Path(p)
        row: dict[str, Any] = {"name": p.stem, "path": str(p), "command": None, "values": {}, "error": None}
        try:
            report = json.loads(p.read_text())
            if not isinstance(report, dict):
                raise ValueError("not a JSON object")
        except (OSError, ValueError) as exc:
            row["error"] = f"could not read {p}: {exc}"
            row["values"] = {k: f"unavailable: {row['error']}" for k, _, _ in COLUMNS}
            rows.append(row)
            continue
        meta = report.get("meta") if isinstance(report.get("meta"), dict) else {}
        row["name"] = str(meta.get("name") or p.stem)
        row["command"] = meta.get("command")
        row["values"] = {k: value(report, k) for k, _, _ in COLUMNS}
        row["bc_gt"] = value(report, "bc_gt")
        row["utterances"] = lookup(report, "details.utterances")
        rows.append(row)
    return rows


def paper_row() -> dict:
    """The paper's Full model (constants of :data:`robogesture.evaluation.report.PAPER`)."""
    vals: dict[str, Any] = {}
    for k, _, _ in COLUMNS:
        if k in PAPER:
            vals[k] = PAPER[k][0]
        else:
            vals[k] = "unavailable: not reported by the paper"
    return {"name": "paper: Full (BEAT)", "path": None, "command": None, "values": vals, "error": None}


def ranking(rows: Sequence[dict], key: str, better: str) -> list[str]:
    """Row names with a number for ``key``, best first (ties keep the input order)."""
    scored = [(r["values"][key], i, r["name"]) for i, r in enumerate(rows) if _is_number(r["values"].get(key))]
    scored.sort(key=lambda t: (t[0] if better == "lower" else -t[0], t[1]))
    return [name for _, _, name in scored]


def markdown(rows: Sequence[dict], title: str = "Ablations and baselines", reference: str | None = "full") -> str:
    lines = [f"# {title}", ""]
    ok = [r for r in rows if r["error"] is None]
    gts = {}
    for r in ok:
        if _is_number(r.get("bc_gt")):
            gts.setdefault(round(float(r["bc_gt"]), 6), []).append(r["name"])
    if len(gts) == 1:
        lines += [f"BC of the ground-truth motion on the same clips (reference level): {next(iter(gts)):.4g}.", ""]
    elif gts:
        parts = "; ".join(f"{v:.4g} ({', '.join(n)})" for v, n in gts.items())
        lines += [f"BC of the ground-truth motion differs between the reports (not the same clips): {parts}.", ""]
    shown = [*rows, paper_row()]
    lines.append("| run | " + " | ".join(h for _, h, _ in COLUMNS) + " |")
    lines.append("|---|" + "---|" * len(COLUMNS))
    for r in shown:
        lines.append(f"| {r['name']} | " + " | ".join(_fmt(k, r["values"].get(k)) for k, _, _ in COLUMNS) + " |")
    lines += [
        "",
        "Better: " + ", ".join(f"{h} {b}" for _, h, b in COLUMNS if b) + ". Col, top-k and the hit rate "
        "in percent; the shuffle delta is eclipse.shuffle_fgd - eclipse.normal_fgd. The paper's row is its "
        "Full model on BEAT (main table, supplementary tables; the hit rate row is its human-judged "
        "'reasonable ratio'), measured with its own FGD encoder: compare rankings, not FGD values.",
        "",
    ]
    fgd_rank = ranking(ok, "fgd", "lower")
    if fgd_rank:
        fgd = {r["name"]: r["values"]["fgd"] for r in ok}
        ranked = fgd_rank[0]
        for prev, name in zip(fgd_rank, fgd_rank[1:]):
            ranked += (" = " if fgd[name] == fgd[prev] else " < ") + name  # equal FGD is a tie
        lines.append("FGD ranking (best first): " + ranked + ".")
        if reference and reference in fgd_rank:
            pos = fgd_rank.index(reference) + 1
            lines.append(
                f"The `{reference}` model ranks {pos} of {len(fgd_rank)} by FGD; in the paper the full "
                "model ranks first (0.8452 against 2.2316 for the best baseline, DiffSHEG)."
            )
        lines.append("")
    reasons: dict[str, list[str]] = {}
    for r in rows:
        if r["error"]:
            reasons.setdefault(r["error"], []).append(r["name"])
            continue
        for k, h, _ in COLUMNS:
            v = r["values"].get(k)
            if not _is_number(v):
                reasons.setdefault(str(v)[len("unavailable: ") :], []).append(f"{r['name']} {h}")
    if reasons:
        lines += ["n/a:", ""] + [f"- {', '.join(w)}: {why}" for why, w in reasons.items()] + [""]
    cmds = [(r["name"], r["command"]) for r in rows if r.get("command")]
    if cmds:
        lines += ["Commands:", "", "```"] + [f"{c}    # {n}" for n, c in cmds] + ["```", ""]
    return "\n".join(lines)


def write_comparison(paths: Sequence[str | Path], out_md: str | Path) -> tuple[Path, Path]:
    """Write the Markdown table to ``out_md`` and the rows as JSON beside it (same stem)."""
    out_md = Path(out_md)
    if out_md.suffix.lower() != ".md":
        raise ValueError(f"--out of --compare must be a .md file (the JSON goes beside it), got {out_md}")
    rows = load_rows(paths)
    if not any(r["error"] is None for r in rows):
        raise ValueError("none of the reports could be read: " + "; ".join(str(r["error"]) for r in rows))
    out_md.parent.mkdir(parents=True, exist_ok=True)
    out_md.write_text(markdown(rows))
    out_json = out_md.with_suffix(".json")
    data = {
        "columns": [{"key": k, "header": h, "better": b} for k, h, b in COLUMNS],
        "rows": rows,
        "paper": paper_row(),
        "fgd_ranking": ranking([r for r in rows if r["error"] is None], "fgd", "lower"),
    }
    out_json.write_text(json.dumps(data, indent=2, allow_nan=False) + "\n")
    return out_md, out_json
