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

from dataclasses import dataclass, field, fields

import cv2
import numpy as np

from motorlab.errors import BadInput

from .frames import Frame


@dataclass
class DetectorConfig:
    k_sigma: float = 7.0  # candidate pixel: excess > k_sigma x spread of the filtered image
    k_peak: float = 8.0  # a spot's peak must reach this many sigmas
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
    exclusion_px: int = 4  # margin around accepted spots kept out of the background update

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


class Detections(list):
    """The spots of one frame (a plain list of ``Spot``) plus why, if none could be sought.

    ``status`` is "ok", "warming_up" or "suppressed"; ``reason`` says why
    detection was suppressed (guard) or is not running yet.
    """

    def __init__(self, spots=(), status: str = "ok", reason: str = "", frame_index: int = -1, gain: float = 1.0):
        super().__init__(spots)
        self.status = status
        self.reason = reason
        self.frame_index = frame_index
        self.gain = gain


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

    # -- public -------------------------------------------------------------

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
        filt = cv2.boxFilter(img, cv2.CV_32F, (3, 3))

        if self._bg is None or self._bg.n < cfg.warmup_frames:
            self._warm_up(filt)
            return Detections(status="warming_up", reason=f"learning the background ({self._bg.n}/{cfg.warmup_frames} frames)", frame_index=frame.index)

        bg = self._bg
        gain = self._global_gain(filt, bg.mean)
        jump = abs(gain / self._last_gain - 1.0)
        self._last_gain = gain
        # Excess in background units (frame / gain - mean), where the spread was learned.
        resid = cv2.addWeighted(filt, 1.0 / gain, bg.mean, -1.0, 0.0)
        cand = cv2.compare(resid, bg.excess, cv2.CMP_GT)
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
            return Detections(status="suppressed", reason=reason or self._guard_reason + " (settling)", frame_index=frame.index, gain=gain)

        spots: list[Spot] = []
        if n_cand:
            spots = []
            for rect in self._search_windows(cand, n_cand):
                spots += self._components(img, filt, resid, cand, gain, rect)
        self._update_background(filt, gain, cfg.alpha, spots)
        return Detections(spots, frame_index=frame.index, gain=gain)

    # -- background -----------------------------------------------------------

    def _warm_up(self, filt: np.ndarray) -> None:
        cfg = self.config
        if self._bg is None:
            z = np.zeros_like(filt)
            self._bg = _Background(mean=filt.copy(), var=z, excess=z.copy(), n=1)
            self._sum2 = np.zeros(filt.shape, np.float64)
            return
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
            del self._sum2
            self._refresh_excess(slice(None))
            self._last_gain = 1.0

    def _refresh_excess(self, rows) -> None:
        cfg = self.config
        bg = self._bg
        # OpenCV ops write into the row-strided view in place (~2x numpy's speed here).
        sd = cv2.sqrt(cv2.max(bg.var[rows], cfg.min_spread_dn**2))
        cv2.max(cv2.multiply(sd, cfg.k_sigma), cfg.floor_dn, dst=bg.excess[rows])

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
        norm = filt[rows] if gain == 1.0 else filt[rows] * (1.0 / gain)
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
        if upd is None:
            cv2.accumulateWeighted(d * d, var, alpha)
            cv2.accumulateWeighted(norm, mean, alpha)
        else:
            cv2.accumulateWeighted(d * d, var, alpha, mask=upd)
            cv2.accumulateWeighted(norm, mean, alpha, mask=upd)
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

    def _components(self, img, filt, resid, cand, gain, rect) -> list[Spot]:
        """Spots = components of the *low*-threshold mask that contain candidate
        (high-threshold) pixels and stay compact. A laser spot is compact at a
        low threshold; the edge of a moving person or a lamp, broken into
        islands by noise at the high threshold, joins up at the low one into
        something large that runs out of the search window."""
        cfg = self.config
        H, W = img.shape
        xa, ya, xb, yb = rect
        low_thr = self._bg.excess[ya:yb, xa:xb] * (cfg.k_isolation / cfg.k_sigma)
        low = cv2.compare(resid[ya:yb, xa:xb], low_thr, cv2.CMP_GT)
        n, labels, stats, _ = cv2.connectedComponentsWithStats(low, connectivity=8)
        if n <= 1:
            return []
        seeds = np.bincount(labels[cand[ya:yb, xa:xb] > 0], minlength=n)
        seeds[0] = 0
        sx, sy, sw, sh, sa = (stats[:, k] for k in range(5))
        rw, rh = xb - xa, yb - ya
        # touching a window edge that lies inside the image = extends beyond the margin
        escapes = ((sx == 0) & (xa > 0)) | ((sy == 0) & (ya > 0)) | ((sx + sw == rw) & (xb < W)) | ((sy + sh == rh) & (yb < H))
        large = (sa > cfg.max_spot_area) | (sw > cfg.max_spot_extent_px) | (sh > cfg.max_spot_extent_px) | escapes
        ok = (seeds > 0) & ~large & (sa >= cfg.min_spot_area)
        idx = np.nonzero(ok)[0]
        if idx.size == 0:
            return []
        big = np.nonzero(large & (sa > 0))[0]
        big = big[big > 0]
        g = cfg.large_margin_px
        spots = []
        for i in idx:
            bx, by, bw, bh, area = (int(v) for v in stats[i])
            if big.size and np.any(
                (sx[big] - g < bx + bw) & (sx[big] + sw[big] + g > bx) & (sy[big] - g < by + bh) & (sy[big] + sh[big] + g > by)
            ):
                continue  # next to a large structure (a person's outline, a lamp): not trusted
            gx, gy = bx + xa, by + ya
            sub_lab = labels[by: by + bh, bx: bx + bw] == i
            sub_res = resid[gy: gy + bh, gx: gx + bw]
            sub_exc = self._bg.excess[gy: gy + bh, gx: gx + bw]
            # excess / threshold x k_sigma = excess in sigmas (or floor-limited sigmas)
            score = float(np.max(np.where(sub_lab, sub_res / sub_exc, 0.0))) * cfg.k_sigma
            if score < cfg.k_peak:
                continue
            spot = self._measure(img, gain, gx, gy, bw, bh, area, score, sub_lab)
            if spot is None:
                continue
            if self.mask is not None:
                xi, yi = int(round(spot.x)), int(round(spot.y))
                if not (0 <= xi < W and 0 <= yi < H and self.mask[yi, xi]):
                    continue
            spots.append(spot)
        return spots

    def _measure(self, img, gain, gx, gy, bw, bh, area, score, comp=None) -> Spot | None:
        """Sub-pixel centroid (or streak start) from the raw image over a component."""
        cfg = self.config
        H, W = img.shape
        pad = 3
        xa, ya = max(0, gx - pad), max(0, gy - pad)
        xb, yb = min(W, gx + bw + pad), min(H, gy + bh + pad)
        raw = img[ya:yb, xa:xb].astype(np.float32)
        w = raw - self._bg.mean[ya:yb, xa:xb] * np.float32(gain)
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
        V = np.where(keep, self._bg.var[ya:yb, xa:xb], 0.0).astype(np.float32) * np.float32(9.0 * gain * gain)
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
        if length >= cfg.streak_min_length_px and np.sqrt(lmax / lmin) >= cfg.streak_min_elongation:
            ends = _streak_ends(w, xa, ya, (cx, cy), axis, length)
            if ends is not None:
                (sx, sy), (ex, ey), L = ends
                spot.x, spot.y = sx, sy
                spot.other_end = (ex, ey)
                spot.is_streak = True
                spot.length_px = L
        return spot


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
    return (p0, p1, L) if b0 >= b1 else (p1, p0, L)
