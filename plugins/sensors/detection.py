"""Laser-spot detection in NIR camera frames.

Per frame (all in camera pixels):

1. A 3x3 box filter: a laser dot covers several pixels, so averaging them
   triples the signal-to-noise ratio against white sensor noise and lets a
   dot 6 sigma above per-pixel noise clear a threshold that pure noise
   essentially never reaches (~1e-12 per pixel).
2. A per-pixel background: running mean and spread of the filtered image,
   updated away from accepted spots (a held laser is never learned), on a
   rotating quarter of the rows per frame so the cost is constant.
3. A global gain (robust median of frame / background on a sparse grid)
   that follows ambient-IR changes and lamp flicker for the whole picture.
4. Candidate pixels: excess over gain x background above
   ``max(k_sigma x spread, floor_dn)``.
5. The illumination guard: a jump of the global gain, or more candidate
   pixels than ``max_bright_fraction``, suppresses detection for
   ``guard_frames`` frames while the background relearns fast; the reason
   is reported in ``Detections.reason``.
6. Connected components of a lower (``k_isolation``) threshold, over the
   bounding box of the candidates plus a margin, in one pass. A component
   with candidate pixels is a spot if it is compact (area, extent, does not
   run out of the margin: a person's outline or a lamp's edge, broken into
   islands at the high threshold, joins up at the low one), not next to a
   large component, inside the projection mask, and peaks above ``k_peak``
   sigmas. Its position is the brightness-weighted sub-pixel centroid of the
   background-subtracted raw image over the component's pixels.
7. An elongated component is a recoil streak: its position is the streak's
   *start*, defined as the end whose first quarter is brighter (the muzzle
   moves slowest when the pulse begins, so the beam dwells longest there),
   located where the profile along the streak falls to half of that end's
   plateau. A streak that continues a spot seen in the previous frame
   belongs to that pulse (the latch matches it to the whole segment).
"""

from __future__ import annotations

import collections
from dataclasses import dataclass, field, fields

import cv2
import numpy as np

from motorlab.errors import BadInput

from .frames import Frame, exposure_midpoint_ns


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
    large_margin_px: int = 12  # small components this close to a large one are rejected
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
    duplicate_mean_dn: float = 0.2  # mean |frame - previous| below this: a repeated frame
    new_fraction: float = 0.5  # a spot not continuing one must have risen by this fraction of its excess since the last exposure
    continue_px: float = 8.0  # a spot this close to one of the last exposure continues it
    max_rejected: int = 40  # rejected candidates kept per frame (for the audit trail)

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

    ALL = (WEAK, SPECK, TOO_LARGE, BESIDE_LARGE, TOO_WIDE, RING, LOCAL_CHANGE, OUTSIDE_MASK, STATIC)


@dataclass
class Candidate:
    """A bright component the detector looked at and rejected, with its reason."""

    t_ns: int  # exposure midpoint of the frame (session clock)
    x: float  # camera px
    y: float
    reason: str  # one of ``Reject.ALL``
    sigma_score: float = 0.0
    frame_index: int = -1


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


@dataclass
class _Background:
    mean: np.ndarray  # float32, filtered image
    var: np.ndarray  # float32
    excess: np.ndarray  # float32 threshold on the excess: max(k sigma, floor)
    n: int = 0


class SpotDetector:
    """Stateful detector: feed it every frame in order, ``process(frame) -> Detections``."""

    def __init__(self, config: DetectorConfig | dict | None = None, mask: np.ndarray | None = None):
        if config is None:
            config = DetectorConfig()
        elif isinstance(config, dict):
            config = DetectorConfig.from_dict(config)
        self.config = config
        self.mask = None if mask is None else (np.asarray(mask) > 0).astype(np.uint8)
        self._bg: _Background | None = None
        self._phase = 0
        self._guard_left = 0
        self._guard_reason = ""
        self._last_gain = 1.0
        self._shape: tuple[int, int] | None = None
        self.frames_seen = 0
        self.frames_suppressed = 0
        self.frames_duplicate = 0
        self._prev: np.ndarray | None = None
        self._level: np.ndarray | None = None  # local level of the residual (reused buffer)
        self._var_typ: tuple[int, float] | None = None
        self._prev_spots: list[Spot] = []  # spots of the last exposure (a spot near one continues it)
        self._history: collections.deque = collections.deque(maxlen=self.config.change_lag_frames + 1)
        self._pix_ratio = 2.0  # raw pixel sigma / filtered sigma (2 for MJPG noise, 3 for white): measured at warm-up

    # -- public -------------------------------------------------------------

    @property
    def k_scale(self) -> float:
        """The thresholds are set for MJPG-decoded noise, which the 3x3 filter cuts
        only ~1.9-2.1x; white sensor noise it cuts 3x, so a dot scores ~1.5x higher
        against the same pixel noise and the thresholds scale up by 1.35x
        (k_sigma 4.5 -> 6.1, k_peak 5.5 -> 7.4), keeping noise out at no cost."""
        return float(np.clip(self._pix_ratio / 2.1, 1.0, 1.35))

    def reset(self) -> None:
        self._bg = None
        self._guard_left = 0
        self._last_gain = 1.0

    def prime(self, images) -> None:
        """Learn the background from a stack of frames at once, robustly
        (median and MAD, so a shot in them is not learned), instead of the
        warm-up: offline, the first frames can then be searched too."""
        cfg = self.config
        stack = np.stack([cv2.boxFilter(np.asarray(im, np.uint8), cv2.CV_32F, (3, 3)) for im in images])
        if len(stack) < 3:
            raise ValueError("prime: need at least 3 frames")
        mean = np.median(stack, axis=0).astype(np.float32)
        var = (1.4826 * np.median(np.abs(stack - mean), axis=0)) ** 2
        # The MAD of a dozen frames scatters widely and its median across pixels runs
        # low, so half of it let quiet-looking pixels start at ~0.55 of the true spread
        # and fire on 4-5 sigma noise (a false hit at frame 5 of a plain noise video).
        # Floor at the typical pixel's spread instead; the running update refines it.
        floor = max(cfg.min_spread_dn**2, float(np.median(var)))
        z = np.zeros_like(mean)
        raw = np.stack([np.asarray(im, np.float32)[_SPARSE] for im in images])
        self._pix_ratio = _noise_ratio(raw, stack[(slice(None),) + _SPARSE])
        self._bg = _Background(mean=mean, var=np.maximum(var, floor).astype(np.float32), excess=z, n=cfg.warmup_frames)
        self._refresh_excess(slice(None))
        self._last_gain = 1.0
        self._shape = mean.shape

    def spread(self) -> np.ndarray | None:
        """Current per-pixel background spread of the filtered image (for diagnostics)."""
        return None if self._bg is None else np.sqrt(self._bg.var)

    def process(self, frame: Frame) -> Detections:
        img = frame.image
        if img.ndim != 2 or img.dtype != np.uint8:
            raise ValueError(f"frame {frame.index}: image must be uint8 H x W grey, got {img.dtype} {img.shape}")
        if self._shape is not None and img.shape != self._shape:
            raise ValueError(f"frame {frame.index}: image size changed from {self._shape} to {img.shape}")
        self._shape = img.shape
        if self.mask is not None and self.mask.shape != img.shape:
            raise ValueError(f"projection mask is {self.mask.shape}, frames are {img.shape}")
        self.frames_seen += 1
        cfg = self.config
        # A repeated frame (a driver re-sending its last buffer when it missed an
        # exposure) is not a new look at the screen: it must neither start a pulse
        # nor, being identical, count as a second frame of one; nor teach the
        # background a zero variance.
        prev, self._prev = self._prev, img
        if prev is not None and cv2.norm(img, prev, cv2.NORM_L1) <= cfg.duplicate_mean_dn * img.size:
            self.frames_duplicate += 1
            return Detections(status="duplicate", reason="the frame repeats the previous one", frame_index=frame.index)
        filt = cv2.boxFilter(img, cv2.CV_32F, (3, 3))

        if self._bg is None or self._bg.n < cfg.warmup_frames:
            self._history.append((img, 1.0, filt))
            self._warm_up(filt, img)
            return Detections(status="warming_up", reason=f"learning the background ({self._bg.n}/{cfg.warmup_frames} frames)", frame_index=frame.index)

        bg = self._bg
        gain = self._global_gain(filt, bg.mean)
        jump = abs(gain / self._last_gain - 1.0)
        self._last_gain = gain
        self._history.append((img, gain, filt))  # recent exposures: local-change test, what holds still
        # Excess in grey levels (frame - gain x mean): sensor noise does not scale
        # with the room light, so the spread is learned and thresholded in grey
        # levels (in background units a light switched on shrank the learned spread
        # 1.8x and, once it went off again, noise cleared the thresholds for minutes).
        resid = cv2.addWeighted(filt, 1.0, bg.mean, -gain, 0.0)
        # Local change (a person, projected content, a lamp's glow) is smooth on the
        # scale of local_px or has edges; a laser spot is a few px. Removing the local
        # level keeps a spot on top of changed content and turns a change into its
        # edges. Most frames have a few candidates and no change: the level is then
        # taken only around them (the full-frame box filter costs ~0.4 ms).
        cand = cv2.compare(resid, bg.excess, cv2.CMP_GT)
        if self.mask is not None:
            cand &= self.mask
        n_cand = cv2.countNonZero(cand)
        level = self._level
        if level is None or level.shape != resid.shape:
            level = self._level = np.zeros_like(resid)
        changed = n_cand > 64 or cv2.countNonZero(cv2.compare(resid, -bg.excess, cv2.CMP_LT)) > 64
        if changed:
            k = cfg.local_px
            cv2.boxFilter(resid, -1, (k, k), dst=level)
            cand = cv2.compare(cv2.subtract(resid, level), bg.excess, cv2.CMP_GT)
            if self.mask is not None:
                cand &= self.mask
            n_cand = cv2.countNonZero(cand)

        why = []
        if jump > cfg.gain_jump:
            why.append(f"illumination jump: global brightness changed {jump * 100:.0f}% in one frame (guard at {cfg.gain_jump * 100:.0f}%)")
        if n_cand > cfg.max_bright_fraction * cand.size:
            why.append(f"too many bright pixels: {n_cand} ({n_cand / cand.size * 100:.1f}% of the image, guard at {cfg.max_bright_fraction * 100:.1f}%)")
        reason = "; ".join(why)
        if reason:
            self._guard_left = cfg.guard_frames
            self._guard_reason = reason
        if self._guard_left > 0 or reason:
            if not reason:
                self._guard_left -= 1
            self.frames_suppressed += 1
            self._update_background(filt, gain, cfg.relearn_alpha, spots=(), all_rows=True)
            self._prev_spots = []
            return Detections(status="suppressed", reason=reason or self._guard_reason + " (settling)", frame_index=frame.index, gain=gain)

        spots: list[Spot] = []
        rejected: list[Candidate] = []
        if n_cand:
            t_ns = exposure_midpoint_ns(frame)
            for rect in self._search_windows(cand, n_cand):
                if not changed:
                    self._window_level(resid, level, rect)
                spots += self._components(img, resid, level, gain, rect, rejected)
            for c in rejected:
                c.t_ns, c.frame_index = t_ns, frame.index
            del rejected[cfg.max_rejected:]
        self._update_background(filt, gain, cfg.alpha, spots)
        self._prev_spots = spots
        return Detections(spots, frame_index=frame.index, gain=gain, rejected=rejected)

    # -- background -----------------------------------------------------------

    def _warm_up(self, filt: np.ndarray, img: np.ndarray) -> None:
        cfg = self.config
        if self._bg is None:
            z = np.zeros_like(filt)
            self._bg = _Background(mean=filt.copy(), var=z, excess=z.copy(), n=1)
            self._sum2 = np.zeros(filt.shape, np.float64)
            self._samples = [(img[_SPARSE].astype(np.float32), filt[_SPARSE])]
            return
        self._samples.append((img[_SPARSE].astype(np.float32), filt[_SPARSE]))
        bg = self._bg
        bg.n += 1
        # Welford: exact mean and variance of the warm-up frames.
        delta = filt - bg.mean
        bg.mean += delta / bg.n
        self._sum2 += delta * (filt - bg.mean)
        if bg.n >= cfg.warmup_frames:
            var = (self._sum2 / (bg.n - 1)).astype(np.float32)
            # A dozen frames estimate each pixel's spread only to ~20%; do not let
            # an unluckily quiet pixel start far below its neighbours.
            floor = max(cfg.min_spread_dn**2, 0.5 * float(np.median(var)))
            bg.var = np.maximum(var, floor).astype(np.float32)
            raw, flt = (np.stack(v) for v in zip(*self._samples))
            self._pix_ratio = _noise_ratio(raw, flt)
            del self._sum2, self._samples
            self._refresh_excess(slice(None))
            self._last_gain = 1.0

    def _refresh_excess(self, rows) -> None:
        cfg = self.config
        bg = self._bg
        # OpenCV ops write into the row-strided view in place (~2x numpy's speed here).
        sd = cv2.sqrt(cv2.max(bg.var[rows], cfg.min_spread_dn**2))
        cv2.max(cv2.multiply(sd, cfg.k_sigma * self.k_scale), cfg.floor_dn, dst=bg.excess[rows])

    def _global_gain(self, filt: np.ndarray, mean: np.ndarray) -> float:
        # Median on a sparse grid: robust to spots and to a blob covering < half the picture.
        f = filt[4::16, 4::16]
        m = mean[4::16, 4::16]
        ok = m > 4.0
        if np.count_nonzero(ok) < 16:
            return 1.0
        return float(np.median(f[ok] / m[ok]))

    def _update_background(self, filt, gain, alpha, spots, all_rows: bool = False) -> None:
        cfg = self.config
        bg = self._bg
        rows = slice(None) if all_rows else slice(self._phase, None, cfg.row_phases)
        self._phase = (self._phase + 1) % cfg.row_phases
        norm = filt[rows] if gain == 1.0 else filt[rows] * (1.0 / gain)  # the mean learns the picture's shape
        upd = None
        if spots:
            upd = np.full(filt.shape, 255, np.uint8)
            e = cfg.exclusion_px
            for s in spots:
                x, y, w, h = s.bbox
                upd[max(0, y - e): y + h + e, max(0, x - e): x + w + e] = 0
            upd = upd[rows]
        mean = bg.mean[rows]
        var = bg.var[rows]
        d = norm - mean
        if gain != 1.0:
            d *= np.float32(gain)  # the spread is in grey levels of the frame
        if all_rows:
            # The guard relearns everything (a light switched on); the mean is still
            # catching up, so its lag is not noise: the spread waits for the ordinary updates.
            if upd is None:
                cv2.accumulateWeighted(norm, mean, alpha)
            else:
                cv2.accumulateWeighted(norm, mean, alpha, mask=upd)
        else:
            # Pixels far (> 3 sigma) from the background are something passing (a
            # person): learned 20x slower, so they leave no ghost and do not inflate
            # the spread, while content that stays (a new poster) is absorbed in minutes.
            d2 = d * d
            far = cv2.compare(d2, var * np.float32(9.0), cv2.CMP_GT)
            near = cv2.bitwise_not(far)
            if upd is not None:
                near &= upd
                far &= upd
            cv2.accumulateWeighted(d2, var, alpha, mask=near)
            cv2.accumulateWeighted(norm, mean, alpha, mask=near)
            cv2.accumulateWeighted(norm, mean, alpha * cfg.changed_alpha_factor, mask=far)
        self._refresh_excess(rows)

    # -- components -------------------------------------------------------------

    def _search_windows(self, cand, n_cand) -> list[tuple[int, int, int, int]]:
        """Disjoint windows (x0, y0, x1, y1) holding every candidate plus the
        isolation margin. A few scattered candidates (the usual frame: a spot,
        or a noise pixel) get small windows each instead of one window
        spanning the image, which keeps connected components cheap."""
        H, W = cand.shape
        m = self.config.isolation_margin_px

        def grow(x0, y0, x1, y1):
            return (max(0, x0 - m), max(0, y0 - m), min(W, x1 + m), min(H, y1 + m))

        if n_cand > 64:
            x, y, w, h = cv2.boundingRect(cand)
            return [grow(x, y, x + w, y + h)]
        cells: dict[tuple[int, int], list[int]] = {}
        for x, y in cv2.findNonZero(cand).reshape(-1, 2):
            r = cells.setdefault((int(x) >> 6, int(y) >> 6), [int(x), int(y), int(x) + 1, int(y) + 1])
            r[0], r[1], r[2], r[3] = min(r[0], x), min(r[1], y), max(r[2], x + 1), max(r[3], y + 1)
        rects = [grow(*r) for r in cells.values()]
        merged = True
        while merged and len(rects) > 1:
            merged = False
            for i in range(len(rects)):
                for j in range(i + 1, len(rects)):
                    a, b = rects[i], rects[j]
                    if a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]:
                        rects[i] = (min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3]))
                        del rects[j]
                        merged = True
                        break
                if merged:
                    break
        return rects

    def _typical_var(self) -> float:
        """Median background variance over a sparse grid, refreshed every 32 frames."""
        if self._var_typ is None or self.frames_seen - self._var_typ[0] >= 32:
            self._var_typ = (self.frames_seen, float(np.median(self._bg.var[_SPARSE])))
        return self._var_typ[1]

    def _window_level(self, resid, level, rect) -> None:
        """The local level over one search window (what the full-frame box filter gives there)."""
        H, W = resid.shape
        xa, ya, xb, yb = rect
        r = self.config.local_px // 2
        px0, py0, px1, py1 = max(0, xa - r), max(0, ya - r), min(W, xb + r), min(H, yb + r)
        k = self.config.local_px
        lv = cv2.boxFilter(resid[py0:py1, px0:px1], -1, (k, k))
        level[ya:yb, xa:xb] = lv[ya - py0: yb - py0, xa - px0: xb - px0]

    def _components(self, img, resid, level, gain, rect, rejected) -> list[Spot]:
        """Spots = components of the *low*-threshold mask that contain candidate
        (high-threshold) pixels, stay compact and look like a laser spot. A laser
        spot is compact at a low threshold; the edge of a moving person or a lamp,
        broken into islands by noise at the high threshold, joins up at the low one
        into something large that runs out of the search window."""
        cfg = self.config
        H, W = img.shape
        xa, ya, xb, yb = rect
        loc = cv2.subtract(resid[ya:yb, xa:xb], level[ya:yb, xa:xb])
        exc = self._bg.excess[ya:yb, xa:xb]
        low = cv2.compare(loc, exc * (cfg.k_isolation / cfg.k_sigma), cv2.CMP_GT)
        cand = cv2.compare(loc, exc, cv2.CMP_GT)
        if self.mask is not None:
            cand &= self.mask[ya:yb, xa:xb]
        n, labels, stats, _ = cv2.connectedComponentsWithStats(low, connectivity=8)
        if n <= 1:
            return []
        seeds = np.bincount(labels[cand > 0], minlength=n)
        seeds[0] = 0
        sx, sy, sw, sh, sa = (stats[:, k] for k in range(5))
        rw, rh = xb - xa, yb - ya
        # touching a window edge that lies inside the image = extends beyond the margin
        escapes = ((sx == 0) & (xa > 0)) | ((sy == 0) & (ya > 0)) | ((sx + sw == rw) & (xb < W)) | ((sy + sh == rh) & (yb < H))
        large = (sa > cfg.max_spot_area) | (sw > cfg.max_spot_extent_px) | (sh > cfg.max_spot_extent_px) | escapes

        def reject(i, reason, score=0.0, at=None):
            if len(rejected) < cfg.max_rejected:
                x, y = at or (xa + sx[i] + sw[i] / 2 - 0.5, ya + sy[i] + sh[i] / 2 - 0.5)
                rejected.append(Candidate(0, float(x), float(y), reason, round(float(score), 2)))

        for i in np.nonzero((seeds > 0) & large)[0][:8]:
            reject(i, Reject.TOO_LARGE)
        idx = np.nonzero((seeds > 0) & ~large & (sa >= cfg.min_spot_area))[0]
        if idx.size == 0:
            return []
        big = np.nonzero(large & (sa > 0))[0]
        big = big[big > 0]
        near_big = None
        if big.size:
            # within large_margin_px of a large structure's own pixels (not of its
            # bounding box: a spot inside a projected rectangle is not beside its edge)
            g = cfg.large_margin_px
            lut = np.zeros(n, np.uint8)
            lut[big] = 255
            near_big = cv2.dilate(lut[labels], cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * g + 1, 2 * g + 1)))
        spots = []
        for i in idx:
            bx, by, bw, bh, area = (int(v) for v in stats[i])
            if near_big is not None and near_big[by: by + bh, bx: bx + bw][labels[by: by + bh, bx: bx + bw] == i].any():
                reject(i, Reject.BESIDE_LARGE)  # a person's outline, a lamp: not trusted
                continue
            gx, gy = bx + xa, by + ya
            sub_lab = labels[by: by + bh, bx: bx + bw] == i
            # local excess / threshold x k_sigma = excess in sigmas (or floor-limited sigmas)
            score = float(np.max(np.where(sub_lab, loc[by: by + bh, bx: bx + bw] / exc[by: by + bh, bx: bx + bw], 0.0))) * cfg.k_sigma * self.k_scale
            if score < cfg.k_peak * self.k_scale:
                reject(i, Reject.WEAK, score)
                continue
            spot = self._measure(img, gain, level, gx, gy, bw, bh, area, score, sub_lab)
            if spot is None:
                continue
            why = self._not_a_spot(img, gain, level, spot)
            if why:
                reject(i, why, score, (spot.x, spot.y))
                continue
            if self.mask is not None:
                xi, yi = int(round(spot.x)), int(round(spot.y))
                if not (0 <= xi < W and 0 <= yi < H and self.mask[yi, xi]):
                    reject(i, Reject.OUTSIDE_MASK, score, (spot.x, spot.y))
                    continue
            if not self._is_new(gain, loc, gx - xa, gy - ya, sub_lab, spot):
                reject(i, Reject.STATIC, score, (spot.x, spot.y))
                continue
            spots.append(spot)
        return spots

    def _is_new(self, gain, loc, ox, oy, comp, spot: Spot) -> bool:
        """A laser spot is an onset (it has risen since the last exposure) or continues
        a spot of the last exposure; a ghost the background took in, or fixed content,
        was as bright before (the difference of the 3x3-filtered frames stays at noise)."""
        cfg = self.config
        if len(self._history) < 2 or any(p.distance_to(spot.x, spot.y) <= cfg.continue_px for p in self._prev_spots):
            return True
        bw, bh = comp.shape[1], comp.shape[0]
        gx, gy = spot.bbox[0], spot.bbox[1]
        now = self._history[-1][2][gy: gy + bh, gx: gx + bw][comp]
        need = cfg.new_fraction * float(np.sum(loc[oy: oy + bh, ox: ox + bw][comp]))
        # against the last exposure, or the one before (a pulse that began late in
        # the last one rose over two, too dim to be a spot in the first)
        for _, g_then, then in list(self._history)[-2: -4: -1]:
            # summed over the component (a matched filter: the noise of one pixel's
            # difference let a ghost's corner through every few dozen frames)
            if float(np.sum(now - then[gy: gy + bh, gx: gx + bw][comp] * np.float32(gain / g_then))) >= need:
                return True
        return False

    def _not_a_spot(self, img, gain, level, spot: "Spot") -> str:
        """The shape tests: '' for a laser spot, else the ``Reject`` reason.

        Around the spot (a dot, or a streak's segment) a ring from ~2.5 PSF sigmas
        out must be flat screen: its brightest tenth well below the spot's peak
        (else it is the edge or corner of something bright) and its spread at
        the noise (else changing structure: clothing, a moving outline). A dot
        must be wider than one pixel and no wider than the declared spot size.
        """
        cfg = self.config
        lo, hi = cfg.spot_sigma_px
        H, W = img.shape
        if not spot.saturated and spot.width_px > 1.15 * hi + 0.2:
            return Reject.TOO_WIDE  # (a streak's width is its PSF's too)
        if not spot.is_streak and spot.width_px < cfg.narrow_width_px and spot.sigma_score < cfg.k_peak_narrow * self.k_scale:
            # MJPG noise at threshold comes in narrow blobs (sigma ~0.5 px); a dim
            # laser dot is wider (its core alone measures >= 0.65 px)
            return Reject.SPECK
        ax, ay = spot.x, spot.y
        bx, by = spot.other_end or (ax, ay)
        r_in = max(3.5, 2.5 * min(max(spot.width_px, lo), hi))
        r_out = r_in + 3.0
        r_far = max(r_in, 2.5 * hi) + 4.0  # the outer edge of the moving test's ring
        x0, x1 = max(0, int(min(ax, bx) - r_far)), min(W, int(max(ax, bx) + r_far) + 2)
        y0, y1 = max(0, int(min(ay, by) - r_far)), min(H, int(max(ay, by) + r_far) + 2)
        patch = img[y0:y1, x0:x1].astype(np.float32) - self._bg.mean[y0:y1, x0:x1] * np.float32(gain) - level[y0:y1, x0:x1]
        yy, xx = np.ogrid[y0:y1, x0:x1]
        dx, dy = bx - ax, by - ay
        L2 = dx * dx + dy * dy
        u = 0.0 if L2 == 0 else np.clip(((xx - ax) * dx + (yy - ay) * dy) / L2, 0.0, 1.0)
        dist = np.hypot(xx - (ax + u * dx), yy - (ay + u * dy))
        ring = patch[(dist >= r_in) & (dist <= r_out)]
        core = dist <= 1.5
        if ring.size < 12 or not core.any():
            return ""
        m = float(np.median(ring))
        top = float(patch[core].max()) - m
        if float(np.percentile(ring, 90)) - m > cfg.ring_fraction * top:
            return Reject.RING
        yi, xi = min(max(int(round(spot.y)), 0), H - 1), min(max(int(round(spot.x)), 0), W - 1)
        # the pixel's own spread, but never far above the typical pixel's (a
        # person lingering there may have inflated it)
        sd_pix = float(np.sqrt(min(self._bg.var[yi, xi], 2.0 * self._typical_var()))) * self._pix_ratio
        spread = 1.4826 * float(np.median(np.abs(ring - m)))
        if spread > cfg.k_structure * sd_pix and not spot.saturated:
            return Reject.LOCAL_CHANGE
        if len(self._history) == self._history.maxlen and not spot.saturated:
            # The screen around a laser spot holds still: projected content that has
            # appeared and stays is fine, but around a person's reflective badge or
            # a fold of their clothing the picture moves.
            then, g_then, _ = self._history[0]
            # a ring beyond the largest spot's wings (only the new spot's own light
            # differs there otherwise)
            m_in = max(r_in, 2.5 * hi) + 1.0
            sel = (dist >= m_in) & (dist <= m_in + 3.0)
            was = then[y0:y1, x0:x1][sel].astype(np.float32) * np.float32(gain / g_then)
            diff = img[y0:y1, x0:x1][sel].astype(np.float32) - was
            md = float(np.median(diff))
            sd_diff = 1.4826 * float(np.median(np.abs(diff - md)))
            # on changed surroundings (the local level far from the learned screen)
            # only content that holds really still may carry a spot
            own = spot.flux / float(cfg.local_px * cfg.local_px)  # the spot's own light in the local level
            changed = abs(float(level[yi, xi]) - own) > cfg.k_change * float(np.sqrt(self._bg.var[yi, xi]))
            k = cfg.k_moving_changed if changed else cfg.k_moving
            if max(abs(md), sd_diff) > k * 1.41 * sd_pix:
                return Reject.LOCAL_CHANGE
        if not spot.is_streak:
            # brightest pixel against the mean of its 3x3: 1.2-1.7 for a PSF of sigma
            # 1.1-1.8 px, 9 for one hot pixel (1.4-2.6 once MJPG has smeared it)
            py, px = np.unravel_index(int(np.argmax(np.where(core, patch, -np.inf))), patch.shape)
            nb = patch[max(0, py - 1): py + 2, max(0, px - 1): px + 2]
            # (by more than the noise could make it: with white sensor noise a dim
            # dot's brightest pixel scatters well above its 3x3 mean)
            # (unsmeared, with white noise, one hot pixel stands out more: ratio x k_scale)
            if patch[py, px] - m - cfg.speck_ratio * self.k_scale * (float(nb.mean()) - m) > 2.5 * sd_pix:
                return Reject.SPECK
        return ""

    def _measure(self, img, gain, level, gx, gy, bw, bh, area, score, comp=None) -> Spot | None:
        """Sub-pixel centroid (or streak start) from the raw image over a component."""
        cfg = self.config
        H, W = img.shape
        pad = 3
        xa, ya = max(0, gx - pad), max(0, gy - pad)
        xb, yb = min(W, gx + bw + pad), min(H, gy + bh + pad)
        raw = img[ya:yb, xa:xb].astype(np.float32)
        # above the background and the local level (a spot on newly projected content)
        w = raw - self._bg.mean[ya:yb, xa:xb] * np.float32(gain) - level[ya:yb, xa:xb]
        # Weigh only the component's own pixels: noise around the spot would
        # drag the centroid (measured: 0.22 px mean error at 6 sigma this way,
        # 0.39 px with a 2-sigma cut over the bounding box).
        keep = w > 0
        if comp is not None:
            m = np.zeros(w.shape, bool)
            m[gy - ya: gy - ya + bh, gx - xa: gx - xa + bw] = comp
            keep &= m
        w[~keep] = 0.0
        M = cv2.moments(w)  # one C pass: flux, centroid, second moments
        flux = float(M["m00"])
        if flux <= 0:
            return None
        cx = M["m10"] / flux + xa
        cy = M["m01"] / flux + ya
        peak = float(raw.max())
        # Independent pixel noise through the weighted mean: var = sum sd_i^2 r_i^2 / (2 flux^2)
        # per axis, x1.5 in sd because the noise also picks which pixels are in the
        # component (factor measured on synthetic spots, tests/sensors/test_detection.py);
        # 0.02 px floor. sd_raw ~ 3x the 3x3-filtered spread.
        V = np.where(keep, self._bg.var[ya:yb, xa:xb], 0.0).astype(np.float32) * np.float32(9.0)
        Mv = cv2.moments(V)
        if Mv["m00"] > 0:
            vx, vy = Mv["m10"] / Mv["m00"] + xa - cx, Mv["m01"] / Mv["m00"] + ya - cy
            r2 = Mv["mu20"] + Mv["mu02"] + Mv["m00"] * (vx * vx + vy * vy)
        else:
            r2 = 0.0
        var_c = 2.25 * r2 / (2 * flux * flux)
        spot = Spot(
            x=cx, y=cy, peak=peak, area=area, sigma_score=score, bbox=(gx, gy, bw, bh), flux=flux,
            centroid=(cx, cy), saturated=peak >= 254.5, position_sd_px=float(np.hypot(np.sqrt(var_c), 0.02)),
        )
        # Elongation from the weighted second moments.
        cxx, cyy, cxy = M["mu20"] / flux, M["mu02"] / flux, M["mu11"] / flux
        tr, det = cxx + cyy, cxx * cyy - cxy * cxy
        disc = np.sqrt(max(tr * tr / 4 - det, 0.0))
        lmax, lmin = tr / 2 + disc, max(tr / 2 - disc, 1e-6)
        length = np.sqrt(12.0 * lmax)  # a uniform segment of length L has variance L^2/12
        if abs(cxy) > 1e-9:
            ax_, ay_ = cxy, lmax - cxx
        else:
            ax_, ay_ = (1.0, 0.0) if cxx >= cyy else (0.0, 1.0)
        nrm = float(np.hypot(ax_, ay_))
        axis = np.array([ax_ / nrm, ay_ / nrm])
        # A dot smeared over L px: variance along = PSF^2 + L^2/12, across = PSF^2.
        spot.motion_px = float(np.sqrt(12.0 * max(lmax - lmin, 0.0)))
        spot.axis = (float(axis[0]), float(axis[1]))
        spot.width_px = float(np.sqrt(lmin))
        if length >= cfg.streak_min_length_px and np.sqrt(lmax / lmin) >= cfg.streak_min_elongation:
            ends = _streak_ends(w, xa, ya, (cx, cy), axis, length)
            if ends is not None:
                (sx, sy), (ex, ey), L, contrast = ends
                spot.ambiguous = contrast < self.config.streak_end_contrast
                spot.x, spot.y = sx, sy
                spot.other_end = (ex, ey)
                spot.is_streak = True
                spot.length_px = L
        return spot


_SPARSE = (slice(4, None, 8), slice(4, None, 8))  # pixels sampled to measure the noise's correlation


def _noise_ratio(raw: np.ndarray, filt: np.ndarray) -> float:
    """Raw pixel sigma / 3x3-filtered sigma over a frame stack (3 for white noise,
    ~2 for MJPG-decoded noise, which is spatially correlated)."""
    r = np.median(raw.std(axis=0))
    f = np.median(filt.std(axis=0))
    return float(np.clip(r / f, 1.0, 3.0)) if f > 0 else 3.0


def _streak_ends(w, xa, ya, centre, axis, length):
    """The streak's two ends along ``axis``, brighter-first, located at half of
    each end's plateau level on the profile along the streak."""
    from scipy.ndimage import map_coordinates

    cx, cy = centre
    normal = np.array([-axis[1], axis[0]])
    half = length / 2 + 6.0
    s = np.arange(-half, half + 1e-9, 0.25)
    offs = np.arange(-2.0, 2.01, 1.0)
    px = cx + s[:, None] * axis[0] + offs[None, :] * normal[0] - xa
    py = cy + s[:, None] * axis[1] + offs[None, :] * normal[1] - ya
    prof = map_coordinates(w, [py.ravel(), px.ravel()], order=1, mode="constant", cval=0.0).reshape(px.shape).sum(axis=1)
    if prof.max() <= 0:
        return None
    on = np.nonzero(prof > 0.25 * prof.max())[0]
    i0, i1 = on[0], on[-1]
    span = i1 - i0
    if span < 8:
        return None
    q = max(span // 4, 2)
    lvl0 = prof[i0: i0 + q].max()
    lvl1 = prof[i1 - q + 1: i1 + 1].max()

    def crossing(i_edge, step, level):
        # walk inward from the outer edge to where the profile reaches level/2
        target = level / 2
        j = i_edge
        while 0 <= j - step < len(prof) and prof[j] > target:
            j -= step
        while 0 <= j < len(prof) and prof[j] < target:
            j += step
        k = j - step
        if not (0 <= k < len(prof)) or prof[j] == prof[k]:
            return s[j]
        return s[k] + (s[j] - s[k]) * (target - prof[k]) / (prof[j] - prof[k])

    s0 = crossing(i0, 1, lvl0)
    s1 = crossing(i1, -1, lvl1)
    p0 = (cx + s0 * axis[0], cy + s0 * axis[1])
    p1 = (cx + s1 * axis[0], cy + s1 * axis[1])
    # Brightest end first: sum over the first quarter of each end.
    b0 = prof[i0: i0 + q].sum()
    b1 = prof[i1 - q + 1: i1 + 1].sum()
    L = float(abs(s1 - s0))
    contrast = float(max(b0, b1) / max(min(b0, b1), 1e-9))
    return (p0, p1, L, contrast) if b0 >= b1 else (p1, p0, L, contrast)
