"""The projector window and the deadline frame loop.

Frames are paced by the session clock, never by ``pygame.time.Clock.tick``
(which drifted 3-8 % on these machines): sleep until ~1.5 ms before the
deadline, then spin. Deadlines are ``t_start + k * period`` so timing errors
never accumulate; after an overrun the loop skips to the next future
deadline and the late frame is reported as dropped (> 1.2 x period, the
PsychoPy rule). Headless runs use ``SDL_VIDEODRIVER=dummy``.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from typing import Any

from .clock import SessionClock

DROPPED_FACTOR = 1.2
DEFAULT_SPIN_NS = 1_500_000


@dataclass
class FrameTime:
    frame: int
    t_deadline_ns: int
    t_flip_ns: int
    interval_ns: int | None
    dropped: bool
    prepare_ns: int | None = None

    def as_message(self, trial_index: int | None) -> dict[str, Any]:
        return {
            "prepare_ns": self.prepare_ns,
            "frame": self.frame,
            "t_flip_ns": self.t_flip_ns,
            "t_deadline_ns": self.t_deadline_ns,
            "interval_ns": self.interval_ns,
            "dropped": self.dropped,
            "trial_index": trial_index,
        }


def request_realtime_priority(priority: int = 10, switch_interval_s: float = 0.001) -> str:
    """Best effort: SCHED_FIFO for the calling thread, and a short GIL switch interval.

    On a busy machine ``time.sleep`` overshot by ~4 ms at the 99th percentile
    (more than the 1.5 ms spin margin), while a SCHED_FIFO thread overshot by
    < 0.1 ms. Only the calling thread is changed (Linux); threads it starts
    later inherit the policy, which is wanted: a normal-priority thread that
    is preempted while holding the GIL stalls a real-time main thread. The
    loop sleeps most of each frame, and the kernel's RT throttling (95 %)
    bounds any runaway. Returns what was done, for the log.
    """
    import sys

    sys.setswitchinterval(switch_interval_s)  # the main thread gets the GIL back sooner from sensor threads
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        return f"SCHED_FIFO priority {priority}, GIL switch interval {switch_interval_s * 1e3:g} ms"
    except (AttributeError, PermissionError, OSError) as exc:
        return f"normal priority ({type(exc).__name__}: {exc}); GIL switch interval {switch_interval_s * 1e3:g} ms"


def drop_realtime_priority() -> None:
    try:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except (AttributeError, PermissionError, OSError):
        pass


class FramePacer:
    """Deadline pacing on a SessionClock at a fixed rate."""

    def __init__(self, clock: SessionClock, rate_hz: float = 60.0, spin_ns: int = DEFAULT_SPIN_NS):
        if not (rate_hz > 0):
            raise ValueError(f"frame rate must be > 0 Hz, got {rate_hz}")
        self.clock = clock
        self.period_ns = int(round(1e9 / rate_hz))
        self.spin_ns = spin_ns
        self._t0: int | None = None
        self._k = 0
        self.frame = 0
        self._last_flip: int | None = None

    def next_deadline(self) -> int:
        """Session ns of the next frame's flip (what the frame being prepared should show)."""
        now = self.clock.now_ns()
        if self._t0 is None:
            self._t0 = now + self.period_ns
            self._k = 0
        deadline = self._t0 + self._k * self.period_ns
        if deadline < now:  # overran: skip to the next deadline still in the future
            self._k = (now - self._t0) // self.period_ns + 1
            deadline = self._t0 + self._k * self.period_ns
        return deadline

    def wait(self, deadline_ns: int) -> None:
        """Sleep, then spin, until the session clock reaches ``deadline_ns``."""
        clock = self.clock
        if getattr(clock, "virtual", False):
            clock.wait_until(deadline_ns)
            return
        remaining = deadline_ns - clock.now_ns()
        if remaining > self.spin_ns:
            time.sleep((remaining - self.spin_ns) / 1e9)
        while clock.now_ns() < deadline_ns:
            pass

    def flipped(self, deadline_ns: int, t_flip_ns: int) -> FrameTime:
        """Record a flip made for ``deadline_ns``; advance to the next deadline."""
        interval = None if self._last_flip is None else t_flip_ns - self._last_flip
        dropped = interval is not None and interval > DROPPED_FACTOR * self.period_ns
        ft = FrameTime(self.frame, deadline_ns, t_flip_ns, interval, dropped)
        self._last_flip = t_flip_ns
        self.frame += 1
        self._k += 1
        return ft

    def restart(self) -> None:
        """Forget the schedule (after a pause such as a screen that waited for input)."""
        self._t0 = None
        self._last_flip = None


class Display:
    """A pygame window (or headless dummy surface) in projector pixels."""

    def __init__(self, size: tuple[int, int] = (1280, 720), fullscreen: bool = False, title: str = "motorlab", headless: bool | None = None):
        if headless is None:
            headless = not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY")
        if headless:
            os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
        os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        import pygame

        self._pg = pygame
        pygame.display.init()
        pygame.font.init()
        flags = pygame.FULLSCREEN if fullscreen else 0
        self.surface = pygame.display.set_mode(size, flags)
        pygame.display.set_caption(title)
        self.size = self.surface.get_size()
        self._font: Any = None

    def clear(self, color: tuple[int, int, int] = (0, 0, 0)) -> None:
        self.surface.fill(color)

    def text(self, text: str, color: tuple[int, int, int] = (230, 230, 230)) -> None:
        """Draw centred multi-line text (instruction and break screens).

        pygame.freetype without kerning: pygame.font's SDL_ttf shaping widened
        some letter pairs by 1-2 px at this size ("ac tivator", "T hank";
        measured: "activator" 6 px wider than its glyphs' advances)."""
        if self._font is None:
            import pygame.freetype

            pygame.freetype.init()
            # pygame.font draws its default font at 0.6875 of the asked size: keep that look
            self._font = pygame.freetype.Font(None, round(0.6875 * max(24, self.size[1] // 20)))
            self._font.kerning = False
        lines = str(text).splitlines() or [""]
        h = round(1.25 * self._font.get_sized_height())  # line spacing as pygame.font gave
        y = self.size[1] // 2 - h * len(lines) // 2
        for line in lines:
            img, _ = self._font.render(line, color)
            self.surface.blit(img, (self.size[0] // 2 - img.get_width() // 2, y))
            y += h

    def flip(self, clock: SessionClock) -> int:
        self._pg.display.flip()
        return clock.now_ns()

    def pump(self) -> list[Any]:
        """Window events (keys, quit); keeps the OS from marking the window unresponsive."""
        return self._pg.event.get()

    def close(self) -> None:
        self._pg.display.quit()
