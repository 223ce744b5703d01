"""Synthetic NIR videos of a lived-in room, with the laser pulses' ground truth.

A reusable, seeded generator for scoring the detector the way a new user
would meet it: 640x480 frames JPEG-compressed (what an MJPG camera or
container delivers), at 30 or 60 fps, with any mix of

* plain pulses (a Gaussian PSF integrated over the exposure it overlaps),
* recoil streaks: an accelerating muzzle flip (displacement ~ u^2, so the
  beam dwells at the start: the start is the brightest end) or a uniform
  smear (displacement ~ u: the start is the end seen first),
* dim pulses whose decoded peak is ``dim_sigma`` x the decoded per-pixel
  temporal noise (both measured on this generator's own JPEG output),
* held lasers (2 s, with a little tremor) and pairs 100 ms apart at one spot,
* a person walking through (textured, soft-edged, with small bright
  reflective features that look like laser dots),
* projected rectangles appearing and disappearing,
* the room light switched on (and off): a global step plus a lamp's glow,
* duplicated frames (a slot that repeats the previous image, as a camera
  driver does when it misses an exposure),
* the camera upside down (the whole picture rotated 180 degrees).

``RoomVideo(RoomConditions(...), seed).frames()`` yields the decoded uint8
frames; ``.truth`` lists the pulses as the camera saw them: the first slot in
which a pulse is visible (its integrated peak >= 3 decoded sigma), and where
the beam was at the first moment of that exposure (for a streak: its
start as seen). ``write_video(path)`` writes an MJPG AVI for
``platform detect``; ``sensors.pulse_scoring.score(truth, hits)`` scores a
detector against ``.truth``. ``PRESETS`` are the issue's table rows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import numpy as np

from .synthetic_views import add_gaussian_spot, ambient_background

SIZE = (640, 480)  # w, h


@dataclass(frozen=True)
class RoomConditions:
    fps: float = 30.0
    n_pulses: int = 200
    pulse_rate_hz: float = 6.0  # mean pulses per second (positions far apart, so lasers can overlap in time)
    exposure_fraction: float = 0.6  # exposure / frame period
    pulse_s: float = 0.025  # a trainer's pulse
    noise_sd: float = 2.0  # sensor noise before compression (DN)
    jpeg_quality: int = 90  # a typical MJPG webcam setting
    level: float = 40.0  # ambient IR grey level
    amplitude_sigma: tuple[float, float] = (12.0, 60.0)  # ordinary pulses' decoded peak, in decoded sigmas
    spot_sigma_px: tuple[float, float] = (1.1, 1.8)  # PSF sigma range
    saturating_fraction: float = 0.1  # pulses far brighter (clipped, blooming)
    recoil_fraction: float = 0.0  # pulses with a recoil streak ...
    recoil_px: tuple[float, float] = (14.0, 40.0)  # ... this long over the pulse
    dim_fraction: float = 0.0  # pulses at ``dim_sigma``
    dim_sigma: float = 6.0
    held_count: int = 0  # 2 s held lasers
    pair_fraction: float = 0.0  # pulses followed by a second one 100 ms later at the same spot
    person: bool = False
    rectangles: bool = False
    light_switches: int = 0  # light on/off events spread over the video
    duplicate_rate: float = 0.0
    upside_down: bool = False
    screen_floor_dn: float = 8.0  # the screen's level with the projector dark (content cannot go below it)
    specks_per_frame: float = 0.3  # isolated hot pixels (single-pixel, single-frame)

    @property
    def period_s(self) -> float:
        return 1.0 / self.fps

    @property
    def exposure_s(self) -> float:
        return self.exposure_fraction / self.fps


PRESETS: dict[str, RoomConditions] = {
    "plain": RoomConditions(fps=30.0),
    "shooting": RoomConditions(fps=30.0, recoil_fraction=0.3, dim_fraction=0.25, held_count=4, pair_fraction=0.15),
    "busy_room": RoomConditions(fps=60.0, person=True, rectangles=True, light_switches=2, duplicate_rate=0.07),
    "upside_down": RoomConditions(fps=30.0, upside_down=True, recoil_fraction=0.2, dim_fraction=0.1),
}


@dataclass
class Pulse:
    t_on: float
    duration: float
    x: float  # aim at onset (scene px, before any rotation)
    y: float
    amplitude: float  # PSF peak (DN, before compression) when it covers a whole exposure
    sigma: float
    kind: str = "dot"  # dot | accelerating | uniform | dim | held | pair
    recoil: tuple[float, float] = (0.0, 0.0)  # displacement over the pulse
    tremor: float = 0.0  # held laser: px of slow wobble

    def position(self, t: float) -> tuple[float, float]:
        u = min(max((t - self.t_on) / self.duration, 0.0), 1.0)
        prof = u * u if self.kind == "accelerating" else u
        x = self.x + self.recoil[0] * prof
        y = self.y + self.recoil[1] * prof
        if self.tremor:
            dt = t - self.t_on
            x += self.tremor * math.sin(2 * math.pi * 1.3 * dt)
            y += self.tremor * math.sin(2 * math.pi * 0.9 * dt + 1.0)
        return x, y

    @property
    def moving(self) -> bool:
        return self.recoil != (0.0, 0.0) or self.tremor > 0


@dataclass
class TruePulse:
    slot: int  # first written frame in which the pulse is visible
    x: float  # camera px as written (rotated if the camera is upside down)
    y: float
    kind: str
    t_on: float


@dataclass
class Person:
    t_enter: float
    speed: float  # px/s, sign = direction
    y: float
    delta: float
    texture: np.ndarray  # smooth relative texture over the body box
    features: list  # (dx, dy, amplitude) bright reflective dots on the body

    W = 110
    H = 330

    def cx(self, t: float) -> float:
        x0 = -self.W if self.speed > 0 else SIZE[0] + self.W
        return x0 + self.speed * (t - self.t_enter)

    def box(self, t: float, margin: float = 0.0) -> tuple[float, float, float, float]:
        c = self.cx(t)
        return (c - self.W / 2 - margin, self.y - self.H / 2 - margin, c + self.W / 2 + margin, self.y + self.H / 2 + margin)


@dataclass
class Rect:
    t_on: float
    t_off: float
    x0: int
    y0: int
    x1: int
    y1: int
    delta: float


class RoomVideo:
    """A rendered video and its truth; frames are generated lazily and reproducibly."""

    def __init__(self, conditions: RoomConditions | str = "plain", seed: int = 0, **overrides):
        c = PRESETS[conditions] if isinstance(conditions, str) else conditions
        self.c = replace(c, **overrides) if overrides else c
        self.seed = seed
        self.rng = np.random.default_rng(seed)
        w, h = SIZE
        self.base = ambient_background((h, w), self.c.level, seed=seed)
        self._lamp = self._lamp_glow()
        self.sigma_dec, self.peak_gain = self._measure_compression()
        self.people: list[Person] = []
        self.rects: list[Rect] = []
        self.switches: list[float] = []
        self.pulses: list[Pulse] = []
        self._plan()
        self.n_slots = int(math.ceil((self.duration_s) * self.c.fps))
        self._source = self._slot_sources()
        self.truth = self._truth()

    # -- planning ------------------------------------------------------------------

    def _lamp_glow(self) -> np.ndarray:
        w, h = SIZE
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        return (30.0 * np.exp(-((xx - 0.85 * w) ** 2 + (yy - 0.1 * h) ** 2) / (2 * 260.0**2))).astype(np.float32)

    def _measure_compression(self) -> tuple[float, float]:
        """Decoded per-pixel temporal noise, and decoded / rendered spot peak,
        measured on this generator's own JPEG output (seeded, so reproducible)."""
        rng = np.random.default_rng(10_000 + self.seed)
        stack = [self._jpeg(self._finish(self.base.copy(), rng)) for _ in range(10)]
        full = np.stack(stack).astype(np.float32)
        sigma = float(np.median(full[:, 100:380, 100:540].std(axis=0, ddof=1)))
        mean = full.mean(axis=0)
        ratios = []
        for k in range(24):
            img = self.base.copy()
            x, y = 60 + 20 * k + rng.uniform(0, 1), 240 + rng.uniform(0, 1)
            add_gaussian_spot(img, x, y, 40.0, 1.4)
            xi, yi = int(round(x)), int(round(y))
            dec = self._jpeg(self._finish(img, rng)).astype(np.float32) - mean
            ratios.append(dec[yi - 1: yi + 2, xi - 1: xi + 2].max() / 40.0)
        return sigma, float(np.median(ratios))

    @property
    def duration_s(self) -> float:
        return self._duration

    def _plan(self) -> None:
        c, rng = self.c, self.rng
        w, h = SIZE
        # a second of quiet to learn the background, then pulses at the planned rate
        t, planned = 1.0, []
        n_pairs = int(round(c.pair_fraction * c.n_pulses / 2))
        n_single = c.n_pulses - 2 * n_pairs - c.held_count
        kinds = ["pair"] * n_pairs + ["held"] * c.held_count
        n_dim = int(round(c.dim_fraction * n_single))
        n_rec = int(round(c.recoil_fraction * n_single))
        kinds += ["dim"] * n_dim + ["accelerating"] * (n_rec - n_rec // 2) + ["uniform"] * (n_rec // 2)
        kinds += ["dot"] * (n_single - n_dim - n_rec)
        rng.shuffle(kinds)
        times = []
        for k in kinds:
            times.append(t)
            t += rng.exponential(1.0 / c.pulse_rate_hz) * (1.0 if k != "pair" else 2.0) + 0.03
            if k == "held":
                t += 1.0
        self._duration = t + 1.0 + (2.0 if c.held_count else 0.0)
        if c.person:
            tp = 0.5
            while tp < self._duration:
                speed = float(rng.uniform(150, 260)) * (1 if rng.random() < 0.5 else -1)
                # clothing folds on a ~12 px scale, and broad shading
                tex = cv2.resize(rng.normal(0, 1, (28, 10)).astype(np.float32), (Person.W, Person.H), interpolation=cv2.INTER_CUBIC)
                tex += cv2.resize(rng.normal(0, 1, (6, 3)).astype(np.float32), (Person.W, Person.H), interpolation=cv2.INTER_CUBIC)
                feats = [(float(rng.uniform(-35, 35)), float(rng.uniform(-120, 120)), float(rng.uniform(25, 60))) for _ in range(3)]
                self.people.append(Person(tp, speed, float(rng.uniform(200, 300)), float(rng.uniform(25, 50)), 0.25 * tex, feats))
                tp += (w + 2 * Person.W) / abs(speed) + float(rng.uniform(1.0, 3.0))
        if c.rectangles:
            tr = 0.3
            while tr < self._duration:
                rw, rh = int(rng.uniform(40, 220)), int(rng.uniform(40, 160))
                x0, y0 = int(rng.uniform(0, w - rw)), int(rng.uniform(0, h - rh))
                dur = float(rng.uniform(0.4, 2.5))
                self.rects.append(Rect(tr, tr + dur, x0, y0, x0 + rw, y0 + rh, float(rng.choice([-1, 1]) * rng.uniform(20, 60))))
                tr += float(rng.uniform(0.2, 0.8))
        if c.light_switches:
            self.switches = sorted(float(v) for v in rng.uniform(2.0, self._duration - 1.0, c.light_switches))
        for t_on, k in zip(times, kinds):
            self._place(t_on, k, planned)
        self.pulses = planned

    def _place(self, t_on: float, kind: str, planned: list) -> None:
        c, rng = self.c, self.rng
        w, h = SIZE
        sig = float(rng.uniform(*c.spot_sigma_px))
        dur = c.pulse_s
        if kind == "held":
            dur = 2.0
        elif kind == "dim":
            dur = c.period_s + c.exposure_s  # covers at least one whole exposure at the stated peak
        elif kind == "uniform":
            dur = 1.5 * c.period_s  # a smear split over two exposures (the end seen first is its start)
        if kind == "dim":
            amp = c.dim_sigma * self.sigma_dec / self.peak_gain
        elif rng.random() < c.saturating_fraction and kind in ("dot", "pair"):
            amp = float(rng.uniform(300, 900))
        else:
            amp = float(rng.uniform(*c.amplitude_sigma)) * self.sigma_dec / self.peak_gain
        recoil = (0.0, 0.0)
        if kind in ("accelerating", "uniform"):
            L = float(rng.uniform(*c.recoil_px))
            a = -math.pi / 2 + float(rng.uniform(-0.6, 0.6))  # the muzzle flips up
            recoil = (L * math.cos(a), L * math.sin(a))
        span = (t_on - 0.35, t_on + dur + 0.35)
        for _ in range(200):
            x, y = float(rng.uniform(25, w - 25)), float(rng.uniform(25, h - 25))
            end = (x + recoil[0], y + recoil[1])
            if not (12 < end[0] < w - 12 and 12 < end[1] < h - 12):
                continue
            if any(abs(p.t_on - t_on) < max(p.duration, dur) + 0.4 and math.hypot(p.x - x, p.y - y) < 80 for p in planned):
                continue
            if self._occupied(x, y, end, span):
                continue
            break
        else:
            return
        planned.append(Pulse(t_on, dur, x, y, amp, sig, kind, recoil, 0.4 if kind == "held" else 0.0))
        if kind == "pair":
            planned.append(Pulse(t_on + 0.1, dur, x + float(rng.uniform(-0.5, 0.5)), y + float(rng.uniform(-0.5, 0.5)),
                                 amp, sig, "pair"))

    def _occupied(self, x, y, end, span) -> bool:
        """Pulses land on the screen where no person stands and off any changing rectangle edge."""
        xs, ys = (x, end[0]), (y, end[1])
        for p in self.people:
            for t in np.arange(span[0], span[1], 0.05):
                bx0, by0, bx1, by1 = p.box(t, 30)
                if min(xs) < bx1 and max(xs) > bx0 and min(ys) < by1 and max(ys) > by0:
                    return True
        for r in self.rects:
            if r.t_on > span[1] or r.t_off < span[0]:
                continue
            for px, py in ((x, y), end):
                inside_outer = r.x0 - 12 < px < r.x1 + 12 and r.y0 - 12 < py < r.y1 + 12
                inside_inner = r.x0 + 12 < px < r.x1 - 12 and r.y0 + 12 < py < r.y1 - 12
                if inside_outer and not inside_inner:
                    return True
        return False

    # -- timing and truth ----------------------------------------------------------------

    def _slot_sources(self) -> np.ndarray:
        """Which exposure each written slot shows (a duplicate repeats the previous slot's)."""
        rng = np.random.default_rng(20_000 + self.seed)
        src = np.arange(self.n_slots)
        for s in range(1, self.n_slots):
            if rng.random() < self.c.duplicate_rate:
                src[s] = src[s - 1]
        return src

    def _exposure(self, e: int) -> tuple[float, float]:
        t0 = e * self.c.period_s
        return t0, t0 + self.c.exposure_s

    def _seen_peak(self, p: Pulse, e: int) -> tuple[float, float | None]:
        a, b = self._exposure(e)
        lo, hi = max(a, p.t_on), min(b, p.t_on + p.duration)
        if hi <= lo:
            return 0.0, None
        frac = (hi - lo) / self.c.exposure_s
        if p.moving and p.recoil != (0.0, 0.0):
            # a moving beam spreads its light: the peak is what dwells within ~1 sigma
            x0, y0 = p.position(lo)
            x1, y1 = p.position(hi)
            frac *= min(1.0, 2.5 * p.sigma / max(math.hypot(x1 - x0, y1 - y0), 1e-9))
        return p.amplitude * frac * self.peak_gain, lo

    def _truth(self) -> list[TruePulse]:
        out = []
        w, h = SIZE
        for p in self.pulses:
            e0 = int(math.floor(p.t_on / self.c.period_s))
            for s in range(max(0, e0 - 1), self.n_slots):
                e = int(self._source[s])
                if e < e0 - 1:
                    continue
                peak, lo = self._seen_peak(p, e)
                if lo is not None and peak >= 3.0 * self.sigma_dec:
                    x, y = p.position(lo)
                    if self.c.upside_down:
                        x, y = w - 1 - x, h - 1 - y
                    out.append(TruePulse(s, x, y, p.kind, p.t_on))
                    break
                if self._exposure(e)[0] > p.t_on + p.duration:
                    break
        return sorted(out, key=lambda t: t.slot)

    # -- rendering ---------------------------------------------------------------------

    def _finish(self, img: np.ndarray, rng) -> np.ndarray:
        img = img + rng.normal(0.0, self.c.noise_sd, img.shape).astype(np.float32)
        if img.max() > 255:
            over = np.clip(img - 255, 0, None)
            img += cv2.GaussianBlur(over, (0, 0), 2.0) * 0.5
        return np.clip(np.rint(img), 0, 255).astype(np.uint8)

    def _jpeg(self, img: np.ndarray) -> np.ndarray:
        ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, int(self.c.jpeg_quality)])
        return cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE)

    def light_on(self, t: float) -> float:
        """0 (off) .. 1 (on): each switch toggles, ramping over ~2 frames (a tube starting)."""
        state = 0.0
        for k, ts in enumerate(self.switches):
            target = 1.0 if k % 2 == 0 else 0.0
            u = min(max((t - ts) / (2 * self.c.period_s), 0.0), 1.0)
            state = state + (target - state) * u
        return state

    def render_exposure(self, e: int, rng) -> np.ndarray:
        c = self.c
        a, b = self._exposure(e)
        tm = 0.5 * (a + b)
        on = self.light_on(tm)
        img = self.base * np.float32(1.0 + 0.6 * on)
        if on:
            img += self._lamp * np.float32(on)
        for r in self.rects:
            if r.t_on <= tm < r.t_off:
                img[r.y0:r.y1, r.x0:r.x1] += r.delta
        if self.rects:
            # a projector only adds light: darker content leaves the unlit screen, not black
            np.maximum(img, np.float32(c.screen_floor_dn), out=img)
        for p in self.people:
            self._draw_person(img, p, tm)
        for p in self.pulses:
            self._draw_pulse(img, p, a, b)
        n_specks = rng.poisson(c.specks_per_frame)
        for _ in range(n_specks):
            img[int(rng.integers(0, SIZE[1])), int(rng.integers(0, SIZE[0]))] += float(rng.uniform(5, 14))
        out = self._jpeg(self._finish(img, rng))
        if c.upside_down:
            out = np.ascontiguousarray(out[::-1, ::-1])
        return out

    def _draw_person(self, img, p: Person, t: float) -> None:
        x0, y0, x1, y1 = (int(round(v)) for v in p.box(t))
        h, w = img.shape
        if x1 <= 0 or x0 >= w:
            return
        yy, xx = np.mgrid[0:p.H, 0:p.W].astype(np.float32)
        # torso ellipse plus a head, soft edges, a smooth texture of clothing folds
        body = 1 / (1 + np.exp(np.minimum((np.hypot((xx - p.W / 2) / (p.W / 2), (yy - 0.62 * p.H) / (0.38 * p.H)) - 1) * 12, 50.0)))
        head = 1 / (1 + np.exp(np.minimum((np.hypot(xx - p.W / 2, yy - 0.14 * p.H) - 0.12 * p.H) / 1.5, 50.0)))
        layer = p.delta * np.maximum(body, head) * (1 + p.texture)
        for dx, dy, amp in p.features:
            fx, fy = p.W / 2 + dx, 0.62 * p.H + dy * 0.6
            layer += amp * np.exp(-((xx - fx) ** 2 + (yy - fy) ** 2) / (2 * 1.3**2))
        cx0, cy0 = max(0, x0), max(0, y0)
        cx1, cy1 = min(w, x0 + p.W), min(h, y0 + p.H)
        img[cy0:cy1, cx0:cx1] += layer[cy0 - y0: cy1 - y0, cx0 - x0: cx1 - x0]

    def _draw_pulse(self, img, p: Pulse, a: float, b: float) -> None:
        lo, hi = max(a, p.t_on), min(b, p.t_on + p.duration)
        if hi <= lo:
            return
        exp = self.c.exposure_s
        if not p.moving:
            x, y = p.position(lo)
            add_gaussian_spot(img, x, y, p.amplitude * (hi - lo) / exp, p.sigma)
            return
        x0, y0 = p.position(lo)
        x1, y1 = p.position(hi)
        n = max(2, int(math.hypot(x1 - x0, y1 - y0) / 0.25) + 1, int((hi - lo) / 0.004) + 1)
        dt = (hi - lo) / n
        for k in range(n):
            x, y = p.position(lo + (k + 0.5) * dt)
            add_gaussian_spot(img, x, y, p.amplitude * dt / exp, p.sigma)

    def frames(self):
        """Decoded uint8 frames, one per written slot (duplicates repeat the previous image)."""
        rng = np.random.default_rng(30_000 + self.seed)
        last_e, last = None, None
        for s in range(self.n_slots):
            e = int(self._source[s])
            if e != last_e:
                last, last_e = self.render_exposure(e, rng), e
            yield last

    def write_video(self, path: str | Path) -> Path:
        """An MJPG AVI at the video's frame rate (each frame JPEG-compressed once more by the writer)."""
        path = Path(path)
        w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), self.c.fps, SIZE, False)
        if not w.isOpened():
            raise RuntimeError(f"{path}: OpenCV cannot write MJPG here")
        for img in self.frames():
            w.write(img)
        w.release()
        return path
