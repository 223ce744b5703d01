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

from deathstar.dynamics import N_PLATES, StarParams

from . import paint
from .media import VideoWriter
from .soundtrack import SoundSettings, synthesize
from .staging import Hull, Motion, Puff, flights, occluders, scene_extent, simulate_motion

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


class _Painter:
    """Draws the trial as the shaken camera sees it at a video time, and what hides the target."""

    def __init__(self, s: RenderSettings, scene: _Scene, motion: Motion, ground_y: float, puffs: list[Puff],
                 hulls: list[Hull], flights: dict, smoke_tex: np.ndarray):
        self.s, self.scene, self.motion, self.ground_y = s, scene, motion, ground_y
        self.puffs, self.hulls, self.flights, self.smoke_tex = puffs, hulls, flights, smoke_tex

    def draw(self, img, tau, want_occlusion=False):
        """Draw at video time tau; with want_occlusion, return the fraction of light each pixel loses to occluders."""
        m = self.scene.matrix(tau)
        flying = self._target(img, m, tau - self.motion.tau0, want_occlusion)
        occl = np.zeros(img.shape[:2], np.float32) if want_occlusion else None
        for fx, fy in flying:  # a departing plate flies in front of the star: it hides what it covers
            _disc(occl, m, fx, fy, 0.11, 1.0)
        for p in self.puffs:
            ps = p.at(tau)
            if ps is not None:
                hit = _blend_puff(img, m, ps, p.colour, self.smoke_tex)
                if hit is not None and occl is not None:
                    (v0, v1, u0, u1), a = hit
                    occl[v0:v1, u0:u1] = 1 - (1 - occl[v0:v1, u0:u1]) * (1 - a)
        for h in self.hulls:
            hs = h.at(tau)
            if hs is not None:
                _draw_hull(img, m, hs, h)
                if occl is not None:
                    _draw_hull(occl, m, hs, h, colour=1.0)
        return occl

    def _target(self, img, m, t, want_flying):
        """Stand, anchors, star and plates at motion time t; -> departing plates in view (world metres)."""
        (xs, ys), (xp, yp) = self.motion.positions_at(t)
        xs, ys = float(xs), float(ys)
        dep_t, ground_y = self.motion.dep_t, self.ground_y
        # Stand: two legs to the ground and the hinge arm (drawn behind the star).
        _bar(img, m, 0.0, 0.05, -0.9, ground_y, 0.08, paint.FRAME_BGR)
        _bar(img, m, 0.0, 0.05, 0.9, ground_y, 0.08, paint.FRAME_BGR)
        _bar(img, m, 0.0, 0.0, xs, ys, 0.06, paint.FRAME_BGR)
        _disc(img, m, 0.0, 0.0, 0.06, paint.FRAME_BGR)
        for ax, ay in self.scene.anchors:
            _poly(img, m, [ax - 0.15, ax + 0.15, ax + 0.15, ax - 0.15], [ay - 0.15, ay - 0.15, ay + 0.15, ay + 0.15], paint.ANCHOR_BGR)
        for i in range(N_PLATES):
            _bar(img, m, xs, ys, float(xp[i]), float(yp[i]), 0.09, paint.ARM_BGR if i == 3 else paint.STAR_BGR)
        _disc(img, m, xs, ys, 0.13, paint.STAR_BGR)
        flying = []
        for i in range(N_PLATES):
            colour = paint.PLATE4_BGR if i == 3 else paint.PLATE_BGR
            if t < dep_t[i]:
                _disc(img, m, float(xp[i]), float(yp[i]), 0.11, colour)
            elif i in self.flights and t - dep_t[i] < 0.6:
                age = t - dep_t[i]
                x0, y0, vx, vy = self.flights[i]
                _disc(img, m, x0 + vx * age, y0 + vy * age - 4.9 * age * age, 0.11, colour)
                if want_flying:
                    flying.append((x0 + vx * age, y0 + vy * age - 4.9 * age * age))
        return flying

    def mask_of(self, tau, colour_key):
        """Where the star body (or the coloured arm, or an anchor) would be, drawn alone."""
        s, m = self.s, self.scene.matrix(tau)
        mask = np.zeros((s.height, s.width), np.uint8)
        if colour_key.startswith("anchor"):
            ax, ay = self.scene.anchors[int(colour_key[-1])]
            _poly(mask, m, [ax - 0.15, ax + 0.15, ax + 0.15, ax - 0.15], [ay - 0.15, ay - 0.15, ay + 0.15, ay + 0.15], 255)
            return mask > 127
        (xs, ys), (xp, yp) = self.motion.positions_at(tau - self.motion.tau0)
        for i in range(N_PLATES):
            if colour_key == "arm" and i != 3:
                continue
            _bar(mask, m, float(xs), float(ys), float(xp[i]), float(yp[i]), 0.09, 255)
        if colour_key == "star":
            _disc(mask, m, float(xs), float(ys), 0.13, 255)
        return mask > 127

    def truth_row(self, k: int, tau_k: float, occl_mid: np.ndarray) -> tuple:
        """Frame k's truth: angles, how visible each part is, where the star centre and anchors really are."""
        st = self.motion.at(tau_k - self.motion.tau0)
        vis = {}
        for key in ("star", "arm", "anchor0", "anchor1"):
            mk = self.mask_of(tau_k, key)
            n_px = mk.sum()
            vis[key] = float(1.0 - occl_mid[mk].sum() / n_px) if n_px else 0.0
        m_k = self.scene.matrix(tau_k)  # the shaken camera of this frame
        L2 = self.motion.arms[1]
        su, sv = _to_px(m_k, -L2 * math.cos(st[2]), -L2 * math.sin(st[2]))
        anchors = self.scene.anchors
        (a0u, a1u), (a0v, a1v) = _to_px(m_k, np.array([a[0] for a in anchors]), np.array([a[1] for a in anchors]))
        return (k, tau_k, tau_k - self.motion.tau0, float(st[0]), float(st[2]), vis["star"], vis["arm"], vis["anchor0"],
                vis["anchor1"], float(su), float(sv), float(a0u), float(a0v), float(a1u), float(a1v))


TRUTH_COLUMNS = ["frame", "tau", "t", "theta1", "theta2", "star_visible", "arm_visible", "anchor0_visible", "anchor1_visible",
                 "star_u", "star_v", "anchor0_u", "anchor0_v", "anchor1_u", "anchor1_v"]


def _exposure(painter: _Painter, bg: np.ndarray, frame_tau: float, sub_taus: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """One frame's sub-frames averaged over the shutter; the occlusion of the middle one."""
    s = painter.s
    acc = np.zeros((s.height, s.width, 3), np.float32)
    # The background barely moves within one exposure: warp it once per frame.
    shaken_bg = cv2.warpAffine(bg, painter.scene.image_matrix(frame_tau), (s.width, s.height), borderMode=cv2.BORDER_REFLECT)
    occl_mid = None
    for j, tau in enumerate(sub_taus):
        img = shaken_bg.copy()
        occl = painter.draw(img, tau, want_occlusion=(j == len(sub_taus) // 2))
        if occl is not None:
            occl_mid = occl
        acc += img
    acc /= len(sub_taus)
    return acc, occl_mid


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
    rng = np.random.default_rng(s.seed)  # drawn from in a fixed order: scene, occluders, flights, background, noise
    shots = sorted((float(t), int(p)) for t, p in shots)
    tau0 = s.lead_in_s + float(params.shot_to_departure_s)
    n_frames = int(math.ceil((tau0 + t_end) * s.fps))
    n_sub = s.blur_subframes or (3 if s.fps >= 100 else 7)
    frame_tau = np.arange(n_frames) / s.fps
    offsets = (np.arange(n_sub) + 0.5) / n_sub - 0.5 if n_sub > 1 else np.zeros(1)
    sub_tau = (frame_tau[:, None] + offsets[None, :] * s.shutter / s.fps).ravel()
    motion = simulate_motion(shots, params, s.lead_in_s, [sub_tau, frame_tau], tuple(s.gross_occlusions_s))
    extent, anchors, ground_y = scene_extent(motion)
    scene = _Scene(s, extent, anchors, motion.shot_taus, rng)
    puffs, hulls = occluders(s, motion, anchors, rng)
    flying = flights(motion, rng)
    bg = _background(s.width, s.height, rng)
    smoke_tex = cv2.GaussianBlur(rng.uniform(-1, 1, (s.height, s.width)).astype(np.float32), (0, 0), 4.0)
    smoke_tex /= np.abs(smoke_tex).max() + 1e-9
    painter = _Painter(s, scene, motion, ground_y, puffs, hulls, flying, smoke_tex)

    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    audio = synthesize(motion.shot_taus, n_frames / s.fps + 0.2, s.sound, seed=s.seed + 1)
    # Sensor noise: a small bank of noise frames, rolled at random, costs far less than fresh noise.
    noise_bank = rng.normal(0, s.noise_sigma, (8, s.height, s.width, 3)).astype(np.float32)
    rows = []
    with VideoWriter(out_path, s.width, s.height, s.fps, sample_rate=s.sound.sample_rate, crf=s.crf) as writer:
        for k in range(n_frames):
            acc, occl_mid = _exposure(painter, bg, frame_tau[k], sub_tau[k * n_sub:(k + 1) * n_sub])
            acc += noise_bank[rng.integers(len(noise_bank))]
            writer.write_frame(np.clip(acc, 0, 255).astype(np.uint8))
            rows.append(painter.truth_row(k, frame_tau[k], occl_mid))
        writer.write_audio(audio)
    pivot = _to_px(np.array([[scene.scale, 0, scene.cx], [0, -scene.scale, scene.cy]]), 0.0, 0.0)
    return RenderedVideo(out_path, pd.DataFrame(rows, columns=TRUTH_COLUMNS), motion.shot_taus, tau0, s.fps, scene.scale,
                         (float(pivot[0]), float(pivot[1])))
