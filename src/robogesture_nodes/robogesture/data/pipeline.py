"""One semi-synthetic utterance, end to end (paper, "Semi-Synthetic Data Generation Pipeline").

:meth:`SamplePipeline.make` turns (seed, index) into a :class:`~robogesture.data.corpus.Sample`
or raises :class:`SampleError` naming the stage that rejected it:

1. ``script``   scenario script (template generator, or the LLM backend) with an emotion tag;
2. ``tagging``  gesture tags validated / found (unknown class -> rejected);
3. ``tts``      Piper or espeak-ng speech with word times, the voice/prosody setting drawn from
                the sentence's split; resampled to 16 kHz and augmented (speed, gain, room,
                noise; word times follow the speed change); silence before and after, the clip
                rounded up to whole chunks;
4. ``gesture``  keyword times from the TTS, a gesture instance per tag, onsets 0.4 s before the
                keywords, overlapping ones dropped (a semantic sample needs at least one);
5. ``beat``     prosody-driven beat motion over the whole clip;
6. ``blend``    fifth-order blending of the gestures into the beat motion, per-frame labels;
7. ``safety``   the MPC safety filter (collision frames before/after); a sample still colliding
                after cleaning, or outside joint/velocity limits, is rejected, never written.

Everything random comes from ``numpy.random.default_rng([seed, corpus code, index])`` (and the TTS
seed drawn from it), so a sample depends only on (seed, corpus kind, index).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from robogesture.config_files import read_mapping
from robogesture.data.corpus import Sample, audio_to_int16

CORPUS_KINDS = ("semantic", "beat")


class SampleSkipped(Exception):
    """Not a failure: the sample belongs to a split the pipeline was not asked to make (its script,
    which decides the split, is the only stage that ran)."""

    def __init__(self, split: str) -> None:
        super().__init__(f"split {split!r} not wanted")
        self.split = split


class SampleError(RuntimeError):
    def __init__(self, stage: str, message: str) -> None:
        super().__init__(f"{stage}: {message}")
        self.stage = stage
        self.message = message


def load_synth_config(path: str | Path | None = None) -> dict:
    """The synthesis settings (default config/synth.yaml)."""
    return read_mapping(path, "synth.yaml")[0]


@dataclass
class AugmentResult:
    audio: np.ndarray
    speed: float
    params: dict


def augment_speech(x: np.ndarray, sr: int, rng: np.random.Generator, cfg: dict) -> AugmentResult:
    """Speed (word times scale by 1/speed), gain, room reverb and noise, each with its probability."""
    from robogesture.audio.augment import add_noise, add_reverb, change_speed

    params: dict = {}
    speed = 1.0
    if rng.random() < cfg.get("speed_p", 0.0):
        speed = float(rng.uniform(*cfg["speed"]))
        x = change_speed(x, sr, speed)
        params["speed"] = round(speed, 4)
    if rng.random() < cfg.get("reverb_p", 0.0):
        rt = float(rng.uniform(*cfg["reverb_rt60"]))
        x = add_reverb(x, sr, rng, rt)
        params["reverb_rt60"] = round(rt, 3)
    if rng.random() < cfg.get("noise_p", 0.0):
        snr = float(rng.uniform(*cfg["noise_snr_db"]))
        colour = "pink" if rng.random() < 0.5 else "white"
        x = add_noise(x, rng, snr, colour)
        params["noise"] = {"snr_db": round(snr, 2), "colour": colour}
    gain = float(rng.uniform(*cfg.get("gain_db", [0, 0])))
    x = x * 10 ** (gain / 20)
    params["gain_db"] = round(gain, 2)
    peak = float(np.max(np.abs(x))) if x.size else 0.0
    if peak > 0.97:  # never clip
        x = x * (0.97 / peak)
    return AugmentResult(np.asarray(x, dtype=np.float32), speed, params)


class SamplePipeline:
    """Makes samples of one corpus kind (``semantic`` or ``beat``); one instance per worker process."""

    def __init__(
        self,
        kind: str,
        seed: int,
        config: dict | None = None,
        cache_dir: str | Path | None = None,
        library=None,
        generator=None,
        use_filter: bool | None = None,
        only_splits: tuple[str, ...] | None = None,
    ) -> None:
        from robogesture.data.beat import BeatMotion
        from robogesture.data.safety import SafetyStep
        from robogesture.data.scripts import TemplateScripts, load_lexicon
        from robogesture.data.splits import SettingsGrid
        from robogesture.gestures.generator import GestureGenerator
        from robogesture.gestures.library import load_library
        from robogesture.robot import RobotConfig

        if kind not in CORPUS_KINDS:
            raise ValueError(f"corpus kind must be one of {CORPUS_KINDS}, got {kind!r}")
        self.kind = kind
        self.seed = int(seed)
        self.only_splits = None if only_splits is None else tuple(only_splits)  # None: every split
        self.cfg_synth = config or load_synth_config()
        self.lib = library or load_library()
        self.robot = RobotConfig.load() if generator is None else generator.cfg
        self.gen = generator or GestureGenerator(
            self.lib,
            self.robot,
            samples_per_variant=self.cfg_synth["gestures"]["samples_per_variant"],
            cache_dir=cache_dir,
        )
        self.lexicon = load_lexicon()
        self.scripts = self._script_backend()
        self.grid = SettingsGrid(self.cfg_synth["tts"])
        self.beat = BeatMotion(self.robot, self.lib.hand_presets["relaxed"])
        use = self.cfg_synth["safety"]["use_filter"] if use_filter is None else use_filter
        self.safety = SafetyStep(self.gen.collision, use_filter=use)
        self.sr = int(self.cfg_synth["sample_rate"])
        self.fps = self.robot.fps
        self.chunk = self.robot.chunk
        self._templates = TemplateScripts(self.lib, self.lexicon)

    def _script_backend(self):
        sc = self.cfg_synth["scripts"]
        if sc.get("backend", "template") == "llm":
            from robogesture.data.llm import LLMScripts

            return LLMScripts(self.lib, **sc["llm"])
        from robogesture.data.scripts import TemplateScripts

        return TemplateScripts(self.lib, self.lexicon)

    def sample_id(self, index: int) -> str:
        return f"{self.kind[:3]}{self.seed:03d}-{index:07d}"

    # ------------------------------------------------------------------ stages
    def make(self, index: int) -> Sample:
        from robogesture.audio.resample import resample
        from robogesture.audio.tts import synthesize
        from robogesture.audio.words import text_words
        from robogesture.data.beat import limit_velocity, prosody_features
        from robogesture.data.blending import BlendedGesture, blend, chunk_labels, onset_frame
        from robogesture.data.splits import split_of_text
        from robogesture.data.tagging import TaggingError, place_tags, resolve_tags, schedule
        from robogesture.gestures.generator import GestureError

        cs = self.cfg_synth
        rng = np.random.default_rng([self.seed, CORPUS_KINDS.index(self.kind), int(index)])
        # 1. script
        try:
            if self.kind == "semantic":
                script = self.scripts.semantic(rng, cs["scripts"]["max_gestures"])
            else:  # beat-centric scripts are neutral clauses from the template generator
                script = self._templates.beat(rng)
        except (ValueError, RuntimeError, OSError) as exc:
            raise SampleError("script", str(exc)) from None
        split = split_of_text(script.text, cs["splits"]["ratios"], cs["splits"]["salt"])
        if self.only_splits is not None and split not in self.only_splits:
            raise SampleSkipped(split)
        # 2. tagging
        tags = []
        if self.kind == "semantic":
            try:
                tags = resolve_tags(script, self.lib, rng, cs["scripts"]["max_gestures"])
            except TaggingError as exc:
                raise SampleError("tagging", str(exc)) from None
            if not tags:
                raise SampleError("tagging", f"no gesture trigger in {script.text!r}")
        # 3. speech
        setting, tts_kwargs = self.grid.draw(split, rng)
        tts_seed = int(rng.integers(0, 2**31 - 1))
        try:
            utt = synthesize(script.text, engine=setting.engine, seed=tts_seed, **tts_kwargs)
        except Exception as exc:  # noqa: BLE001 - any engine failure is this sample's failure, never the run's
            raise SampleError("tts", f"{setting.id}: {type(exc).__name__}: {exc}") from None
        if utt.samples.size == 0 or not utt.words or not np.all(np.isfinite(utt.samples)):
            raise SampleError("tts", f"{setting.id}: empty or invalid audio / no word times")
        x = resample(np.asarray(utt.samples, dtype=np.float32), utt.sample_rate, self.sr)
        aug = augment_speech(x, self.sr, rng, cs["augment"])
        lead_in = float(rng.uniform(*cs["blending"]["lead_in_s"]))
        tail = float(rng.uniform(*cs["blending"]["tail_s"]))
        words = [(w, lead_in + s / aug.speed, lead_in + e / aug.speed) for w, s, e in utt.words]
        speech_end = lead_in + aug.audio.size / self.sr
        # 4. gestures
        gestures: list[BlendedGesture] = []
        intervals: list[dict] = []
        notes: list[str] = []
        if tags:
            placed, dropped = place_tags(tags, text_words(script.text), words, cs["blending"]["lead_s"])
            notes += dropped
            insts = []
            for p in placed:
                try:
                    insts.append(self.gen.instance(p.tag.cls, rng))
                except (GestureError, KeyError) as exc:
                    raise SampleError("gesture", str(exc)) from None
            kept, dropped = schedule(placed, [i.duration for i in insts], cs["blending"]["min_gap_s"])
            notes += dropped
            for i in kept:
                p, inst = placed[i], insts[i]
                f0 = onset_frame(p.start, self.fps)
                gestures.append(BlendedGesture(inst, f0))
                intervals.append(
                    {
                        "class": inst.name,
                        "class_id": inst.class_id,
                        "variant": inst.variant,
                        "start": f0 / self.fps,
                        "end": (f0 + len(inst)) / self.fps,
                        "stroke_start": (f0 + inst.stroke_start) / self.fps,
                        "hold_end": (f0 + inst.hold_end) / self.fps,
                        "start_frame": f0,
                        "end_frame": f0 + len(inst),
                        "keyword": p.keyword,
                        "keyword_start": round(p.keyword_start, 4),
                        "keyword_end": round(p.keyword_end, 4),
                        "word_index": p.tag.word_index,
                        "trigger": p.tag.trigger,
                        "params": {k: (round(v, 4) if isinstance(v, float) else v) for k, v in inst.params.items()},
                    }
                )
            if not gestures:
                raise SampleError("gesture", "no gesture could be placed: " + "; ".join(notes))
        end_t = max([speech_end + tail] + [g.end_frame / self.fps + 0.1 for g in gestures])
        n_chunks = int(np.ceil(end_t * self.fps / self.chunk))
        n = n_chunks * self.chunk
        n_samples = n_chunks * int(round(self.chunk / self.fps * self.sr))
        audio = np.zeros(n_samples, dtype=np.float32)
        a0 = int(round(lead_in * self.sr))
        seg = aug.audio[: max(0, n_samples - a0)]
        audio[a0 : a0 + seg.size] = seg
        # 5. beat motion from the clip's own prosody
        feats = prosody_features(audio, self.sr, self.fps, n)
        beat, events = self.beat.synthesize(feats, rng, script.emotion)
        # 6. blending
        try:
            Q, labels, _ = blend(beat, gestures)
        except ValueError as exc:
            raise SampleError("blend", str(exc)) from None
        Q = limit_velocity(self.robot, Q)
        # 7. safety
        res = self.safety(Q)
        max_after = int(cs["safety"]["max_collision_frames_after"])
        if res.collision_frames_after > max_after:
            how = "after the MPC filter" if res.filtered else "(the filter is off: config/synth.yaml safety.use_filter)"
            raise SampleError("safety", f"{res.collision_frames_after} colliding frames {how}")
        Q = res.q
        self._validate(Q)
        meta = {
            "index": int(index),
            "seed": self.seed,
            "kind": self.kind,
            "split": split,
            "text": script.text,
            "emotion": script.emotion,
            "scenario": script.scenario,
            "template": script.template,
            "script_source": script.source,
            "words": [[w, round(s, 4), round(e, 4)] for w, s, e in words],
            "duration": n / self.fps,
            "speech": [round(lead_in, 4), round(speech_end, 4)],
            "voice": {
                "engine": setting.engine,
                "voice": setting.voice,
                "setting": setting.id,
                "prosody": {k: (round(v, 4) if isinstance(v, float) else v) for k, v in tts_kwargs.items()},
                "tts_seed": tts_seed,
                "word_timing": utt.settings.get("word_timing", ""),
            },
            "augment": aug.params,
            "semantic": intervals,
            "chunk_labels": chunk_labels(labels, self.chunk),
            "beat_events": [round(e.frame / self.fps, 3) for e in events],
            "collision_frames_before": res.collision_frames_before,
            "collision_frames_after": res.collision_frames_after,
            "filtered": res.filtered,
            "notes": notes,
        }
        return Sample(self.sample_id(index), audio_to_int16(audio), Q.astype(np.float32), labels.astype(np.int16), meta)

    def _validate(self, Q: np.ndarray) -> None:
        cfg = self.robot
        if not np.all(np.isfinite(Q)):
            raise SampleError("validate", "motion contains NaN/Inf")
        if np.any(Q < cfg.lower - 1e-6) or np.any(Q > cfg.upper + 1e-6):
            raise SampleError("validate", "motion outside the joint limits")
        vel = np.abs(np.diff(Q, axis=0)) * self.fps
        over = vel > cfg.vel_limit * 1.0001
        if over.any():
            j = int(np.argmax(over.any(axis=0)))
            raise SampleError("validate", f"joint {cfg.joint_names[j]} exceeds its velocity limit")
