"""What the laser-spot detector reports: its settings, spots, rejected candidates and why."""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from motorlab.errors import BadInput


@dataclass
class DetectorConfig:
    # Thresholds are in sigmas of the 3x3-filtered image. Sensor noise is white
    # and the filter cuts it 3x (a 6-sigma dot scores ~12); an MJPG camera's
    # decoded noise is spatially correlated and the filter cuts it only ~2x (a
    # 6-sigma dot of PSF sigma 1.1-1.8 px scores 6-11, while the largest pure
    # noise blob of a 640x480 frame reaches ~5): hence 4.5 / 5.5, with the shape
    # tests below rejecting what noise gets through.
    k_sigma: float = 4.5  # candidate pixel: local excess > k_sigma x spread of the filtered image
    k_peak: float = 5.5  # a spot's peak above its ring must reach this many sigmas
    floor_dn: float = 3.0  # absolute floor on the filtered excess (grey levels)
    min_spread_dn: float = 0.35  # spread never below this (quantisation, dead-quiet pixels)
    alpha: float = 0.05  # background learning rate per update of a pixel
    relearn_alpha: float = 0.3  # learning rate while the guard is active
    row_phases: int = 4  # background rows updated per frame = 1/row_phases
    warmup_frames: int = 12  # frames averaged before detection starts
    max_spot_area: int = 1500  # px above the low threshold; larger = not a laser
    max_spot_extent_px: int = 90  # width/height limit (a 40 px recoil streak fits)
    min_spot_area: int = 1
    large_margin_px: int = 6  # small components this close to a large one are rejected (12 lost pulses 13-17 px from fresh content's edge)
    gain_jump: float = 0.12  # relative global gain change in one frame that trips the guard
    max_bright_fraction: float = 0.25  # fraction of candidate pixels that trips the guard
    k_isolation: float = 3.0  # a spot must be compact at this lower threshold (sigmas) ...
    isolation_margin_px: int = 20  # ... within this margin around its candidates (blob edges are not)
    guard_frames: int = 3  # frames detection stays suppressed after the guard trips
    streak_min_length_px: float = 10.0  # major-axis length above which a spot is a streak
    streak_min_elongation: float = 2.5  # major / minor axis ratio of a streak
    streak_end_contrast: float = 1.5  # brighter end / dimmer end below this: a uniform smear (start unknown yet)
    exclusion_px: int = 4  # margin around accepted spots kept out of the background update
    change_lag_frames: int = 4  # a spot's ring must have held still over this many frames ...
    k_moving: float = 2.5  # ... to within this many sigmas of the frame difference
    k_change: float = 4.0  # local level beyond this many sigmas: the surroundings have changed ...
    k_moving_changed: float = 1.6  # ... and must then hold still to within this many
    changed_alpha_factor: float = 0.05  # learning rate factor for pixels far from the background
    # What a laser spot looks like (declared, or from the calibration: the
    # projector's pixel as the camera sees it sets the smallest).
    spot_sigma_px: tuple = (0.8, 2.2)  # PSF sigma range of a round spot
    local_px: int = 15  # box over which the local level is removed (people, projected content, lamps)
    speck_ratio: float = 1.9  # peak pixel / 3x3 mean of the excess above this: a single-pixel speck
    narrow_width_px: float = 0.62  # a dot narrower than this ...
    k_peak_narrow: float = 7.0  # ... must reach this many sigmas (noise blobs are narrow)
    ring_fraction: float = 0.5  # the brightest tenth of the ring may reach this fraction of the peak
    k_structure: float = 3.0  # ring spread above this many pixel sigmas: changing structure around it
    jpeg_ringing: float = 0.045  # ... plus this fraction of the spot's peak (compression rings around a bright dot)
    duplicate_mean_dn: float = 0.2  # mean |frame - previous| below this: a repeated frame
    new_fraction: float = 0.5  # a spot not continuing one must have risen by this fraction of its excess since the last exposure
    continue_px: float = 8.0  # a spot this close to one of the last exposure continues it
    max_rejected: int = 40  # rejected candidates kept per frame (for the audit trail)
    # Noise blobs at threshold are single-frame and independent from frame to frame;
    # a weak laser onset (a pulse that began late in the exposure, a dim one) has
    # light in the exposure before or after it.
    k_confirm: float = 6.0  # an onset scoring below this needs light at its centre in an adjacent exposure ...
    k_support: float = 2.0  # ... of this many sigmas (3x3-filtered residual at the centre pixel)
    # A candidate that clears k_peak but not k_peak raised for the noise's measured tail
    # (a hard-compressed video: OpenCV's writer) is a spot only with this many sigmas at
    # its centre in the exposure before or after it (0: turned down as weak). Noise
    # blobs of such video are one exposure each: the tail's own rate at 4 sigmas was
    # 1.6-2.4e-3 per pixel, while a dim pulse split over two exposures shows 4.5-7 in both.
    k_tail_support: float = 4.0

    @classmethod
    def from_dict(cls, values: dict | None, where: str = "detector settings") -> "DetectorConfig":
        values = dict(values or {})
        known = {f.name: f for f in fields(cls)}
        unknown = sorted(set(values) - set(known))
        if unknown:
            raise BadInput(f"{where}: unknown field(s) {', '.join(unknown)}; valid fields are {', '.join(known)}")
        cfg = cls(**values)
        cfg.validate(where)
        return cfg

    def validate(self, where: str = "detector settings") -> None:
        for name in ("k_sigma", "k_peak", "min_spread_dn", "alpha", "relearn_alpha", "streak_min_length_px"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
                raise BadInput(f"{where}: {name}={v!r} must be a finite number > 0")
        if not (0 < self.alpha <= 1 and 0 < self.relearn_alpha <= 1):
            raise BadInput(f"{where}: alpha and relearn_alpha must lie in (0, 1]")
        if self.row_phases < 1 or self.warmup_frames < 2 or self.guard_frames < 0:
            raise BadInput(f"{where}: row_phases >= 1, warmup_frames >= 2, guard_frames >= 0 required")
        lo, hi = (tuple(self.spot_sigma_px) + (None, None))[:2]
        if not (isinstance(lo, (int, float)) and isinstance(hi, (int, float)) and 0 < lo < hi):
            raise BadInput(f"{where}: spot_sigma_px={self.spot_sigma_px!r} must be [smallest, largest] PSF sigma in px, 0 < smallest < largest")
        if self.local_px < 7:
            raise BadInput(f"{where}: local_px={self.local_px} must be >= 7 (well above a spot's size)")
        if not (0 < self.max_bright_fraction < 1):
            raise BadInput(f"{where}: max_bright_fraction must lie in (0, 1)")


@dataclass
class Spot:
    """One laser spot in one frame, camera pixels (sub-pixel)."""

    x: float  # position used for the hit: the centroid, or a streak's start
    y: float
    peak: float  # highest raw grey level in the spot
    area: int  # pixels in the candidate component
    sigma_score: float  # peak filtered excess in background sigmas
    bbox: tuple[int, int, int, int]  # x, y, w, h in camera px
    flux: float  # sum of background-subtracted raw grey levels
    centroid: tuple[float, float] = (0.0, 0.0)  # brightness-weighted centroid of the whole spot
    is_streak: bool = False
    length_px: float = 0.0  # streak length between its two half-level ends
    other_end: tuple[float, float] | None = None  # a streak's end that was not chosen as start
    saturated: bool = False
    position_sd_px: float = 0.1  # centroid noise propagated from the per-pixel background spread
    motion_px: float = 0.0  # smear length estimated from the second moments (0 for a round dot)
    axis: tuple[float, float] = (1.0, 0.0)  # unit vector of the major axis
    width_px: float = 0.0  # sigma across the major axis (the PSF's, for a round dot)
    ambiguous: bool = False  # a streak whose two ends are about equally bright (a uniform smear)
    confirmed: bool = True  # False: a weak onset with no light there in the last exposure (the latch waits a frame)
    support_k: float = 0.0  # > 0: the light (sigmas) an adjacent exposure must hold at its centre (``k_tail_support``)
    bright_end: tuple[float, float] | None = None  # a short smear's clearly brighter end (where an accelerating muzzle flip began)
    frame_level: bool = False  # measured against the frame's own ring: the background was stale there (``second_look``)

    def distance_to(self, x: float, y: float) -> float:
        """Distance from a point to this spot (to the segment, for a streak)."""
        if not self.is_streak or self.other_end is None:
            return float(np.hypot(self.x - x, self.y - y))
        ax, ay = self.x, self.y
        bx, by = self.other_end
        dx, dy = bx - ax, by - ay
        L2 = dx * dx + dy * dy
        u = 0.0 if L2 == 0 else min(1.0, max(0.0, ((x - ax) * dx + (y - ay) * dy) / L2))
        return float(np.hypot(ax + u * dx - x, ay + u * dy - y))


class Reject:
    """Why a candidate was not taken for a laser spot (``Candidate.reason``)."""

    WEAK = "weak"  # peak above its ring below k_peak sigmas
    SPECK = "speck"  # one bright pixel (hot pixel, compression artefact): narrower than any laser spot
    TOO_LARGE = "too_large"  # area or extent beyond a spot's or a recoil streak's, or runs out of its margin
    BESIDE_LARGE = "beside_large"  # next to a large bright structure (a person's outline, a lamp)
    TOO_WIDE = "too_wide"  # round but wider than the declared spot size
    RING = "ring"  # not brighter than its immediate ring: the edge or corner of something bright
    LOCAL_CHANGE = "local_change"  # changing structure around it (a person, moving content), not a flat screen
    OUTSIDE_MASK = "outside_mask"  # outside the projection
    STATIC = "static"  # as bright in the previous exposure, where it was no spot: part of the picture (a ghost), not an onset
    CHANGED_REGION = "changed_region"  # in or beside a large region that is changing (a person walking, content moved or switched), or on the edge of changed content not yet learned
    UNCONFIRMED = "unconfirmed"  # a weak onset (below k_confirm) with no light in the exposure before or after it: a noise blob

    ALL = (WEAK, SPECK, TOO_LARGE, BESIDE_LARGE, TOO_WIDE, RING, LOCAL_CHANGE, OUTSIDE_MASK, STATIC, CHANGED_REGION,
           UNCONFIRMED)


@dataclass
class Candidate:
    """A bright component the detector looked at and rejected, with its reason."""

    t_ns: int  # exposure midpoint of the frame (session clock)
    x: float  # camera px
    y: float
    reason: str  # one of ``Reject.ALL``
    sigma_score: float = 0.0
    frame_index: int = -1
    bbox: tuple[int, int, int, int] | None = None  # x, y, w, h of its component (camera px)


def stamp(rejected: list[Candidate], t_ns: int, frame_index: int, limit: int) -> None:
    """The frame's rejected candidates get its exposure time and index (they are
    made before either is at hand); the first ``limit`` are kept (the audit's share)."""
    for c in rejected:
        c.t_ns, c.frame_index = t_ns, frame_index
    del rejected[limit:]


class Detections(list):
    """The spots of one frame (a plain list of ``Spot``) plus why, if none could be sought.

    ``status`` is "ok", "warming_up", "suppressed" (the illumination guard) or
    "duplicate" (the frame repeats the previous one: not a new exposure, so it
    neither starts nor ends a pulse); ``reason`` says why. ``rejected`` lists
    the candidates turned down, each with its reason (for the audit trail).
    """

    def __init__(self, spots=(), status: str = "ok", reason: str = "", frame_index: int = -1, gain: float = 1.0,
                 rejected=None):
        super().__init__(spots)
        self.status = status
        self.reason = reason
        self.frame_index = frame_index
        self.gain = gain
        self.rejected: list[Candidate] = list(rejected or [])
        # (x, y) -> whether this exposure has light at that pixel (``k_support``; set by
        # the detector on searched frames: the latch confirms a weak onset with it)
        self.confirms = None
