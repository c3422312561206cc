"""Motion metrics of the paper (supplementary "Details on Evaluation Metrics"), in the robot's 41-D space.

- FGD: Frechet distance between the latent features of real and generated clips
  (:func:`frechet_distance` on :func:`feature_statistics`; the features come from the project's
  temporal motion autoencoder, :mod:`robogesture.evaluation.motion_encoder`).
- BC: beat consistency between motion beats (velocity minima, :func:`motion_beats`) and audio onsets
  (:func:`robogesture.audio.onset.onset_times`). The headline is the paper's form
  (:func:`beat_consistency`: every motion beat scored against its nearest onset, sigma 0.1 s);
  EMAGE's variant (:func:`beat_consistency_emage`: every onset against its nearest motion beat,
  sigma 0.3 s) is reported beside it.
- DIV: mean over clip pairs of the mean absolute difference over T x D (:func:`diversity`).
- MSE: mean squared error against paired reference motion (:func:`mse`).
- Col: :func:`collision_rate` pools :func:`robogesture.safety.metrics.collision_frames` (the one Col
  implementation) over clips.

Inputs are validated: wrong shapes and NaN/Inf raise :class:`MetricError` with a clear message rather
than producing a number.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

BC_SIGMA = 0.1  # s, paper
BC_SIGMA_EMAGE = 0.3  # s, EMAGE's audio-to-motion variant
BEAT_ORDER = 7  # frames each side a velocity minimum must undercut (EMAGE: argrelextrema order=7)
# A velocity minimum is a beat only where the 41-D joint speed is at least this (rad/s). Minima of a
# numerically still body (a held pose, a frozen output, float jitter of ~1e-4 rad per frame, i.e.
# ~3e-3 rad/s) are not beats; any real deceleration of the arms or hands stays well above it (idle
# sway and breathing alone move the 41-D vector at a few 1e-2 rad/s). EMAGE drops minima in the same
# way ("vel_mask": normalized speed above a threshold).
BEAT_MIN_SPEED = 0.01
# "Strictly lower" means lower by more than this (rad/s): on a constant-speed stretch, rounding noise
# (float32 motion: ~1e-6 rad/s) would otherwise make strict minima out of equal values.
BEAT_MARGIN = 1e-4


class MetricError(ValueError):
    """Input a metric cannot score (wrong shape, NaN/Inf, too few samples)."""


# ----------------------------------------------------------------------------------------- helpers
def _finite(name: str, a: np.ndarray) -> np.ndarray:
    if not np.all(np.isfinite(a)):
        raise MetricError(f"{name} contains NaN or Inf")
    return a


def as_motion(Q, name: str = "motion", dim: int | None = None) -> np.ndarray:
    """``Q`` as a finite float64 (T, D) array (D checked against ``dim`` when given)."""
    Q = np.asarray(Q, dtype=np.float64)
    if Q.ndim != 2:
        raise MetricError(f"{name}: expected a (frames, joints) array, got shape {Q.shape}")
    if dim is not None and Q.shape[1] != dim:
        raise MetricError(f"{name}: expected {dim} joints, got {Q.shape[1]}")
    return _finite(name, Q)


def fix_length(Q: np.ndarray, length: int, pad: str = "zero") -> np.ndarray:
    """Truncate ``Q`` (T, D) to ``length`` frames or pad it: ``"zero"`` (the paper's DIV) or ``"edge"``."""
    if length <= 0:
        raise MetricError(f"fix_length: length must be positive, got {length}")
    Q = np.asarray(Q)
    if len(Q) >= length:
        return Q[:length]
    if pad == "zero":
        fill = np.zeros((length - len(Q), Q.shape[1]), dtype=Q.dtype)
    elif pad == "edge":
        if len(Q) == 0:
            raise MetricError("fix_length: cannot edge-pad an empty clip")
        fill = np.repeat(Q[-1:], length - len(Q), axis=0)
    else:
        raise MetricError(f"fix_length: unknown pad mode {pad!r}")
    return np.concatenate([Q, fill], axis=0)


def sliding_windows(Q: np.ndarray, length: int, stride: int) -> np.ndarray:
    """All full windows ``Q[s : s + length]`` for s = 0, stride, ...; shape (n, length, D) (n may be 0)."""
    if length <= 0 or stride <= 0:
        raise MetricError(f"sliding_windows: length and stride must be positive (got {length}, {stride})")
    Q = np.asarray(Q)
    starts = range(0, len(Q) - length + 1, stride)
    if len(starts) == 0:
        return np.zeros((0, length, Q.shape[1]), dtype=Q.dtype)
    return np.stack([Q[s : s + length] for s in starts])


# --------------------------------------------------------------------------------------------- FGD
def feature_statistics(features) -> tuple[np.ndarray, np.ndarray]:
    """Mean (F,) and covariance (F, F) of a feature set (N, F), N >= 2."""
    X = np.asarray(features, dtype=np.float64)
    if X.ndim != 2:
        raise MetricError(f"features: expected (samples, dims), got shape {X.shape}")
    if X.shape[0] < 2:
        raise MetricError(f"features: need at least 2 samples for a covariance, got {X.shape[0]}")
    _finite("features", X)
    return X.mean(axis=0), np.cov(X, rowvar=False).reshape(X.shape[1], X.shape[1])


def frechet_distance(mu1, sigma1, mu2, sigma2, eps: float = 1e-6) -> float:
    """Frechet distance ||mu1 - mu2||^2 + Tr(S1 + S2 - 2 sqrtm(S1 S2)) between two Gaussians.

    The real part of the matrix square root is used (rounding gives it a tiny imaginary part); when
    the product is singular enough that ``sqrtm`` is not finite, ``eps * I`` is added to both
    covariances. The result is clamped at 0 (it is a distance; negatives are rounding).
    """
    from scipy import linalg

    mu1, mu2 = np.atleast_1d(np.asarray(mu1, np.float64)), np.atleast_1d(np.asarray(mu2, np.float64))
    s1, s2 = np.atleast_2d(np.asarray(sigma1, np.float64)), np.atleast_2d(np.asarray(sigma2, np.float64))
    F = mu1.shape[0]
    if mu2.shape != (F,) or s1.shape != (F, F) or s2.shape != (F, F):
        raise MetricError(
            f"frechet_distance: shapes do not match: mu {mu1.shape}/{mu2.shape}, sigma {s1.shape}/{s2.shape}"
        )
    for name, a in (("mu1", mu1), ("mu2", mu2), ("sigma1", s1), ("sigma2", s2)):
        _finite(name, a)
    diff = mu1 - mu2
    covmean = linalg.sqrtm(s1 @ s2)
    if not np.all(np.isfinite(covmean)):
        offset = np.eye(F) * eps
        covmean = linalg.sqrtm((s1 + offset) @ (s2 + offset))
        if not np.all(np.isfinite(covmean)):
            raise MetricError("frechet_distance: sqrtm is not finite even with eps * I added")
    covmean = np.real(covmean)
    fd = float(diff @ diff + np.trace(s1) + np.trace(s2) - 2.0 * np.trace(covmean))
    return max(fd, 0.0)


def fgd(real_features, generated_features) -> float:
    """FGD between two feature sets (N, F) and (M, F) (features of the FGD motion encoder)."""
    mu_r, s_r = feature_statistics(real_features)
    mu_g, s_g = feature_statistics(generated_features)
    return frechet_distance(mu_r, s_r, mu_g, s_g)


# ---------------------------------------------------------------------------------------------- BC
def velocity_norm(Q, fps: float) -> np.ndarray:
    """Frame-wise joint speed ||dq/dt|| (rad/s) of ``Q`` (T, D): central differences, one-sided at the ends."""
    Q = as_motion(Q)
    if fps <= 0:
        raise MetricError(f"velocity_norm: invalid fps {fps}")
    if len(Q) < 2:
        return np.zeros(len(Q))
    return np.linalg.norm(np.gradient(Q, axis=0), axis=1) * fps


def motion_beat_frames(Q, fps: float, order: int = BEAT_ORDER, min_speed: float = BEAT_MIN_SPEED) -> np.ndarray:
    """Frames of the motion beats: local minima of the speed (``argrelextrema``, ``order`` frames each
    side, "less" by more than ``BEAT_MARGIN``) where the speed is at least ``min_speed`` rad/s."""
    from scipy.signal import argrelextrema

    v = velocity_norm(Q, fps)
    if len(v) < 3:
        return np.zeros(0, dtype=np.int64)
    idx = argrelextrema(v, lambda a, b: a < b - BEAT_MARGIN, order=order)[0]
    return idx[v[idx] >= min_speed].astype(np.int64)


def motion_beats(Q, fps: float, order: int = BEAT_ORDER, min_speed: float = BEAT_MIN_SPEED) -> np.ndarray:
    """Motion beat times in seconds (frame / fps), see :func:`motion_beat_frames`."""
    return motion_beat_frames(Q, fps, order, min_speed) / float(fps)


def _times(name: str, t) -> np.ndarray:
    t = np.asarray(t, dtype=np.float64).reshape(-1)
    return _finite(name, t)


def _nearest_gaussian(src: np.ndarray, dst: np.ndarray, sigma: float) -> np.ndarray:
    """exp(-min_j |src_i - dst_j|^2 / (2 sigma^2)) per element of ``src`` (dst non-empty)."""
    d = np.abs(src[:, None] - dst[None, :]).min(axis=1)
    return np.exp(-(d**2) / (2.0 * sigma**2))


def bc_terms(motion_beat_times, audio_beat_times, sigma: float = BC_SIGMA) -> np.ndarray:
    """One term per motion beat: exp(-min_a |b_m - b_a|^2 / (2 sigma^2)); empty when either set is."""
    m, a = _times("motion beats", motion_beat_times), _times("audio beats", audio_beat_times)
    if sigma <= 0:
        raise MetricError(f"BC: sigma must be positive, got {sigma}")
    if m.size == 0 or a.size == 0:
        return np.zeros(0)
    return _nearest_gaussian(m, a, sigma)


def beat_consistency(motion_beat_times, audio_beat_times, sigma: float = BC_SIGMA) -> float:
    """The paper's BC: mean over motion beats of the Gaussian of the distance to the nearest onset.

    NaN when it is undefined (no motion beats or no audio onsets); corpus-level scores pool the
    terms with :class:`BeatConsistency` instead of averaging per-clip scores.
    """
    t = bc_terms(motion_beat_times, audio_beat_times, sigma)
    return float(t.mean()) if t.size else math.nan


def bc_terms_emage(motion_beat_times, audio_beat_times, sigma: float = BC_SIGMA_EMAGE) -> np.ndarray:
    """EMAGE's direction: one term per audio onset, scored against its nearest motion beat.

    With onsets but no motion beat every onset scores 0 (the motion missed them all); with no
    onsets there is nothing to score.
    """
    m, a = _times("motion beats", motion_beat_times), _times("audio beats", audio_beat_times)
    if sigma <= 0:
        raise MetricError(f"BC: sigma must be positive, got {sigma}")
    if a.size == 0:
        return np.zeros(0)
    if m.size == 0:
        return np.zeros(a.size)
    return _nearest_gaussian(a, m, sigma)


def beat_consistency_emage(motion_beat_times, audio_beat_times, sigma: float = BC_SIGMA_EMAGE) -> float:
    """EMAGE's BC (audio onset -> nearest motion beat); NaN when there are no onsets."""
    t = bc_terms_emage(motion_beat_times, audio_beat_times, sigma)
    return float(t.mean()) if t.size else math.nan


@dataclass
class BeatConsistency:
    """Corpus-level BC: the terms of every clip pooled (each beat counts once, whatever its clip).

    ``add(motion, onsets)`` detects the clip's motion beats and accumulates both forms.
    """

    fps: float
    sigma: float = BC_SIGMA
    sigma_emage: float = BC_SIGMA_EMAGE
    order: int = BEAT_ORDER
    min_speed: float = BEAT_MIN_SPEED

    def __post_init__(self) -> None:
        self._paper: list[np.ndarray] = []
        self._emage: list[np.ndarray] = []
        self.clips = 0
        self.clips_without_onsets = 0
        self.clips_without_beats = 0

    def add(self, Q, onset_times) -> None:
        beats = motion_beats(Q, self.fps, self.order, self.min_speed)
        onsets = _times("audio beats", onset_times)
        self.clips += 1
        self.clips_without_onsets += int(onsets.size == 0)
        self.clips_without_beats += int(beats.size == 0)
        self._paper.append(bc_terms(beats, onsets, self.sigma))
        self._emage.append(bc_terms_emage(beats, onsets, self.sigma_emage))

    @staticmethod
    def _mean(parts: list[np.ndarray]) -> tuple[float, int]:
        n = int(sum(p.size for p in parts))
        return (float(np.concatenate(parts).mean()) if n else math.nan), n

    @property
    def score(self) -> float:
        """Paper form (NaN when no clip had both beats and onsets)."""
        return self._mean(self._paper)[0]

    @property
    def score_emage(self) -> float:
        return self._mean(self._emage)[0]

    def summary(self) -> dict:
        bc, n = self._mean(self._paper)
        bce, ne = self._mean(self._emage)
        return {
            "bc": bc,
            "motion_beats": n,
            "bc_emage": bce,
            "audio_onsets": ne,
            "clips": self.clips,
            "clips_without_onsets": self.clips_without_onsets,
            "clips_without_beats": self.clips_without_beats,
            "sigma": self.sigma,
            "sigma_emage": self.sigma_emage,
            "order": self.order,
            "min_speed": self.min_speed,
        }


# --------------------------------------------------------------------------------------------- DIV
def diversity(
    clips: Sequence[np.ndarray], length: int | None = None, num_samples: int | None = None, seed: int = 0
) -> float:
    """DIV: mean over all pairs of clips of the mean absolute difference over the T x D matrix.

    Clips are aligned to ``length`` frames (shorter ones zero-padded, longer ones truncated, as in the
    paper; default: the shortest clip's length, so nothing is padded). ``num_samples`` draws that
    many clips without replacement with ``seed`` (default: all).
    """
    arrays = [as_motion(c, f"clip {i}") for i, c in enumerate(clips)]
    if len(arrays) < 2:
        raise MetricError(f"diversity: need at least 2 clips, got {len(arrays)}")
    if len({a.shape[1] for a in arrays}) != 1:
        raise MetricError("diversity: clips have different numbers of joints")
    if num_samples is not None and num_samples < len(arrays):
        if num_samples < 2:
            raise MetricError("diversity: num_samples must be at least 2")
        pick = np.random.default_rng(seed).choice(len(arrays), size=num_samples, replace=False)
        arrays = [arrays[i] for i in sorted(pick)]
    length = min(len(a) for a in arrays) if length is None else int(length)
    X = np.stack([fix_length(a, length, "zero") for a in arrays])
    total, pairs = 0.0, 0
    for i in range(len(X) - 1):
        total += float(np.abs(X[i + 1 :] - X[i]).mean(axis=(1, 2)).sum())
        pairs += len(X) - 1 - i
    return total / pairs


# --------------------------------------------------------------------------------------------- MSE
def mse(generated, reference) -> float:
    """Mean squared error over T x D of one clip pair, or pooled over a list of pairs.

    Each pair is cut to its common length (generation may end a chunk later than the reference);
    the joint counts must agree.
    """
    if isinstance(generated, np.ndarray) and generated.ndim == 2:
        generated, reference = [generated], [reference]
    if len(generated) != len(reference):
        raise MetricError(f"mse: {len(generated)} generated clips but {len(reference)} references")
    sq, count = 0.0, 0
    for i, (g, r) in enumerate(zip(generated, reference)):
        g, r = as_motion(g, f"generated {i}"), as_motion(r, f"reference {i}")
        if g.shape[1] != r.shape[1]:
            raise MetricError(f"mse: pair {i} has {g.shape[1]} vs {r.shape[1]} joints")
        n = min(len(g), len(r))
        if n == 0:
            continue
        sq += float(np.square(g[:n] - r[:n]).sum())
        count += n * g.shape[1]
    if count == 0:
        raise MetricError("mse: no overlapping frames")
    return sq / count


# --------------------------------------------------------------------------------------------- Col
def collision_rate(clips: Sequence[np.ndarray], model=None, threshold: float | None = None) -> tuple[float, int, int]:
    """Col over a set of clips: (colliding frames / all frames, colliding frames, frames).

    Frames are pooled over clips; each frame is judged by
    :func:`robogesture.safety.metrics.collision_frames` (the filter's pair set, -0.01 m).
    """
    from robogesture.safety.metrics import collision_frames

    hits, total = 0, 0
    for Q in clips:
        mask = collision_frames(Q, model, threshold)
        hits += int(mask.sum())
        total += int(mask.size)
    if total == 0:
        raise MetricError("collision_rate: no frames to check")
    return hits / total, hits, total
