"""The evaluation's default corpus: the test and val utterances of the standard semantic corpus.

``robogesture eval`` without ``--corpus`` needs the held-out utterances of the corpus the shipped
models were trained and scored on (config/synth.yaml ``standard_corpora``), not its 10 h training
split. :func:`ensure_eval_corpus` uses the full corpus when it is already on disk; otherwise it
makes exactly its test and val utterances (sample ``i`` depends only on seed, kind and ``i``, and
the split is decided by the script before any speech is made) over the full corpus' recorded index
range, caches them under ``$ROBOGESTURE_DATA/corpus/<kind>_eval`` and says how long that took.
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path

log = logging.getLogger(__name__)

EVAL_SPLITS = ("test", "val")


def standard_corpus(kind: str = "semantic", config: dict | None = None) -> dict:
    """``{hours, seed, indices}`` of a standard corpus (config/synth.yaml ``standard_corpora``)."""
    from robogesture.data.pipeline import load_synth_config

    cfg = config or load_synth_config()
    spec = (cfg.get("standard_corpora") or {}).get(kind)
    if not isinstance(spec, dict) or "seed" not in spec or "hours" not in spec:
        raise ValueError(f"config/synth.yaml: standard_corpora.{kind} needs hours and seed")
    return {"hours": float(spec["hours"]), "seed": int(spec["seed"]), "indices": spec.get("indices")}


def _meta(path: Path) -> dict | None:
    try:
        meta = json.loads((path / "meta.json").read_text())
    except (OSError, ValueError):
        return None
    return meta if (path / "index.jsonl").is_file() else None


def is_standard(path: Path, kind: str, spec: dict) -> bool:
    """Whether the corpus at ``path`` is the full standard corpus (same kind, seed and hours target)."""
    meta = _meta(path)
    return (
        bool(meta)
        and meta.get("kind") == kind
        and int(meta.get("seed", -1)) == spec["seed"]
        and meta.get("target_hours") == spec["hours"]
        and not meta.get("only_splits")
    )


def ensure_eval_corpus(
    kind: str = "semantic",
    data_root: Path | None = None,
    progress: bool = True,
    workers: int | None = None,
) -> Path:
    """The folder of a corpus holding the standard corpus' test and val utterances (made if missing)."""
    from robogesture import paths
    from robogesture.data.synth import synthesize_corpus

    root = Path(data_root) if data_root is not None else paths.data_dir()
    spec = standard_corpus(kind)
    full = root / "corpus" / kind
    if is_standard(full, kind, spec):
        log.info(f"evaluation corpus: the standard {kind} corpus at {full}")
        return full
    if not spec["indices"]:
        raise FileNotFoundError(
            f"no standard {kind} corpus at {full}, and config/synth.yaml standard_corpora.{kind} "
            "records no index range to make its test/val utterances from"
        )
    sub = root / "corpus" / f"{kind}_eval"
    meta = _meta(sub)
    if (
        meta
        and meta.get("target_indices") == int(spec["indices"])
        and int(meta.get("seed", -1)) == spec["seed"]
        and meta.get("only_splits") == list(EVAL_SPLITS)
        and meta.get("kind") == kind
    ):
        log.info(f"evaluation corpus: {sub} (cached test + val of the standard {kind} corpus)")
        return sub
    log.info(
        f"evaluation corpus: making the test + val utterances of the standard {kind} corpus (seed {spec['seed']}, "
        f"indices 0..{int(spec['indices']) - 1}) into {sub} ..."
    )
    t0 = time.perf_counter()
    command = (
        f"robogesture synth --corpus {kind} --indices {int(spec['indices'])} --splits {','.join(EVAL_SPLITS)} "
        f"--seed {spec['seed']} --out {sub}"
    )
    stats = synthesize_corpus(
        kind,
        None,
        sub,
        seed=spec["seed"],
        workers=workers,
        progress=progress,
        command=command,
        indices=int(spec["indices"]),
        only_splits=EVAL_SPLITS,
    )
    log.info(
        f"evaluation corpus: {stats['utterances']} utterances ({stats['utterances_by_split']}) made in "
        f"{time.perf_counter() - t0:.0f} s; cached in {sub}"
    )
    return sub
