"""The projected scene as Foxglove sees it: a small JPEG of the projector frame a
few times a second (``/scene/image``) and, every frame, the target's hittable
elements and the recent hits drawn over it (``/scene/annotations``).

Why an image with ImageAnnotations rather than a 3D SceneUpdate with a
FrameTransform tree: the target plugin API gives the host shapes in projector
pixels and a rendered surface, nothing about its mechanism, so an image plus
2D annotations works for any target plugin; a transform tree (pivot, hinge
arm, star) would make the core know the Death Star. Angles over time are
plotted from ``/target/state`` directly.

Cost to the frame loop: one nearest-neighbour downscale of the surface
(~0.2 ms at 1280x720 -> 640x360) every ``1/image_hz`` s; converting to bytes,
JPEG encoding (OpenCV releases the GIL) and logging run on a worker thread.
Annotations are a few hundred bytes of JSON per frame, built from the shapes
the scheduler has anyway.
"""

from __future__ import annotations

import collections
import queue
import threading
from typing import Any

from ..logging import foxglove as fg

NS = 1_000_000_000
FRAME_ID = "projector"
IMAGE_TOPIC = "/scene/image"
ANNOTATIONS_TOPIC = "/scene/annotations"
HIT_SHOWN_S = 1.0  # a hit stays drawn this long after it happened

ACTIVE = fg.color(0.2, 1.0, 0.3)
INACTIVE = fg.color(0.6, 0.6, 0.6, 0.6)
ACTIVATOR = fg.color(1.0, 0.85, 0.1)
HIT = fg.color(0.1, 1.0, 0.1)
MISS = fg.color(1.0, 0.15, 0.15)
LABEL = fg.color(1.0, 1.0, 1.0)


def _px(v: float) -> float:
    return round(float(v), 2)  # 1/100 px is far below what is drawn; shorter JSON


class SceneRecorder:
    """Logs the scene for Foxglove; ``frame()`` is called once per displayed frame."""

    def __init__(self, log: Any, projector_size: tuple[int, int], image_hz: float = 5.0, image_width: int = 640, jpeg_quality: int = 75):
        self.log = log
        w, h = int(projector_size[0]), int(projector_size[1])
        self.scale = min(1.0, int(image_width) / w) if image_width else 1.0
        self.size = (max(1, round(w * self.scale)), max(1, round(h * self.scale)))
        self.image_period_ns = int(NS / image_hz) if image_hz > 0 else 0
        self.quality = int(jpeg_quality)
        self._next_image_ns = 0
        self._hits: collections.deque[dict[str, Any]] = collections.deque(maxlen=64)
        self._drew_nothing = True
        self.images_logged = 0
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._worker: threading.Thread | None = None
        if self.image_period_ns:
            self._worker = threading.Thread(target=self._encode_loop, name="motorlab-scene-jpeg", daemon=True)
            self._worker.start()
        log.add_tap(self._tap)

    # -- main loop -------------------------------------------------------------
    def frame(self, surface: Any, t_ns: int, shapes: list[Any], trial_index: int | None, t_trial: float | None) -> None:
        """The frame to be shown at session time ``t_ns``: its image (when due) and its annotations."""
        if self.image_period_ns and t_ns >= self._next_image_ns:
            import pygame

            self._next_image_ns = t_ns + self.image_period_ns
            self._queue.put((pygame.transform.scale(surface, self.size), t_ns))  # a copy: the surface is redrawn next frame
        if not shapes and self._drew_nothing:
            return  # nothing on screen, and Foxglove already shows nothing
        self._drew_nothing = not shapes
        self.log.write(ANNOTATIONS_TOPIC, self.annotations(t_ns, shapes, trial_index, t_trial), t_ns)

    def annotations(self, t_ns: int, shapes: list[Any], trial_index: int | None, t_trial: float | None) -> dict[str, Any]:
        """Elements (outlined green while hittable, grey once hit, yellow the activator) and the last second's hits."""
        k = self.scale
        circles, marks = [], []
        for s in shapes:
            if s.id == "activator" and not s.active:
                continue  # not drawn once motion starts
            colour = ACTIVATOR if s.id == "activator" else ACTIVE if s.active else INACTIVE
            circles.append(fg.circle(t_ns, _px(s.x * k), _px(s.y * k), _px(2 * s.radius * k), colour, thickness=2.0 if s.active else 1.0))
        if shapes:
            for h in self._hits:
                if h["trial_index"] == trial_index and 0 <= t_ns - h["t_ns"] <= HIT_SHOWN_S * NS:
                    x, y, r = _px(h["x"] * k), _px(h["y"] * k), 6.0
                    colour = HIT if h.get("target_id") else MISS
                    marks.append(fg.points(t_ns, [(x - r, y - r), (x + r, y + r), (x - r, y + r), (x + r, y - r)], colour, "line_list", 2.0))
        label = "" if trial_index is None else f"trial {trial_index}" + ("" if t_trial is None else f"  t = {t_trial:5.2f} s")
        texts = [fg.text(t_ns, 4, 18, label, LABEL, font_size=14.0)] if label else []  # (x, y): the label's bottom-left
        return fg.image_annotations(circles, marks, texts)

    def _tap(self, topic: str, msg: dict[str, Any], log_time_ns: int) -> None:
        if topic == "/hits":
            self._hits.append(msg)

    # -- worker ----------------------------------------------------------------
    def _encode_loop(self) -> None:
        import cv2
        import numpy as np
        import pygame

        while True:
            item = self._queue.get()
            if item is None:
                return
            small, t_ns = item
            rgb = np.frombuffer(pygame.image.tobytes(small, "RGB"), np.uint8).reshape(self.size[1], self.size[0], 3)
            ok, jpeg = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, self.quality])
            if ok:
                self.log.write(IMAGE_TOPIC, fg.compressed_image(t_ns, FRAME_ID, jpeg.tobytes()), t_ns)
                self.images_logged += 1

    def close(self) -> None:
        """Encode what is queued, then stop (before the log closes)."""
        self.log.remove_tap(self._tap)
        if self._worker is not None:
            self._queue.put(None)
            self._worker.join()
            self._worker = None
