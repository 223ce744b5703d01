"""The target's geometry in pixels, found from the video itself.

The star centre moves on a circle of radius L2 about the hinge pivot, so a
circle fitted to the tracked star centres gives the pivot and L2 in pixels:
no metric calibration, no tape measure. The fit is Kasa's algebraic circle
(linear least squares, a good start) refined by a robust geometric fit
(radial residuals, soft-L1 loss, so a few bad centroids do not drag it).

Then the angles follow the spec's conventions (docs/spec/measured-data.md),
with image rows pointing down and the world's y pointing up:

    star - pivot = (-L2 cos th2, -L2 sin th2)
    arm direction (plate 4, i = 4) = (-sin(th1 + 3 alpha), cos(th1 + 3 alpha))

Camera roll is taken from the rest pose: at rest the star hangs straight
below the pivot (th2 = pi/2), which defines "down" in the image.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy.optimize import least_squares

from deathstar.dynamics import ALPHA

from motorlab.errors import BadInput

MAD_TO_SIGMA = 1.4826
COLOURED_PLATE = 4  # the activator plate; its arm is the coloured one
ARM_PHASE = (COLOURED_PLATE - 1) * ALPHA  # phi_4 = theta1 + 3 alpha


@dataclass(frozen=True)
class CircleFit:
    cx: float
    cy: float
    r: float
    rms_px: float
    arc_rad: float  # angle the data span around the centre: a short arc fits poorly
    sigma_u: float = math.nan  # 1-sigma uncertainty of the centre (pixels)
    sigma_v: float = math.nan


def kasa_fit(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """Algebraic circle fit: solve x^2 + y^2 + D x + E y + F = 0 in least squares."""
    A = np.column_stack([x, y, np.ones_like(x)])
    b = -(x * x + y * y)
    (D, E, F), *_ = np.linalg.lstsq(A, b, rcond=None)
    cx, cy = -D / 2, -E / 2
    return float(cx), float(cy), float(math.sqrt(max(cx * cx + cy * cy - F, 0.0)))


def _arc(x, y, cx, cy) -> float:
    """Angle spanned by the points around (cx, cy), robust to wrap-around."""
    a = np.sort(np.arctan2(y - cy, x - cx))
    if a.size < 2:
        return 0.0
    gaps = np.diff(np.concatenate([a, [a[0] + 2 * math.pi]]))
    return float(2 * math.pi - gaps.max())


def fit_circle(x: np.ndarray, y: np.ndarray, loss_scale_px: float = 1.0) -> CircleFit:
    """Kasa start, then a robust geometric fit of the radial distances."""
    x, y = _finite(x, y)
    cx, cy, r = kasa_fit(x, y)

    def resid(p):
        return np.hypot(x - p[0], y - p[1]) - p[2]

    sol = least_squares(resid, [cx, cy, r], loss="soft_l1", f_scale=loss_scale_px)
    cx, cy, r = sol.x
    res = resid(sol.x)
    # Centre uncertainty from the fit's Jacobian, scaled by the robust spread of the residuals.
    sigma = MAD_TO_SIGMA * float(np.median(np.abs(res - np.median(res))))
    J = sol.jac
    try:
        cov = np.linalg.inv(J.T @ J) * sigma * sigma
        su, sv = float(math.sqrt(max(cov[0, 0], 0.0))), float(math.sqrt(max(cov[1, 1], 0.0)))
    except np.linalg.LinAlgError:
        su = sv = math.inf
    return CircleFit(float(cx), float(cy), float(abs(r)), float(np.sqrt(np.median(res * res))), _arc(x, y, cx, cy), su, sv)


def _finite(x, y):
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 10:
        raise BadInput(f"only {int(ok.sum())} usable star positions to fit the pivot circle (need >= 10); check --hsv-star and --roi with --preview")
    return x[ok], y[ok]


@dataclass(frozen=True)
class Geometry:
    """Pivot (image pixels), lengths in pixels and the camera roll (rad)."""

    pivot_u: float
    pivot_v: float
    L2_px: float
    L1_px: float | None
    roll_rad: float
    circle_rms_px: float
    arc_rad: float
    method: str  # "circle fit", or "rest pose below the pivot, ..." for short arcs
    pivot_sigma_u: float = math.nan  # 1-sigma uncertainty of the pivot (pixels); see find_pivot for what it covers
    pivot_sigma_v: float = math.nan
    L1_sigma_px: float | None = None
    L1_source: str | None = None  # which frames' plates gave L1
    hub_radius_px: float | None = None  # the hub's radius at rest (plates are looked for beyond two of it)

    def as_dict(self) -> dict:
        return {k: (round(v, 6) if isinstance(v, float) else v) for k, v in asdict(self).items()}


MIN_ARC_RAD = 0.6  # below this the free circle fit's radius is unreliable
HUB_BIAS_PX = 1.0  # the hub centre's own error at rest on compressed video (measured 0.1-1.4 px, 6 clips, 320x240)
RING_BIAS_PX = 0.25  # the plate ring centre's (measured <= 0.12 px on the same clips)
MIN_REST_FRAMES = 3  # frames of the rest pose needed to take the plate ring from it


@dataclass(frozen=True)
class PlateRing:
    """The plates' distance from the star's centre (= L1 in pixels) and where it was measured."""

    L1_px: float
    sigma_px: float  # 1-sigma uncertainty of L1_px
    frames: int
    source: str


@dataclass(frozen=True)
class RestPose:
    """Where the star's centre hangs at rest (shake removed), per rest frame, and how it was found."""

    u: np.ndarray
    v: np.ndarray
    what: str  # "plate ring centre at rest" or "hub at rest"
    bias_px: float  # that centre's own error, which averaging over frames does not remove


def _robust_sigma(x: np.ndarray) -> float:
    return MAD_TO_SIGMA * float(np.median(np.abs(x - np.median(x)))) if x.size else math.nan


def plate_ring(plate_dist: np.ndarray, ring_r: np.ndarray, rest: np.ndarray) -> PlateRing | None:
    """L1 in pixels from the plate ring, measured where all plates are on.

    In the rest pose (before plate 4 leaves) the plates sit on their ring,
    still, without smoke: the radius of the circle through them is L1.
    Later frames mix in plates flying away (farther out every frame) and
    fewer plates, so only when the video shows no rest pose is L1 the
    plates' median distance from the hub over every 10th frame. The
    uncertainty is the robust spread over frames over the square root of
    their number, plus the centroids' bias.
    """
    rest = np.asarray(rest, bool)
    r = np.asarray(ring_r, dtype=float)
    pick = rest & np.isfinite(r)
    if pick.sum() >= MIN_REST_FRAMES:
        x, source, bias = r[pick], "plate ring at rest (before plate 4 leaves)", RING_BIAS_PX
    else:
        d = np.asarray(plate_dist, dtype=float)
        ok = np.isfinite(d)
        if not ok.any():
            return None
        x, source, bias = d[ok], "plates' distance from the hub in every 10th frame (too little rest pose; flying plates may lengthen it)", HUB_BIAS_PX
    sigma = math.hypot(max(_robust_sigma(x), 0.3) / math.sqrt(x.size), bias)
    return PlateRing(float(np.median(x)), float(sigma), int(x.size), source)


def find_pivot(u: np.ndarray, v: np.ndarray, rest: RestPose, ring: PlateRing | None, L2_over_L1: float) -> tuple[CircleFit, str]:
    """Pivot circle from star centres (image pixels); on short arcs, from the target's known geometry.

    A free circle fit needs curvature: an arc of >= MIN_ARC_RAD whose radius
    agrees with the plate ring's scale. Otherwise the pivot is placed from
    what the target itself fixes: L2 = L1 (the plate ring, in pixels) x the
    nominal L2/L1, and at rest the star's centre hangs straight below the
    pivot (a level camera). The reported uncertainty covers the rest
    position's spread and bias and the ring's; a tilted camera adds
    L2 x tilt sideways, which nothing here can see.
    """
    L2_prior = ring.L1_px * L2_over_L1 if ring else None
    free = fit_circle(u, v)
    plausible = L2_prior is None or abs(free.r / L2_prior - 1.0) < 0.15
    if free.arc_rad >= MIN_ARC_RAD and plausible:
        return free, "circle fit"
    if L2_prior is None:
        raise BadInput(
            f"the star swings over only {free.arc_rad:.2f} rad of its circle (need >= {MIN_ARC_RAD}), too little to find the pivot, "
            "and no plates were found to give the scale; check --hsv-plate with --preview, or track a trial with a larger swing"
        )
    ok = np.isfinite(rest.u) & np.isfinite(rest.v)
    if ok.any():
        ru, rv, where, bias = rest.u[ok], rest.v[ok], rest.what, rest.bias_px
    else:
        (ru, rv), where, bias = _finite(u, v), "median star position (no rest frames)", HUB_BIAS_PX
    cu, cv = float(np.median(ru)), float(np.median(rv))
    n = ru.size
    sigma_u = math.hypot(max(_robust_sigma(ru), 0.3) / math.sqrt(n), bias)
    sigma_v = math.hypot(max(_robust_sigma(rv), 0.3) / math.sqrt(n), bias, ring.sigma_px * L2_over_L1)
    uu, vv = _finite(u, v)
    res = np.hypot(uu - cu, vv - (cv - L2_prior)) - L2_prior
    fit = CircleFit(cu, cv - L2_prior, L2_prior, float(np.sqrt(np.median(res * res))), _arc(uu, vv, cu, cv - L2_prior), sigma_u, sigma_v)
    return fit, f"{where}, straight below the pivot (level camera); L2 from the plate ring"


def camera_roll(pivot_u: float, pivot_v: float, rest_u: np.ndarray, rest_v: np.ndarray) -> float:
    """Angle by which the image is rolled, from where the star hangs at rest.

    Positive when the image's 'down' is rotated counter-clockwise from the
    true down (as seen with y up). Returns 0 when no rest frames are known.
    """
    if rest_u.size == 0:
        return 0.0
    du = float(np.median(rest_u)) - pivot_u
    dy = -(float(np.median(rest_v)) - pivot_v)
    # True down is angle -pi/2 (y up); measured direction atan2(dy, du).
    return math.atan2(dy, du) + math.pi / 2


def to_world(geom: Geometry, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Image pixels -> pivot-centred, y-up, roll-corrected coordinates (pixels)."""
    x = np.asarray(u, dtype=float) - geom.pivot_u
    y = -(np.asarray(v, dtype=float) - geom.pivot_v)
    c, s = math.cos(-geom.roll_rad), math.sin(-geom.roll_rad)
    return c * x - s * y, s * x + c * y


def theta2_from_star(geom: Geometry, star_u, star_v) -> np.ndarray:
    """Hinge angle from the left-pointing horizontal (rest = pi/2), wrapped to (-pi, pi]."""
    x, y = to_world(geom, star_u, star_v)
    return np.arctan2(-y, -x)


def theta1_from_arm(geom: Geometry, star_u, star_v, arm_u, arm_v) -> np.ndarray:
    """Star angle from the coloured (plate-4) arm: phi_4 - 3 alpha, wrapped to (-pi, pi]."""
    xs, ys = to_world(geom, star_u, star_v)
    xa, ya = to_world(geom, arm_u, arm_v)
    ax, ay = xa - xs, ya - ys
    phi4 = np.arctan2(-ax, ay)
    return np.angle(np.exp(1j * (phi4 - ARM_PHASE)))


def unwrap_from(angles: np.ndarray, start: float, t: np.ndarray | None = None, history: int = 3, rate_history: int = 5) -> np.ndarray:
    """Unwrap a track with gaps: each sample goes to within pi of a robust prediction.

    np.unwrap follows every difference, so one wild sample can slip the rest
    of a track by 2 pi. Here the prediction is the median of the last few
    kept samples, carried forward (when times ``t`` are given) at the median
    of their recent rates, so the star's spin through a long gap is not lost.
    """
    out = np.full(angles.shape, np.nan)
    vals: list[float] = []
    times: list[float] = []
    for k, a in enumerate(angles):
        if not np.isfinite(a):
            continue
        ref = float(np.median(vals[-history:])) if vals else start
        if t is not None and len(vals) > rate_history:
            # Median of several recent rates: one wild sample spoils two of them, not the median.
            tv = np.asarray(times[-rate_history - 1 :])
            vv = np.asarray(vals[-rate_history - 1 :])
            rate = float(np.median(np.diff(vv) / np.diff(tv)))
            ref += rate * (float(t[k]) - float(np.median(tv[-history:])))
        out[k] = a + 2 * math.pi * round((ref - a) / (2 * math.pi))
        vals.append(float(out[k]))
        times.append(float(t[k]) if t is not None else float(k))
    return out
