"""Where does the semantic head's information live? The probes behind docs/MODELS.md's "Status of the semantic head".

    python scripts/diagnostics/semantic_probes.py test-split ALIGNER_DIR TOKENIZER_YAML
        per-chunk top-1 / top-5 of an exported aligner's head on the test split (streaming
        AlignerStage, the eval harness's definition), beside always answering "none"
    python scripts/diagnostics/semantic_probes.py deep ALIGNER_DIR TOKENIZER_YAML
        an MLP on the aligner's pooled deep features (6000 training windows) scored on the val split
    python scripts/diagnostics/semantic_probes.py codes TOKENIZER_YAML [CODEBOOKS]
        an MLP on histograms of the first CODEBOOKS (default 3) codebooks over the window and the
        current chunk, scored on the val split after 250 ... 5000 batch-32 steps
    python scripts/diagnostics/semantic_probes.py oracle [SPLIT]
        the headroom of a causal head (no model, no audio): per-chunk top-1 of a listener who knows
        the transcript and maps each trigger phrase to the class it had most often in the training
        split, counting a labelled chunk as knowable when its keyword has started (or ended) by the
        chunk's end, or ended by the chunk's end + 0.25 / 0.5 / 1.0 s of lookahead
    python scripts/diagnostics/semantic_probes.py asr [UTTERANCES]
        could a speech recogniser be the semantic front end? whisper-base (faster-whisper, int8, 1
        thread, greedy) transcribes each chunk's causal 3 s window of the first UTTERANCES (default
        40) test utterances; prints how often the labelled chunk's trigger phrase is in the
        transcript (chunks whose keyword has started by the chunk's end) and the time per window

Data: the semantic corpus and code caches under $ROBOGESTURE_DATA (default ~/.cache/robogesture),
as scripts/train_models.sh makes them; the codes come from the cache (built when missing).
Run after `. scripts/env.sh`. Diagnostics only: nothing in the package imports this.
"""

from __future__ import annotations

import sys

import numpy as np
import torch

from robogesture import paths
from robogesture.audio.tokenizer import load_config
from robogesture.data.corpus import Corpus
from robogesture.data.corpus_checks import joint_order
from robogesture.data.target_cache import load_targets
from robogesture.data.training_options import beat_settings, training_options
from robogesture.data.windows import WindowSource
from robogesture.models.config import load_model_config
from robogesture.robot import RobotConfig

ROOT = paths.project_root()
DATA = paths.data_dir()
torch.set_num_threads(2)


def corpus_and_targets(tok_yaml: str):
    beat = beat_settings(training_options({}))
    corpus = Corpus(DATA / "corpus/semantic")
    targets, _, status = load_targets(corpus, load_config(tok_yaml), DATA / "cache", beat, False)
    return corpus, targets, status


def windows(tok_yaml: str):
    corpus, targets, _ = corpus_and_targets(tok_yaml)
    cfg = load_model_config(ROOT / "config/model.yaml", root=ROOT, tokenizer_config=tok_yaml).aligner
    order = joint_order(corpus, RobotConfig.load().joint_names, "semantic")
    common = dict(cfg=cfg, joint_order=order, batch_size=64, seed=0, source_index=0, source_names=("semantic",))
    return (
        WindowSource("semantic", corpus, targets, "train", **common),
        WindowSource("semantic", corpus, targets, "val", fixed_order=True, **common),
    )


def mlp_probe(Xtr, Ytr, Xva, Yva, steps=(250, 500, 1000, 2000, 3000, 5000), batch=32) -> None:
    mu, sd = Xtr.mean(0), Xtr.std(0) + 1e-3
    Xtr, Xva = (Xtr - mu) / sd, (Xva - mu) / sd
    torch.manual_seed(0)
    m = torch.nn.Sequential(
        torch.nn.Dropout(0.2),
        torch.nn.Linear(Xtr.shape[1], 512),
        torch.nn.GELU(),
        torch.nn.Dropout(0.3),
        torch.nn.Linear(512, int(max(Ytr.max(), Yva.max())) + 1),
    )
    opt = torch.optim.AdamW(m.parameters(), 1e-3, weight_decay=0.05)
    step = 0
    while step < max(steps):
        perm = torch.randperm(len(Xtr))
        for i in range(0, len(perm) - batch + 1, batch):
            m.train()
            b = perm[i : i + batch]
            loss = torch.nn.functional.cross_entropy(m(Xtr[b]), Ytr[b])
            opt.zero_grad()
            loss.backward()
            opt.step()
            step += 1
            if step in steps:
                m.eval()
                with torch.no_grad():
                    p = m(Xva)
                top1 = (p.argmax(1) == Yva).float().mean().item()
                top5 = (p.topk(5, 1).indices == Yva[:, None]).any(1).float().mean().item()
                print(
                    f"step {step}: val top-1 {top1:.3f}, top-5 {top5:.3f} (none {(Yva == 0).float().mean().item():.3f})"
                )
            if step >= max(steps):
                break


def test_split(aligner_dir: str, tok_yaml: str) -> None:
    from robogesture.models.inference import AlignerStage

    corpus, targets, _ = corpus_and_targets(tok_yaml)
    pos = {u: i for i, u in enumerate(targets.ids)}
    stage = AlignerStage.from_dir(aligner_dir, num_threads=2)
    hit1 = hit5 = n = none = 0
    for e in corpus.split("test"):
        stage.reset()
        for f, y in zip(stage.push(targets.utterance_codes(pos[e["id"]])) + stage.flush(), e["chunk_labels"]):
            ids = list(np.asarray(f.topk_ids))
            hit1, hit5, n, none = hit1 + int(ids[0] == y), hit5 + int(y in ids[:5]), n + 1, none + int(y == 0)
    print(
        f"test split: {n} chunks of {len(corpus.split('test'))} utterances; top-1 {hit1 / n:.4f}, "
        f"top-5 {hit5 / n:.4f}; always 'none' {none / n:.4f}"
    )


def deep(aligner_dir: str, tok_yaml: str) -> None:
    from robogesture.models.checkpoint import load_aligner

    tr, va = windows(tok_yaml)
    al = load_aligner(aligner_dir).eval()

    def feats(src, n):
        rows = np.random.default_rng(0).permutation(src.num_windows)[:n]
        X, Y = [], []
        with torch.no_grad():
            for i in range(0, len(rows), 64):
                b = src.batch(rows[i : i + 64])
                d = al(b.codes, b.code_pad).deep
                X.append(torch.cat([d.mean(1), d.amax(1), d[:, -al.cfg.chunk_frames :].mean(1)], 1))
                Y.append(b.label)
        return torch.cat(X), torch.cat(Y)

    mlp_probe(*feats(tr, 6000), *feats(va, 1840), steps=(1000, 3000, 7500))


def codes(tok_yaml: str, S: int = 3) -> None:
    tr, va = windows(tok_yaml)
    V, n_cur = tr.cfg.codebook_size, int(round(tr.cfg.chunk_frames / tr.cfg.fps * tr.cfg.frame_rate))

    def feats(src, n):
        rows = np.random.default_rng(0).permutation(src.num_windows)[:n]
        a = src.arrays(rows)
        X = np.zeros((len(rows), 2 * S * V), np.float32)
        for j in range(len(rows)):
            real = ~a["code_pad"][j]
            for s in range(S):
                v = a["codes"][j, real, s]
                X[j, s * V : (s + 1) * V] = np.bincount(v, minlength=V) / max(1, len(v))
                cur = a["codes"][j, -n_cur:, s]
                X[j, (S + s) * V : (S + s + 1) * V] = np.bincount(cur, minlength=V) / n_cur
        return torch.tensor(X), torch.tensor(a["label"])

    mlp_probe(*feats(tr, 20000), *feats(va, 1840))


def oracle(split: str = "test") -> None:
    from collections import Counter, defaultdict

    corpus = Corpus(DATA / "corpus/semantic")
    by_trigger: dict[str, Counter] = defaultdict(Counter)
    for e in corpus.split("train"):
        for g in e["semantic"]:
            by_trigger[g["trigger"].lower()][g["class_id"]] += 1
    ambiguous = sum(len(c) > 1 for c in by_trigger.values())
    rules = {"keyword started": lambda g, end: g["keyword_start"] < end}
    rules.update(
        {
            f"keyword ended + {la:g} s": (lambda lag: lambda g, end: g["keyword_end"] <= end + lag)(la)
            for la in (0.0, 0.25, 0.5, 1.0)
        }
    )
    hits, n, none, unseen = Counter(), 0, 0, 0
    T, chunk_s = corpus.chunk, corpus.chunk / corpus.fps
    for e in corpus.split(split):
        for k, y in enumerate(e["chunk_labels"]):
            n += 1
            if y == 0:
                none += 1
                hits.update(list(rules))  # nothing spoken that maps to a class: "none" is right
                continue
            g = next(
                g
                for g in e["semantic"]
                if g["class_id"] == y and g["start_frame"] < (k + 1) * T and g["end_frame"] > k * T
            )
            seen = by_trigger.get(g["trigger"].lower())
            if not seen or seen.most_common(1)[0][0] != y:
                unseen += 1
                continue
            hits.update(name for name, rule in rules.items() if rule(g, (k + 1) * chunk_s))
    print(
        f"{split} split: {n} chunks, always 'none' {none / n:.4f}; {len(by_trigger)} trigger phrases in "
        f"train ({ambiguous} map to more than one class); {unseen} labelled chunks whose trigger is not "
        "learnable from train"
    )
    for name in rules:
        print(f"  transcript oracle, {name} by the chunk's end: top-1 {hits[name] / n:.4f}")


def asr(utterances: int = 40) -> None:
    import re
    import time

    from faster_whisper import WhisperModel

    from robogesture.dialogue.asr import whisper_base_dir

    corpus = Corpus(DATA / "corpus/semantic")
    model = WhisperModel(str(whisper_base_dir()), device="cpu", compute_type="int8", cpu_threads=1)
    sr, chunk_s = corpus.sample_rate, corpus.chunk / corpus.fps
    window = int(round(3 * chunk_s * sr))  # the aligner's window: the chunk + 2 chunks of history

    def words(text):
        return " " + re.sub(r"[^a-z' ]", " ", text.lower()) + " "

    hit = miss = 0
    seconds = []
    for e in corpus.split("test")[:utterances]:
        audio = corpus.audio(e).astype(np.float32)
        for k, y in enumerate(e["chunk_labels"]):
            t0 = time.perf_counter()
            end = int(round((k + 1) * chunk_s * sr))
            segments, _ = model.transcribe(
                audio[max(0, end - window) : end],
                language="en",
                beam_size=1,
                without_timestamps=True,
                condition_on_previous_text=False,
            )
            text = words(" ".join(s.text for s in segments))
            seconds.append(time.perf_counter() - t0)
            g = (
                next((g for g in e["semantic"] if g["class_id"] == y and g["keyword_start"] < (k + 1) * chunk_s), None)
                if y
                else None
            )
            if g is not None:
                found = " " + " ".join(g["trigger"].lower().split()) + " " in text
                hit, miss = hit + found, miss + (not found)
    print(
        f"{utterances} test utterances: trigger phrase in the window's transcript for {hit} of {hit + miss} "
        f"labelled chunks ({hit / max(1, hit + miss):.3f}); per 3 s window median "
        f"{1000 * np.median(seconds):.0f} ms, p90 {1000 * np.percentile(seconds, 90):.0f} ms"
    )


if __name__ == "__main__":
    from robogesture.cli import log_to_stderr

    log_to_stderr()  # the library's [data] cache messages, as under the robogesture CLI
    cmd, *args = sys.argv[1:] or ["-h"]
    if cmd == "test-split" and len(args) == 2:
        test_split(*args)
    elif cmd == "deep" and len(args) == 2:
        deep(*args)
    elif cmd == "codes" and len(args) in (1, 2):
        codes(args[0], *(int(a) for a in args[1:]))
    elif cmd == "oracle" and len(args) <= 1:
        oracle(*args)
    elif cmd == "asr" and len(args) <= 1:
        asr(*(int(a) for a in args))
    else:
        print(__doc__)
        sys.exit(2)
