"""Semantic metrics: the aligner's semantic head and the semantic gesture hit rate of the motion.

Class ids follow the gesture library: 0 = no semantic gesture, 1..N the classes in sorted name
order. ``family_ids[c]`` is the family index of class ``c`` (``GestureLibrary.family_ids()``;
index 0 = none, which only matches itself). Two classes of one family are interchangeable
("semantic-equivalent" credit: e.g. two ways of waving hello).

- :func:`semantic_scores`: top-1 / top-5 accuracy, macro-F1 and the equivalent-credit accuracies of
  a score matrix (N, C) against labels (N,), plus per-class precision / recall / F1.
- :func:`keyword_hits` / :class:`HitRate`: for each tagged keyword of a test utterance, did the
  *motion* perform that class (or an equivalent one) within a window around the keyword, as judged
  by the motion classifier (:mod:`robogesture.evaluation.motion_classifier`) -- never by the
  generator's own semantic head.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from robogesture.evaluation.motion_metrics import MetricError

# Window around a keyword's start in which the motion must show the class (s). Gestures start 0.4 s
# before their keyword (paper) and take 1.5-3 s; the classifier's 2 s windows are placed by their
# centre, so a window centred 0.5 s before to 2.0 s after the keyword overlaps the stroke.
HIT_WINDOW = (-0.5, 2.0)
# Consecutive windows (5 frames apart in the harness: 0.33 s) that must agree on the class.
HIT_MIN_RUN = 3


def _labels(labels, n: int | None = None) -> np.ndarray:
    y = np.asarray(labels)
    if y.ndim != 1 or (n is not None and y.shape[0] != n):
        raise MetricError(f"labels: expected shape ({n if n is not None else 'N'},), got {y.shape}")
    if y.size and not np.issubdtype(y.dtype, np.integer):
        if not np.all(np.isfinite(y)) or not np.all(y == np.round(y)):
            raise MetricError("labels must be integer class ids")
    return y.astype(np.int64)


def _scores(scores) -> np.ndarray:
    S = np.asarray(scores, dtype=np.float64)
    if S.ndim != 2 or S.shape[1] < 1:
        raise MetricError(f"scores: expected (samples, classes), got shape {S.shape}")
    if not np.all(np.isfinite(S)):
        raise MetricError("scores contain NaN or Inf")
    return S


def topk_predictions(scores, k: int) -> np.ndarray:
    """The ``k`` highest-scoring class ids per row (N, k), best first (ties: lower id first)."""
    S = _scores(scores)
    k = min(int(k), S.shape[1])
    if k < 1:
        raise MetricError("top-k: k must be at least 1")
    order = np.argsort(-S, axis=1, kind="stable")
    return order[:, :k]


def topk_accuracy(scores, labels, k: int = 1) -> float:
    """Fraction of rows whose label is among the ``k`` best-scored classes."""
    S = _scores(scores)
    y = _labels(labels, S.shape[0])
    if y.size == 0:
        raise MetricError("top-k: no samples")
    return float(np.mean(np.any(topk_predictions(S, k) == y[:, None], axis=1)))


def confusion_matrix(predictions, labels, num_classes: int) -> np.ndarray:
    """Counts (C, C): rows are the true class, columns the predicted one."""
    p, y = _labels(predictions), _labels(labels)
    if p.shape != y.shape:
        raise MetricError(f"confusion: {p.size} predictions for {y.size} labels")
    for name, a in (("predictions", p), ("labels", y)):
        if a.size and (a.min() < 0 or a.max() >= num_classes):
            raise MetricError(f"{name} outside [0, {num_classes})")
    C = np.zeros((num_classes, num_classes), dtype=np.int64)
    np.add.at(C, (y, p), 1)
    return C


def per_class_prf(confusion: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Precision, recall, F1 and support per class (0 where undefined)."""
    C = np.asarray(confusion, dtype=np.float64)
    tp = np.diag(C)
    pred = C.sum(axis=0)
    support = C.sum(axis=1)
    precision = np.divide(tp, pred, out=np.zeros_like(tp), where=pred > 0)
    recall = np.divide(tp, support, out=np.zeros_like(tp), where=support > 0)
    denom = precision + recall
    f1 = np.divide(2 * precision * recall, denom, out=np.zeros_like(tp), where=denom > 0)
    return precision, recall, f1, support.astype(np.int64)


def macro_f1(predictions, labels, num_classes: int) -> float:
    """Unweighted mean F1 over the classes that occur as a label or as a prediction."""
    C = confusion_matrix(predictions, labels, num_classes)
    _, _, f1, _ = per_class_prf(C)
    present = (C.sum(axis=0) + C.sum(axis=1)) > 0
    if not present.any():
        raise MetricError("macro-F1: no samples")
    return float(f1[present].mean())


def _families(family_ids: Sequence[int] | None, num_classes: int) -> np.ndarray:
    if family_ids is None:
        return np.arange(num_classes)  # every class its own family: equivalent == exact
    fam = np.asarray(family_ids, dtype=np.int64)
    if fam.shape != (num_classes,):
        raise MetricError(f"family_ids: expected {num_classes} entries (one per class id), got {fam.shape}")
    return fam


def equivalent(a, b, family_ids: Sequence[int] | None) -> np.ndarray:
    """Element-wise: class ``a`` and class ``b`` are the same class or of the same family."""
    a, b = np.asarray(a, np.int64), np.asarray(b, np.int64)
    if family_ids is None:
        return a == b
    fam = np.asarray(family_ids, np.int64)
    return (a == b) | (fam[a] == fam[b])


def semantic_scores(
    scores, labels, family_ids: Sequence[int] | None = None, names: Sequence[str] | None = None, k: int = 5
) -> dict:
    """top1, top5, f1 (macro), top1_equiv, top5_equiv and per-class figures of a classifier.

    ``scores`` (N, C) are logits or probabilities over class ids 0..C-1; ``labels`` (N,).
    """
    S = _scores(scores)
    N, Cn = S.shape
    y = _labels(labels, N)
    if N == 0:
        raise MetricError("semantic scores: no samples")
    if y.min() < 0 or y.max() >= Cn:
        raise MetricError(f"labels outside [0, {Cn})")
    fam = _families(family_ids, Cn)
    top = topk_predictions(S, k)
    pred = top[:, 0]
    eq_top = equivalent(top, y[:, None], fam)
    C = confusion_matrix(pred, y, Cn)
    precision, recall, f1, support = per_class_prf(C)
    names = list(names) if names is not None else [str(c) for c in range(Cn)]
    if len(names) != Cn:
        raise MetricError(f"names: expected {Cn}, got {len(names)}")
    present = (C.sum(axis=0) + C.sum(axis=1)) > 0
    classes = {
        names[c]: {
            "support": int(support[c]),
            "precision": float(precision[c]),
            "recall": float(recall[c]),
            "f1": float(f1[c]),
        }
        for c in range(Cn)
        if present[c]
    }
    return {
        "top1": float(np.mean(pred == y)),
        "top5": float(np.mean(np.any(top == y[:, None], axis=1))),
        "f1": float(f1[present].mean()),
        "top1_equiv": float(np.mean(eq_top[:, 0])),
        "top5_equiv": float(np.mean(np.any(eq_top, axis=1))),
        "classes": classes,
        "samples": int(N),
        "k": int(min(k, Cn)),
    }


# -------------------------------------------------------------------------------------- hit rate
@dataclass(frozen=True)
class KeywordTag:
    """A tagged keyword of a test utterance: the class it calls for and the keyword's start (s)."""

    class_id: int
    time: float


def _longest_run(mask: np.ndarray) -> int:
    best = run = 0
    for m in mask:
        run = run + 1 if m else 0
        best = max(best, run)
    return best


def keyword_hits(
    tags: Sequence[KeywordTag],
    window_times,
    window_classes,
    family_ids: Sequence[int] | None = None,
    window: tuple[float, float] = HIT_WINDOW,
    min_run: int = HIT_MIN_RUN,
) -> np.ndarray:
    """Per tag: do at least ``min_run`` consecutive classifier windows centred in
    [time + window[0], time + window[1]] show the tag's class (or, with ``family_ids``, a class of
    its family)? Class 0 (none) never counts.

    ``window_times`` (M,) are the centres (s) of the motion classifier's windows over the clip, in
    order, and ``window_classes`` (M,) their predicted class ids. Requiring a run of agreeing windows
    keeps a judge that flickers between classes from scoring hits by chance.
    """
    t = np.asarray(window_times, dtype=np.float64).reshape(-1)
    c = _labels(window_classes, t.size)
    if not np.all(np.isfinite(t)):
        raise MetricError("window times contain NaN or Inf")
    lo, hi = window
    if not hi >= lo:
        raise MetricError(f"hit window {window} is empty")
    if min_run < 1:
        raise MetricError("min_run must be at least 1")
    out = np.zeros(len(tags), dtype=bool)
    for i, tag in enumerate(tags):
        if tag.class_id <= 0:
            raise MetricError(f"tag {i}: class id {tag.class_id} is not a semantic class")
        if not math.isfinite(tag.time):
            raise MetricError(f"tag {i}: keyword time is not finite")
        inside = (t >= tag.time + lo) & (t <= tag.time + hi)
        cand = c[inside]
        if family_ids is None:
            match = cand == tag.class_id
        else:
            match = equivalent(cand, np.full_like(cand, tag.class_id), family_ids)
        out[i] = _longest_run(match & (cand > 0)) >= min_run
    return out


@dataclass
class HitRate:
    """Accumulates keyword hits over clips (exact class and family-equivalent credit)."""

    family_ids: Sequence[int] | None = None
    window: tuple[float, float] = HIT_WINDOW
    min_run: int = HIT_MIN_RUN
    hits: int = 0
    hits_exact: int = 0
    total: int = 0
    per_class: dict[int, list[int]] = field(default_factory=dict)  # class id -> [hits (equiv), total]

    def add(self, tags: Sequence[KeywordTag], window_times, window_classes) -> np.ndarray:
        equiv = keyword_hits(tags, window_times, window_classes, self.family_ids, self.window, self.min_run)
        exact = keyword_hits(tags, window_times, window_classes, None, self.window, self.min_run)
        self.hits += int(equiv.sum())
        self.hits_exact += int(exact.sum())
        self.total += len(tags)
        for tag, h in zip(tags, equiv):
            rec = self.per_class.setdefault(int(tag.class_id), [0, 0])
            rec[0] += int(h)
            rec[1] += 1
        return equiv

    @property
    def rate(self) -> float:
        """Fraction of keywords hit with equivalent credit (NaN with no keywords)."""
        return self.hits / self.total if self.total else math.nan

    def summary(self, names: Sequence[str] | None = None) -> dict:
        def name(c: int) -> str:
            return names[c] if names is not None and 0 <= c < len(names) else str(c)

        return {
            "rate": self.rate,
            "rate_exact": self.hits_exact / self.total if self.total else math.nan,
            "hits": self.hits,
            "hits_exact": self.hits_exact,
            "keywords": self.total,
            "window_s": list(self.window),
            "min_run": self.min_run,
            "per_class": {name(c): {"hits": h, "keywords": n} for c, (h, n) in sorted(self.per_class.items())},
        }
