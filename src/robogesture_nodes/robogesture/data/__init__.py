"""The semi-synthetic audio-motion data pipeline (scripts, tagging, TTS, beat motion, blending,
safety) and the corpus format with its training loader. See docs/DATA.md."""

from __future__ import annotations


def load_sample_for_render(spec: str):
    """``DIR/ID`` -> (motion, fps, (audio, sr), per-frame labels); used by ``robogesture render --sample``."""
    from robogesture.data.corpus import load_sample_for_render as _load

    return _load(spec)
