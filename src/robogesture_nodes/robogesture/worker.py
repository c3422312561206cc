"""A stage's worker thread: ``step()`` in a loop until stopped, ROS-free.

:class:`StepWorker` is what the listener's recognition and the speaker's playback share: a subclass
sets ``self._stop`` (a threading.Event) and ``self._thread = None`` in its ``__init__`` and defines
``step()`` (one unit of work, waiting a short while for it; tests call it directly on a simulated
clock instead of starting the thread).
"""

from __future__ import annotations

import threading
from typing import Self


class StepWorker:
    THREAD_NAME = "worker"
    _stop: threading.Event
    _thread: threading.Thread | None

    def step(self) -> bool:
        raise NotImplementedError

    def start(self) -> Self:
        self._thread = threading.Thread(target=self.run, name=self.THREAD_NAME, daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout: float = 3.0) -> None:
        """Stop after the step in progress and join the thread."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=timeout)

    def run(self) -> None:
        while not self._stop.is_set():
            self.step()
