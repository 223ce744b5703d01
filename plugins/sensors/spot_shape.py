"""What makes a component a laser spot: its measurement (sub-pixel centroid, a
streak's start) and the shape and onset tests, as a part of ``SpotDetector``."""

from __future__ import annotations

import cv2
import numpy as np
from scipy.ndimage import map_coordinates

from .block_grid import block_span
from .detection_types import Reject, Spot
from .order_stats import median, percentile, robust_sd
from .uniform_step import stepped_uniformly


SD_PIX_FLOOR_DN = 0.5  # the least raw-pixel spread the ring tests assume (quantisation, 1/sqrt(12) = 0.29, and a margin)
SMEAR_RING_PX = 4.0  # a smear at least this long (second moments) gets its ring round the segment ...
SMEAR_WIDTH = 0.8  # ... if no wider than this fraction of the largest PSF sigma
DWELL_SKEW = 0.3  # a short smear skewed at least this much along itself began at its dense end (``_dwell_end``) ...
DWELL_AT = 0.45  # ... this fraction of its length from the centroid


class SpotShape:
    """The per-component tests of ``SpotDetector`` (uses its config, background and history)."""

    def _is_new(self, gain, loc, ox, oy, comp, spot: Spot, back: int = 2) -> bool:
        """A laser spot is an onset (it has risen since the last exposure, or the one
        before: ``back``) or continues a spot of the last exposure; a ghost the
        background took in, or fixed content, was as bright before (the difference
        of the 3x3-filtered frames stays at noise)."""
        cfg = self.config
        if len(self._history) < 2 or self._continues_last(spot):
            return True
        bw, bh = comp.shape[1], comp.shape[0]
        gx, gy = spot.bbox[0], spot.bbox[1]
        now = self._history[-1][2][gy: gy + bh, gx: gx + bw][comp]
        need = cfg.new_fraction * float(np.sum(loc[oy: oy + bh, ox: ox + bw][comp]))
        # against the last exposure, or the one before (a pulse that began late in
        # the last one rose over two, too dim to be a spot in the first)
        for _, g_then, then in list(self._history)[-2: -2 - back: -1]:
            # summed over the component (a matched filter: the noise of one pixel's
            # difference let a ghost's corner through every few dozen frames)
            if float(np.sum(now - then[gy: gy + bh, gx: gx + bw][comp] * np.float32(gain / g_then))) >= need:
                return True
        return False

    def _continues_last(self, spot: Spot) -> bool:
        """Whether the spot lies within ``continue_px`` of a spot of the last exposure."""
        return any(p.distance_to(spot.x, spot.y) <= self.config.continue_px for p in self._prev_spots)

    def _confirmed(self, spot: Spot) -> bool:
        """Whether an onset needs no second look: it scores above ``k_confirm``, continues
        a spot of the last exposure, or that exposure already had light at its centre
        (a pulse that began in it too dim to be a spot). Else the latch waits for the
        next exposure (``Detections.confirms``)."""
        cfg = self.config
        if self._strong(spot):
            return True
        if len(self._history) < 2 or self._continues_last(spot):
            return True
        _, g_then, then = self._history[-2]
        return self._excess_sigmas(then, g_then, spot.x, spot.y, local=spot.support_k > 0) >= max(cfg.k_support, spot.support_k)

    def _strong(self, spot: Spot) -> bool:
        """Whether an onset is strong enough to need no other exposure: ``k_confirm``
        (not raised with the noise tail: where k_peak rose, its rise already did this
        job), unless it lies under the raised k_peak (``support_k``: it needs one)."""
        return spot.sigma_score >= self.config.k_confirm * self.k_scale and not spot.support_k

    def _stepped(self, bbox) -> bool:
        """Whether the surroundings of the component at ``bbox`` changed, since the
        exposure ``change_lag_frames`` before, by one uniform step (content or a
        light switched) rather than by something moving (``uniform_step``)."""
        if len(self._history) < self._history.maxlen:
            return False
        (_, g_then, then), (_, g_now, now) = self._history[0], self._history[-1]
        return stepped_uniformly(now, then, g_now / g_then, self._bg.var, bbox, 2.5 * self.config.spot_sigma_px[1] + 2.0)

    def _excess_sigmas(self, filt, gain, x: float, y: float, local: bool = False) -> float:
        """(filt - gain x mean) at (x, y) in sigmas; ``local``: above the median of the same
        5-7 px out (light of its own, not a picture the background lags: a light just
        switched, content just shown, lift a whole neighbourhood)."""
        bg = self._bg
        yi, xi = _pixel(filt.shape, x, y)
        level = 0.0
        if local:
            y0, x0 = max(0, yi - 7), max(0, xi - 7)
            win = filt[y0: yi + 8, x0: xi + 8] - np.float32(gain) * bg.mean[y0: yi + 8, x0: xi + 8]
            ring = np.maximum(np.abs(np.arange(y0, y0 + win.shape[0]) - yi)[:, None], np.abs(np.arange(x0, x0 + win.shape[1]) - xi)[None, :]) >= 5
            level = float(median(win[ring]))
        return float(filt[yi, xi] - gain * bg.mean[yi, xi] - level) / float(np.sqrt(max(bg.var_eff[yi, xi], 1e-6)))

    def _confirms_in(self, resid):
        """(x, y[, need]) -> whether this exposure has ``k_support`` (or ``need``) sigmas
        at that pixel (``resid`` = filtered - gain x mean): the latch's second look at a weak onset."""
        k = self.config.k_support
        return lambda x, y, need=0.0: self._excess_sigmas(resid, 0.0, x, y, local=need > 0) >= max(k, need)

    def _pixel_sd(self, yi: int, xi: int) -> float:
        """The raw pixel's spread the ring tests assume: its own, but never far above
        the typical pixel's (a person lingering there may have inflated it), nor
        below ``SD_PIX_FLOOR_DN`` (grey levels are integers: a strongly compressed
        video's noise is quantised to +-1 level, and a spread measured from such
        values is 0 or >= ~1 level)."""
        sd = float(np.sqrt(min(self._bg.var[yi, xi], 2.0 * self._typical_var()))) * self._pix_ratio
        return max(sd, SD_PIX_FLOOR_DN)

    def _not_a_spot(self, img, gain, level, spot: "Spot") -> str:
        """The shape tests: '' for a laser spot, else the ``Reject`` reason.

        Around the spot (a dot, or the segment of a streak or a thin short smear) a
        ring from ~2.5 PSF sigmas out must be flat screen: its brightest tenth well
        below the spot's peak (else it is the edge or corner of something bright)
        and its spread at the noise (else changing structure: clothing, a moving
        outline). A dot must be wider than one pixel and no wider than the
        declared spot size.
        """
        cfg = self.config
        lo, hi = cfg.spot_sigma_px
        H, W = img.shape
        if not spot.saturated and spot.width_px > 1.15 * hi + 0.2:
            return Reject.TOO_WIDE  # (a streak's width is its PSF's too)
        if not spot.is_streak and spot.width_px < cfg.narrow_width_px and spot.sigma_score < cfg.k_peak_narrow * self.k_scale * self.tail_rise(spot.x, spot.y)[0]:
            # MJPG noise at threshold comes in narrow blobs (sigma ~0.5 px); a dim
            # laser dot is wider (its core alone measures >= 0.65 px)
            return Reject.SPECK
        ax, ay = spot.x, spot.y
        bx, by = spot.other_end or (ax, ay)
        if spot.other_end is None and spot.motion_px >= SMEAR_RING_PX and spot.width_px <= SMEAR_WIDTH * hi:
            # a short smear (too short for a streak): its ring goes round the segment,
            # not round the centroid, where it would lie on the smear's own light. Only
            # a thin one: across, a smear is its PSF's core (measured widths 0.65-0.75
            # of the PSF sigma); a dot beside a glint is wider (a lit square: 2.0 px)
            h = spot.motion_px / 2
            ax, ay = spot.x - spot.axis[0] * h, spot.y - spot.axis[1] * h
            bx, by = spot.x + spot.axis[0] * h, spot.y + spot.axis[1] * h
        r_in = max(3.5, 2.5 * min(max(spot.width_px, lo), hi))
        r_out = r_in + 3.0
        r_far = max(r_in, 2.5 * hi) + 4.0  # the outer edge of the moving test's ring
        x0, x1 = max(0, int(min(ax, bx) - r_far)), min(W, int(max(ax, bx) + r_far) + 2)
        y0, y1 = max(0, int(min(ay, by) - r_far)), min(H, int(max(ay, by) + r_far) + 2)
        patch = img[y0:y1, x0:x1].astype(np.float32) - self._bg.mean[y0:y1, x0:x1] * np.float32(gain) - level[y0:y1, x0:x1]
        yy, xx = np.arange(y0, y1)[:, None], np.arange(x0, x1)[None, :]  # (np.ogrid costs 20 us)
        dx, dy = bx - ax, by - ay
        L2 = dx * dx + dy * dy
        u = 0.0 if L2 == 0 else np.clip(((xx - ax) * dx + (yy - ay) * dy) / L2, 0.0, 1.0)
        dist = np.hypot(xx - (ax + u * dx), yy - (ay + u * dy))
        ring = patch[(dist >= r_in) & (dist <= r_out)]
        core = dist <= 1.5
        if ring.size < 12 or not core.any():
            return ""
        m = float(median(ring))
        top = float(patch[core].max()) - m
        if float(percentile(ring, 90)) - m > cfg.ring_fraction * top:
            return Reject.RING
        yi, xi = _pixel(img.shape, spot.x, spot.y)
        sd_pix = self._pixel_sd(yi, xi)
        spread = robust_sd(ring, m)
        # JPEG rings round a bright dot in proportion to its contrast (0.02-0.03 of the
        # peak): allowed on top of the noise (a re-encoded video lost 3 % of its dots here)
        ringing = cfg.jpeg_ringing * self._ringing_scale * top
        if spread > float(np.hypot(cfg.k_structure * sd_pix, ringing)) and not spot.saturated:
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
            md = float(median(diff))
            sd_diff = robust_sd(diff, md)
            # on changed surroundings (the local level far from the learned screen)
            # only content that holds really still may carry a spot
            own = spot.flux / float(cfg.local_px * cfg.local_px)  # the spot's own light in the local level
            changed = abs(float(level[yi, xi]) - own) > cfg.k_change * float(np.sqrt(self._bg.var[yi, xi]))
            k = cfg.k_moving_changed if changed else cfg.k_moving
            lim = float(np.hypot(k * 1.41 * sd_pix, ringing))
            # (a ring that moved by one step, content switched round the spot: no motion)
            if max(abs(md), sd_diff) > lim and (sd_diff > lim or not self._stepped(spot.bbox)):
                return Reject.LOCAL_CHANGE
        if not spot.is_streak:
            # brightest pixel against the mean of its 3x3: 1.2-1.7 for a PSF of sigma
            # 1.1-1.8 px, 9 for one hot pixel (1.4-2.6 once MJPG has smeared it)
            py, px = np.unravel_index(int(np.argmax(np.where(core, patch, -np.inf))), patch.shape)
            nb = float(patch[max(0, py - 1): py + 2, max(0, px - 1): px + 2].mean())
            if self._blocks is not None:
                # JPEG keeps a hot pixel's light inside its 8x8 block, and a hard-compressed
                # spot may have lost what lay across the block's edge: the neighbours
                # within the block speak for a spot too
                nb = max(nb, float(patch[self._in_block(py, y0, 1), self._in_block(px, x0, 0)].mean()))
            # (by more than the noise could make it: with white sensor noise a dim
            # dot's brightest pixel scatters well above its 3x3 mean)
            # (unsmeared, with white noise, one hot pixel stands out more: ratio x k_scale)
            if patch[py, px] - m - cfg.speck_ratio * self.k_scale * (nb - m) > 2.5 * sd_pix:
                return Reject.SPECK
        return ""

    def _in_block(self, i: int, origin: int, axis: int) -> slice:
        """Pixel ``i`` of a patch starting at ``origin`` and its neighbours along one
        axis (0: x) that lie in its JPEG block."""
        start, end = block_span(self._blocks[axis], origin + i)
        return slice(max(i - 1, start - origin, 0), min(i + 2, end - origin))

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
        V = self._bg.var[ya:yb, xa:xb] * np.float32(9.0)
        V[~keep] = 0.0
        Mv = cv2.moments(V)
        if Mv["m00"] > 0:
            vx, vy = Mv["m10"] / Mv["m00"] + xa - cx, Mv["m01"] / Mv["m00"] + ya - cy
            r2 = Mv["mu20"] + Mv["mu02"] + Mv["m00"] * (vx * vx + vy * vy)
        else:
            r2 = 0.0
        # (max: cv2.moments' central moments come from m20 - m10^2/m00, a few ulp below 0
        # for a tiny component; that made position_sd NaN)
        var_c = 2.25 * max(r2, 0.0) / (2 * flux * flux)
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
        if spot.motion_px >= 3.0:
            spot.bright_end = _bright_end(w, xa, ya, (cx, cy), axis, spot.motion_px) or _dwell_end(M, (cx, cy), axis, spot.motion_px)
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


def _pixel(shape, x: float, y: float) -> tuple[int, int]:
    """(row, column) of the pixel nearest (x, y), kept inside the image."""
    H, W = shape
    return min(max(int(round(y)), 0), H - 1), min(max(int(round(x)), 0), W - 1)


def _bright_end(w, xa, ya, centre, axis, motion):
    """Where a short smear's brightest pixel lies along it, if clearly off the centre
    (> 0.3 of the smear's length: a beam that dwelt at one end, as an accelerating
    muzzle flip does at its start), else None. (Not half the length out: a beam
    that dwells at its start puts the centroid only ~1/3 of the way along.)"""
    py, px = np.unravel_index(int(np.argmax(w)), w.shape)
    u = (px + xa - centre[0]) * axis[0] + (py + ya - centre[1]) * axis[1]
    if abs(u) <= 0.3 * motion:
        return None
    h = float(np.clip(u, -motion / 2, motion / 2))
    return (float(centre[0] + axis[0] * h), float(centre[1] + axis[1] * h))


def _dwell_end(M, centre, axis, motion):
    """Where a short smear began, from the skew of its light along it, if clearly
    skewed (an accelerating muzzle flip dwells at its start: the light thins out
    along the motion: |skew| 0.03-0.86, the start always on the side away from
    the tail, 32 of 32 on shooting 44/46 and upside down 44/45; 66 uniform smears
    measured |skew| <= 0.28, with their start on either side), else None. The
    start lies ~0.45 x the smear's length from the centroid (0.32-0.69 measured)."""
    ax, ay = axis
    mu3 = ax**3 * M["mu30"] + 3 * ax * ax * ay * M["mu21"] + 3 * ax * ay * ay * M["mu12"] + ay**3 * M["mu03"]
    var = ax * ax * M["mu20"] + 2 * ax * ay * M["mu11"] + ay * ay * M["mu02"]
    if var <= 0:
        return None
    skew = mu3 / M["m00"] / (var / M["m00"]) ** 1.5
    if abs(skew) < DWELL_SKEW:
        return None
    h = -np.sign(skew) * DWELL_AT * motion
    return (float(centre[0] + ax * h), float(centre[1] + ay * h))


def _streak_ends(w, xa, ya, centre, axis, length):
    """The streak's two ends along ``axis``, brighter-first, located at half of
    each end's plateau level on the profile along the streak."""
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
