"""Audio sources behind one interface: a file, a microphone, text through TTS, a topic feed.

Every source yields ``AudioBlock``s: float32 samples at the source's own rate with the channels
it has (``(n,)`` or ``(n, channels)``), stamped with the audio time of their first sample. Mono
mixing, resampling to the tokenizer rate and framing all happen in one place, the ``Chunker``.

    for block in FileSource("speech.wav"):
        frames = chunker.push(block.samples, block.sample_rate, block.t0, block.seq,
                              block.utterance_id, block.end_of_utterance)

``make_source(kind, **options)`` builds one by name ("file", "microphone", "tts", "topic").
"""

from __future__ import annotations

import queue
import threading
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .resample import to_float32

FILE_SUFFIXES = (".wav", ".flac", ".ogg")


@dataclass
class AudioBlock:
    samples: np.ndarray  # float32, (n,) or (n, channels), at sample_rate
    sample_rate: int
    t0: float  # audio time (s) of the first sample
    seq: int  # block counter of this source
    utterance_id: str = ""
    end_of_utterance: bool = False


class AudioSource(ABC):
    """Iterable of AudioBlocks; ``start()`` opens a device (raises when it cannot), ``close()`` ends the stream."""

    sample_rate: int

    @abstractmethod
    def blocks(self) -> Iterator[AudioBlock]: ...

    def start(self) -> AudioSource:
        return self

    def __iter__(self) -> Iterator[AudioBlock]:
        return self.blocks()

    def close(self) -> None:  # noqa: B027 - optional
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class _Pacer:
    """Sleeps so that audio comes out no faster than real time (for live demos)."""

    def __init__(self, enabled: bool) -> None:
        self.enabled = enabled
        self.t_start: float | None = None

    def wait_until(self, audio_s: float) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if self.t_start is None:
            self.t_start = now
        delay = self.t_start + audio_s - now
        if delay > 0:
            time.sleep(delay)


class FileSource(AudioSource):
    """Blocks of an audio file (wav, flac, ogg) read with soundfile."""

    def __init__(
        self,
        path: str | Path,
        block_s: float = 0.02,
        t0: float = 0.0,
        utterance_id: str | None = None,
        realtime: bool = False,
    ) -> None:
        import soundfile as sf

        self.path = Path(path)
        if not self.path.is_file():
            raise FileNotFoundError(f"audio file not found: {self.path}")
        if self.path.suffix.lower() not in FILE_SUFFIXES:
            raise ValueError(f"unsupported audio file type {self.path.suffix!r}; use one of {FILE_SUFFIXES}")
        try:
            info = sf.info(str(self.path))
        except (RuntimeError, sf.LibsndfileError) as exc:
            raise ValueError(f"cannot read audio file {self.path}: {exc}") from exc
        self.sample_rate = int(info.samplerate)
        self.channels = int(info.channels)
        self.frames = int(info.frames)
        self.block_size = max(1, int(round(block_s * self.sample_rate)))
        self.t0 = float(t0)
        self.utterance_id = utterance_id if utterance_id is not None else self.path.stem
        self.realtime = realtime

    @property
    def duration(self) -> float:
        return self.frames / self.sample_rate

    def blocks(self) -> Iterator[AudioBlock]:
        import soundfile as sf

        pacer = _Pacer(self.realtime)
        done = 0
        with sf.SoundFile(str(self.path)) as f:
            seq = 0
            while True:
                data = f.read(self.block_size, dtype="float32", always_2d=True)
                if data.shape[0] == 0:
                    break
                samples = data[:, 0].copy() if data.shape[1] == 1 else data
                last = done + data.shape[0] >= self.frames
                pacer.wait_until(done / self.sample_rate)
                yield AudioBlock(
                    samples, self.sample_rate, self.t0 + done / self.sample_rate, seq, self.utterance_id, last
                )
                done += data.shape[0]
                seq += 1
                if last:
                    break


class TtsSource(AudioSource):
    """Speech synthesised from text (``tts.synthesize``), one utterance per text."""

    def __init__(
        self,
        texts: str | Sequence[str],
        engine: str = "piper",
        voice: str | None = None,
        block_s: float = 0.02,
        t0: float = 0.0,
        gap_s: float = 0.5,
        seed: int = 0,
        realtime: bool = False,
        **prosody: float,
    ) -> None:
        self.texts = [texts] if isinstance(texts, str) else list(texts)
        if not self.texts:
            raise ValueError("TtsSource needs at least one text")
        self.engine, self.voice, self.seed, self.prosody = engine, voice, seed, prosody
        self.block_s, self.t0, self.gap_s, self.realtime = block_s, float(t0), gap_s, realtime
        self.sample_rate = 22050
        self.utterances: list = []  # tts.Utterance per text, filled as they are spoken (word times)

    def blocks(self) -> Iterator[AudioBlock]:
        from . import tts

        pacer = _Pacer(self.realtime)
        t = self.t0
        seq = 0
        for i, text in enumerate(self.texts):
            utt = tts.synthesize(text, engine=self.engine, voice=self.voice, seed=self.seed + i, **self.prosody)
            self.utterances.append(utt)
            self.sample_rate = utt.sample_rate
            n = max(1, int(round(self.block_s * utt.sample_rate)))
            uid = f"tts-{i}"
            for start in range(0, len(utt.samples), n):
                pacer.wait_until(t - self.t0 + start / utt.sample_rate)
                last = start + n >= len(utt.samples)
                yield AudioBlock(
                    utt.samples[start : start + n], utt.sample_rate, t + start / utt.sample_rate, seq, uid, last
                )
                seq += 1
            t += utt.duration + self.gap_s


class TopicSource(AudioSource):
    """Adapter for audio received from a topic: the node calls ``feed``; consumers iterate or ``poll``.

    No ROS import here: the node converts each AudioChunk message to ``feed`` arguments.
    """

    def __init__(self, max_blocks: int = 1000) -> None:
        self.sample_rate = 0
        self._queue: queue.Queue = queue.Queue(maxsize=max_blocks)
        self._closed = threading.Event()
        self.dropped = 0

    def feed(
        self,
        samples,
        sample_rate: int,
        stamp: float,
        seq: int,
        utterance_id: str = "",
        end_of_utterance: bool = False,
    ) -> bool:
        """Queue one received chunk; False (and counted in ``dropped``) when the queue is full."""
        block = AudioBlock(
            np.asarray(samples), int(sample_rate), float(stamp), int(seq), utterance_id, end_of_utterance
        )
        try:
            self._queue.put_nowait(block)
        except queue.Full:
            self.dropped += 1
            return False
        self.sample_rate = int(sample_rate)
        return True

    def poll(self) -> list[AudioBlock]:
        """Everything queued so far, without waiting."""
        out = []
        while True:
            try:
                out.append(self._queue.get_nowait())
            except queue.Empty:
                return out

    def blocks(self, timeout: float = 0.1) -> Iterator[AudioBlock]:
        while not (self._closed.is_set() and self._queue.empty()):
            try:
                yield self._queue.get(timeout=timeout)
            except queue.Empty:
                continue

    def close(self) -> None:
        self._closed.set()


def input_devices() -> list[dict]:
    """Input-capable sound devices (name, channels, default rate); [] when PortAudio has none."""
    try:
        import sounddevice as sd

        devices = sd.query_devices()
    except (OSError, ImportError):
        return []
    return [
        {"index": i, "name": d["name"], "channels": d["max_input_channels"], "sample_rate": d["default_samplerate"]}
        for i, d in enumerate(devices)
        if d["max_input_channels"] > 0
    ]


class MicrophoneSource(AudioSource):
    """A sound input device through sounddevice (PortAudio); blocks are queued by its callback.

    ``t0`` of a block is the source clock at the first sample plus the samples delivered before it, so
    blocks tile the timeline without gaps; ``overflows`` counts input overruns PortAudio reported,
    ``dropped`` the blocks lost to a full queue (the consumer was too slow).
    """

    def __init__(
        self,
        device: str | int | None = None,
        sample_rate: int = 16000,
        channels: int = 1,
        block_size: int = 320,
        max_queue_s: float = 5.0,
        clock: Callable[[], float] = time.time,
        utterance_id: str = "mic",
    ) -> None:
        self.device, self.sample_rate, self.channels = device, int(sample_rate), int(channels)
        self.block_size, self.clock, self.utterance_id = int(block_size), clock, utterance_id
        self._queue: queue.Queue = queue.Queue(maxsize=max(1, int(max_queue_s * sample_rate / block_size)))
        self._stream = None
        self._closed = threading.Event()
        self.first_callback = threading.Event()
        self.overflows = 0
        self.dropped = 0
        self._t_start = 0.0

    def start(self) -> MicrophoneSource:
        import sounddevice as sd

        if self._stream is not None:
            return self
        try:
            self._stream = sd.InputStream(
                device=self.device,
                samplerate=self.sample_rate,
                channels=self.channels,
                dtype="float32",
                blocksize=self.block_size,
                callback=self._callback,
            )
        except (sd.PortAudioError, ValueError) as exc:
            names = ", ".join(d["name"] for d in input_devices()) or "none"
            raise RuntimeError(f"cannot open microphone {self.device!r}: {exc} (input devices: {names})") from exc
        self._stream.start()
        return self

    def _callback(self, indata, frames, time_info, status) -> None:
        if not self.first_callback.is_set():
            # the first block's first sample was captured about one block before this call
            # (PortAudio's inputBufferAdcTime is not reliable through ALSA's pulse plugin)
            self._t_start = self.clock() - frames / self.sample_rate
        if status.input_overflow:
            self.overflows += 1
        block = indata[:, 0].copy() if self.channels == 1 else indata.copy()
        try:
            self._queue.put_nowait(block)
        except queue.Full:
            self.dropped += 1
        self.first_callback.set()

    def read(self, timeout: float | None = None) -> np.ndarray | None:
        """The next raw block of samples, or None after ``timeout`` seconds."""
        try:
            return self._queue.get(timeout=timeout)
        except queue.Empty:
            return None

    def blocks(self, timeout: float = 0.1) -> Iterator[AudioBlock]:
        self.start()
        seq = 0
        done = 0
        while not (self._closed.is_set() and self._queue.empty()):
            data = self.read(timeout)
            if data is None:
                continue
            yield AudioBlock(
                to_float32(data), self.sample_rate, self._t_start + done / self.sample_rate, seq, self.utterance_id
            )
            done += data.shape[0]
            seq += 1

    def close(self) -> None:
        self._closed.set()
        if self._stream is not None:
            try:
                self._stream.stop()
                self._stream.close()
            finally:
                self._stream = None


def make_source(kind: str, **options) -> AudioSource:
    """Build a source by name: "file" (path=...), "microphone", "tts" (texts=...), "topic"."""
    kinds = {"file": FileSource, "microphone": MicrophoneSource, "tts": TtsSource, "topic": TopicSource}
    if kind not in kinds:
        raise ValueError(f"unknown audio source {kind!r}; choose one of {sorted(kinds)}")
    return kinds[kind](**options)
