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
   large component, not in a large changing region (``change_mask``), inside
   the projection mask, and peaks above ``k_peak`` sigmas. Its position is the brightness-weighted sub-pixel centroid of the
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
from dataclasses import dataclass

import cv2
import numpy as np

from .detection_types import Candidate, Detections, DetectorConfig, Reject, Spot, stamp  # noqa: F401 (the public API)
from .frames import Frame, exposure_midpoint_ns
from .block_grid import block_phase
from .change_mask import ChangeMask
from .noise_tail import DarkExceedances, NoiseTailMap, NoiseTailMeter
from .order_stats import median
from .spread import PooledSpread, noise_ratio
from .components import beside_large, label_window, maybe_beside, peak_ratios, search_windows
from .second_look import STALE_REASONS, SecondLook
from .spot_shape import SpotShape


@dataclass
class _Background:
    mean: np.ndarray  # float32, filtered image
    var: np.ndarray  # float32
    excess: np.ndarray  # float32 threshold on the excess: max(k sigma, floor)
    n: int = 0
    neg_excess: np.ndarray | None = None  # -excess, kept with it (the darkening test reads it every frame)
    var_eff: np.ndarray | None = None  # the variance the thresholds use (``spread.PooledSpread``)


class SpotDetector(SpotShape, SecondLook):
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
        self._change = ChangeMask(lag=self.config.change_lag_frames)  # large regions changing: people, content
        self.noise_tail = NoiseTailMeter()  # heavier-tailed noise (a re-encoded video) raises k_peak ...
        self.noise_map = NoiseTailMap()  # ... and so does, locally, a spread that lags changed content
        self._dark = DarkExceedances()
        self._pooled = PooledSpread()  # the neighbourhood floor of the spread (thresholds, noise tail)
        self._pix_ratio = 2.0  # raw pixel sigma / filtered sigma (2 for MJPG noise, 3 for white): measured at warm-up
        self._blocks: tuple[int, int] | None = None  # where the JPEG blocks begin (x, y mod 8): measured at warm-up

    # -- public -------------------------------------------------------------

    @property
    def k_scale(self) -> float:
        """The thresholds are set for MJPG-decoded noise (the 3x3 filter cuts it ~2x);
        white sensor noise it cuts 3x, so a dot scores ~1.5x higher against the same
        pixel noise: thresholds x1.25 (k_peak 5.5 -> 6.9; no noise hit in 10 minutes of
        white noise, a 6-sigma dot still found; 1.35 lost 9 % of them)."""
        return self._k_scale

    @property
    def _pix_ratio(self) -> float:
        return self._ratio

    @_pix_ratio.setter
    def _pix_ratio(self, value: float) -> None:
        # k_scale is read a dozen times per candidate: computed once here
        self._ratio = float(value)
        self._k_scale = float(np.clip(self._ratio / 2.1, 1.0, 1.25))
        # JPEG rings round a dot in proportion to its contrast, the more the harder it
        # compressed (the ratio falls): 0.045 of the peak at a webcam's ~q90 (ratio ~2),
        # ~0.1 after OpenCV's MJPG writer (ratio ~1.45, rendered videos), none for white noise
        self._ringing_scale = float(np.clip((2.0 / self._ratio) ** 2.5, 0.25, 2.5))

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
        self._learn_noise(raw, stack[(slice(None),) + _SPARSE], images[0], images[-1])
        self._bg = _Background(mean=mean, var=np.maximum(var, floor).astype(np.float32), excess=z, n=cfg.warmup_frames)
        self._refresh_excess(slice(None))
        self._last_gain = 1.0
        self._shape = mean.shape

    def _read_noise_tail(self, resid: np.ndarray, changed: bool) -> None:
        below = self._dark(resid, self._bg.var_eff)
        if not changed:  # the whole video's reading: quiet frames only
            self.noise_tail.add(below)
            self.noise_map.reference = self.noise_tail.rate if self.noise_tail.factor > 1.0 else 0.0
        self.noise_map.add(below)

    def tail_rise(self, x: float, y: float) -> tuple[float, float]:
        """The thresholds' rise at (x, y) for the noise's tail: the whole video's times a
        cell's beyond it, and the cell's alone (the part support cannot stand in for)."""
        local = self.noise_map.factor_at(x, y)
        return self.noise_tail.factor * local, local

    def spread(self) -> np.ndarray | None:
        """Current per-pixel background spread of the filtered image (for diagnostics)."""
        return None if self._bg is None else np.sqrt(self._bg.var)

    def process(self, frame: Frame) -> Detections:
        img = frame.image
        self._check_frame(img, frame.index)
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
        self._change.update(filt, gain, float(np.sqrt(self._typical_var())), bg.mean)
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
        changed = n_cand > 64 or cv2.countNonZero(cv2.compare(resid, bg.neg_excess, cv2.CMP_LT)) > 64
        if changed:
            k = cfg.local_px
            cv2.boxFilter(resid, -1, (k, k), dst=level)
            cand = cv2.compare(loc := cv2.subtract(resid, level), bg.excess, cv2.CMP_GT)
            if self.mask is not None:
                cand &= self.mask
            n_cand = cv2.countNonZero(cand)

        reason = self._guard(jump, n_cand, cand.size)
        if self._guard_left > 0 or reason:
            if not reason:
                self._guard_left -= 1
            self.frames_suppressed += 1
            # (not in a frame that trips it: what came on with the light, a lamp's glint on
            # something shiny, is then no laser onset, and in the next it is no longer new)
            spots, rejected = ([], []) if reason else self._guarded_look(img, resid, level, gain, frame)
            self._update_background(filt, gain, cfg.relearn_alpha, spots, all_rows=True)
            self._change.relearn(bg.mean, filt, gain, cfg.relearn_alpha, spots, cfg.exclusion_px)
            self._prev_spots = spots
            return Detections(spots, status="suppressed", reason=reason or self._guard_reason + " (settling)",
                              frame_index=frame.index, gain=gain, rejected=rejected)

        self._read_noise_tail(loc if changed else resid, changed)
        spots: list[Spot] = []
        rejected: list[Candidate] = []
        if n_cand:
            for rect in self._search_windows(cand, n_cand):
                if not changed:
                    self._window_level(resid, level, rect)
                spots += self._components(img, resid, level, gain, rect, rejected, (loc, cand) if changed else None)
            spots += self._second_look(img, resid, level, gain, rejected, spots)
            stamp(rejected, exposure_midpoint_ns(frame), frame.index, cfg.max_rejected)
        self._update_background(filt, gain, cfg.alpha, spots)
        self._change.relearn(bg.mean, filt, gain, cfg.relearn_alpha, spots, cfg.exclusion_px)
        self._prev_spots = spots
        out = Detections(spots, frame_index=frame.index, gain=gain, rejected=rejected)
        out.confirms = self._confirms_in(resid)
        return out

    def _check_frame(self, img: np.ndarray, index: int) -> None:
        """A frame the detector can compare with what it learned, or a clear error."""
        if img.ndim != 2 or img.dtype != np.uint8:
            raise ValueError(f"frame {index}: image must be uint8 H x W grey, got {img.dtype} {img.shape}")
        if self._shape is not None and img.shape != self._shape:
            raise ValueError(f"frame {index}: image size changed from {self._shape} to {img.shape}")
        self._shape = img.shape
        if self.mask is not None and self.mask.shape != img.shape:
            raise ValueError(f"projection mask is {self.mask.shape}, frames are {img.shape}")

    def _guard(self, jump: float, n_cand: int, size: int) -> str:
        """The illumination guard's reason to suppress this frame ('' for none); arms the guard."""
        cfg = self.config
        why = []
        if jump > cfg.gain_jump:
            why.append(f"illumination jump: global brightness changed {jump * 100:.0f}% in one frame (guard at {cfg.gain_jump * 100:.0f}%)")
        if n_cand > cfg.max_bright_fraction * size:
            why.append(f"too many bright pixels: {n_cand} ({n_cand / size * 100:.1f}% of the image, guard at {cfg.max_bright_fraction * 100:.1f}%)")
        reason = "; ".join(why)
        if reason:
            self._guard_left = cfg.guard_frames
            self._guard_reason = reason
        return reason

    # -- background -----------------------------------------------------------

    def _warm_up(self, filt: np.ndarray, img: np.ndarray) -> None:
        cfg = self.config
        if self._bg is None:
            z = np.zeros_like(filt)
            self._bg = _Background(mean=filt.copy(), var=z, excess=z.copy(), n=1)
            self._sum2 = np.zeros(filt.shape, np.float64)
            self._samples = [(img[_SPARSE].astype(np.float32), filt[_SPARSE])]
            self._first_raw = img.copy()  # (a driver may reuse its buffer)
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
            self._learn_noise(raw, flt, self._first_raw, img)
            del self._sum2, self._samples, self._first_raw
            self._refresh_excess(slice(None))
            self._last_gain = 1.0

    def _learn_noise(self, raw, filt, first, last) -> None:
        """The noise's correlation (sampled raw / filtered pixels) and JPEG grid (first, last frames)."""
        self._pix_ratio = noise_ratio(raw, filt)
        self._blocks = block_phase(np.asarray(last, np.float32) - np.asarray(first, np.float32))

    def _refresh_excess(self, rows) -> None:
        cfg = self.config
        bg = self._bg
        # OpenCV ops write into the row-strided view in place (~2x numpy's speed here).
        self._pooled.refresh(bg.var, everything=rows == slice(None))
        eff = self._pooled.floor(bg.var, rows)
        if bg.var_eff is None or bg.var_eff.shape != bg.var.shape:
            bg.var_eff = np.empty_like(bg.var)
        bg.var_eff[rows] = eff
        sd = cv2.sqrt(cv2.max(eff, cfg.min_spread_dn**2))
        cv2.max(cv2.multiply(sd, cfg.k_sigma * self.k_scale), cfg.floor_dn, dst=bg.excess[rows])
        if bg.neg_excess is None or bg.neg_excess.shape != bg.excess.shape:
            bg.neg_excess = np.negative(bg.excess)
        else:
            cv2.multiply(bg.excess[rows], -1.0, dst=bg.neg_excess[rows])  # (numpy on the row-strided view: ~1.5x)

    def _global_gain(self, filt: np.ndarray, mean: np.ndarray) -> float:
        # Median on a sparse grid: robust to spots and to a blob covering < half the picture.
        f = filt[4::16, 4::16]
        m = mean[4::16, 4::16]
        ok = m > 4.0
        if np.count_nonzero(ok) < 16:
            return 1.0
        return float(median(f[ok] / m[ok]))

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
        return search_windows(cand, n_cand, self.config.isolation_margin_px)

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

    def _window_masks(self, resid, level, exc, rect, whole):
        """The window's (resid - level, candidate mask): cut from the frame loop's
        whole-frame ones when it has them, else computed over the window only."""
        xa, ya, xb, yb = rect
        if whole is not None:
            return whole[0][ya:yb, xa:xb], whole[1][ya:yb, xa:xb]
        loc = cv2.subtract(resid[ya:yb, xa:xb], level[ya:yb, xa:xb])
        cand = cv2.compare(loc, exc, cv2.CMP_GT)
        if self.mask is not None:
            cand &= self.mask[ya:yb, xa:xb]
        return loc, cand

    def _components(self, img, resid, level, gain, rect, rejected, whole=None, busy_at=None, back=2) -> list[Spot]:
        """Spots = components of the *low*-threshold mask that contain candidate
        (high-threshold) pixels, stay compact and look like a laser spot. A laser
        spot is compact at a low threshold; the edge of a moving person or a lamp,
        broken into islands by noise at the high threshold, joins up at the low one
        into something large that runs out of the search window. ``whole``: the
        frame loop's (resid - level, candidates) over the whole frame, if it has them;
        ``busy_at`` the change test (the change mask's ``busy_at`` unless given);
        ``back`` the exposures an onset may have risen over (``_is_new``)."""
        cfg = self.config
        busy_at = busy_at or self._change.busy_at
        H, W = img.shape
        xa, ya, xb, yb = rect
        exc = self._bg.excess[ya:yb, xa:xb]
        loc, cand = self._window_masks(resid, level, exc, rect, whole)
        found = label_window(loc, exc, cand, cfg.k_isolation / cfg.k_sigma)
        if found is None:
            return []
        n, labels, stats, seeds, pts = found
        sx, sy, sw, sh, sa = (stats[:, k] for k in range(5))
        rw, rh = xb - xa, yb - ya
        # touching a window edge = extends beyond the margin (at the image border too:
        # a person entering the view is cut there, and a cut spot cannot be measured)
        escapes = (sx == 0) | (sy == 0) | (sx + sw == rw) | (sy + sh == rh)
        large = (sa > cfg.max_spot_area) | (sw > cfg.max_spot_extent_px) | (sh > cfg.max_spot_extent_px) | escapes

        def reject(i, reason, score=0.0, at=None):
            # (the audit keeps max_rejected a frame, but the second look needs every
            # candidate a stale background may have hidden: in a busy room people's
            # outlines filled the audit's share and hid the pulses after them)
            if len(rejected) < cfg.max_rejected or reason in STALE_REASONS:
                x, y = at or (xa + sx[i] + sw[i] / 2 - 0.5, ya + sy[i] + sh[i] / 2 - 0.5)
                box = (int(xa + sx[i]), int(ya + sy[i]), int(sw[i]), int(sh[i]))
                rejected.append(Candidate(0, float(x), float(y), reason, round(float(score), 2), bbox=box))

        for i in np.nonzero((seeds > 0) & large)[0][:8]:
            reject(i, Reject.TOO_LARGE)
        idx = np.nonzero((seeds > 0) & ~large & (sa >= cfg.min_spot_area))[0]
        if idx.size == 0:
            return []
        big = np.nonzero(large & (sa > 0))[0]
        big = big[big > 0]
        lut = maybe = None
        st = stats.tolist()
        if big.size:
            lut = np.zeros(n, np.uint8)
            lut[big] = 255
            maybe = maybe_beside(lut, labels, n, idx.size, cfg.large_margin_px)
        # local excess / threshold = excess in k_sigma units (pixels above the threshold
        # outside the projection count too, as over the whole component)
        if self.mask is not None:
            pts = cv2.findNonZero(cv2.compare(loc, exc, cv2.CMP_GT)).reshape(-1, 2)
        peaks = peak_ratios(loc, exc, labels, n, pts)
        spots = []
        for i in idx:
            bx, by, bw, bh, area = st[i]
            if lut is not None and (maybe is None or maybe[i]) and beside_large(lut, labels, i, st[i][:4], cfg.large_margin_px):
                reject(i, Reject.BESIDE_LARGE)  # a person's outline, a lamp: not trusted
                continue
            score = float(peaks[i]) * cfg.k_sigma * self.k_scale  # in sigmas (or floor-limited sigmas)
            # (the uniform-step test only for what could be a spot: ~25 such candidates a frame in a busy room)
            if busy_at(xa + bx + bw / 2, ya + by + bh / 2) and (score < cfg.k_peak * self.k_scale or not self._stepped((xa + bx, ya + by, bw, bh))):
                reject(i, Reject.CHANGED_REGION)  # a person's badge or clothing, content being moved
                continue
            gx, gy = bx + xa, by + ya
            sub_lab = labels[by: by + bh, bx: bx + bw] == i
            # (under the whole video's share of the rise: a spot with k_tail_support in its other exposure)
            rise, local = self.tail_rise(xa + bx + bw / 2, ya + by + bh / 2)
            tail = score < cfg.k_peak * self.k_scale * rise
            if score < cfg.k_peak * self.k_scale * (local if cfg.k_tail_support > 0 else rise):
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
            if not self._is_new(gain, loc, gx - xa, gy - ya, sub_lab, spot, back):
                reject(i, Reject.STATIC, score, (spot.x, spot.y))
                continue
            spot.support_k = cfg.k_tail_support if tail else 0.0
            spot.confirmed = self._confirmed(spot)
            spots.append(spot)
        return spots


_SPARSE = (slice(4, None, 8), slice(4, None, 8))  # pixels sampled to measure the noise's correlation
