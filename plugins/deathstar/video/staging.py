"""What a rendered trial shows, before any pixel: the motion on the renderer's time grid, the
occluders (smoke, dust, hulls) and the departing plates' flights, drawn from the render's
generator in a fixed order (the same seed gives the same video)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from deathstar.dynamics import N_PLATES, StarParams, departure_times, positions, simulate_events

from . import paint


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


@dataclass
class Motion:
    """The simulated trial at every time the renderer asks for (motion time t; video time tau = t + tau0)."""

    params: StarParams
    tau0: float  # video time of t = 0
    shot_taus: np.ndarray  # when each shot is heard (video time)
    dep_t: np.ndarray  # motion time each plate leaves (inf = never)
    t_grid: np.ndarray
    states: np.ndarray

    @property
    def arms(self) -> tuple[float, float]:
        return float(self.params.L1), float(self.params.L2)

    def at(self, t: float) -> np.ndarray:
        return self.states[min(np.searchsorted(self.t_grid, max(t, 0.0) - 1e-12), self.t_grid.size - 1)]

    def positions_at(self, t: float):
        """((star centre x, y), (plate xs, ys)) at motion time t."""
        st = self.at(t)
        return positions(st[0], st[2], *self.arms)


def simulate_motion(shots: list[tuple[float, int]], params: StarParams, lead_in_s: float, video_taus: list[np.ndarray],
                    extra_t: tuple[float, ...]) -> Motion:
    """Simulate once on the union of the video times asked for (clipped to t >= 0), each departure
    (and 1 ms after, for the plate's velocity) and ``extra_t``."""
    delay = float(params.shot_to_departure_s)
    tau0 = lead_in_s + delay
    shot_taus = np.array([tau0 + t for t, _ in shots])
    dep_t = departure_times(shots, delay)
    dep_probe = [t for t in dep_t[np.isfinite(dep_t)]]
    need = np.concatenate([*(np.clip(tau - tau0, 0, None) for tau in video_taus), dep_probe, np.add(dep_probe, 1e-3),
                           [t for t in extra_t]])
    t_grid = np.unique(need)
    return Motion(params, tau0, shot_taus, dep_t, t_grid, simulate_events(shots, t_grid, params))


def scene_extent(motion: Motion) -> tuple[tuple[tuple[float, float], tuple[float, float]], list[tuple[float, float]], float]:
    """(extent, anchors, ground_y): everything the star and its plates sweep, the stand, and the anchors."""
    L1, L2 = motion.arms
    (xs_, ys_), (xp_, yp_) = positions(motion.states[:, 0], motion.states[:, 2], L1, L2)
    ground_y = -(L2 + L1 + 0.35)
    anchors = [(-1.6, ground_y + 0.35), (1.6, ground_y + 0.35)]
    xs_all = np.concatenate([xs_, xp_.ravel(), [a[0] for a in anchors], [0.0]])
    ys_all = np.concatenate([ys_, yp_.ravel(), [a[1] for a in anchors], [0.3]])
    pad = 0.3
    extent = ((xs_all.min() - pad, xs_all.max() + pad), (min(ys_all.min(), ground_y) - pad, ys_all.max() + pad))
    return extent, anchors, ground_y


def occluders(s, motion: Motion, anchors: list[tuple[float, float]], rng) -> tuple[list[Puff], list[Hull]]:
    """Smoke and a thrown hull per shot, dust where a plate leaves, the settings' dense-smoke occlusions."""
    puffs: list[Puff] = []
    hulls: list[Hull] = []
    L1, L2 = motion.arms
    for tau_shot in motion.shot_taus:
        if s.smoke:
            puffs.append(Puff(tau_shot, rng.uniform(-1.5, 1.5), rng.uniform(-2.0, 0.0), rng.uniform(-0.4, 0.4), 0.2,
                              0.15, 0.5, rng.uniform(0.3, 0.6), 1.5, paint.SMOKE_BGR))
        if s.hulls:
            side = rng.choice([-1, 1])
            hulls.append(Hull(tau_shot + 0.05, side * 2.2, rng.uniform(-1.6, -0.4), -side * rng.uniform(4.0, 6.0),
                              rng.uniform(2.0, 4.0), rng.uniform(-25, 25)))
    if s.dust:
        for plate in range(N_PLATES):
            if np.isfinite(motion.dep_t[plate]):
                (_, _), (xp, yp) = motion.positions_at(motion.dep_t[plate])
                puffs.append(Puff(motion.tau0 + motion.dep_t[plate], float(xp[plate]), float(yp[plate]), 0, 0.1, 0.05, 0.4,
                                  0.45, 0.6, paint.DUST_BGR))
    for t_occ in s.gross_occlusions_s:
        st = motion.at(t_occ)
        xc, yc = -L2 * math.cos(st[2]), -L2 * math.sin(st[2])
        puffs.append(Puff(motion.tau0 + t_occ - 0.15, xc, yc, 0, 0, L1 * 0.9, 0.3, 3.0, 0.4, paint.SMOKE_BGR))  # opaque core
    for t_occ in s.anchor_occlusions_s:
        ax, ay = anchors[0]
        puffs.append(Puff(motion.tau0 + t_occ - 0.2, ax - 0.3, ay, 0.8, 0, 0.25, 0.2, 3.0, 0.8, paint.SMOKE_BGR))
    return puffs, hulls


def flights(motion: Motion, rng) -> dict[int, tuple[float, float, float, float]]:
    """Departing plates fly off ballistically with their velocity at departure plus a push:
    plate -> (x0, y0, vx, vy)."""
    out = {}
    for plate in range(N_PLATES):
        if np.isfinite(motion.dep_t[plate]):
            (_, _), (xa, ya) = motion.positions_at(motion.dep_t[plate])
            (_, _), (xb, yb) = motion.positions_at(motion.dep_t[plate] + 1e-3)
            vx, vy = (xb[plate] - xa[plate]) / 1e-3, (yb[plate] - ya[plate]) / 1e-3
            push = rng.normal(0, 1.0, 2)
            out[plate] = (float(xa[plate]), float(ya[plate]), vx + push[0], vy + push[1] + 2.0)
    return out
