"""Turn per-frame spots into hits: one laser pulse is one hit however many
frames it lasts; a laser held on is one hit; two pulses at the same place
separated by at least one dark frame are two hits.

A *track* is a spot seen in consecutive processed frames within
``radius_px`` of where it was (for a streak: within ``radius_px`` of the
streak segment, so the recoil smear continues the pulse that started it).
A track ends after ``gap_frames`` processed frames without it. Frames the
source dropped (index jumps) and frames the illumination guard suppressed
do not count as dark: we did not see them, so we cannot say the laser was
off.

A hit is emitted when its track ends, or as soon as the track has lasted
``hold_frames`` (a laser held on), so a pulse's hit arrives one frame after
the pulse; the hit's *time* is its first frame's exposure midpoint minus the
calibrated latency, so the delay in emitting it never moves it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .detection import Detections, Spot
from .frames import Frame, exposure_midpoint_ns


@dataclass
class LatchConfig:
    radius_px: float = 25.0  # a spot this close to a track's last position continues it (aim moves)
    gap_frames: int = 1  # processed frames without the spot that end a pulse
    hold_frames: int = 4  # a track this long is a held laser: emit now, stay latched
    latency_s: float = 0.0  # calibrated round trip subtracted from every onset


@dataclass
class Hit:
    """One laser shot, in camera pixels (the pipeline maps it to projector px).

    ``t_onset_ns``: the first frame's exposure midpoint on the session clock
    minus the calibrated latency. ``uncertainty_px``: 1-sigma position
    uncertainty; ``t_uncertainty_s``: 1-sigma onset uncertainty (the pulse
    began somewhere within a frame period).
    """

    onset_index: int
    t_onset_ns: int
    x: float
    y: float
    n_frames: int
    uncertainty_px: float
    t_uncertainty_s: float = 0.0
    t_device_ns: int | None = None  # onset frame's own timestamp (device clock)
    t_arrival_ns: int = 0  # onset frame's arrival on the session clock
    peak: float = 0.0
    sigma_score: float = 0.0
    is_streak: bool = False
    held: bool = False  # emitted while still on (laser held down)
    latency_s: float = 0.0
    x_cam: float | None = None  # camera px, kept when x, y were mapped to projector px
    y_cam: float | None = None
    # per-frame observations of the pulse: (t_mid_ns, x, y, sd_px)
    track: list[tuple[int, float, float, float]] = field(default_factory=list, repr=False)


@dataclass
class _Track:
    first: Spot
    first_frame: Frame
    last_x: float
    last_y: float
    last_index: int
    n_frames: int = 1
    dark: int = 0
    emitted: bool = False
    obs: list = field(default_factory=list)


class HitLatch:
    """Stateful: call ``update(spots, frame)`` for every processed frame, in order;
    call ``flush()`` at the end of a stream to emit pulses still open."""

    def __init__(self, config: LatchConfig | dict | None = None):
        if isinstance(config, dict):
            config = LatchConfig(**config)
        self.config = config or LatchConfig()
        self._tracks: list[_Track] = []
        self._periods: list[int] = []
        self._last_arrival: int | None = None
        self._last_index: int | None = None

    def update(self, spots: list[Spot], frame: Frame) -> list[Hit]:
        cfg = self.config
        self._note_period(frame)
        seen = getattr(spots, "status", "ok") == "ok"
        t_mid = exposure_midpoint_ns(frame)
        unmatched = list(spots)
        # Greedy nearest association, tracks first so a held laser keeps its track.
        for tr in self._tracks:
            best, best_d = None, cfg.radius_px
            for s in unmatched:
                d = s.distance_to(tr.last_x, tr.last_y)
                if d <= best_d:
                    best, best_d = s, d
            if best is not None:
                unmatched.remove(best)
                x, y = _leading_point(best, tr.last_x, tr.last_y)
                tr.last_x, tr.last_y, tr.last_index = x, y, frame.index
                tr.n_frames += 1
                tr.dark = 0
                if not best.is_streak:  # a recoil smear is not where the shooter aimed
                    tr.obs.append((t_mid, x, y, best.position_sd_px))
            elif seen:
                tr.dark += 1
        for s in unmatched:
            self._tracks.append(
                _Track(first=s, first_frame=frame, last_x=(s.other_end or (s.x, s.y))[0],
                       last_y=(s.other_end or (s.x, s.y))[1], last_index=frame.index,
                       obs=[(t_mid, s.x, s.y, s.position_sd_px)])
            )
        hits: list[Hit] = []
        keep = []
        for tr in self._tracks:
            if not tr.emitted and tr.n_frames >= cfg.hold_frames:
                hits.append(self._hit(tr, held=True))
                tr.emitted = True
            if tr.dark >= cfg.gap_frames:
                if not tr.emitted:
                    hits.append(self._hit(tr, held=False))
                continue
            keep.append(tr)
        self._tracks = keep
        return sorted(hits, key=lambda h: h.t_onset_ns)

    def flush(self) -> list[Hit]:
        """Emit every pulse still open (end of a recording)."""
        hits = [self._hit(tr, held=tr.n_frames >= self.config.hold_frames) for tr in self._tracks if not tr.emitted]
        self._tracks = []
        return sorted(hits, key=lambda h: h.t_onset_ns)

    @property
    def open_tracks(self) -> int:
        return len(self._tracks)

    def frame_period_s(self) -> float | None:
        if not self._periods:
            return None
        p = sorted(self._periods)
        return p[len(p) // 2] * 1e-9

    # -- internals --------------------------------------------------------------

    def _note_period(self, frame: Frame) -> None:
        if self._last_arrival is not None and self._last_index is not None and frame.index > self._last_index:
            dt = (frame.t_arrival_ns - self._last_arrival) / (frame.index - self._last_index)
            if dt > 0:
                self._periods.append(int(dt))
                del self._periods[:-64]
        self._last_arrival, self._last_index = frame.t_arrival_ns, frame.index

    def _hit(self, tr: _Track, held: bool) -> Hit:
        s, f = tr.first, tr.first_frame
        latency_ns = int(round(self.config.latency_s * 1e9))
        period = self.frame_period_s() or f.exposure_s
        return Hit(
            onset_index=f.index,
            t_onset_ns=exposure_midpoint_ns(f) - latency_ns,
            x=s.x,
            y=s.y,
            n_frames=tr.n_frames,
            uncertainty_px=s.position_sd_px,
            t_uncertainty_s=period / math.sqrt(12.0),
            t_device_ns=f.t_device_ns,
            t_arrival_ns=f.t_arrival_ns,
            peak=s.peak,
            sigma_score=s.sigma_score,
            is_streak=s.is_streak,
            held=held,
            latency_s=self.config.latency_s,
            track=list(tr.obs),
        )


def _leading_point(s: Spot, x: float, y: float) -> tuple[float, float]:
    """Where the beam is now: for a streak continuing a track at (x, y), the
    end farther from the track (the smear runs away from where it began)."""
    if s.is_streak and s.other_end is not None:
        if math.hypot(s.other_end[0] - x, s.other_end[1] - y) > math.hypot(s.x - x, s.y - y):
            return s.other_end
    return s.x, s.y
