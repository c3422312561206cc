"""The evaluation metrics on cases with known answers (robogesture.evaluation).

FGD on identical / shifted / analytically known Gaussians, BC on beats placed on (and far from)
onsets -- including onsets detected by the project's onset function in audio made here -- the
velocity-minima beat detector on strokes with known boundaries, Col on a real MuJoCo trajectory
whose arm is swept into the torso for frames 10-19, DIV, MSE, top-k / macro-F1 on a constructed
confusion, semantic-equivalent credit, the keyword hit rate, the eclipse probes on generators
whose sensitivity is known, and the two evaluation models: the motion classifier must learn three
synthetic motion classes, the FGD autoencoder must round-trip and reduce its loss.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch

from robogesture.evaluation import eclipse as ecl
from robogesture.evaluation import motion_metrics as mm
from robogesture.evaluation import semantic_metrics as sm
from robogesture.evaluation.motion_classifier import (
    ClassifierConfig,
    load_classifier,
    save_classifier,
    train_classifier,
)
from robogesture.evaluation.motion_encoder import (
    MotionEncoderConfig,
    cut_clips,
    load_motion_encoder,
    save_motion_encoder,
    train_autoencoder,
)
from robogesture.evaluation.training import FitConfig
from robogesture.gestures.generator import smoothstep5

torch.set_num_threads(1)
D = 41
FPS = 30
SR = 16000


# ------------------------------------------------------------------------------------------------ FGD
def test_fgd_of_identical_sets_is_zero():
    X = np.random.default_rng(0).normal(size=(300, 16))
    assert mm.fgd(X, X.copy()) == pytest.approx(0.0, abs=1e-6)


def test_fgd_of_shifted_sets_is_the_squared_mean_shift():
    rng = np.random.default_rng(1)
    X = rng.normal(size=(400, 8)) @ rng.normal(size=(8, 8))  # correlated features
    shift = rng.normal(size=8)
    # same sample covariance, means apart by `shift`: FD = ||shift||^2 exactly
    assert mm.fgd(X, X + shift) == pytest.approx(float(shift @ shift), rel=1e-6)


def test_frechet_distance_of_diagonal_gaussians():
    a, b = np.array([1.0, 4.0, 0.25]), np.array([4.0, 1.0, 0.25])
    mu1, mu2 = np.zeros(3), np.array([1.0, 0.0, 2.0])
    expected = 1.0 + 4.0 + np.sum((np.sqrt(a) - np.sqrt(b)) ** 2)
    assert mm.frechet_distance(mu1, np.diag(a), mu2, np.diag(b)) == pytest.approx(expected, rel=1e-9)


def test_frechet_distance_falls_back_to_eps_when_sqrtm_is_not_finite():
    # rank-1 and rank-2 covariances whose product has no finite scipy sqrtm; analytically
    # Tr sqrtm(S1 S2) = sqrt(a' S2 a), so FD = Tr S1 + Tr S2 - 2 sqrt(a' S2 a)
    a = np.array([[1.0, -1.0, -1.0, 0.0]]).T
    b = np.array([[2.0, -2.0, 1.0, -1.0], [2.0, 0.0, -1.0, -1.0]]).T
    s1, s2 = a @ a.T, b @ b.T
    from scipy import linalg

    with np.errstate(all="ignore"), pytest.warns(Warning):
        assert not np.all(np.isfinite(linalg.sqrtm(s1 @ s2)))
    expected = np.trace(s1) + np.trace(s2) - 2 * np.sqrt((a.T @ s2 @ a).item())
    with np.errstate(all="ignore"), pytest.warns(Warning):
        fd = mm.frechet_distance(np.zeros(4), s1, np.zeros(4), s2)
    assert math.isfinite(fd) and fd == pytest.approx(expected, abs=0.02)


def test_fgd_rejects_bad_input():
    with pytest.raises(mm.MetricError, match="at least 2"):
        mm.fgd(np.zeros((1, 4)), np.zeros((5, 4)))
    with pytest.raises(mm.MetricError, match="NaN"):
        mm.fgd(np.full((5, 4), np.nan), np.zeros((5, 4)))
    with pytest.raises(mm.MetricError, match="shapes"):
        mm.fgd(np.zeros((5, 4)), np.zeros((5, 3)))


# ------------------------------------------------------------------------------------------------- BC
def test_bc_is_one_for_beats_on_onsets_and_near_zero_far_from_them():
    onsets = np.array([0.5, 2.0, 3.5, 5.0])
    assert mm.beat_consistency(onsets, onsets) == pytest.approx(1.0)
    assert mm.beat_consistency_emage(onsets, onsets) == pytest.approx(1.0)
    far = onsets + 0.5  # 0.5 s from the nearest onset: exp(-0.25 / 0.02)
    assert mm.beat_consistency(far, onsets) == pytest.approx(math.exp(-0.25 / 0.02))
    assert mm.beat_consistency(far, onsets) < 1e-5
    # one beat off by exactly sigma scores exp(-1/2)
    assert mm.beat_consistency([0.6], [0.5]) == pytest.approx(math.exp(-0.5))
    # EMAGE's direction: an extra motion beat far from every onset does not lower it, the paper's form does
    extra = np.append(onsets, 8.0)
    assert mm.beat_consistency_emage(extra, onsets) == pytest.approx(1.0)
    assert mm.beat_consistency(extra, onsets) == pytest.approx(4 / 5, abs=1e-6)


def test_bc_undefined_cases():
    assert math.isnan(mm.beat_consistency([], [1.0]))
    assert math.isnan(mm.beat_consistency([1.0], []))
    assert mm.beat_consistency_emage([], [1.0, 2.0]) == 0.0  # every onset missed
    with pytest.raises(mm.MetricError, match="NaN"):
        mm.beat_consistency([np.nan], [1.0])


def _stroke_motion(boundaries: list[int], n: int, seed: int = 0, floor: float = 0.1, width: int = 6) -> np.ndarray:
    """Piecewise strokes: the 41-D pose moves in a new random direction in every segment between
    consecutive boundary frames, at 1 rad/s, slowing to ``floor`` rad/s in a symmetric dip of
    +-``width`` frames around each boundary (so the speed minima are exactly the boundaries)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) + 0.5  # step k goes from frame k to k + 1
    dist = np.min(np.abs(t[:, None] - np.asarray(boundaries)[None, :]), axis=1)
    speed = 1.0 - (1.0 - floor) * np.where(dist < width, np.cos(np.pi * dist / (2 * width)) ** 2, 0.0)
    seg = np.searchsorted(np.asarray(boundaries), t)
    dirs = rng.normal(size=(len(boundaries) + 1, D))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    steps = speed[:, None] * dirs[seg] / FPS
    return np.vstack([np.zeros(D), np.cumsum(steps, axis=0)])[:n]


def test_motion_beats_are_the_velocity_minima_at_the_stroke_boundaries():
    boundaries = [20, 41, 60, 85, 100, 131]
    Q = _stroke_motion(boundaries, 160)
    assert list(mm.motion_beat_frames(Q, FPS)) == boundaries
    np.testing.assert_allclose(mm.motion_beats(Q, FPS), np.array(boundaries) / FPS)
    # minima closer than `order` (7) frames apart: only the slower one of the two is a beat
    close = _stroke_motion([40, 45], 90)
    assert len(mm.motion_beat_frames(close, FPS)) == 1


def test_a_still_body_with_float_jitter_has_no_beats():
    rng = np.random.default_rng(3)
    Q = 0.3 + 3e-5 * rng.standard_normal((150, D))  # ~4e-3 rad/s of jitter
    assert mm.motion_beat_frames(Q, FPS, min_speed=0.0).size >= 3  # jitter minima exist ...
    assert mm.motion_beat_frames(Q, FPS).size == 0  # ... and the speed threshold drops them


def _clicks(times: list[float], seconds: float) -> np.ndarray:
    rng = np.random.default_rng(0)
    x = 0.001 * rng.standard_normal(int(SR * seconds)).astype(np.float32)
    n = int(0.03 * SR)
    burst = (0.8 * rng.standard_normal(n) * np.exp(-np.arange(n) / 80)).astype(np.float32)
    for t in times:
        i = int(t * SR)
        x[i : i + n] += burst
    return x


def test_bc_of_motion_beats_on_detected_audio_onsets():
    from robogesture.audio.onset import onset_times

    boundaries = [24, 60, 96, 132]  # 1.2 s apart
    Q = _stroke_motion(boundaries, 160, seed=4)
    onsets = onset_times(_clicks([f / FPS for f in boundaries], 5.0), SR)
    assert len(onsets) == len(boundaries)
    acc = mm.BeatConsistency(fps=FPS)
    acc.add(Q, onsets)
    assert acc.score > 0.9  # onset detection is within a frame or so of the clicks
    # the same motion against onsets 0.6 s later (midway between beats) scores near 0
    late = mm.BeatConsistency(fps=FPS)
    late.add(Q, onsets + 0.6)
    assert late.score < 1e-3
    s = acc.summary()
    assert s["motion_beats"] == len(boundaries) and s["clips"] == 1


def test_bc_pools_beats_over_clips():
    acc = mm.BeatConsistency(fps=FPS)
    on_beat = _stroke_motion([30, 60], 90)
    acc.add(on_beat, [1.0, 2.0])  # 2 beats, both on onsets: terms 1, 1
    acc.add(_stroke_motion([30, 60, 75], 90), [5.0])  # 3 beats far from the onset: terms ~0
    assert acc.score == pytest.approx(2 / 5, abs=1e-6)
    acc.add(on_beat, [])  # a clip without onsets adds no term
    assert acc.score == pytest.approx(2 / 5, abs=1e-6) and acc.clips_without_onsets == 1


# ------------------------------------------------------------------------------------------------ Col
def test_col_counts_exactly_the_penetrating_frames():
    from robogesture.safety.metrics import default_collision_model

    cfg = default_collision_model().cfg

    def pose(**joints):
        q = cfg.rest.copy()
        for k, v in joints.items():
            q[cfg.index(k)] = v
        return q

    outside = pose(left_shoulder_pitch=-0.3, left_shoulder_roll=0.3, left_elbow=1.5)
    inside = pose(left_shoulder_pitch=-0.3, left_shoulder_roll=-1.2, left_shoulder_yaw=0.5, left_elbow=1.5)
    Q = np.repeat(outside[None], 40, axis=0)
    Q[10:20] = inside  # the left forearm swept into the torso
    rate, hits, total = mm.collision_rate([Q])
    assert (hits, total) == (10, 40) and rate == pytest.approx(0.25)
    from robogesture.safety.metrics import collision_frames

    assert list(np.flatnonzero(collision_frames(Q))) == list(range(10, 20))
    # pooled over clips: a clean clip of 60 frames dilutes it to 10 / 100
    rate2, hits2, total2 = mm.collision_rate([Q, np.repeat(outside[None], 60, axis=0)])
    assert (hits2, total2) == (10, 100) and rate2 == pytest.approx(0.1)


# ------------------------------------------------------------------------------------------ DIV / MSE
def test_diversity_known_answers():
    base = np.random.default_rng(0).normal(size=(50, D))
    assert mm.diversity([base, base.copy(), base.copy()]) == 0.0
    assert mm.diversity([base, base + 0.3]) == pytest.approx(0.3)
    # offsets 0, 0.1, 0.4: pairs 0.1, 0.4, 0.3 -> mean 0.8 / 3
    assert mm.diversity([base, base + 0.1, base + 0.4]) == pytest.approx(0.8 / 3)
    # the paper's alignment: zero-padded to 100 frames, so the padded half adds no difference
    assert mm.diversity([base, base + 0.3], length=100) == pytest.approx(0.15)
    # longer clips are truncated to the shortest by default
    assert mm.diversity([np.vstack([base, base + 5.0]), base + 0.3]) == pytest.approx(0.3)
    clips = [base + k for k in range(10)]
    a = mm.diversity(clips, num_samples=4, seed=7)
    assert a == mm.diversity(clips, num_samples=4, seed=7)  # fixed seed, fixed sample
    assert a != mm.diversity(clips)
    with pytest.raises(mm.MetricError, match="at least 2"):
        mm.diversity([base])


def test_mse_known_answers():
    ref = np.random.default_rng(1).normal(size=(40, D))
    assert mm.mse(ref, ref) == 0.0
    assert mm.mse(ref + 0.1, ref) == pytest.approx(0.01)
    # pooled over pairs; a generated clip one chunk longer is cut to its reference
    assert mm.mse([ref + 0.1, np.vstack([ref + 0.2, ref])], [ref, ref]) == pytest.approx((0.01 + 0.04) / 2)
    with pytest.raises(mm.MetricError, match="joints"):
        mm.mse(ref[:, :40], ref)


# ------------------------------------------------------------------------------------------- semantic
def _scores_for(order_per_row: list[list[int]], num_classes: int) -> np.ndarray:
    """Score rows whose ranking is the given class order (best first)."""
    S = np.zeros((len(order_per_row), num_classes))
    for i, order in enumerate(order_per_row):
        for rank, c in enumerate(order):
            S[i, c] = num_classes - rank
    return S


def test_topk_and_macro_f1_on_a_constructed_confusion():
    labels = [0, 0, 1, 1, 2, 2]
    # top-1 predictions 0, 1, 1, 1, 2, 0; second choices chosen so top-2 misses only row 5
    S = _scores_for([[0, 1, 2], [1, 0, 2], [1, 0, 2], [1, 2, 0], [2, 1, 0], [0, 1, 2]], 3)
    C = sm.confusion_matrix(S.argmax(axis=1), labels, 3)
    np.testing.assert_array_equal(C, [[1, 1, 0], [0, 2, 0], [1, 0, 1]])
    # F1: class 0 P 1/2 R 1/2 -> 0.5; class 1 P 2/3 R 1 -> 0.8; class 2 P 1 R 1/2 -> 2/3
    expected_f1 = (0.5 + 0.8 + 2 / 3) / 3
    assert sm.macro_f1(S.argmax(axis=1), labels, 3) == pytest.approx(expected_f1)
    r = sm.semantic_scores(S, labels, names=["none", "wave", "point"], k=2)
    assert r["top1"] == pytest.approx(4 / 6)
    assert r["top5"] == pytest.approx(5 / 6)  # k = 2 here
    assert r["f1"] == pytest.approx(expected_f1)
    wave = r["classes"]["wave"]
    assert wave == {"support": 2, "precision": pytest.approx(2 / 3), "recall": 1.0, "f1": pytest.approx(0.8)}
    assert sm.topk_accuracy(S, labels, k=3) == 1.0


def test_semantic_equivalent_credit_through_families():
    # ids: 0 none, 1 wave_hello, 2 wave_big (family 1), 3 point_left (family 2)
    families = [0, 1, 1, 2]
    labels = [1, 2, 3, 0]
    S = _scores_for([[2, 1, 3, 0], [1, 3, 2, 0], [1, 3, 0, 2], [0, 1, 2, 3]], 4)
    r = sm.semantic_scores(S, labels, family_ids=families, k=2)
    assert r["top1"] == pytest.approx(1 / 4)  # only "none" exactly right
    assert r["top1_equiv"] == pytest.approx(3 / 4)  # wave <-> wave counts, wave for point does not
    assert r["top5_equiv"] == pytest.approx(4 / 4)  # point is second in row 2
    assert r["top5"] == pytest.approx(3 / 4)  # row 1's label is not in its top 2
    no_fam = sm.semantic_scores(S, labels, k=2)
    assert no_fam["top1_equiv"] == no_fam["top1"]


def test_keyword_hit_rate_with_given_classifier_outputs():
    families = [0, 1, 1, 2]
    times = np.arange(0.0, 6.0, 0.5)
    classes = np.zeros(times.size, dtype=int)
    classes[times == 1.5] = 1  # class 1 shown 0.5 s after a keyword at 1.0
    classes[times == 4.0] = 2  # class 2 (same family as 1) shown near a keyword of class 1 at 3.8
    classes[times == 5.5] = 3  # class 3 shown 3.5 s after a keyword at 2.0: outside the window
    tags = [sm.KeywordTag(1, 1.0), sm.KeywordTag(1, 3.8), sm.KeywordTag(3, 2.0)]
    assert list(sm.keyword_hits(tags, times, classes, families, min_run=1)) == [True, True, False]
    assert list(sm.keyword_hits(tags, times, classes, min_run=1)) == [True, False, False]
    hr = sm.HitRate(family_ids=families, min_run=1)
    hr.add(tags, times, classes)
    hr.add([sm.KeywordTag(3, 5.0)], times, classes)  # class 3 at 5.5: inside [4.5, 7.0]
    s = hr.summary(names=["none", "wave_hello", "wave_big", "point_left"])
    assert (s["hits"], s["hits_exact"], s["keywords"]) == (3, 2, 4)
    assert hr.rate == pytest.approx(0.75) and s["rate_exact"] == pytest.approx(0.5)
    assert s["per_class"]["point_left"] == {"hits": 1, "keywords": 2}
    # "none" windows never count, even for a keyword whose window holds nothing else
    assert not sm.keyword_hits([sm.KeywordTag(2, 0.0)], times, np.zeros(times.size, int), families, min_run=1)[0]
    with pytest.raises(mm.MetricError, match="semantic class"):
        sm.keyword_hits([sm.KeywordTag(0, 1.0)], times, classes)


def test_a_hit_needs_a_run_of_agreeing_windows():
    families = [0, 1, 1, 2]
    times = np.arange(0.0, 3.0, 1 / 6)  # every 5 frames
    tag = [sm.KeywordTag(1, 1.0)]
    flicker = np.array([1, 3, 1, 3, 1, 3] * 3)  # never two agreeing windows in a row
    assert sm.keyword_hits(tag, times, flicker, families, min_run=1)[0]
    assert not sm.keyword_hits(tag, times, flicker, families)[0]  # default: 3 in a row
    steady = np.zeros(times.size, int)
    steady[8:11] = [1, 2, 1]  # three windows of the class's family in a row, within the keyword's window
    assert sm.keyword_hits(tag, times, steady, families)[0]
    assert not sm.keyword_hits(tag, times, steady)[0]  # exact class only: the run is broken by class 2


# -------------------------------------------------------------------------------------------- eclipse
def _linear_generator(alpha: float, beta: float, T: int = 30):
    """out = alpha * mean(history) (broadcast over T) + beta * audio feature (T, D): deterministic."""

    def generate(hist: np.ndarray, audio) -> np.ndarray:
        a = np.stack([np.asarray(x) for x in audio])
        return alpha * hist.mean(axis=1, keepdims=True).repeat(T, axis=1) + beta * a

    return generate


def test_swap_sensitivity_matches_the_analytic_output_change():
    rng = np.random.default_rng(0)
    N, H, T = 12, 60, 30
    hist = rng.normal(size=(N, H, D))
    audio = [rng.normal(size=(T, D)) for _ in range(N)]
    gen = _linear_generator(alpha=2.0, beta=0.5, T=T)
    r = ecl.swap_sensitivity(gen, hist, audio, seed=3, batch_size=5)
    perm = ecl.derangement(N, 3)
    A = np.stack(audio)
    hm = hist.mean(axis=1)
    assert r.audio_swap_mse == pytest.approx(0.25 * np.mean((A[perm] - A) ** 2))
    assert r.history_swap_mse == pytest.approx(4.0 * np.mean((hm[perm] - hm) ** 2))
    assert r.ratio == pytest.approx(r.history_swap_mse / r.audio_swap_mse)
    assert r.noise_floor_mse == 0.0 and r.samples == N
    # a generator that ignores the audio: no audio-swap change, no ratio (not an Inf)
    deaf = ecl.swap_sensitivity(_linear_generator(1.0, 0.0, T), hist, audio)
    assert deaf.audio_swap_mse == 0.0 and deaf.ratio is None and deaf.history_swap_mse > 0
    json.dumps(deaf.as_dict(), allow_nan=False)


def test_swap_sensitivity_reports_a_nondeterministic_generator():
    rng = np.random.default_rng(1)
    hist, audio = rng.normal(size=(4, 10, D)), [rng.normal(size=(30, D)) for _ in range(4)]
    noise = np.random.default_rng(2)

    def noisy(h, a):
        return _linear_generator(1.0, 1.0)(h, a) + noise.normal(size=(len(h), 30, D))

    assert ecl.swap_sensitivity(noisy, hist, audio).noise_floor_mse > 0.5


def test_derangement_moves_every_sample():
    for n in (2, 3, 10, 50):
        p = ecl.derangement(n, seed=n)
        assert sorted(p) == list(range(n)) and not np.any(p == np.arange(n))
    with pytest.raises(mm.MetricError):
        ecl.derangement(1)


def test_audio_shuffle_fgd_of_an_audio_driven_and_a_deaf_generator():
    rng = np.random.default_rng(5)
    N = 40
    context = rng.normal(size=(N, 4))  # per-clip motion context
    audio = 2.0 * context + 0.3 * rng.normal(size=(N, 4))  # each clip's audio goes with its motion
    real = context + audio  # the "real" clip features: context + its own audio

    def driven(order):
        return [context[k] + audio[i] for k, i in enumerate(order)]

    def deaf(order):
        return [context[k] for k in range(len(order))]

    def feats(clips):  # features = the clip vectors here
        return np.stack(clips)

    r = ecl.audio_shuffle_fgd(driven, N, real, feats, seed=0)
    # shuffling breaks the audio-motion correlation: the variance drops from ~9 to ~5 per dimension
    assert r.normal_fgd == pytest.approx(0.0, abs=1e-6) and r.delta > 1.0
    r2 = ecl.audio_shuffle_fgd(deaf, N, real, feats, seed=0)
    assert r2.delta == pytest.approx(0.0, abs=1e-9)


def test_gradient_norms_of_a_known_loss_and_their_aggregation():
    w_h, w_a = torch.full((60, D), 0.5), torch.full((30, D), 2.0)

    def loss(h, a):  # linear: dL/dh = w_h, dL/da = w_a for every sample
        return (h * w_h).sum() + (a * w_a).sum()

    g = ecl.input_grad_norms(loss, torch.randn(3, 60, D), torch.randn(3, 30, D))
    assert g["G_hist"] == pytest.approx(0.5 * math.sqrt(60 * D), rel=1e-5)
    assert g["G_audio"] == pytest.approx(2.0 * math.sqrt(30 * D), rel=1e-5)
    # per-batch figures weighted by batch size; ratio of the means
    batches = [np.zeros(2), np.zeros(6)]
    figures = iter([{"G_hist": 1.0, "G_audio": 2.0}, {"G_hist": 3.0, "G_audio": 2.0}])
    r = ecl.gradient_ratio(lambda b: next(figures), batches)
    assert r.grad_hist == pytest.approx((2 * 1 + 6 * 3) / 8) and r.grad_audio == pytest.approx(2.0)
    assert r.ratio == pytest.approx(2.5 / 2.0) and r.samples == 8
    only_dit = ecl.gradient_ratio(lambda b: {"G_hist": 1.0, "G_audio": math.nan}, batches)
    assert only_dit.grad_audio is None and only_dit.ratio is None


# ----------------------------------------------------------------------------------- evaluation models
def _synthetic_classes(n_per: int, T: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Three motion classes: still (+ noise), a 2 Hz right-arm oscillation, a left-arm raise."""
    rng = np.random.default_rng(seed)
    t = np.arange(T) / FPS
    X, y = [], []
    for c in range(3):
        for _ in range(n_per):
            q = 0.1 * rng.normal(size=D) + 0.01 * rng.normal(size=(T, D))
            if c == 1:
                q[:, 20:24] += 0.4 * np.sin(2 * np.pi * rng.uniform(1.6, 2.4) * t + rng.uniform(0, 6.3))[:, None]
            elif c == 2:
                s = smoothstep5((t - rng.uniform(0.2, 0.8)) / 0.6)
                q[:, 3:7] += 0.8 * s[:, None]
            X.append(q)
            y.append(c)
    return np.stack(X).astype(np.float32), np.array(y)


@pytest.mark.slow  # trains a classifier: ~40 s
def test_motion_classifier_learns_three_synthetic_classes(tmp_path):
    X, y = _synthetic_classes(40, 60, seed=0)
    Xv, yv = _synthetic_classes(15, 60, seed=1)
    cfg = ClassifierConfig(num_outputs=3, channels=(32, 32, 32), hidden=32, names=["none", "shake", "raise"])
    fc = FitConfig(steps=80, batch_size=32, lr=3e-3, warmup=10, val_every=80)
    run = train_classifier(X, y, cfg, fc, val=(Xv, yv), progress=False)
    pred = run.model.predict_proba(Xv).argmax(axis=1)
    assert np.mean(pred == yv) >= 0.9
    assert run.log.val[-1]["val_accuracy"] >= 0.9
    assert np.mean(run.log.losses[-10:]) < np.mean(run.log.losses[:10])
    save_classifier(tmp_path / "clf", run.model, {"test": True})
    loaded = load_classifier(tmp_path / "clf")
    np.testing.assert_allclose(loaded.predict_proba(Xv), run.model.predict_proba(Xv), atol=1e-6)
    assert loaded.cfg.names == ["none", "shake", "raise"]
    # sliding over a whole motion: one window every 5 frames, centres in seconds
    long = np.concatenate([X[0], X[45], X[90]])  # still, shake, raise
    centres, probs = loaded.predict_windows(long, stride=5)
    assert probs.shape == (len(centres), 3) and centres[0] == pytest.approx(1.0)
    with pytest.raises(mm.MetricError, match="NaN"):
        loaded.predict_proba(np.full((1, 60, D), np.nan))


@pytest.mark.slow  # trains the FGD autoencoder: ~35 s
def test_fgd_autoencoder_round_trip_and_loss_decrease(tmp_path):
    rng = np.random.default_rng(0)
    t = np.arange(40) / FPS
    dirs = rng.normal(size=(3, D))  # clips: sums of three joint-space oscillation modes
    clips = np.stack(
        [
            sum(
                rng.uniform(0.1, 0.4) * np.sin(2 * np.pi * rng.uniform(0.5, 1.5) * t + rng.uniform(0, 6.3))[:, None] * d
                for d in dirs
            )
            for _ in range(64)
        ]
    ).astype(np.float32)
    cfg = MotionEncoderConfig(clip_frames=40, channels=(16, 32), latent_dim=24)
    run = train_autoencoder(
        clips, cfg, FitConfig(steps=40, batch_size=16, lr=3e-3, warmup=5), val_windows=clips[:8], progress=False
    )
    model = run.model
    assert model.reconstruct(clips[:5]).shape == (5, 40, D)
    feats = model.features(clips)
    assert feats.shape == (64, 24) and np.all(np.isfinite(feats))
    assert np.mean(run.log.losses[-5:]) < 0.8 * np.mean(run.log.losses[:5])
    assert mm.fgd(feats, feats) == pytest.approx(0.0, abs=1e-6)
    save_motion_encoder(tmp_path / "enc", model)
    loaded = load_motion_encoder(tmp_path / "enc")
    np.testing.assert_allclose(loaded.features(clips), feats, atol=1e-5)
    # whole motions of any length are cut into clips (a short one edge-padded)
    assert cut_clips([np.zeros((100, D)), np.zeros((10, D))], 40).shape == (3, 40, D)
    with pytest.raises(mm.MetricError, match="shape"):
        loaded.features(np.zeros((2, 30, D)))


def test_classifier_training_windows_from_the_gesture_library():
    from robogesture.evaluation.motion_classifier import library_training_set
    from robogesture.gestures.generator import GestureGenerator
    from robogesture.gestures.library import load_library
    from robogesture.paths import out_dir

    lib = load_library()
    gen = GestureGenerator(lib, samples_per_variant=6, cache_dir=out_dir() / "cache")
    names = lib.names[:2]
    X, y, summary = library_training_set(gen, num_per_class=3, none_windows=2, classes=names, seed=1, progress=False)
    assert X.shape == (8, 60, D) and X.dtype == np.float32 and np.all(np.isfinite(X))
    assert sorted(y.tolist()) == sorted([lib.id_of(names[0])] * 3 + [lib.id_of(names[1])] * 3 + [0, 0])
    cfg = gen.cfg
    assert np.all(X >= cfg.lower - 1e-5) and np.all(X <= cfg.upper + 1e-5)
    # a window labelled with a class comes nearer one of the class's key poses (either handedness
    # variant) on the joints that pose moves than the rest pose is
    for name in names:
        for row in X[y == lib.id_of(name)]:
            closer = []
            for variant in lib[name].handedness:
                key = gen.key_pose(name, variant)
                moved = np.abs(key - cfg.rest) > 0.2
                nearest = np.abs(row[:, moved] - key[moved]).mean(axis=1).min()
                closer.append(moved.any() and nearest < np.abs(cfg.rest[moved] - key[moved]).mean())
            assert any(closer), name
    assert summary["skipped"] == {} and summary["windows"] == 8
