"""Turn per-frame spots into hits: one laser pulse is one hit however many
frames it lasts; a laser held on is one hit; two pulses at the same place
separated by at least one dark frame are two hits.

A *track* is a spot seen in consecutive processed frames within
``radius_px`` of where it was (for a streak: within ``radius_px`` of the
streak segment, or of the path the smear is predicted to take while the
shutter is closed, so the recoil smear continues the pulse that started
it). In the first frames of a pulse, when recoil throws the dot furthest,
the radius is ``recoil_radius_px``: two lasers firing within a frame of each
other that close together would be taken for one (a known limit).
A track ends after ``gap_frames`` processed frames without it. Frames the
source dropped (index jumps) and frames the illumination guard suppressed
do not count as dark: we did not see them, so we cannot say the laser was
off.

A hit is emitted at the pulse's *rising edge*: in the first frame the spot
is seen, with that exposure's timestamp and centroid (or a streak's start),
so it reaches the target while the pulse is still on. Later frames of the
same pulse update the emitted ``Hit`` in place (``n_frames``, ``held``,
``track``) but are never new hits. The one exception: a recoil streak whose
two ends are equally bright (a uniform smear) does not say where it began,
so its hit waits one frame: the start is the end away from where the smear
continues (the end seen first), or, when it does not continue, the
brighter end. Duplicated frames (``Detections.status == "duplicate"``)
neither start nor end a pulse. The hit's *time* is its first frame's
exposure midpoint minus the calibrated latency.

``emit="pulse_end"`` keeps the older behaviour (a hit when its track ends,
or after ``hold_frames``): ``LaserPipeline(refine=True)`` needs the whole
pulse to smooth its frames back to the onset.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from .detection import Candidate, Detections, Reject, Spot
from .frames import Frame, exposure_midpoint_ns
from .recoil_prior import RecoilPrior


@dataclass
class LatchConfig:
    radius_px: float = 25.0  # a spot this close to a track's last position continues it (aim moves)
    gap_frames: int = 1  # processed frames without the spot that end a pulse
    hold_frames: int = 4  # a track this long is a held laser: emit now, stay latched
    latency_s: float = 0.0  # calibrated round trip subtracted from every onset
    max_lead_px: float = 150.0  # furthest a recoil smear is followed across the closed shutter
    recoil_radius_px: float = 60.0  # radius for the frame after a pulse's first (or second) frame
    smear_px: float = 4.0  # a dot smeared this long (too short for a streak) also waits a frame for its direction
    confirm_px: float = 4.0  # a round dot continues a weak onset only this close (a dim pulse stays put: 0.1-0.6 px measured)
    rise_px: float = 2.5  # a dot where the exposure before (an exposure lost or repeated between) had a weak candidate this close began in that exposure
    held_gap_frames: int = 2  # a held laser (>= hold_frames) ends only after this many dark frames
    emit: str = "onset"  # "onset": at the rising edge; "pulse_end": when the track ends (for refine)

    def __post_init__(self):
        if self.emit not in ("onset", "pulse_end"):
            from motorlab.errors import BadInput

            raise BadInput(f"latch settings: emit={self.emit!r}; valid choices are 'onset', 'pulse_end'")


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
    pending: bool = False  # an ambiguous streak waiting one frame for its direction
    provisional: bool = False  # a weak onset waiting one exposure for light that confirms it
    hit: "Hit | None" = None  # the emitted hit, updated in place while the pulse lasts
    obs: list = field(default_factory=list)
    lead: list | None = None  # segments ((x0, y0), (x1, y1)) along which a smear may reappear next frame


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
        self._weak: tuple[list, Frame | None] = ([], None)  # the last frame's candidates in _EARLIER, and that frame
        self._recoil = RecoilPrior()  # which way this session's smears run (orients a lone uniform one)

    def update(self, spots: list[Spot], frame: Frame) -> list[Hit]:
        cfg = self.config
        status = getattr(spots, "status", "ok")
        if status == "duplicate":
            return []  # the same exposure again: nothing new about any pulse
        prev_index = self._last_index
        self._note_period(frame)
        seen = status == "ok"
        t_mid = exposure_midpoint_ns(frame)
        unmatched = list(spots)
        hits: list[Hit] = []
        # Greedy nearest association, tracks first so a held laser keeps its track.
        for tr in self._tracks:
            # A pulse that has just begun and was lit in the previous frame may
            # jump far with recoil; a laser cannot go dark and fire again in
            # between, so only a second laser could be that close that soon.
            just_fired = tr.n_frames <= 2 and tr.last_index == prev_index
            best, best_d = None, max(cfg.radius_px, cfg.recoil_radius_px) if just_fired else cfg.radius_px
            for s in unmatched:
                d = _distance(s, tr)
                if d <= best_d and not self._too_far_to_confirm(tr, s, d):
                    best, best_d = s, d
            if best is not None:
                unmatched.remove(best)
                tr.provisional = False
                if tr.pending:
                    self._orient(tr, best)
                    self._recoil.add((tr.first.x, tr.first.y), (best.x, best.y))  # its start now known
                if tr.pending or (cfg.emit == "onset" and not tr.emitted):
                    hits.append(self._emit(tr))
                x, y = _leading_point(best, tr.last_x, tr.last_y)
                near = (best.x, best.y) if (x, y) == best.other_end else (best.other_end or (best.x, best.y))
                tr.last_x, tr.last_y, tr.last_index = x, y, frame.index
                tr.lead = self._lead(best, near, (x, y), frame)
                tr.n_frames += 1
                tr.dark = 0
                if not best.is_streak:  # a recoil smear is not where the shooter aimed
                    tr.obs.append((t_mid, x, y, best.position_sd_px))
            elif seen:
                tr.dark += 1
                if tr.provisional:
                    self._confirm(tr, spots)
        for s in unmatched:
            far = s.other_end or (s.x, s.y)
            tr = _Track(first=s, first_frame=frame, last_x=far[0], last_y=far[1], last_index=frame.index,
                        obs=[(t_mid, s.x, s.y, s.position_sd_px)], lead=self._lead(s, (s.x, s.y), far, frame))
            self._tracks.append(tr)
            tr.provisional = not s.confirmed
            if s.is_streak and not s.ambiguous and s.other_end:
                self._recoil.add((s.x, s.y), s.other_end)  # a clearly brighter end: where it began
            elif not s.is_streak and s.bright_end:
                self._recoil.add(s.bright_end, (s.x, s.y))
            earlier = self._earlier_start(s, prev_index, frame.index)
            if earlier is not None:
                self._start_earlier(tr, *earlier)
            if cfg.emit == "onset" and earlier is not None:
                hits.append(self._emit(tr))
            elif cfg.emit == "onset":
                if (s.is_streak and s.ambiguous) or (not s.is_streak and s.motion_px >= cfg.smear_px):
                    tr.pending = True
                elif not tr.provisional:
                    hits.append(self._emit(tr))
        if status == "ok":  # a smear seen next frame may have begun as one of these
            self._weak = ([c for c in spots.rejected if c.reason in _EARLIER and c.bbox]
                          if hasattr(spots, "rejected") else [], frame)
        elif status != "duplicate":
            self._weak = ([], frame)
        keep = []
        for tr in self._tracks:
            if tr.hit is not None:
                tr.hit.n_frames = tr.n_frames
                tr.hit.track = list(tr.obs)
            if tr.n_frames >= cfg.hold_frames:
                if tr.hit is not None:
                    tr.hit.held = True
                elif cfg.emit == "pulse_end" and not tr.emitted:
                    hits.append(self._emit(tr, held=True))
            if tr.dark >= (cfg.held_gap_frames if tr.n_frames >= cfg.hold_frames else cfg.gap_frames):
                if not tr.emitted and not tr.provisional:  # a pending streak that did not continue, or pulse_end
                    if tr.pending and tr.n_frames == 1 and not tr.first.is_streak and tr.first.bright_end:
                        _move_start(tr, *tr.first.bright_end)  # a short smear alone: where the beam dwelt
                    elif tr.pending and tr.n_frames == 1:
                        self._orient_by_prior(tr)
                    hits.append(self._emit(tr))
                continue
            keep.append(tr)
        self._tracks = keep
        return sorted(hits, key=lambda h: h.t_onset_ns)

    def _too_far_to_confirm(self, tr: "_Track", s: Spot, d: float) -> bool:
        """A weak onset still waiting for confirmation (``provisional``) is not
        continued by a round dot further than ``confirm_px``: a pulse that began dim
        stays where it is, and recoil would smear the next sight of it. Such a dot
        is a pulse of its own (upside down 45 slot 1012: a 25-sigma onset 8.5 px from
        a 5.6-sigma noise blob of the frame before took that blob's frame and place)."""
        return tr.provisional and not (s.is_streak or s.motion_px >= self.config.smear_px) and d > self.config.confirm_px

    def flush(self) -> list[Hit]:
        """Emit every pulse still open (end of a recording)."""
        hits = [self._emit(tr) for tr in self._tracks if not tr.emitted and not tr.provisional]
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

    def _lead(self, s: Spot, near, far, frame: Frame):
        """A smear moving ``length`` px during the exposure keeps moving while
        the shutter is closed, so next frame it reappears beyond its far end:
        predict how far (x1.5 for a margin, at most ``max_lead_px``)."""
        if frame.exposure_s <= 0:
            return None
        period = self.frame_period_s() or frame.exposure_s
        gap = max(period - frame.exposure_s, 0.0)
        cap = self.config.max_lead_px
        if s.is_streak and s.length_px > 0:
            reach = min(1.5 * s.length_px * gap / frame.exposure_s, cap)
            dx, dy = far[0] - near[0], far[1] - near[1]
            L = math.hypot(dx, dy)
            if L == 0 or reach <= 0:
                return None
            return [(far, (far[0] + dx / L * reach, far[1] + dy / L * reach))]
        if s.motion_px >= 3.0:
            # a short smear, direction unknown: either way along its axis
            half = min(s.motion_px / 2 + 1.5 * s.motion_px * gap / frame.exposure_s, cap)
            ux, uy = s.axis
            cx, cy = s.centroid
            return [((cx, cy), (cx + ux * half, cy + uy * half)), ((cx, cy), (cx - ux * half, cy - uy * half))]
        return None

    def _note_period(self, frame: Frame) -> None:
        if self._last_arrival is not None and self._last_index is not None and frame.index > self._last_index:
            dt = (frame.t_arrival_ns - self._last_arrival) / (frame.index - self._last_index)
            if dt > 0:
                self._periods.append(int(dt))
                del self._periods[:-64]
        self._last_arrival, self._last_index = frame.t_arrival_ns, frame.index

    def _emit(self, tr: _Track, held: bool | None = None) -> Hit:
        hit = self._hit(tr, tr.n_frames >= self.config.hold_frames if held is None else held)
        tr.emitted, tr.pending = True, False
        if self.config.emit == "onset":
            tr.hit = hit
        return hit

    def _earlier_start(self, s: Spot, prev_index: int | None, index: int):
        """A spot that begins no track, where a recoil smear of the frame before was
        turned down (too dim for a spot, or a short smear whose ring lay on its own
        light): the pulse began there, spread over two exposures. For a smear (a
        streak, or a dot smeared >= ``smear_px``) any such candidate behind one of
        its ends; for a round dot a smeared one (>= ``smear_px`` across) that it
        continues, or, when an exposure between was lost or repeated (``index``, this
        frame's, more than one past ``prev_index``), a weak one at its place (within
        ``rise_px``: the pulse rose late in that exposure, and this sight of it came
        a period late; with none lost, either exposure's midpoint is about as far
        from the pulse when the exposure fills the frame period, and at this one the
        hit leaves with the frame it is stamped at).
        (that frame, its start) or None. Not for a spot the background was stale
        around (``Spot.frame_level``): its neighbours then were stale too."""
        weak, frame = self._weak
        if not weak or frame is None or frame.index != prev_index or s.frame_level:
            return None  # (a stale background there made the frame before's candidates too)
        smear = s.is_streak or s.motion_px >= self.config.smear_px
        if not smear and index - frame.index > 1 and any(
                c.reason == Reject.WEAK and math.hypot(c.x - s.x, c.y - s.y) <= self.config.rise_px for c in weak):
            return frame, (s.x, s.y)  # a pulse that rose in that exposure, too dim then for a spot
        ends = [(s.x, s.y)] + ([s.other_end] if s.other_end else [])
        reach = max(12.0, 0.8 * (s.length_px or s.motion_px))
        best = None
        for c in weak:
            extent = max(c.bbox[2], c.bbox[3])
            if not smear and extent < self.config.smear_px + 4:  # (+ the PSF's wings)
                continue
            r = max(reach if smear else 0.0, 12.0 + 0.5 * extent)
            for ex, ey in ends:
                d = math.hypot(c.x - ex, c.y - ey)
                if d <= r and (best is None or d < best[0]):
                    best = (d, c, (ex, ey))
        if best is None:
            return None
        _, c, (ex, ey) = best
        # the weak component's far end from the smear, less a PSF's wing: where it began
        bx, by, bw, bh = c.bbox
        cx, cy = bx + bw / 2 - 0.5, by + bh / 2 - 0.5
        L = math.hypot(ex - cx, ey - cy)
        if L < 1e-6:
            return frame, (cx, cy)
        ux, uy = (ex - cx) / L, (ey - cy) / L
        back = max(0.0, 0.5 * (abs(bw * ux) + abs(bh * uy)) - 2.0)
        return frame, (cx - ux * back, cy - uy * back)

    @staticmethod
    def _start_earlier(tr: _Track, frame: Frame, start) -> None:
        x, y = float(start[0]), float(start[1])
        tr.first = dataclasses.replace(tr.first, x=x, y=y, ambiguous=False)
        tr.first_frame = frame
        tr.pending = tr.provisional = False
        tr.obs.insert(0, (exposure_midpoint_ns(frame), x, y, tr.first.position_sd_px))
        tr.n_frames += 1

    def _confirm(self, tr: _Track, dets) -> None:
        """A weak onset that no spot continued: a hit if this exposure still has
        light at its centre (a pulse split over two exposures, each too dim to be
        a spot), else a noise blob: dropped, and reported as a rejected candidate."""
        s = tr.first
        confirms = getattr(dets, "confirms", None)
        if confirms is not None and confirms(s.x, s.y, s.support_k):
            tr.provisional = False
            return
        rejected = getattr(dets, "rejected", None)
        if rejected is not None:
            rejected.append(Candidate(exposure_midpoint_ns(tr.first_frame), s.x, s.y, Reject.UNCONFIRMED,
                                      round(s.sigma_score, 2), tr.first_frame.index))

    def _orient_by_prior(self, tr: _Track) -> None:
        """A uniform smear seen once alone (no continuation, no brighter end): it
        began at the end the session's other smears begin at (``recoil_prior``), if
        they agree and its axis lies along theirs; else it stays where it was measured."""
        s = tr.first
        fwd = self._recoil.forward(s.axis if s.other_end is None else _unit(s.x, s.y, *s.other_end))
        if fwd is not None:
            _start_behind(tr, fwd)

    @staticmethod
    def _orient(tr: _Track, cont: Spot) -> None:
        """An ambiguous first streak, continued by ``cont``: it began at the end away from it."""
        s = tr.first
        cx, cy = cont.x, cont.y
        if s.other_end is None:  # a short smear: the beam moved along its axis towards cont
            ux, uy = s.axis
            _start_behind(tr, (ux, uy) if (cx - s.x) * ux + (cy - s.y) * uy >= 0 else (-ux, -uy))
            return
        a, b = (s.x, s.y), s.other_end
        # towards the end nearer cont
        _start_behind(tr, _unit(*b, *a) if math.hypot(a[0] - cx, a[1] - cy) < math.hypot(b[0] - cx, b[1] - cy) else _unit(*a, *b))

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


def _distance(s: Spot, tr: _Track) -> float:
    """Spot to track: to its last position, or to the path a smear is predicted to take."""
    d = s.distance_to(tr.last_x, tr.last_y)
    for (ax, ay), (bx, by) in tr.lead or ():
        for u in _LEAD_SAMPLES:
            d = min(d, s.distance_to(ax + u * (bx - ax), ay + u * (by - ay)))
    return d


_LEAD_SAMPLES = np.linspace(0.0, 1.0, 9)[1:]
# candidates a smear of the next frame may have begun as: too dim for a spot, or a
# short smear whose ring lay on its own light
_EARLIER = (Reject.WEAK, Reject.LOCAL_CHANGE)


def _start_behind(tr: _Track, fwd: tuple[float, float]) -> None:
    """The pulse's first smear ran along ``fwd`` (a unit vector): it began at the end
    behind it. A short smear's start is half its length back from the centroid; a
    streak whose measured start lies ahead swaps its ends (and the track's last
    position is then the other one)."""
    s = tr.first
    if s.other_end is None:
        h = s.motion_px / 2
        _move_start(tr, s.x - fwd[0] * h, s.y - fwd[1] * h)
    elif (s.other_end[0] - s.x) * fwd[0] + (s.other_end[1] - s.y) * fwd[1] < 0:
        a = (s.x, s.y)
        _move_start(tr, *s.other_end, other_end=a, ambiguous=False)
        tr.last_x, tr.last_y = a


def _unit(ax: float, ay: float, bx: float, by: float) -> tuple[float, float]:
    d = math.hypot(bx - ax, by - ay) or 1.0
    return (bx - ax) / d, (by - ay) / d


def _move_start(tr: _Track, x: float, y: float, **changes) -> None:
    """The pulse began at (x, y), not where its first spot was measured: the hit's
    position and its first observation move there (``changes``: more Spot fields)."""
    tr.first = dataclasses.replace(tr.first, x=x, y=y, **changes)
    tr.obs[0] = (tr.obs[0][0], x, y, tr.obs[0][3])


def _leading_point(s: Spot, x: float, y: float) -> tuple[float, float]:
    """Where the beam is now: for a streak continuing a track at (x, y), the
    end farther from the track (the smear runs away from where it began)."""
    if s.is_streak and s.other_end is not None:
        if math.hypot(s.other_end[0] - x, s.other_end[1] - y) > math.hypot(s.x - x, s.y - y):
            return s.other_end
    return s.x, s.y
