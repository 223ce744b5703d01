"""The runtime context shared by every phase: clock, display, pacer, log, sensors.

``Rig.frame(prepare)`` is the real-time loop's one step: compute and draw the
frame that will be shown at the next deadline, wait for the deadline on the
session clock, flip, and log the flip time (and whether the frame was
dropped) on /render/frames.
"""

from __future__ import annotations

import dataclasses
import threading
from typing import Any, Callable

from ..api import Target
from ..clock import SessionClock
from ..display import Display, FramePacer
from ..logging.writer import SessionLog
from .hits import ACTIVATOR_ID
from .sensors import SensorHub


class TargetView:
    """What sensors may see of the target (``SensorContext.target_view``), thread-safe.

    Before motion the rest pose is visible, with the activator until the
    host has registered its hit (phase "delay": it is shown inactive, as it
    disappears from the screen); during motion the target at any trial time;
    otherwise (ITI, screens) nothing. A simulated shooter thus reacts to
    what the host registered, as a participant does, never to ground truth.
    """

    def __init__(self) -> None:
        self.lock = threading.RLock()
        self.target: Target | None = None
        self.phase = "idle"  # idle | activator | delay | motion
        self.t0_ns: int | None = None

    def __call__(self, t_s: float | None = None) -> list[Any]:
        with self.lock:
            if self.target is None or self.phase == "idle":
                return []
            if self.phase == "motion":
                return list(self.target.shapes(t_s))
            shapes = list(self.target.shapes(0.0))
            if self.phase == "delay":
                shapes = [dataclasses.replace(s, active=False) if s.id == ACTIVATOR_ID else s for s in shapes]
            return shapes

    def trial_time_s(self, t_ns: int) -> float | None:
        t0 = self.t0_ns
        return None if t0 is None else (t_ns - t0) / 1e9

    def set(self, target: Target | None, phase: str, t0_ns: int | None = None) -> None:
        with self.lock:
            self.target, self.phase, self.t0_ns = target, phase, t0_ns


class UserAbort(KeyboardInterrupt):
    """The operator closed the window or pressed Escape."""


class Rig:
    def __init__(self, clock: SessionClock, display: Display, pacer: FramePacer, log: SessionLog, hub: SensorHub, view: TargetView):
        self.clock, self.display, self.pacer, self.log, self.hub, self.view = clock, display, pacer, log, hub, view
        self.frames = 0
        self.dropped = 0
        self.last_flip_ns: int | None = None  # the newest frame on screen (the hit rule's "already shown")
        self.key_presses = 0  # keys other than Escape, for screens that wait for a key
        self.scene: Any = None  # a motorlab.scheduler.scene.SceneRecorder when the scene is logged

    def frame(self, prepare: Callable[[int], None], trial_index: int | None) -> int:
        """Run one frame; ``prepare(deadline_ns)`` simulates and draws it. Returns the flip time."""
        deadline = self.pacer.next_deadline()
        a = self.clock.now_ns()
        prepare(deadline)
        if self.scene is not None:
            self._log_scene(deadline, trial_index)
        work = self.clock.now_ns() - a
        self.pacer.wait(deadline)
        t_flip = self.display.flip(self.clock)
        self.last_flip_ns = t_flip
        ft = self.pacer.flipped(deadline, t_flip)
        ft.prepare_ns = work
        self.frames += 1
        self.dropped += int(ft.dropped)
        self.log.write("/render/frames", ft.as_message(trial_index), t_flip)
        self.log.tick()
        self._check_operator()
        return t_flip

    def _log_scene(self, deadline: int, trial_index: int | None) -> None:
        """The frame just drawn, with what is hittable on it (as sensors see it), for Foxglove."""
        view = self.view
        t_trial = max(0.0, (deadline - view.t0_ns) / 1e9) if view.phase == "motion" and view.t0_ns is not None else None
        shapes = view(t_trial)
        self.scene.frame(self.display.surface, deadline, shapes, trial_index, t_trial)

    def _check_operator(self) -> None:
        import pygame

        for e in self.display.pump():
            if e.type == pygame.QUIT or (e.type == pygame.KEYDOWN and e.key == pygame.K_ESCAPE):
                raise UserAbort("operator stopped the session (window closed or Escape)")
            if e.type == pygame.KEYDOWN:
                self.key_presses += 1

    def log_line(self, level: str, message: str) -> None:
        self.log.log_line(level, message, self.clock.now_ns(), self.clock.wall_time_of_zero_ns + self.clock.now_ns(), name="motorlab.scheduler")
