"""Residual k-means: the quantiser training of the project's tokenizers.

Stage 1 clusters the frames, every later stage the residual of the stages before it (k-means++
seeding on a subsample, Lloyd iterations on all frames, empty clusters re-seeded on the worst-fit
frames). :func:`codebook_use` measures how a trained codebook is used on held-out frames.
"""

from __future__ import annotations

import logging

import numpy as np

log = logging.getLogger(__name__)


def assign(x: np.ndarray, centers: np.ndarray, block: int = 32768) -> tuple[np.ndarray, np.ndarray]:
    """Nearest center and squared distance of each row (BLAS, in blocks of rows)."""
    c2 = np.sum(centers.astype(np.float64) ** 2, axis=1).astype(np.float32)
    labels = np.empty(x.shape[0], np.int64)
    dist = np.empty(x.shape[0], np.float32)
    for b in range(0, x.shape[0], block):
        xb = x[b : b + block]
        d = c2[None, :] - 2.0 * (xb @ centers.T)
        lab = np.argmin(d, axis=1)
        labels[b : b + block] = lab
        dist[b : b + block] = np.maximum(d[np.arange(len(xb)), lab] + np.sum(xb * xb, axis=1), 0.0)
    return labels, dist


def _kmeans_pp(x: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    centers = np.empty((k, x.shape[1]), np.float32)
    centers[0] = x[rng.integers(len(x))]
    d2 = np.sum((x - centers[0]) ** 2, axis=1).astype(np.float64)
    for i in range(1, k):
        total = d2.sum()
        idx = int(rng.choice(len(x), p=d2 / total)) if total > 0 else int(rng.integers(len(x)))
        centers[i] = x[idx]
        d2 = np.minimum(d2, np.sum((x - centers[i]) ** 2, axis=1))
    return centers


def kmeans(x: np.ndarray, k: int, iters: int, rng: np.random.Generator, init_sample: int = 20000) -> np.ndarray:
    """Lloyd's k-means with k-means++ seeding; returns ``(k, dim)`` float32 centers."""
    sub = x[rng.choice(len(x), size=min(init_sample, len(x)), replace=False)]
    centers = _kmeans_pp(sub, k, rng)
    for _ in range(iters):
        labels, dist = assign(x, centers)
        counts = np.bincount(labels, minlength=k)
        sums = np.stack([np.bincount(labels, weights=x[:, j], minlength=k) for j in range(x.shape[1])], axis=1)
        alive = counts > 0
        centers[alive] = (sums[alive] / counts[alive, None]).astype(np.float32)
        dead = np.nonzero(~alive)[0]
        if dead.size:  # re-seed empty clusters on the frames that fit worst
            worst = np.argsort(dist)[-dead.size :]
            centers[dead] = x[worst]
    return centers


def residual_kmeans(x: np.ndarray, stages: int, k: int, iters: int, rng: np.random.Generator) -> np.ndarray:
    """``(stages, k, dim)`` codebooks: each stage's k-means over the residual the stages before leave."""
    from tqdm import tqdm

    residual = x.astype(np.float32, copy=True)
    books = []
    for s in tqdm(range(stages), desc="residual k-means", unit="stage"):
        cb = kmeans(residual, k, iters, rng)
        labels, _ = assign(residual, cb)
        residual -= cb[labels]
        books.append(cb)
        log.info(f"stage {s + 1}: residual MSE {float(np.mean(residual**2)):.4f}")
    return np.stack(books)


def codebook_use(codes: np.ndarray, codebook_size: int) -> tuple[list[float], list[float]]:
    """Per stage (column of ``codes``): the fraction of entries used and the perplexity of their use."""
    usage, perplexity = [], []
    for s in range(codes.shape[1]):
        counts = np.bincount(codes[:, s], minlength=codebook_size).astype(np.float64)
        p = counts / counts.sum()
        usage.append(float(np.mean(counts > 0)))
        perplexity.append(float(np.exp(-np.sum(p[p > 0] * np.log(p[p > 0])))))
    return usage, perplexity
