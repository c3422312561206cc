"""Corpus synthesis driver: ``robogesture synth --corpus semantic|beat --hours H --out DIR --seed S``.

Samples are made by :class:`~robogesture.data.pipeline.SamplePipeline` in worker processes (spawned;
one pipeline each) and written by the main process in index order, so the corpus depends only on
(seed, kind, target hours), never on the number of workers: sample ``i`` is a function of
(seed, kind, i), and the corpus is the shortest prefix of indices whose accepted samples reach the
target duration. Rejected samples are logged to ``failures.jsonl`` with their stage and counted;
they are never written. The gesture IK cache is built once up front so the workers only load it.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

from robogesture.data.corpus import CorpusWriter
from robogesture.data.pipeline import CORPUS_KINDS, SampleError, SamplePipeline, load_synth_config

_WORKER: SamplePipeline | None = None
_STOP = None  # multiprocessing Event: set when the target is reached, queued tasks then return at once


def _init_worker(kind: str, seed: int, config: dict, cache_dir: str, stop) -> None:
    global _WORKER, _STOP
    _STOP = stop
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:
        pass
    _WORKER = SamplePipeline(kind, seed, config=config, cache_dir=cache_dir)


def _make(index: int):
    assert _WORKER is not None
    if _STOP is not None and _STOP.is_set():
        return "skipped", None
    return _run_one(_WORKER, index)


def _run_one(pipe: SamplePipeline, index: int):
    try:
        return "ok", pipe.make(index)
    except SampleError as exc:
        return "fail", {"index": index, "stage": exc.stage, "error": exc.message}
    except Exception as exc:  # a bug in one sample must not kill the run; it is reported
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


def synthesize_corpus(kind: str, hours: float, out: str | Path, seed: int = 0, workers: int | None = None,
                      config: dict | None = None, progress: bool = True, command: str = "",
                      max_fail_ratio: float = 5.0) -> dict:  # fmt: skip
    """Synthesize a corpus of ``hours`` hours into ``out``; returns the statistics written to meta.json."""
    from robogesture.data.scripts import lexicon_digest, load_lexicon
    from robogesture.data.splits import SettingsGrid
    from robogesture.gestures.generator import GestureGenerator
    from robogesture.gestures.library import load_library
    from robogesture.paths import out_dir
    from robogesture.robot import RobotConfig

    if kind not in CORPUS_KINDS:
        raise ValueError(f"--corpus must be one of {CORPUS_KINDS}")
    if not (hours > 0 and np.isfinite(hours)):
        raise ValueError("--hours must be a positive number")
    cfg = config or load_synth_config()
    workers = int(workers or cfg.get("workers", 2))
    cache_dir = out_dir() / "cache"
    lib = load_library()
    robot = RobotConfig.load()
    gen = GestureGenerator(lib, robot, samples_per_variant=cfg["gestures"]["samples_per_variant"], cache_dir=cache_dir)
    failed = gen.build_all(progress=progress)
    if failed:
        names = ", ".join(f"{n}[{v}]" for n, v in failed)
        print(f"synth: {len(failed)} class variants unusable (their samples will be rejected): {names}", file=sys.stderr)
    grid = SettingsGrid(cfg["tts"])
    meta = {
        "kind": kind, "seed": int(seed), "target_hours": float(hours), "command": command,
        "created": time.strftime("%Y-%m-%d %H:%M:%S"),
        "fps": robot.fps, "chunk": robot.chunk, "sample_rate": int(cfg["sample_rate"]),
        "joint_names": list(robot.joint_names), "classes": lib.meta(),
        "lexicon_digest": lexicon_digest(load_lexicon()), "synth_config": cfg,
        "settings_split": grid.split_of,
    }  # fmt: skip
    writer = CorpusWriter(out, meta, cfg.get("shard_size", 100))
    stats = _Stats(lib)
    target_s = hours * 3600.0
    done_s = 0.0
    n_fail = n_ok = 0
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(
            total=round(target_s / 60, 2), desc=f"synth {kind}", dynamic_ncols=True,
            bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} audio min [{elapsed}<{remaining}{postfix}]",
        )  # fmt: skip
    t0 = time.perf_counter()

    def handle(status, payload) -> bool:
        nonlocal done_s, n_fail, n_ok
        if status == "ok":
            writer.add(payload)
            stats.add(payload)
            if bar is not None:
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
            raise RuntimeError(f"too many rejected samples ({n_fail} rejected, {n_ok} accepted): see {Path(out) / 'failures.jsonl'}")
        return done_s >= target_s

    try:
        if workers <= 1:
            pipe = SamplePipeline(kind, seed, config=cfg, generator=gen)
            i = 0
            while not handle(*_run_one(pipe, i)):
                i += 1
        else:
            ctx = mp.get_context("spawn")
            stop = ctx.Event()
            pool = ctx.Pool(workers, initializer=_init_worker, initargs=(kind, seed, cfg, str(cache_dir), stop))
            try:
                window = 3 * workers  # tasks in flight; results are consumed in index order
                pending = {i: pool.apply_async(_make, (i,)) for i in range(window)}
                nxt, i = window, 0
                while True:
                    status, payload = pending.pop(i).get()
                    if handle(status, payload):
                        break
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
    result["filter"] = "mpc" if stats.filtered else "none (collisions counted, colliding samples rejected)"
    writer.close(result)
    return result
