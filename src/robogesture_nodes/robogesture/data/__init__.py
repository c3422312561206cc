"""The semi-synthetic audio-motion data pipeline (scripts, tagging, TTS, beat motion, blending,
safety) and the corpus format with its training loader. See docs/DATA.md."""
