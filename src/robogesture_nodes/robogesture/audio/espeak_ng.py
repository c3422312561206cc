"""espeak-ng through ctypes, run in a helper process so every synthesis is deterministic.

libespeak-ng keeps synthesis state between utterances (the same text spoken twice in one process
comes out a few samples different), cannot be re-initialised in a process, and its callbacks are
not re-entrant. So the library lives in a small single-threaded helper process started from this
file: it initialises espeak-ng once, then forks a child per request, and each child speaks from
the same freshly initialised state and writes its result back. Callers use ``speak()``.

The helper runs this file as a script (it imports only the standard library), talking
length-prefixed pickles over stdin/stdout.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import pickle
import struct
import subprocess
import sys
import threading

_AUDIO_OUTPUT_SYNCHRONOUS = 2
_INITIALIZE_DONT_EXIT = 0x8000
_POS_CHARACTER = 1
_CHARS_UTF8 = 1
_EVENT_LIST_TERMINATED = 0
_EVENT_WORD = 1
_PARAM_RATE, _PARAM_VOLUME, _PARAM_PITCH, _PARAM_RANGE, _PARAM_WORDGAP = 1, 2, 3, 4, 7
# espeak_SetVoiceByName looks voices up by name; en-gb's voice is named "en"
_NAME_ALIASES = {"en-gb": "en"}


class _Event(ctypes.Structure):
    _fields_ = [
        ("type", ctypes.c_int),
        ("unique_identifier", ctypes.c_uint),
        ("text_position", ctypes.c_int),
        ("length", ctypes.c_int),
        ("audio_position", ctypes.c_int),
        ("sample", ctypes.c_int),
        ("user_data", ctypes.c_void_p),
        ("id", ctypes.c_void_p),  # union {int number; const char *name; char string[8]}
    ]


_CALLBACK = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.POINTER(ctypes.c_short), ctypes.c_int, ctypes.POINTER(_Event))


class _Library:
    """libespeak-ng in this process (the helper only)."""

    def __init__(self) -> None:
        lib = ctypes.CDLL(ctypes.util.find_library("espeak-ng") or "libespeak-ng.so.1")
        lib.espeak_Initialize.restype = ctypes.c_int
        lib.espeak_Initialize.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_char_p, ctypes.c_int]
        lib.espeak_SetVoiceByName.argtypes = [ctypes.c_char_p]
        lib.espeak_SetParameter.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_int]
        lib.espeak_Synth.argtypes = [
            ctypes.c_char_p,
            ctypes.c_size_t,
            ctypes.c_uint,
            ctypes.c_int,
            ctypes.c_uint,
            ctypes.c_uint,
            ctypes.c_void_p,
            ctypes.c_void_p,
        ]
        self.sample_rate = lib.espeak_Initialize(_AUDIO_OUTPUT_SYNCHRONOUS, 0, None, _INITIALIZE_DONT_EXIT)
        if self.sample_rate <= 0:
            raise RuntimeError("espeak_Initialize failed (is espeak-ng-data installed?)")
        self.lib = lib
        self._pcm: list[bytes] = []
        self._words: list[tuple[int, int, int]] = []
        self._callback = _CALLBACK(self._on_synth)  # keep a reference: C holds the pointer
        lib.espeak_SetSynthCallback(self._callback)

    def _on_synth(self, wav, n, events) -> int:
        if n > 0 and wav:
            self._pcm.append(ctypes.string_at(wav, 2 * n))
        i = 0
        while events[i].type != _EVENT_LIST_TERMINATED:
            ev = events[i]
            if ev.type == _EVENT_WORD:
                self._words.append((ev.text_position, ev.length, ev.sample))
            i += 1
        return 0

    def speak(self, text: str, voice: str, rate: int, pitch: int, pitch_range: int, word_gap: int) -> dict:
        lang, _, variant = voice.partition("+")
        name = _NAME_ALIASES.get(lang, lang) + (f"+{variant}" if variant else "")
        if self.lib.espeak_SetVoiceByName(name.encode()) != 0:
            return {"error": f"espeak-ng has no voice {voice!r} (see tts.ESPEAK_VOICES)"}
        for param, value in (
            (_PARAM_RATE, rate),
            (_PARAM_PITCH, pitch),
            (_PARAM_RANGE, pitch_range),
            (_PARAM_WORDGAP, word_gap),
            (_PARAM_VOLUME, 100),
        ):
            self.lib.espeak_SetParameter(param, int(value), 0)
        data = text.encode("utf-8")
        err = self.lib.espeak_Synth(data, len(data) + 1, 0, _POS_CHARACTER, 0, _CHARS_UTF8, None, None)
        self.lib.espeak_Synchronize()
        if err != 0:
            return {"error": f"espeak_Synth failed with code {err}"}
        return {"pcm16": b"".join(self._pcm), "sample_rate": self.sample_rate, "words": self._words}


def _read_msg(stream):
    head = stream.read(8)
    if len(head) < 8:
        return None
    (n,) = struct.unpack("<Q", head)
    return pickle.loads(stream.read(n))


def _write_msg_fd(fd: int, obj) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    buf = memoryview(struct.pack("<Q", len(data)) + data)
    while buf:
        buf = buf[os.write(fd, buf) :]


def _serve() -> int:
    """Helper process: initialise once, fork a child per request."""
    try:
        lib = _Library()
    except (OSError, RuntimeError) as exc:
        _write_msg_fd(1, {"error": f"cannot start espeak-ng: {exc}"})
        return 1
    _write_msg_fd(1, {"ready": lib.sample_rate})
    stdin = sys.stdin.buffer
    while True:
        req = _read_msg(stdin)
        if req is None:
            return 0
        pid = os.fork()
        if pid == 0:  # child: speak from the clean state, answer, leave without cleanup
            try:
                res = lib.speak(**req)
            except Exception as exc:  # noqa: BLE001 - reported to the caller
                res = {"error": f"{type(exc).__name__}: {exc}"}
            _write_msg_fd(1, res)
            os._exit(0)
        _, status = os.waitpid(pid, 0)
        if status != 0:
            _write_msg_fd(1, {"error": f"espeak-ng child process failed (status {status})"})


class _Client:
    def __init__(self) -> None:
        self.owner_pid = os.getpid()
        self.proc = subprocess.Popen(
            [sys.executable, os.path.abspath(__file__)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            env={k: v for k, v in os.environ.items() if k != "PYTHONPATH"},
        )
        hello = _read_msg(self.proc.stdout)
        if not hello or "ready" not in hello:
            self.close()
            reason = hello.get("error") if hello else "helper exited"
            raise RuntimeError(f"espeak-ng is unavailable ({reason}); Debian packages: espeak-ng libespeak-ng1")
        self.sample_rate = int(hello["ready"])

    def request(self, req: dict) -> dict:
        data = pickle.dumps(req, protocol=pickle.HIGHEST_PROTOCOL)
        self.proc.stdin.write(struct.pack("<Q", len(data)) + data)
        self.proc.stdin.flush()
        res = _read_msg(self.proc.stdout)
        if res is None:
            raise RuntimeError("the espeak-ng helper process exited")
        return res

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.stdin.close()
            try:
                self.proc.wait(timeout=2)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


_LOCK = threading.Lock()
_CLIENT: _Client | None = None


def speak(text: str, voice: str, rate: int, pitch: int, pitch_range: int, word_gap: int) -> dict:
    """Speak with espeak-ng: ``{"pcm16": bytes, "sample_rate": int, "words": [(pos, len, sample)]}``.

    ``pos`` counts characters of ``text`` from 1; ``sample`` is the word's first sample.
    Raises ValueError for an unknown voice and RuntimeError when espeak-ng cannot run.
    """
    global _CLIENT
    req = {
        "text": text,
        "voice": voice,
        "rate": int(rate),
        "pitch": int(pitch),
        "pitch_range": int(pitch_range),
        "word_gap": int(word_gap),
    }
    with _LOCK:
        for attempt in range(2):
            # a forked process (multiprocessing) must not share its parent's pipes: start its own
            if _CLIENT is None or _CLIENT.owner_pid != os.getpid() or _CLIENT.proc.poll() is not None:
                _CLIENT = _Client()
            try:
                res = _CLIENT.request(req)
                break
            except (BrokenPipeError, RuntimeError):
                _CLIENT = None
                if attempt:
                    raise
    if "error" in res:
        err = res["error"]
        raise ValueError(err) if "no voice" in err else RuntimeError(err)
    return res


def shutdown() -> None:
    """Stop the helper process (it also ends when this process exits)."""
    global _CLIENT
    with _LOCK:
        if _CLIENT is not None and _CLIENT.owner_pid == os.getpid():
            _CLIENT.close()
        _CLIENT = None


if __name__ == "__main__":
    sys.exit(_serve())
