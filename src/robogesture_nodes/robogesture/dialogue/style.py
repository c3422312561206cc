"""The reply's gesture style (its tag's amplitude and tempo) applied to the generated motion.

The responder publishes one style per reply on /dialogue/style (``reply_id, tag, amplitude,
tempo``); the speaker speaks that reply as the audio utterance ``reply_id``. The generator keeps
the styles it was sent in a :class:`StyleBook` and looks the utterance up when one starts, so a
style applies to exactly the speech of its reply and never changes in the middle of an utterance.
Speech that no reply announced (a microphone, a WAV file) gets the default style.

- ``amplitude`` scales the upper body's motion about the rest pose,
  ``q' = rest + amplitude * (q - rest)`` on the waist and arm joints, clipped to the joint limits
  (:func:`scale_motion`). The hands are left alone: a hand shape (a point, a fist) scaled towards
  open is another hand shape, not a smaller gesture. The generator's own history keeps the
  unscaled motion, so the network always sees the distribution it was trained on.
- ``tempo`` sets the speaking rate (the speaker: Piper ``length_scale = 1 / tempo``, espeak
  ``rate = 175 * tempo``). The motion is generated from that audio, chunk by chunk on its beat
  features, so gestures follow the faster or slower speech; time-warping the motion itself would
  take it out of sync with the words.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

AMPLITUDE_RANGE = (0.0, 3.0)  # exclusive lower bound, inclusive upper
TEMPO_RANGE = (0.25, 4.0)


@dataclass(frozen=True)
class GestureStyle:
    tag: str = "chat"
    amplitude: float = 1.0
    tempo: float = 1.0

    def __post_init__(self) -> None:
        a, t = float(self.amplitude), float(self.tempo)
        if not (math.isfinite(a) and AMPLITUDE_RANGE[0] < a <= AMPLITUDE_RANGE[1]):
            raise ValueError(f"amplitude must be in ({AMPLITUDE_RANGE[0]:g}, {AMPLITUDE_RANGE[1]:g}], got {a}")
        if not (math.isfinite(t) and TEMPO_RANGE[0] <= t <= TEMPO_RANGE[1]):
            raise ValueError(f"tempo must be in [{TEMPO_RANGE[0]:g}, {TEMPO_RANGE[1]:g}], got {t}")

    @classmethod
    def from_payload(cls, payload: dict) -> tuple[str, GestureStyle]:
        """``(reply_id, style)`` from a /dialogue/style payload; ``ValueError`` names what is wrong."""
        rid = payload.get("reply_id")
        if not isinstance(rid, str) or not rid:
            raise ValueError("reply_id missing or not a non-empty string")
        try:
            amplitude, tempo = float(payload["amplitude"]), float(payload["tempo"])
        except KeyError as exc:
            raise ValueError(f"{exc.args[0]} missing") from None
        except (TypeError, ValueError):
            raise ValueError("amplitude and tempo must be numbers") from None
        return rid, cls(str(payload.get("tag") or ""), amplitude, tempo)


class StyleBook:
    """The styles announced for coming utterances, by utterance id (the newest ``capacity`` kept)."""

    def __init__(self, default: GestureStyle | None = None, capacity: int = 64) -> None:
        self.default = default or GestureStyle()
        self.capacity = int(capacity)
        self._styles: OrderedDict[str, GestureStyle] = OrderedDict()

    def add(self, utterance_id: str, style: GestureStyle) -> None:
        self._styles[utterance_id] = style
        self._styles.move_to_end(utterance_id)
        while len(self._styles) > self.capacity:
            self._styles.popitem(last=False)

    def lookup(self, utterance_id: str) -> tuple[GestureStyle, bool]:
        """The utterance's style and whether one was announced for it (else the default)."""
        style = self._styles.get(utterance_id)
        return (style, True) if style is not None else (self.default, False)

    def __len__(self) -> int:
        return len(self._styles)


def scale_motion(
    positions: np.ndarray, rest: np.ndarray, lower: np.ndarray, upper: np.ndarray, joints: np.ndarray, amplitude: float
) -> np.ndarray:
    """``positions`` (frames x D) with ``joints`` scaled about ``rest`` by ``amplitude``, clipped to the limits.

    Amplitude 1 returns the input unchanged (the same values, not a clipped copy).
    """
    q = np.asarray(positions)
    if amplitude == 1.0:
        return q
    out = q.astype(np.float64, copy=True)
    idx = np.asarray(joints, dtype=np.intp)
    r = np.asarray(rest, dtype=np.float64)[idx]
    out[:, idx] = np.clip(r + amplitude * (out[:, idx] - r), np.asarray(lower)[idx], np.asarray(upper)[idx])
    return out.astype(q.dtype, copy=False)
