"""Corpus synthesis driver: ``robogesture synth --corpus semantic|beat --hours H --out DIR --seed S``.

Samples are made by :class:`~robogesture.data.pipeline.SamplePipeline` in worker processes (spawned;
one pipeline each) and written by the main process in index order, so the corpus depends only on
(seed, kind, target hours), never on the number of workers: sample ``i`` is a function of
(seed, kind, i), and the corpus is the shortest prefix of indices whose accepted samples reach the
target duration. Rejected samples are logged to ``failures.jsonl`` with their stage and counted;
they are never written. The gesture IK cache is built once up front so the workers only load it.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import os
import time
from collections import Counter
from pathlib import Path

import numpy as np

from robogesture.data.corpus import CorpusWriter
from robogesture.data.pipeline import CORPUS_KINDS, SampleError, SamplePipeline, SampleSkipped, load_synth_config

log = logging.getLogger(__name__)
_WORKER: SamplePipeline | None = None
_STOP = None  # multiprocessing Event: set when the target is reached, queued tasks then return at once


def _init_worker(kind: str, seed: int, config: dict, cache_dir: str, stop, only_splits=None) -> None:
    global _WORKER, _STOP
    _STOP = stop
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    import torch

    torch.set_num_threads(1)
    _WORKER = SamplePipeline(kind, seed, config=config, cache_dir=cache_dir, only_splits=only_splits)


def _make(index: int):
    assert _WORKER is not None
    if _STOP is not None and _STOP.is_set():
        return "skipped", None
    return _run_one(_WORKER, index)


def warm_jit_cache() -> None:
    """Compile (and cache) librosa's numba functions once in this process, before worker processes
    start: two workers compiling the same cache entry at once left a cache that segfaulted every
    later process (seen here: librosa.util.localmin, numba's on-disk cache)."""
    from robogesture.data.beat import prosody_features

    x = np.random.default_rng(0).standard_normal(48000).astype(np.float32) * 0.1
    prosody_features(x, 16000, 30, 90)


def _run_one(pipe: SamplePipeline, index: int):
    try:
        return "ok", pipe.make(index)
    except SampleSkipped:
        return "skip", {"index": index}
    except SampleError as exc:
        return "fail", {"index": index, "stage": exc.stage, "error": exc.message}
    except Exception as exc:  # noqa: BLE001 - a bug in one sample must not kill the run; it is reported
        return "fail", {"index": index, "stage": "internal", "error": f"{type(exc).__name__}: {exc}"}


class _Stats:
    def __init__(self, lib) -> None:
        self.lib = lib
        self.seconds = Counter()
        self.utterances = Counter()
        self.speech_seconds = 0.0
        self.classes = Counter()
        self.failures = Counter()
        self.frames = 0
        self.col_before = 0
        self.col_after = 0
        self.filtered = 0
        self.dropped_tags = 0
        self.engines = Counter()

    def add(self, sample) -> None:
        m = sample.meta
        self.seconds[m["split"]] += m["duration"]
        self.utterances[m["split"]] += 1
        self.speech_seconds += m["speech"][1] - m["speech"][0]
        for g in m["semantic"]:
            self.classes[g["class"]] += 1
        self.frames += len(sample.motion)
        self.col_before += m["collision_frames_before"]
        self.col_after += m["collision_frames_after"]
        self.filtered += int(m["filtered"])
        self.dropped_tags += len(m["notes"])
        self.engines[m["voice"]["engine"]] += 1

    def as_dict(self, wall_s: float) -> dict:
        total_s = float(sum(self.seconds.values()))
        hist = {n: self.classes.get(n, 0) for n in self.lib.names}
        return {
            "hours": round(total_s / 3600, 4),
            "speech_hours": round(self.speech_seconds / 3600, 4),
            "hours_by_split": {k: round(v / 3600, 4) for k, v in sorted(self.seconds.items())},
            "utterances": int(sum(self.utterances.values())),
            "utterances_by_split": dict(sorted(self.utterances.items())),
            "engines": dict(self.engines),
            "gestures": int(sum(self.classes.values())),
            "classes_used": int(sum(1 for v in hist.values() if v)),
            "class_histogram": hist,
            "dropped_tags": self.dropped_tags,
            "failures": dict(self.failures),
            "frames": self.frames,
            "collision_frames_before": self.col_before,
            "collision_frames_after": self.col_after,
            "collision_pct_before": round(100.0 * self.col_before / max(self.frames, 1), 3),
            "collision_pct_after": round(100.0 * self.col_after / max(self.frames, 1), 3),
            "filtered_utterances": self.filtered,
            "wall_s": round(wall_s, 1),
            "audio_hours_per_wall_hour": round(total_s / max(wall_s, 1e-9), 2),
        }


def synthesize_corpus(
    kind: str,
    hours: float | None,
    out: str | Path,
    seed: int = 0,
    workers: int | None = None,
    config: dict | None = None,
    progress: bool = True,
    command: str = "",
    max_fail_ratio: float = 5.0,
    indices: int | None = None,
    only_splits: tuple[str, ...] | None = None,
) -> dict:
    """Synthesize a corpus of ``hours`` hours into ``out``; returns the statistics written to meta.json.

    ``indices``: make samples 0 .. indices-1 instead (``hours`` is then not a target), e.g. the
    index range a full corpus used (its meta.json ``indices``); with ``only_splits`` only the samples
    of those splits are made (the others stop after their script, which decides the split), so
    ``only_splits=("test", "val"), indices=N`` gives exactly the test and val utterances of the full
    corpus of the same seed whose range was N, in minutes instead of the full corpus' hour.
    """
    from robogesture.data.scripts import lexicon_digest, load_lexicon
    from robogesture.data.splits import SettingsGrid
    from robogesture.gestures.generator import GestureGenerator
    from robogesture.gestures.library import load_library
    from robogesture.paths import out_dir
    from robogesture.robot import RobotConfig

    if kind not in CORPUS_KINDS:
        raise ValueError(f"--corpus must be one of {CORPUS_KINDS}")
    if only_splits is not None and indices is None:
        raise ValueError("only_splits needs an index range (indices): the full corpus' target is in all splits")
    if indices is None and not (hours is not None and hours > 0 and np.isfinite(hours)):
        raise ValueError("--hours must be a positive number")
    if indices is not None and int(indices) < 1:
        raise ValueError("indices must be >= 1")
    cfg = config or load_synth_config()
    workers = int(workers or cfg.get("workers", 2))
    cache_dir = out_dir() / "cache"
    lib = load_library()
    robot = RobotConfig.load()
    gen = GestureGenerator(lib, robot, samples_per_variant=cfg["gestures"]["samples_per_variant"], cache_dir=cache_dir)
    failed = gen.build_all(progress=progress)
    if failed:
        names = ", ".join(f"{n}[{v}]" for n, v in failed)
        log.warning(f"synth: {len(failed)} class variants unusable (their samples will be rejected): {names}")
    grid = SettingsGrid(cfg["tts"])
    meta = {
        "kind": kind,
        "seed": int(seed),
        "target_hours": None if indices is not None else float(hours),
        "target_indices": None if indices is None else int(indices),
        "only_splits": None if only_splits is None else list(only_splits),
        "command": command,
        "created": time.strftime("%Y-%m-%d %H:%M:%S"),
        "fps": robot.fps,
        "chunk": robot.chunk,
        "sample_rate": int(cfg["sample_rate"]),
        "joint_names": list(robot.joint_names),
        "classes": lib.meta(),
        "lexicon_digest": lexicon_digest(load_lexicon()),
        "synth_config": cfg,
        "settings_split": grid.split_of,
    }
    writer = CorpusWriter(out, meta, cfg.get("shard_size", 100))
    stats = _Stats(lib)
    target_s = float("inf") if indices is not None else hours * 3600.0
    done_s = 0.0
    n_fail = n_ok = n_skip = n_seen = 0
    bar = None
    if progress:
        from tqdm import tqdm

        if indices is not None:
            bar = tqdm(
                total=int(indices),
                desc=f"synth {kind} {'+'.join(only_splits or ('all',))}",
                unit="index",
                dynamic_ncols=True,
            )
        else:
            bar = tqdm(
                total=round(target_s / 60, 2),
                desc=f"synth {kind}",
                dynamic_ncols=True,
                bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} audio min [{elapsed}<{remaining}{postfix}]",
            )
    t0 = time.perf_counter()

    def handle(status, payload) -> bool:
        nonlocal done_s, n_fail, n_ok, n_skip, n_seen
        n_seen += 1
        if indices is not None and bar is not None:
            bar.update(1)
        if status == "skip":
            n_skip += 1
            return indices is not None and n_seen >= indices
        if status == "ok":
            writer.add(payload)
            stats.add(payload)
            if bar is not None and indices is None:
                bar.update(round(min(payload.meta["duration"], max(target_s - done_s, 0.0)) / 60, 3))
            done_s += payload.meta["duration"]
            n_ok += 1
        else:
            writer.add_failure(payload)
            stats.failures[payload["stage"]] += 1
            n_fail += 1
        if bar is not None:
            bar.set_postfix(ok=n_ok, rejected=n_fail)
        if n_fail > max(50, max_fail_ratio * n_ok):
            raise RuntimeError(
                f"too many rejected samples ({n_fail} rejected, {n_ok} accepted): see {Path(out) / 'failures.jsonl'}"
            )
        return done_s >= target_s or (indices is not None and n_seen >= indices)

    try:
        if workers <= 1:
            pipe = SamplePipeline(kind, seed, config=cfg, generator=gen, only_splits=only_splits)
            i = 0
            while not handle(*_run_one(pipe, i)):
                i += 1
        else:
            warm_jit_cache()
            ctx = mp.get_context("spawn")
            stop = ctx.Event()
            pool = ctx.Pool(
                workers, initializer=_init_worker, initargs=(kind, seed, cfg, str(cache_dir), stop, only_splits)
            )
            try:
                window = 3 * workers  # tasks in flight; results are consumed in index order
                if indices is not None:
                    window = min(window, int(indices))
                pending = {i: pool.apply_async(_make, (i,)) for i in range(window)}
                nxt, i = window, 0
                while True:
                    status, payload = pending.pop(i).get()
                    if handle(status, payload):
                        break
                    if indices is None or nxt < indices:
                        pending[nxt] = pool.apply_async(_make, (nxt,))
                    nxt += 1
                    i += 1
                stop.set()  # queued samples return at once; the ones being made finish
                pool.close()
                pool.join()
            except BaseException:
                pool.terminate()
                raise
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - t0
    result = stats.as_dict(wall)
    result["workers"] = workers
    result["indices"] = n_seen  # samples 0 .. indices-1 were tried: the range an eval subset reproduces
    result["skipped_other_splits"] = n_skip
    result["filter"] = "mpc" if stats.filtered else "none (collisions counted, colliding samples rejected)"
    writer.close(result)
    return result
