"""``ThreadedSensor``: the base of sensors that run a thread (re-exported by ``motorlab.api``)."""

from __future__ import annotations

import threading
from abc import abstractmethod
from typing import ClassVar

from .api import EventBuffer, Sensor, SensorEvent


class ThreadedSensor(Sensor):
    """A sensor whose events come from a thread of its own (a camera, a network inlet, a script).

    ``start`` calls ``prepare`` (open the device; raise if not configured), then runs
    ``run_thread`` in a daemon thread; the thread hands events over with ``emit`` and
    returns when ``stopping`` (``wait(s)`` sleeps but wakes at ``stop``); ``poll``
    drains what was emitted, oldest first; ``stop`` waits ``join_timeout_s`` for the
    thread. Subclasses call ``super().__init__()`` and implement ``configure``,
    ``health`` and ``run_thread``.
    """

    join_timeout_s: ClassVar[float] = 2.0

    def __init__(self) -> None:
        self._events = EventBuffer()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def prepare(self) -> None:
        """Called by ``start`` before the thread starts."""

    def thread_name(self) -> str:
        return self.name

    def threaded(self) -> bool:
        """Asked by ``start`` after ``prepare``: False when this run needs no thread (the work is
        done inside ``poll``, e.g. on a virtual clock)."""
        return True

    @abstractmethod
    def run_thread(self) -> None:
        """The thread's work: emit events until ``stopping``."""

    def start(self) -> None:
        self.prepare()
        self._stop.clear()
        if not self.threaded():
            return
        self._thread = threading.Thread(target=self.run_thread, name=self.thread_name(), daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=self.join_timeout_s)
            self._thread = None

    def poll(self) -> list[SensorEvent]:
        return self._events.drain()

    def emit(self, *events: SensorEvent) -> None:
        self._events.push(*events)

    @property
    def running(self) -> bool:
        """The thread was started and has not ended."""
        return self._thread is not None and self._thread.is_alive()

    @property
    def stopping(self) -> bool:
        return self._stop.is_set()

    def wait(self, seconds: float) -> bool:
        """Sleep up to ``seconds``; True (at once) when ``stop`` was called."""
        return self._stop.wait(seconds)
