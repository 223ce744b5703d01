"""Per-frame blob measurements and the whole video -> angles pipeline.

Following the paper's Section 3: crop to a region of interest, segment the
paint by colour (HSV boxes, see :mod:`deathstar.video.paint`), take blob
centroids of the star, its coloured arm and the fixed anchor(s), subtract
camera motion using the anchor, and turn the centroids into theta1/theta2
(:mod:`deathstar.video.geometry`). Unlike the paper, bad frames are not
fixed by hand: :mod:`deathstar.video.outliers` rejects them and they stay
empty.

The star blob is the star paint together with the coloured arm; its centre
is the hub's (see :func:`hub_centre`). The arm is the arm-coloured paint
inside the star blob, so a plate flying off or a stray blue object elsewhere
is ignored; its direction is the blob's long axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from motorlab.errors import BadInput

from . import anchors as anchor_match
from . import geometry as geo
from . import outliers
from .media import iter_frames, video_info
from .paint import DEFAULT_ANCHOR, DEFAULT_ARM, DEFAULT_PLATE, DEFAULT_STAR, HSVRange


@dataclass(frozen=True)
class TrackSettings:
    star: HSVRange = DEFAULT_STAR
    arm: HSVRange = DEFAULT_ARM
    anchor: HSVRange = DEFAULT_ANCHOR
    plate: HSVRange = DEFAULT_PLATE
    roi: tuple[int, int, int, int] | None = None  # x, y, w, h in image pixels
    min_blob_px: int = 12
    arm_direction: str = "axis"  # "axis": the arm blob's long axis; "centroid": star centre -> arm centroid
    area_window_s: float = 2.0  # longer than any occlusion, so the median is the unoccluded area
    area_tolerance: float = 0.2  # star/arm blob area may differ this much from its running median
    angle_window_s: float = 0.04  # half-window of the local quadratic (at least 3 frames)
    angle_n_sigma: float = 5.0
    angle_floor_rad: float = 0.03


@dataclass
class FrameBlobs:
    """Centroids (u, v) in full-image pixels and blob areas of one frame (NaN when absent)."""

    star: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    arm: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    anchors: list[tuple[float, float, float]] = field(default_factory=list)  # (u, v, area) of every anchor-coloured blob, largest first
    hub_radius: float = math.nan  # depth of the hub in the star blob (pixels): the hub's radius
    plate_dist: float = math.nan  # median distance of the white plates from the star centre (beyond two hub radii)
    ring: tuple[float, float, float] = (math.nan, math.nan, math.nan)  # circle through the white plates: centre (u, v), radius


def hsv_mask(hsv: np.ndarray, r: HSVRange) -> np.ndarray:
    if r.h_lo <= r.h_hi:
        return cv2.inRange(hsv, (r.h_lo, r.s_lo, r.v_lo), (r.h_hi, r.s_hi, r.v_hi))
    lo = cv2.inRange(hsv, (r.h_lo, r.s_lo, r.v_lo), (179, r.s_hi, r.v_hi))
    hi = cv2.inRange(hsv, (0, r.s_lo, r.v_lo), (r.h_hi, r.s_hi, r.v_hi))
    return lo | hi


def _components(mask: np.ndarray, min_px: int):
    n, labels, stats, cents = cv2.connectedComponentsWithStats(mask, connectivity=8)
    keep = [k for k in range(1, n) if stats[k, cv2.CC_STAT_AREA] >= min_px]
    return labels, stats, cents, keep


def hub_centre(mask: np.ndarray) -> tuple[float, float, float]:
    """Centre of the star's hub: the thickest part of its blob (mask cropped to the blob's box).

    Not the blob's centroid: each plate hides the end of its arm, so the
    blob's centroid moves every time a plate leaves. The hub is the deepest
    place (in distance-transform terms) near that centroid; the pixels deeper
    than half that depth, connected to it, form a disc around the hub's
    centre, and their depth-weighted centroid is that centre to a fraction
    of a pixel. "Near the centroid" matters at low frame rates: a fast-spinning
    arm blurs into a wedge that can be as thick as the hub. Returns (u, v, radius).
    """
    depth = cv2.distanceTransform(np.pad(mask, 1), cv2.DIST_L2, 5)
    mo = cv2.moments(mask, binaryImage=True)
    cu, cv_ = mo["m10"] / mo["m00"] + 1, mo["m01"] / mo["m00"] + 1
    w = max(3, int(0.15 * max(mask.shape)))
    u0, v0 = max(0, int(cu) - w), max(0, int(cv_) - w)
    near = depth[v0 : int(cv_) + w + 1, u0 : int(cu) + w + 1]
    pv, pu = np.unravel_index(int(np.argmax(near)), near.shape)
    peak = (pv + v0, pu + u0)
    core = (depth >= 0.5 * depth[peak]).astype(np.uint8)
    _, labels = cv2.connectedComponents(core)
    weights = np.where(labels == labels[peak], depth, 0.0).astype(np.float32)
    mo = cv2.moments(weights)
    return mo["m10"] / mo["m00"] - 1, mo["m01"] / mo["m00"] - 1, float(depth[peak])


MAX_ANCHOR_BLOBS = 8  # per frame; artefacts beyond the largest few cannot be anchors


def plate_ring_circle(plates: np.ndarray, hub: tuple, hub_radius: float) -> tuple[float, float, float]:
    """Circle through three or more plate centroids (u, v, radius), or NaN.

    The plates are round and sit on a ring about the star's centre, so this
    centre is free of the hub blob's shape bias (up to ~1.5 px on compressed
    video, against ~0.1 px for the ring). A circle whose centre is not on the
    hub means a stray white blob was taken for a plate.
    """
    if len(plates) < 3:
        return (math.nan, math.nan, math.nan)
    cu, cv_, r = geo.kasa_fit(plates[:, 0], plates[:, 1])
    if math.hypot(cu - hub[0], cv_ - hub[1]) > hub_radius:
        return (math.nan, math.nan, math.nan)
    return (cu, cv_, r)


def measure_frame(bgr: np.ndarray, s: TrackSettings, want_plates: bool = False) -> tuple[FrameBlobs, dict[str, np.ndarray]]:
    """Blob centroids of one frame; also the masks (for the preview image)."""
    x0, y0 = 0, 0
    if s.roi is not None:
        x0, y0, w, h = s.roi
        bgr = bgr[y0 : y0 + h, x0 : x0 + w]
    hsv = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)
    m_star = hsv_mask(hsv, s.star)
    m_arm = hsv_mask(hsv, s.arm)
    m_anchor = hsv_mask(hsv, s.anchor)
    out = FrameBlobs()

    # Star: the largest blob of star paint plus arm paint; the rest of the work happens in its box.
    body = cv2.morphologyEx(m_star | m_arm, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8))
    labels, stats, cents, keep = _components(body, s.min_blob_px)
    star_label = None
    if keep:
        star_label = max(keep, key=lambda k: stats[k, cv2.CC_STAT_AREA])
        bx, by, bw, bh = (int(v) for v in stats[star_label, :4])
        star_mask = (labels[by : by + bh, bx : bx + bw] == star_label).astype(np.uint8)
        hu, hv, out.hub_radius = hub_centre(star_mask)
        out.star = (hu + bx + x0, hv + by + y0, float(stats[star_label, cv2.CC_STAT_AREA]))
        # Arm: arm paint inside that star blob (the star has one coloured arm).
        arm_in = cv2.bitwise_and(m_arm[by : by + bh, bx : bx + bw], star_mask * 255)
        mo = cv2.moments(arm_in, binaryImage=True)
        if mo["m00"] >= max(3, s.min_blob_px // 3):
            au, av = mo["m10"] / mo["m00"] + bx + x0, mo["m01"] / mo["m00"] + by + y0
            if s.arm_direction == "axis":
                # The arm's long axis (second moments) points from the hub to the plate; partial
                # occlusion of one end moves the centroid along the axis but barely turns it.
                psi = 0.5 * math.atan2(2 * mo["mu11"], mo["mu20"] - mo["mu02"])
                du, dv = math.cos(psi), math.sin(psi)
                ru, rv = au - out.star[0], av - out.star[1]
                if du * ru + dv * rv < 0:
                    du, dv = -du, -dv
                reach = math.hypot(ru, rv)
                au, av = out.star[0] + du * reach, out.star[1] + dv * reach
            out.arm = (au, av, mo["m00"])

    # Anchor-coloured blobs, largest first; which of them are the anchors is decided over the
    # whole video (deathstar.video.anchors), not per frame.
    labels_a, stats_a, _, keep_a = _components(m_anchor, s.min_blob_px)
    for k in sorted(keep_a, key=lambda j: -stats_a[j, cv2.CC_STAT_AREA])[:MAX_ANCHOR_BLOBS]:
        bx, by, bw, bh = (int(v) for v in stats_a[k, :4])
        mo = cv2.moments((labels_a[by : by + bh, bx : bx + bw] == k).astype(np.uint8), binaryImage=True)
        out.anchors.append((mo["m10"] / mo["m00"] + bx + x0, mo["m01"] / mo["m00"] + by + y0, mo["m00"]))

    masks = {"star": m_star, "arm": m_arm, "anchor": m_anchor}
    if want_plates and star_label is not None:
        m_plate = hsv_mask(hsv, s.plate)
        p_labels, p_stats, p_cents, p_keep = _components(m_plate, s.min_blob_px)
        pts = np.array([(p_cents[k][0] + x0, p_cents[k][1] + y0) for k in p_keep]).reshape(-1, 2)
        d = np.hypot(pts[:, 0] - out.star[0], pts[:, 1] - out.star[1])
        on_arms = d > 2 * out.hub_radius  # plates sit on the arms' ends, never on the hub (smoke over it may be white)
        if on_arms.any():
            out.plate_dist = float(np.median(d[on_arms]))
        out.ring = plate_ring_circle(pts[on_arms], out.star, out.hub_radius)
        masks["plate"] = m_plate
    return out, masks


@dataclass
class TrackResult:
    frames: pd.DataFrame  # per frame: tau, t, theta1, theta2, raw values and the reason for every rejection
    geometry: geo.Geometry
    fps: float
    rejected: dict[str, int]
    t0_video_s: float  # video time of t = 0
    anchors: list[anchor_match.AnchorRef] = field(default_factory=list)  # reference anchors (image pixels)


def measure_video(path: Path, s: TrackSettings, plate_every: int = 10, plates_until_s: float = -math.inf) -> tuple[pd.DataFrame, list, float]:
    """Raw blob measurements of every frame (full-image pixels), the anchor-coloured blobs per frame, and the frame rate.

    Plates are measured in every frame before ``plates_until_s`` (the rest
    pose, all plates on: where the plate ring is known) and in every
    ``plate_every``-th frame after it.
    """
    info = video_info(path)
    if s.roi is not None:
        x, y, w, h = s.roi
        if x < 0 or y < 0 or w <= 0 or h <= 0 or x + w > info["width"] or y + h > info["height"]:
            raise BadInput(f"--roi {x},{y},{w},{h} does not fit inside the {info['width']}x{info['height']} video {path}")
    rows, anchors = [], []
    for k, (tau, bgr) in enumerate(iter_frames(path)):
        blobs, _ = measure_frame(bgr, s, want_plates=(tau < plates_until_s or k % plate_every == 0))
        rows.append((tau, *blobs.star, *blobs.arm, blobs.hub_radius, blobs.plate_dist, *blobs.ring, len(blobs.anchors)))
        anchors.append(blobs.anchors)
    if not rows:
        raise BadInput(f"{path}: the video has no frames")
    df = pd.DataFrame(rows, columns=["tau", "star_u", "star_v", "star_area", "arm_u", "arm_v", "arm_area", "hub_radius", "plate_dist", "ring_u", "ring_v", "ring_r", "n_anchors"])
    return df, anchors, info["fps"]


def _geometry(df: pd.DataFrame, M, su: np.ndarray, sv: np.ndarray, rest: np.ndarray, good: np.ndarray,
              nominal_L2_over_L1: float) -> geo.Geometry:
    """Pivot, arm lengths and camera roll from the frames that passed the gates (``rest``: those at rest)."""
    ring = geo.plate_ring(df.plate_dist.to_numpy(), df.ring_r.to_numpy(), rest)
    ru, rv = anchor_match.apply(M, df.ring_u.to_numpy(), df.ring_v.to_numpy())
    on_ring = rest & np.isfinite(ru)
    if on_ring.sum() >= geo.MIN_REST_FRAMES:
        rest_pose = geo.RestPose(ru[on_ring], rv[on_ring], "plate ring centre at rest", geo.RING_BIAS_PX)
    else:
        rest_pose = geo.RestPose(su[rest], sv[rest], "hub at rest", geo.HUB_BIAS_PX)
    circle, method = geo.find_pivot(su[good], sv[good], rest_pose, ring, nominal_L2_over_L1)
    roll = geo.camera_roll(circle.cx, circle.cy, rest_pose.u, rest_pose.v) if method == "circle fit" else 0.0
    hub_r = df.hub_radius.to_numpy()[rest]
    return geo.Geometry(circle.cx, circle.cy, circle.r, ring.L1_px if ring else None, roll, circle.rms_px, circle.arc_rad, method,
                        circle.sigma_u, circle.sigma_v, ring.sigma_px if ring else None, ring.source if ring else None,
                        float(np.median(hub_r)) if hub_r.size else None)


def track(
    path: Path,
    t0_video_s: float,
    s: TrackSettings = TrackSettings(),
    nominal_L2_over_L1: float = 0.80 / 0.73,
) -> TrackResult:
    """Video -> theta1/theta2 per frame. ``t0_video_s``: video time when plate 4 leaves (t = 0)."""
    rest_until = t0_video_s - 0.02  # the star hangs at rest, all plates on, until plate 4 leaves at t = 0
    df, anchors, fps = measure_video(path, s, plates_until_s=rest_until)
    n = len(df)
    reason = np.array([""] * n, dtype=object)

    def flag(mask, why):
        new = mask & (reason == "")
        reason[new] = why

    win = outliers.frames(s.area_window_s, fps, 5)
    M, cam_ok, refs = anchor_match.camera_motion(anchors, win, s.area_tolerance)
    if not refs:
        raise BadInput(
            f"{path}: no anchor blob found at one place in at least half of the frames, so camera shake cannot be removed; "
            f"adjust --hsv-anchor (now {s.anchor.as_text()}) or --roi, and check with --preview"
        )
    flag(~cam_ok, "anchor_missing")
    su, sv = anchor_match.apply(M, df.star_u.to_numpy(), df.star_v.to_numpy())
    au, av_ = anchor_match.apply(M, df.arm_u.to_numpy(), df.arm_v.to_numpy())
    flag(~np.isfinite(df.star_u.to_numpy()), "star_missing")
    flag(~np.isfinite(df.arm_u.to_numpy()), "arm_missing")

    # Blob-area gate (smoke over the star, a hull stuck to it).
    star_ok = outliers.area_gate(df.star_area.to_numpy(), win, s.area_tolerance)
    arm_ok = outliers.area_gate(df.arm_area.to_numpy(), win, s.area_tolerance)
    flag(~star_ok, "star_area")
    flag(~arm_ok, "arm_area")

    # Geometry from the frames that passed so far.
    tau = df.tau.to_numpy()
    good = reason == ""
    g = _geometry(df, M, su, sv, good & (tau < rest_until), good, nominal_L2_over_L1)

    th2_w = geo.theta2_from_star(g, su, sv)
    th1_w = geo.theta1_from_arm(g, su, sv, au, av_)
    th2 = geo.unwrap_from(np.where(good, th2_w, np.nan), math.pi / 2, tau)
    th1 = geo.unwrap_from(np.where(good, th1_w, np.nan), 0.0, tau)

    # Angle gates on what is left; a bad star centre spoils both angles.
    half = outliers.frames(s.angle_window_s, fps, 3)
    keep2, thr2 = outliers.angle_gate(tau, th2, half, s.angle_n_sigma, s.angle_floor_rad)
    flag(good & ~keep2, "theta2_jump")
    good = reason == ""
    keep1, thr1 = outliers.angle_gate(tau, np.where(good, th1, np.nan), half, s.angle_n_sigma, s.angle_floor_rad)
    flag(good & ~keep1, "theta1_jump")
    good = reason == ""

    out = pd.DataFrame({
        "tau": tau,
        "t": tau - t0_video_s,
        "theta1": np.where(good, th1, np.nan),
        "theta2": np.where(good, th2, np.nan),
        "theta1_raw": th1_w,
        "theta2_raw": th2_w,
        "star_u": df.star_u.to_numpy(),  # measured hub centre, image pixels (before shake removal)
        "star_v": df.star_v.to_numpy(),
        "rejected": reason,
    })
    counts = {k: int((reason == k).sum()) for k in sorted(set(reason) - {""})}
    counts["total"] = int((reason != "").sum())
    counts["frames"] = n
    return TrackResult(out, g, float(fps), counts, float(t0_video_s), refs)
