"""Synthetic videos of the Death Star from a simulated trajectory, with known truth.

A rendered video has what the paper's tracker fought with on real footage:
camera shake (smooth wobble plus a recoil kick after every shot, with a
little roll), smoke puffs, dust where a plate is hit, spent hulls flying
through the view, motion blur (several sub-frames averaged over the shutter
time), sensor noise and lossy H.264 compression; plus a gunshot sound track
with echoes. The truth (angles at every frame time, how much of the star and
of the coloured arm each frame hides, the true shot times) is returned beside
the file, so the tracker and the shot detector can be scored against it.

Timeline: video time tau starts at the first frame. The first shot (plate 4)
is heard at ``lead_in_s``; plate 4 leaves at tau0 = lead_in_s +
shot_to_departure_s, which is t = 0 of the measured-data convention.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from deathstar.dynamics import N_PLATES, StarParams, departure_times, positions, simulate_events

from . import paint
from .media import VideoWriter
from .soundtrack import SoundSettings, synthesize

SHIFT = 4  # cv2 sub-pixel drawing: coordinates carry 4 fractional bits
ONE = 1 << SHIFT


@dataclass(frozen=True)
class RenderSettings:
    width: int = 320
    height: int = 240
    fps: float = 240.0
    lead_in_s: float = 0.3  # video before the first shot is heard
    shutter: float = 0.5  # exposure as a fraction of the frame period
    blur_subframes: int | None = None  # None: 3 at >= 100 fps, 7 below
    shake_px: float = 1.5  # RMS camera wobble
    recoil_px: float = 3.0  # camera kick after each shot
    shake_roll_deg: float = 0.3  # RMS camera roll
    smoke: bool = True
    dust: bool = True
    hulls: bool = True
    gross_occlusions_s: tuple[float, ...] = ()  # motion times t of dense smoke right over the star
    anchor_occlusions_s: tuple[float, ...] = ()  # motion times t of dense smoke drifting over the left anchor
    noise_sigma: float = 2.0  # sensor noise, grey levels
    crf: int = 16
    seed: int = 0
    sound: SoundSettings = field(default_factory=SoundSettings)


@dataclass
class RenderedVideo:
    path: Path
    truth: pd.DataFrame  # per frame: frame, tau, t, theta1, theta2, star/arm/anchor0/anchor1_visible, true pixel positions of star centre and anchors
    shot_times_video_s: np.ndarray  # when each shot is heard, seconds from the first frame
    departure_video_s: float  # tau of t = 0
    fps: float
    px_per_m: float
    pivot_px: tuple[float, float]

    def in_view(self, min_visible: float = 0.9) -> np.ndarray:
        """Frames where the target is not occluded: star and coloured arm, and at least one anchor, >= min_visible in view."""
        t = self.truth
        anchor = (t.anchor0_visible >= min_visible) | (t.anchor1_visible >= min_visible)
        return ((t.star_visible >= min_visible) & (t.arm_visible >= min_visible) & anchor).to_numpy()


# ---------------------------------------------------------------------------
# Occluders
# ---------------------------------------------------------------------------


@dataclass
class Puff:
    """A smoke or dust puff: a soft disc that grows, drifts and fades (world metres, seconds)."""

    tau0: float
    x: float
    y: float
    vx: float
    vy: float
    r0: float
    growth: float
    alpha: float
    life: float
    colour: tuple[int, int, int]

    def at(self, tau: float):
        age = tau - self.tau0
        if age < 0 or age > self.life:
            return None
        fade = 1.0 - age / self.life
        fade = min(1.0, 4.0 * age / self.life + 0.05) * fade  # fades in quickly, out slowly
        return self.x + self.vx * age, self.y + self.vy * age, self.r0 + self.growth * age, self.alpha * fade


@dataclass
class Hull:
    """A spent shotgun hull thrown across the foreground on a parabola, spinning."""

    tau0: float
    x: float
    y: float
    vx: float
    vy: float
    spin: float
    length: float = 0.09
    width: float = 0.035
    life: float = 0.9

    def at(self, tau: float):
        age = tau - self.tau0
        if age < 0 or age > self.life:
            return None
        return self.x + self.vx * age, self.y + self.vy * age - 4.9 * age * age, self.spin * age


# ---------------------------------------------------------------------------
# Renderer
# ---------------------------------------------------------------------------


class _Scene:
    """World (metres, pivot at origin, y up) -> pixels, with camera shake per time."""

    def __init__(self, s: RenderSettings, extent, anchors, shot_taus, rng):
        self.s = s
        (x0, x1), (y0, y1) = extent
        self.scale = min(s.width / (x1 - x0), s.height / (y1 - y0))
        self.cx = s.width / 2 - self.scale * (x0 + x1) / 2
        self.cy = s.height / 2 + self.scale * (y0 + y1) / 2
        self.anchors = anchors
        self.shot_taus = np.asarray(shot_taus)
        # Smooth wobble: a few sinusoids with random phases, 1-9 Hz.
        self.freqs = rng.uniform(1.0, 9.0, (3, 4))
        self.phases = rng.uniform(0, 2 * np.pi, (3, 4))
        self.kick_dir = rng.normal(0, 1, (len(shot_taus), 2))

    def shake(self, tau: float):
        s = self.s
        w = np.sin(2 * np.pi * self.freqs * tau + self.phases).sum(axis=1) / math.sqrt(2.0)  # ~unit RMS per axis
        dx, dy, roll = w[0] * s.shake_px / 2, w[1] * s.shake_px / 2, w[2] * s.shake_roll_deg / 2
        for k, t_shot in enumerate(self.shot_taus):
            age = tau - t_shot
            if age >= 0:
                env = math.exp(-age / 0.08) * math.sin(2 * np.pi * 9 * age)
                dx += s.recoil_px * self.kick_dir[k, 0] * env
                dy += s.recoil_px * self.kick_dir[k, 1] * env
        return dx, dy, math.radians(roll)

    def matrix(self, tau: float) -> np.ndarray:
        """2x3 affine: world (x, y up) -> pixel (u right, v down) at time tau."""
        dx, dy, roll = self.shake(tau)
        c, sn = math.cos(roll), math.sin(roll)
        # Base: u = cx + k x, v = cy - k y; then roll about the image centre and translate.
        base = np.array([[self.scale, 0, self.cx], [0, -self.scale, self.cy], [0, 0, 1.0]])
        w2, h2 = self.s.width / 2, self.s.height / 2
        rot = np.array([[c, -sn, w2 - c * w2 + sn * h2 + dx], [sn, c, h2 - sn * w2 - c * h2 + dy], [0, 0, 1.0]])
        return (rot @ base)[:2]

    def image_matrix(self, tau: float) -> np.ndarray:
        """2x3 affine moving the unshaken image to the shaken one (for the background)."""
        m = self.matrix(tau)
        m0 = np.array([[self.scale, 0, self.cx], [0, -self.scale, self.cy], [0, 0, 1.0]])
        full = np.vstack([m, [0, 0, 1.0]]) @ np.linalg.inv(m0)
        return full[:2]


def _to_px(m: np.ndarray, x, y):
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    return m[0, 0] * x + m[0, 1] * y + m[0, 2], m[1, 0] * x + m[1, 1] * y + m[1, 2]


def _fixed(u, v) -> np.ndarray:
    return np.round(np.stack([np.atleast_1d(u), np.atleast_1d(v)], axis=-1) * ONE).astype(np.int32)


def _poly(img, m, xs, ys, colour):
    u, v = _to_px(m, xs, ys)
    cv2.fillConvexPoly(img, _fixed(u, v), colour, cv2.LINE_AA, SHIFT)


def _disc(img, m, x, y, r, colour):
    u, v = _to_px(m, x, y)
    rp = r * math.hypot(m[0, 0], m[1, 0])
    cv2.circle(img, tuple(int(a) for a in _fixed(u, v)[0]), max(int(round(rp * ONE)), 1), colour, -1, cv2.LINE_AA, SHIFT)


def _bar(img, m, xa, ya, xb, yb, width, colour):
    dx, dy = xb - xa, yb - ya
    n = math.hypot(dx, dy) or 1.0
    nx, ny = -dy / n * width / 2, dx / n * width / 2
    _poly(img, m, [xa + nx, xb + nx, xb - nx, xa - nx], [ya + ny, yb + ny, yb - ny, ya - ny], colour)


def _background(w: int, h: int, rng) -> np.ndarray:
    """Earthy, low-saturation range: green berm above, brown ground below, with texture."""
    yy = np.linspace(0, 1, h)[:, None, None]
    berm = np.array([70, 105, 85.0])
    ground = np.array([80, 100, 115.0])
    img = berm * (1 - yy) + ground * yy
    img = np.broadcast_to(img, (h, w, 3)).copy()
    tex = cv2.GaussianBlur(rng.normal(0, 1, (h, w)).astype(np.float32), (0, 0), 3.0)
    tex /= tex.std() + 1e-9
    img += tex[..., None] * 10.0
    return np.clip(img, 0, 255).astype(np.float32)


def _blend_puff(img, m, puff_state, colour, tex):
    x, y, r, a = puff_state
    u, v = _to_px(m, x, y)
    rp = r * math.hypot(m[0, 0], m[1, 0])
    h, w = img.shape[:2]
    u0, u1 = int(max(u - 2 * rp, 0)), int(min(u + 2 * rp + 1, w))
    v0, v1 = int(max(v - 2 * rp, 0)), int(min(v + 2 * rp + 1, h))
    if u0 >= u1 or v0 >= v1:
        return None
    uu, vv = np.meshgrid(np.arange(u0, u1), np.arange(v0, v1))
    d2 = ((uu - u) ** 2 + (vv - v) ** 2) / (rp * rp)
    alpha = a * np.exp(-d2 * 1.5) * (0.85 + 0.15 * tex[v0:v1, u0:u1])
    alpha = np.clip(alpha, 0, 1)[..., None]
    img[v0:v1, u0:u1] = img[v0:v1, u0:u1] * (1 - alpha) + np.asarray(colour, np.float32) * alpha
    return (v0, v1, u0, u1), alpha[..., 0]


def _draw_hull(img, m, state, hull: Hull, colour=paint.HULL_BGR):
    x, y, ang = state
    c, s = math.cos(ang), math.sin(ang)
    hl, hw = hull.length / 2, hull.width / 2
    xs = [x + c * hl - s * hw, x - c * hl - s * hw, x - c * hl + s * hw, x + c * hl + s * hw]
    ys = [y + s * hl + c * hw, y - s * hl + c * hw, y - s * hl - c * hw, y + s * hl - c * hw]
    _poly(img, m, xs, ys, colour)


def render_trial(
    shots: list[tuple[float, int]],
    out_path: Path,
    params: StarParams | None = None,
    t_end: float = 4.0,
    settings: RenderSettings = RenderSettings(),
) -> RenderedVideo:
    """Render one trial (shots in the measured-data convention: plate 4 at t = -delay) to ``out_path``."""
    params = params or StarParams()
    s = settings
    rng = np.random.default_rng(s.seed)
    delay = float(params.shot_to_departure_s)
    L1, L2 = float(params.L1), float(params.L2)
    shots = sorted((float(t), int(p)) for t, p in shots)
    tau0 = s.lead_in_s + delay  # video time of t = 0
    shot_taus = np.array([tau0 + t for t, _ in shots])
    dep_t = departure_times(shots, delay)  # motion time each plate leaves (inf = never)
    n_frames = int(math.ceil((tau0 + t_end) * s.fps))
    n_sub = s.blur_subframes or (3 if s.fps >= 100 else 7)

    frame_tau = np.arange(n_frames) / s.fps
    offsets = (np.arange(n_sub) + 0.5) / n_sub - 0.5 if n_sub > 1 else np.zeros(1)
    sub_tau = (frame_tau[:, None] + offsets[None, :] * s.shutter / s.fps).ravel()
    dep_probe = [t for t in dep_t[np.isfinite(dep_t)]]
    need = np.concatenate([np.clip(sub_tau - tau0, 0, None), np.clip(frame_tau - tau0, 0, None), dep_probe, np.add(dep_probe, 1e-3),
                           [t for t in settings.gross_occlusions_s]])
    t_grid = np.unique(need)
    states = simulate_events(shots, t_grid, params)

    def state_at(t):
        return states[min(np.searchsorted(t_grid, max(t, 0.0) - 1e-12), t_grid.size - 1)]

    # Extent: everything the star and its plates sweep, the stand, and the anchors.
    (xs_, ys_), (xp_, yp_) = positions(states[:, 0], states[:, 2], L1, L2)
    ground_y = -(L2 + L1 + 0.35)
    anchors = [(-1.6, ground_y + 0.35), (1.6, ground_y + 0.35)]
    xs_all = np.concatenate([xs_, xp_.ravel(), [a[0] for a in anchors], [0.0]])
    ys_all = np.concatenate([ys_, yp_.ravel(), [a[1] for a in anchors], [0.3]])
    pad = 0.3
    extent = ((xs_all.min() - pad, xs_all.max() + pad), (min(ys_all.min(), ground_y) - pad, ys_all.max() + pad))
    scene = _Scene(s, extent, anchors, shot_taus, rng)

    # Occluders.
    puffs: list[Puff] = []
    hulls: list[Hull] = []
    for k, tau_shot in enumerate(shot_taus):
        if s.smoke:
            puffs.append(Puff(tau_shot, rng.uniform(-1.5, 1.5), rng.uniform(-2.0, 0.0), rng.uniform(-0.4, 0.4), 0.2,
                              0.15, 0.5, rng.uniform(0.3, 0.6), 1.5, paint.SMOKE_BGR))
        if s.hulls:
            side = rng.choice([-1, 1])
            hulls.append(Hull(tau_shot + 0.05, side * 2.2, rng.uniform(-1.6, -0.4), -side * rng.uniform(4.0, 6.0),
                              rng.uniform(2.0, 4.0), rng.uniform(-25, 25)))
    if s.dust:
        for plate in range(N_PLATES):
            if np.isfinite(dep_t[plate]):
                st = state_at(dep_t[plate])
                (_, _), (xp, yp) = positions(st[0], st[2], L1, L2)
                puffs.append(Puff(tau0 + dep_t[plate], float(xp[plate]), float(yp[plate]), 0, 0.1, 0.05, 0.4, 0.45, 0.6, paint.DUST_BGR))
    for t_occ in s.gross_occlusions_s:
        st = state_at(t_occ)
        xc, yc = -L2 * math.cos(st[2]), -L2 * math.sin(st[2])
        puffs.append(Puff(tau0 + t_occ - 0.15, xc, yc, 0, 0, L1 * 0.9, 0.3, 3.0, 0.4, paint.SMOKE_BGR))  # opaque core
    for t_occ in s.anchor_occlusions_s:
        ax, ay = anchors[0]
        puffs.append(Puff(tau0 + t_occ - 0.2, ax - 0.3, ay, 0.8, 0, 0.25, 0.2, 3.0, 0.8, paint.SMOKE_BGR))

    # Departing plates fly off ballistically with their velocity at departure plus a push.
    flights = {}
    for plate in range(N_PLATES):
        if np.isfinite(dep_t[plate]):
            a, b = state_at(dep_t[plate]), state_at(dep_t[plate] + 1e-3)
            (_, _), (xa, ya) = positions(a[0], a[2], L1, L2)
            (_, _), (xb, yb) = positions(b[0], b[2], L1, L2)
            vx, vy = (xb[plate] - xa[plate]) / 1e-3, (yb[plate] - ya[plate]) / 1e-3
            push = rng.normal(0, 1.0, 2)
            flights[plate] = (float(xa[plate]), float(ya[plate]), vx + push[0], vy + push[1] + 2.0)

    bg = _background(s.width, s.height, rng)
    smoke_tex = cv2.GaussianBlur(rng.uniform(-1, 1, (s.height, s.width)).astype(np.float32), (0, 0), 4.0)
    smoke_tex /= np.abs(smoke_tex).max() + 1e-9

    def draw(img, tau, want_occlusion=False):
        m = scene.matrix(tau)
        t = tau - tau0
        st = state_at(t)
        th1, th2 = st[0], st[2]
        (xs, ys), (xp, yp) = positions(th1, th2, L1, L2)
        xs, ys = float(xs), float(ys)
        flying = []  # departing plates in view (world metres)
        # Stand: two legs to the ground and the hinge arm (drawn behind the star).
        _bar(img, m, 0.0, 0.05, -0.9, ground_y, 0.08, paint.FRAME_BGR)
        _bar(img, m, 0.0, 0.05, 0.9, ground_y, 0.08, paint.FRAME_BGR)
        _bar(img, m, 0.0, 0.0, xs, ys, 0.06, paint.FRAME_BGR)
        _disc(img, m, 0.0, 0.0, 0.06, paint.FRAME_BGR)
        for ax, ay in scene.anchors:
            _poly(img, m, [ax - 0.15, ax + 0.15, ax + 0.15, ax - 0.15], [ay - 0.15, ay - 0.15, ay + 0.15, ay + 0.15], paint.ANCHOR_BGR)
        for i in range(N_PLATES):
            colour = paint.ARM_BGR if i == 3 else paint.STAR_BGR
            _bar(img, m, xs, ys, float(xp[i]), float(yp[i]), 0.09, colour)
        _disc(img, m, xs, ys, 0.13, paint.STAR_BGR)
        for i in range(N_PLATES):
            colour = paint.PLATE4_BGR if i == 3 else paint.PLATE_BGR
            if t < dep_t[i]:
                _disc(img, m, float(xp[i]), float(yp[i]), 0.11, colour)
            elif i in flights and t - dep_t[i] < 0.6:
                age = t - dep_t[i]
                x0, y0, vx, vy = flights[i]
                _disc(img, m, x0 + vx * age, y0 + vy * age - 4.9 * age * age, 0.11, colour)
                if want_occlusion:  # a departing plate flies in front of the star: it hides what it covers
                    flying.append((x0 + vx * age, y0 + vy * age - 4.9 * age * age))
        # Occluders; with want_occlusion, also the fraction of light each pixel loses to them.
        occl = np.zeros(img.shape[:2], np.float32) if want_occlusion else None
        for fx, fy in flying:
            _disc(occl, m, fx, fy, 0.11, 1.0)
        for p in puffs:
            ps = p.at(tau)
            if ps is not None:
                hit = _blend_puff(img, m, ps, p.colour, smoke_tex)
                if hit is not None and occl is not None:
                    (v0, v1, u0, u1), a = hit
                    occl[v0:v1, u0:u1] = 1 - (1 - occl[v0:v1, u0:u1]) * (1 - a)
        for h in hulls:
            hs = h.at(tau)
            if hs is not None:
                _draw_hull(img, m, hs, h)
                if occl is not None:
                    _draw_hull(occl, m, hs, h, colour=1.0)
        return occl

    def mask_of(tau, colour_key):
        """Where the star body (or the coloured arm, or an anchor) would be, drawn alone."""
        m = scene.matrix(tau)
        if colour_key.startswith("anchor"):
            ax, ay = scene.anchors[int(colour_key[-1])]
            mask = np.zeros((s.height, s.width), np.uint8)
            _poly(mask, m, [ax - 0.15, ax + 0.15, ax + 0.15, ax - 0.15], [ay - 0.15, ay - 0.15, ay + 0.15, ay + 0.15], 255)
            return mask > 127
        st = state_at(tau - tau0)
        (xs, ys), (xp, yp) = positions(st[0], st[2], L1, L2)
        mask = np.zeros((s.height, s.width), np.uint8)
        for i in range(N_PLATES):
            if colour_key == "arm" and i != 3:
                continue
            _bar(mask, m, float(xs), float(ys), float(xp[i]), float(yp[i]), 0.09, 255)
        if colour_key == "star":
            _disc(mask, m, float(xs), float(ys), 0.13, 255)
        return mask > 127

    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    duration = n_frames / s.fps
    audio = synthesize(shot_taus, duration + 0.2, s.sound, seed=s.seed + 1)
    # Sensor noise: a small bank of noise frames, rolled at random, costs far less than fresh noise.
    noise_bank = rng.normal(0, s.noise_sigma, (8, s.height, s.width, 3)).astype(np.float32)
    rows = []
    with VideoWriter(out_path, s.width, s.height, s.fps, sample_rate=s.sound.sample_rate, crf=s.crf) as writer:
        for k in range(n_frames):
            acc = np.zeros((s.height, s.width, 3), np.float32)
            # The background barely moves within one exposure: warp it once per frame.
            shaken_bg = cv2.warpAffine(bg, scene.image_matrix(frame_tau[k]), (s.width, s.height), borderMode=cv2.BORDER_REFLECT)
            occl_mid = None
            for j in range(n_sub):
                img = shaken_bg.copy()
                occl = draw(img, sub_tau[k * n_sub + j], want_occlusion=(j == n_sub // 2))
                if occl is not None:
                    occl_mid = occl
                acc += img
            acc /= n_sub
            acc += noise_bank[rng.integers(len(noise_bank))]
            writer.write_frame(np.clip(acc, 0, 255).astype(np.uint8))
            tau_k = frame_tau[k]
            st = state_at(tau_k - tau0)
            vis = {}
            for key in ("star", "arm", "anchor0", "anchor1"):
                mk = mask_of(tau_k, key)
                n_px = mk.sum()
                vis[key] = float(1.0 - occl_mid[mk].sum() / n_px) if n_px else 0.0
            # Where the star centre and the anchors really are in this frame (shaken camera).
            m_k = scene.matrix(tau_k)
            su, sv = _to_px(m_k, -L2 * math.cos(st[2]), -L2 * math.sin(st[2]))
            (a0u, a1u), (a0v, a1v) = _to_px(m_k, np.array([a[0] for a in anchors]), np.array([a[1] for a in anchors]))
            rows.append((k, tau_k, tau_k - tau0, float(st[0]), float(st[2]), vis["star"], vis["arm"], vis["anchor0"], vis["anchor1"], float(su), float(sv), float(a0u), float(a0v), float(a1u), float(a1v)))
        writer.write_audio(audio)
    truth = pd.DataFrame(rows, columns=["frame", "tau", "t", "theta1", "theta2", "star_visible", "arm_visible", "anchor0_visible", "anchor1_visible",
                                        "star_u", "star_v", "anchor0_u", "anchor0_v", "anchor1_u", "anchor1_v"])
    pivot = _to_px(np.array([[scene.scale, 0, scene.cx], [0, -scene.scale, scene.cy]]), 0.0, 0.0)
    return RenderedVideo(out_path, truth, shot_taus, tau0, s.fps, scene.scale, (float(pivot[0]), float(pivot[1])))
