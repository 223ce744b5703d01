"""The audit trail: what the camera saw around every reported hit, in the log.

Runs in the sensor's own thread, fed every processed frame with its
detections and the hits it produced (``observe``), so JPEG encoding never
touches the display loop. For each hit, once ``window_s`` of later frames
has arrived (or at ``flush``), it emits

- ``camera_image`` events: ``foxglove.CompressedImage`` crops (JPEG,
  ``crop_px`` square around the hit, camera px) of the frames from
  ``frames_before`` before the hit's first frame to ``frames_after`` after;
- ``camera_annotations`` events: ``foxglove.ImageAnnotations`` on each crop
  (the hit, every accepted spot, every rejected candidate with its reason),
  with the image's timestamp so Foxglove pairs them;
- one ``audit`` event: the hit, the crops (frame index, timestamp, origin)
  and every candidate within ``window_s`` of the hit, accepted or rejected,
  with the detector's reason.

While a trial runs, every rejected candidate not already in a hit's window
is reported (``rejected`` events, with its reason), with a crop while the
budget ``reject_bytes_per_s`` (lists and images) allows; over it, a frame's
candidates are counted by reason instead. A frame lists at most
``max_listed`` candidates in full (nearest the hit first), the rest counted
by reason, so a crowded room cannot blow the ~100 kB per hit. The host logs camera_image and
camera_annotations as Foxglove messages (motorlab.logging.schemas).

A candidate's reason comes from the detector (``Detections.rejected``: items
with x, y and reason, in camera px); frames the detector could not search
(warming up, suppressed by the illumination guard) are listed with their
status and reason.
"""

from __future__ import annotations

import collections
import json
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from motorlab.api import SensorEvent
from motorlab.logging import foxglove as fg

from .frames import Frame, exposure_midpoint_ns

GREEN, RED, YELLOW, GREY = fg.color(0.2, 1, 0.2), fg.color(1, 0.25, 0.2), fg.color(1, 0.85, 0), fg.color(0.7, 0.7, 0.7)


@dataclass
class AuditConfig:
    window_s: float = 0.5  # candidates this close to a hit are listed with it
    frames_before: int = 2  # crops of frames before the hit's first frame ...
    frames_after: int = 2  # ... and after it
    crop_px: int = 128  # side of the square crop, camera px
    jpeg_quality: int = 90
    reject_bytes_per_s: float = 30_000.0  # budget (lists + images) for rejected candidates away from hits
    max_listed: int = 10  # candidates listed in full per frame (nearest first); the rest counted by reason
    frame_id: str = "camera"


def candidate_dict(c: Any, accepted: bool) -> dict[str, Any]:
    """A spot or a rejected candidate (object or dict) as plain JSON, camera px."""
    get = c.get if isinstance(c, dict) else (lambda k, d=None: getattr(c, k, d))
    out = {"x": float(get("x")), "y": float(get("y")), "accepted": accepted}
    for k in ("reason", "peak", "sigma_score", "area", "is_streak"):
        v = get(k)
        if v is not None:
            out[k] = v if isinstance(v, (str, bool)) else float(v)
    bbox = get("bbox")
    if bbox is not None:
        out["bbox"] = [int(v) for v in bbox]
    if not accepted and "reason" not in out:
        out["reason"] = "rejected (no reason given)"
    return out


@dataclass
class _Seen:
    frame: Frame
    t_mid_ns: int
    status: str
    reason: str
    spots: list[dict[str, Any]]
    rejected: list[dict[str, Any]]


@dataclass
class _Pending:
    hit: Any
    number: int
    due_ns: int  # emit when a frame this late (exposure midpoint) has been seen


class AuditTrail:
    def __init__(self, emit: Callable[[SensorEvent], None], config: AuditConfig | None = None):
        self.config = config or AuditConfig()
        self._emit = emit
        self._frames: collections.deque[_Seen] = collections.deque()
        self._pending: list[_Pending] = []
        self._hits = 0
        self._covered: set[int] = set()  # frame indices whose candidates went out with a hit
        self._budget = 0.0
        self._budget_t: int | None = None
        self.bytes_emitted = 0  # JPEG + annotation + candidate JSON, for the budget benchmark
        self.images = 0

    # -- input (sensor thread) ------------------------------------------------
    def observe(self, frame: Frame, detections: Any, hits: list[Any], in_trial: bool) -> None:
        t_mid = exposure_midpoint_ns(frame)
        seen = _Seen(frame, t_mid, str(getattr(detections, "status", "ok")), str(getattr(detections, "reason", "")),
                     [candidate_dict(s, True) for s in detections],
                     [candidate_dict(c, False) for c in getattr(detections, "rejected", ()) or ()])
        self._frames.append(seen)
        keep_ns = int(2 * self.config.window_s * 1e9) + 1
        while self._frames and t_mid - self._frames[0].t_mid_ns > keep_ns:
            self._frames.popleft()
        self.add_hits(hits)
        due = [p for p in self._pending if t_mid >= p.due_ns]
        self._pending = [p for p in self._pending if t_mid < p.due_ns]
        for p in due:
            self._audit_hit(p)
        if in_trial and seen.rejected:
            self._report_rejected(seen)

    def add_hits(self, hits: list[Any]) -> None:
        """Hits to audit (``observe`` adds its frame's own; a latch's flush at the end adds more)."""
        for h in hits:
            self._pending.append(_Pending(h, self._hits, self._onset_mid(h) + int(self.config.window_s * 1e9)))
            self._hits += 1

    def flush(self) -> None:
        """Emit what is pending with the frames seen so far (end of a stream or of the sensor)."""
        for p in self._pending:
            self._audit_hit(p)
        self._pending = []

    # -- hits ---------------------------------------------------------------------
    def _onset_mid(self, hit: Any) -> int:
        for s in self._frames:
            if s.frame.index == hit.onset_index:
                return s.t_mid_ns
        return int(hit.t_onset_ns + round(getattr(hit, "latency_s", 0.0) * 1e9))

    def _audit_hit(self, p: _Pending) -> None:
        cfg, hit = self.config, p.hit
        xc = hit.x_cam if getattr(hit, "x_cam", None) is not None else hit.x
        yc = hit.y_cam if getattr(hit, "y_cam", None) is not None else hit.y
        onset_mid = self._onset_mid(hit)
        frames = list(self._frames)
        k0 = next((k for k, s in enumerate(frames) if s.frame.index >= hit.onset_index), len(frames))
        shown = frames[max(0, k0 - cfg.frames_before): k0 + cfg.frames_after + 1]
        label = f"hit {p.number}"
        images = [self._image(s, xc, yc, f"{label} {'onset' if s.frame.index == hit.onset_index else f'{s.frame.index - hit.onset_index:+d}'}",
                              hit_at=(xc, yc) if s.frame.index == hit.onset_index else None) for s in shown]
        window = [s for s in frames if abs(s.t_mid_ns - onset_mid) <= cfg.window_s * 1e9]
        self._covered.update(s.frame.index for s in window)
        data = {
            "hit": {"number": p.number, "t_ns": int(hit.t_onset_ns), "onset_frame": int(hit.onset_index),
                    "x_cam": float(xc), "y_cam": float(yc), "x": float(hit.x), "y": float(hit.y)},
            "window_s": cfg.window_s,
            "images": images,
            "frames": [self._frame_entry(s, (xc, yc)) for s in window],
        }
        self._send(SensorEvent("audit", int(hit.t_onset_ns), data, t_device_ns=hit.t_device_ns,
                               t_arrival_ns=int(hit.t_arrival_ns)))

    def _frame_entry(self, s: _Seen, near: tuple[float, float] | None = None, limit: int | None = None) -> dict[str, Any]:
        """A frame's candidates: the ``limit`` (default ``max_listed``) nearest ``near`` in
        full, every other one counted by reason (a crowded frame must not blow the budget)."""
        limit = self.config.max_listed if limit is None else limit
        cands = s.spots + s.rejected
        if near is not None:
            cands = sorted(cands, key=lambda c: (c["x"] - near[0]) ** 2 + (c["y"] - near[1]) ** 2)
        e = {"frame_index": int(s.frame.index), "t_ns": int(s.t_mid_ns), "status": s.status, "candidates": cands[:limit]}
        if len(cands) > limit:
            more: dict[str, int] = {}
            for c in cands[limit:]:
                key = c.get("reason", "accepted")
                more[key] = more.get(key, 0) + 1
            e["more_by_reason"] = more
        if s.reason:
            e["reason"] = s.reason
        return e

    # -- rejected candidates away from hits ----------------------------------------
    def _report_rejected(self, s: _Seen) -> None:
        if s.frame.index in self._covered or any(s.t_mid_ns <= p.due_ns for p in self._pending):
            return  # listed (or to be listed) with a hit
        self._refill(s.t_mid_ns)
        # Over budget, the frame's candidates are only counted by reason (every one is still reported).
        entry = self._frame_entry(s, limit=self.config.max_listed if self._budget > 0 else 0)
        image = None
        if self._budget > 0:
            c = s.rejected[0]
            image = self._image(s, c["x"], c["y"], f"rejected: {c['reason']}")
            self._budget -= image["logged_bytes"]
        self._budget -= self._send(SensorEvent("rejected", s.t_mid_ns, {**entry, "image": image},
                                               t_device_ns=s.frame.t_device_ns, t_arrival_ns=s.frame.t_arrival_ns))

    def _refill(self, t_ns: int) -> None:
        cfg = self.config
        if self._budget_t is None:
            self._budget = cfg.reject_bytes_per_s  # start with one second's worth
        else:
            self._budget = min(self._budget + (t_ns - self._budget_t) / 1e9 * cfg.reject_bytes_per_s, cfg.reject_bytes_per_s)
        self._budget_t = t_ns

    # -- images -------------------------------------------------------------------
    def _image(self, s: _Seen, xc: float, yc: float, label: str, hit_at=None) -> dict[str, Any]:
        """Crop around (xc, yc), JPEG, emitted with its annotations; returns its reference."""
        cfg = self.config
        img = s.frame.image
        h, w = img.shape[:2]
        side = min(cfg.crop_px, w, h)
        x0 = int(np.clip(round(xc) - side // 2, 0, w - side))
        y0 = int(np.clip(round(yc) - side // 2, 0, h - side))
        jpeg = fg.encode_jpeg(np.ascontiguousarray(img[y0:y0 + side, x0:x0 + side]), cfg.jpeg_quality)
        t = s.t_mid_ns
        frame_id = f"{cfg.frame_id}/crop"
        msg = fg.compressed_image(t, frame_id, jpeg)

        def at(x, y):  # camera px (pixel centres at integers) -> crop px (origin at the corner)
            return x - x0 + 0.5, y - y0 + 0.5

        circles, texts = [], [fg.text(t, 2, 10, f"{label}  frame {s.frame.index}  crop at ({x0}, {y0})", GREY, 8)]
        inside = [c for c in s.spots + s.rejected if x0 <= c["x"] < x0 + side and y0 <= c["y"] < y0 + side]
        for c in inside[: cfg.max_listed]:
            if c["accepted"]:
                circles.append(fg.circle(t, *at(c["x"], c["y"]), 9.0, GREEN, 1.0))
            else:
                circles.append(fg.circle(t, *at(c["x"], c["y"]), 9.0, RED, 1.0))
                texts.append(fg.text(t, *at(c["x"] + 5, c["y"] - 5), c["reason"], RED, 7))
        if hit_at is not None:
            circles.append(fg.circle(t, *at(*hit_at), 15.0, YELLOW, 2.0))
        if s.status != "ok":
            texts.append(fg.text(t, 2, side - 3, f"{s.status}: {s.reason}"[:80], RED, 7))
        ann = fg.image_annotations(circles=circles, texts=texts)
        n = self._send(SensorEvent("camera_image", t, msg, t_device_ns=s.frame.t_device_ns, t_arrival_ns=s.frame.t_arrival_ns))
        n += self._send(SensorEvent("camera_annotations", t, ann, t_device_ns=s.frame.t_device_ns, t_arrival_ns=s.frame.t_arrival_ns))
        self.images += 1
        return {"frame_index": int(s.frame.index), "timestamp_ns": int(t), "crop": [x0, y0, side, side],
                "jpeg_bytes": len(jpeg), "logged_bytes": n}

    def _send(self, ev: SensorEvent) -> int:
        """Emit; returns the event's JSON size (for the budget)."""
        n = len(json.dumps(ev.data, separators=(",", ":")))
        self.bytes_emitted += n
        self._emit(ev)
        return n
