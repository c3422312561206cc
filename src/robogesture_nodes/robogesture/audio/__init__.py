"""Audio front end: sources, the chunker, streaming tokenizers, onset strength and TTS.

Data flow (see docs/AUDIO.md)::

    AudioSource (file | microphone | TTS | topic)  ->  AudioBlock (native rate, any channels)
        -> Chunker (mono mix, validation, streaming resample, fixed frames on the audio timeline)
        -> StreamingEncoder of a Tokenizer backend ("rvq_mel" default, "mimi")  -> codes

``AudioFrontEnd`` (frontend.py) wires the chunker and a streaming encoder together for a node.
Speech: ``tts`` (the facade) over ``piper_tts`` and ``espeak_tts`` (+ ``espeak_ng``, its helper
process), ``words`` (word tokenization and word times); ``tokenizer_training/`` trains the tokenizers.
"""

from __future__ import annotations

import os
from pathlib import Path

# librosa's numba functions compile on first use; keep their cache in a user-writable place
os.environ.setdefault(
    "NUMBA_CACHE_DIR", str(Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "robogesture" / "numba")
)
