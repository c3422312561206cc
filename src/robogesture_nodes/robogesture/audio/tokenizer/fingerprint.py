"""What a tokenizer's codes depend on, as a JSON-able value: the key of every cache of codes.

:func:`tokenizer_fingerprint` names the backend, its settings and its weights (file hashes of the
model folder; for Mimi the weights file's path, size and modification time, the file being large).
Two configs with equal fingerprints give equal codes; settings that do not change the codes (the
whisper_rvq encoder's thread count) are left out.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ... import paths


def _files(directory: Path) -> dict[str, str]:
    return {
        p.name: hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(directory.glob("*"))
        if p.suffix in (".json", ".safetensors")
    }


def tokenizer_fingerprint(tok_cfg: Mapping[str, Any]) -> dict[str, Any]:
    """The fingerprint of a tokenizer config (``load_config`` output; see the module docstring)."""
    backend = tok_cfg["backend"]
    fp: dict[str, Any] = {"backend": backend, "settings": tok_cfg.get(backend)}
    if backend == "rvq_mel":
        fp["files"] = _files(paths.resolve(tok_cfg["rvq_mel"]["model_dir"]))
    elif backend == "whisper_rvq":
        from .whisper_rvq import WhisperRvqTokenizer

        fp["settings"] = {k: v for k, v in dict(tok_cfg["whisper_rvq"]).items() if k != "threads"}  # same codes
        d = paths.resolve(tok_cfg["whisper_rvq"]["model_dir"])
        acoustic = Path(WhisperRvqTokenizer.read_config(d).acoustic_model_dir)
        fp["files"] = _files(d)
        fp["acoustic_files"] = _files(acoustic if acoustic.is_absolute() else (d / acoustic).resolve())
    else:
        w = tok_cfg["mimi"].get("weights")
        if w:
            st = paths.resolve(w).stat()
            fp["files"] = {"weights": [str(paths.resolve(w)), st.st_size, st.st_mtime_ns]}
    return fp
