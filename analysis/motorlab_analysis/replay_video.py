"""`platform replay -o OUT.mp4`: the session as the participant saw it, rendered off-screen.

Every logged frame of every trial is drawn by the target plugin's own
``render`` (pygame, on an off-screen surface of the session's projector
size) while the replay drives the target, with the shots on top: each motion
hit as a ring for half a second after it (green when it knocked an element
down, red for a miss) and, when the sensor logged its ground truth (the
simulated rig's ``truth`` events), the shooter's aim point as a cross. Frames
are encoded with PyAV at the session's frame rate.
"""

from __future__ import annotations

import json
import os
from typing import Any

import numpy as np

SHOT_SHOWN_S = 0.5


def _aims(s) -> dict[int, list[tuple[float, float, float]]]:
    """trial index -> [(t_trial, x, y)] of the shooter's pulses, from sensor truth events, if any."""
    t0: dict[int, int] = {}
    out: dict[int, list[tuple[float, float, float]]] = {}
    for msg in s.messages:
        topic = s.topic(msg)
        if topic == "/trial":
            d = json.loads(msg.data)
            if d.get("event") == "motion_start":
                t0[d["trial_index"]] = int(d["t_ns"])
        elif topic.startswith("/sensor/") and topic.endswith("/truth"):
            d = json.loads(msg.data)
            data = d.get("data") or {}
            idx = data.get("trial_index", d.get("trial_index"))
            if idx in t0 and "x" in data:
                out.setdefault(idx, []).append(((int(d["t_ns"]) - t0[idx]) / 1e9, float(data["x"]), float(data["y"])))
    return out


class SessionVideo:
    """Frames of a replayed session into a video file; pass :meth:`frame` as replay_log's ``on_frame``."""

    def __init__(self, out_path: str, salvaged: Any):
        os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        import pygame

        from deathstar.video.media import VideoWriter

        meta = salvaged.metadata_dict("session") or {}
        self.w, self.h = (int(v) for v in json.loads(meta.get("projector_size") or "[1280, 720]"))
        fps = float(meta.get("frame_rate_hz") or 60)
        self.aims = _aims(salvaged)
        self._pg = pygame
        # No pygame.init()/quit(): an off-screen surface needs no display, and quitting would
        # invalidate what other code in this process keeps (the target's cached fonts).
        self.surface = pygame.Surface((self.w, self.h))
        # yuv420p needs even sizes
        self.buf = np.zeros((self.h + self.h % 2, self.w + self.w % 2, 3), np.uint8)
        self.video = VideoWriter(out_path, self.buf.shape[1], self.buf.shape[0], fps)
        self.frames = 0

    def frame(self, trial, target, i: int, t: float) -> None:
        pg, surface = self._pg, self.surface
        target.render(surface, t)
        for hit in trial.shown_hits:
            if 0.0 <= t - hit["t_trial"] < SHOT_SHOWN_S:
                colour = (40, 220, 80) if hit.get("target_id") else (230, 50, 50)
                pg.draw.circle(surface, colour, (int(hit["x"]), int(hit["y"])), 12, 3)
        for ta, x, y in self.aims.get(trial.index, ()):
            if 0.0 <= t - ta < SHOT_SHOWN_S:
                pg.draw.line(surface, (80, 160, 255), (x - 10, y), (x + 10, y), 2)
                pg.draw.line(surface, (80, 160, 255), (x, y - 10), (x, y + 10), 2)
        self.buf[: self.h, : self.w] = pg.surfarray.array3d(surface).swapaxes(0, 1)[:, :, ::-1]  # RGB -> BGR
        self.video.write_frame(self.buf)
        self.frames += 1

    def close(self) -> None:
        self.video.close()

    def __enter__(self) -> "SessionVideo":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
