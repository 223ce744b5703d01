"""Fixed anchors: which blob in each frame is which anchor, and the camera motion they give.

Compressed video leaves small blobs of the anchor's colour beside an anchor
(chroma kept at half resolution, block artefacts, noise), and smoke can hide
or split an anchor for a while. So a frame's anchors are not "however many
blobs there are": each anchor is found once, as a blob that recurs at the
same place with the same size through the video (its reference), and in
every frame the blob near that place with the reference's size is taken as
that anchor. Blobs that match no reference are ignored; an anchor with no
match, or whose area strays from its running median (smoke over it), is not
trusted in that frame, and the other anchor still removes the shake.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import outliers

Blob = tuple[float, float, float]  # (u, v, area), image pixels

MIN_SHARE = 0.5  # an anchor is a blob seen at its place in at least half of the frames
SIZE_RATIO = 2.0  # a blob more than this far from the reference area (either way) is not the anchor
MIN_RADIUS_PX = 8.0  # search radius floor: the recoil kick of a shaken camera moves an anchor by several pixels
MIN_REL_AREA = 0.1  # blobs below a tenth of the frame's largest are never anchors (keeps the grouping small)


@dataclass(frozen=True)
class AnchorRef:
    """An anchor's reference: median position and area over the frames it was seen in."""

    u: float
    v: float
    area: float
    seen: float  # share of frames with a blob of this size at this place

    @property
    def radius_px(self) -> float:
        """How far from its predicted place a blob may lie and still be this anchor: its own side."""
        return max(MIN_RADIUS_PX, math.sqrt(self.area))

    def as_dict(self) -> dict:
        return {"u": round(self.u, 3), "v": round(self.v, 3), "area_px": round(self.area, 1), "seen": round(self.seen, 3)}


def _same_size(area: float, ref_area: float) -> bool:
    return ref_area / SIZE_RATIO <= area <= ref_area * SIZE_RATIO


def reference_anchors(frames: list[list[Blob]], max_anchors: int = 2) -> list[AnchorRef]:
    """Anchors = places where a blob of one size recurs in >= MIN_SHARE of the frames (largest first).

    Blobs are grouped by place: each blob (largest first in its frame) joins
    the nearest group within that group's radius that has no blob from this
    frame yet, else starts a group. An artefact blob beside an anchor thus
    forms a group of its own, small and seen in few frames.
    """
    groups: list[dict] = []  # running centre, typical area, and the members (frame, u, v, area)
    for k, blobs in enumerate(frames):
        biggest = max((b[2] for b in blobs), default=0.0)
        for u, v, area in sorted(blobs, key=lambda b: -b[2]):
            if area < MIN_REL_AREA * biggest:
                break
            best, best_d = None, math.inf
            for g in groups:
                if g["last"] == k:
                    continue
                d = math.hypot(u - g["u"], v - g["v"])
                if d <= max(MIN_RADIUS_PX, math.sqrt(g["area"])) and d < best_d and _same_size(area, g["area"]):
                    best, best_d = g, d
            if best is None:
                best = {"u": u, "v": v, "area": area, "members": [], "last": -1}
                groups.append(best)
            best["members"].append((u, v, area))
            best["last"] = k
            n = len(best["members"])
            # Running means keep the group's centre on the anchor while the camera shakes about it.
            best["u"] += (u - best["u"]) / n
            best["v"] += (v - best["v"]) / n
            best["area"] += (area - best["area"]) / n
    n_frames = max(len(frames), 1)
    refs = []
    for g in groups:
        m = np.array(g["members"])
        share = len(m) / n_frames
        if share >= MIN_SHARE:
            refs.append(AnchorRef(float(np.median(m[:, 0])), float(np.median(m[:, 1])), float(np.median(m[:, 2])), share))
    refs.sort(key=lambda r: -r.area)
    return sorted(refs[:max_anchors], key=lambda r: r.u)  # left to right


def match_anchors(frames: list[list[Blob]], refs: list[AnchorRef]) -> np.ndarray:
    """(n_frames, n_refs, 3) array of the blob matched to each reference anchor (NaN where none).

    The place to look is the reference position moved by the camera's
    displacement in the previous frame (shake moves both anchors alike); the
    blob taken is the one closest in area to the reference among those
    within its radius and of its size.
    """
    out = np.full((len(frames), len(refs), 3), np.nan)
    ref_uv = np.array([[r.u, r.v] for r in refs]) if refs else np.zeros((0, 2))
    shift = np.zeros(2)
    for k, blobs in enumerate(frames):
        found = []
        for j, r in enumerate(refs):
            pu, pv = ref_uv[j] + shift
            cands = [b for b in blobs if math.hypot(b[0] - pu, b[1] - pv) <= r.radius_px and _same_size(b[2], r.area)]
            if cands:
                out[k, j] = min(cands, key=lambda b: (abs(math.log(b[2] / r.area)), math.hypot(b[0] - pu, b[1] - pv)))
                found.append(out[k, j, :2] - ref_uv[j])
        if found:
            shift = np.median(np.array(found), axis=0)
    return out


def camera_motion(frames: list[list[Blob]], window: int, tolerance: float) -> tuple[np.ndarray, np.ndarray, list[AnchorRef]]:
    """Per-frame similarity transform (2x3) that maps a frame's pixels back onto the reference frame.

    Returns (M, good, refs). With both of two anchors trusted: rotation,
    scale and translation; with one: translation only (the roll of a shaking
    camera is a fraction of a degree); with none: NaN (the frame is dropped).
    An anchor is trusted where its matched blob's area is within
    ``tolerance`` of its running median over ``window`` frames.
    """
    n = len(frames)
    refs = reference_anchors(frames)
    if not refs:
        return np.full((n, 2, 3), np.nan), np.zeros(n, bool), refs
    pts = match_anchors(frames, refs)
    trusted = np.stack([outliers.area_gate(pts[:, j, 2], window, tolerance) for j in range(len(refs))], axis=1)
    pts[~trusted] = np.nan
    ref = np.nanmedian(pts[:, :, :2], axis=0)
    M = np.full((n, 2, 3), np.nan)
    for k in range(n):
        ok = trusted[k]
        if len(refs) >= 2 and ok[:2].all():
            # Similarity from two point pairs, via complex numbers: z_ref = a z + b.
            z = pts[k, :2, 0] + 1j * pts[k, :2, 1]
            zr = ref[:2, 0] + 1j * ref[:2, 1]
            a = (zr[1] - zr[0]) / (z[1] - z[0])
            b = zr[0] - a * z[0]
            M[k] = [[a.real, -a.imag, b.real], [a.imag, a.real, b.imag]]
        elif ok.any():
            j = int(np.flatnonzero(ok)[0])
            d = ref[j] - pts[k, j, :2]
            M[k] = [[1, 0, d[0]], [0, 1, d[1]]]
    good = np.all(np.isfinite(M.reshape(n, -1)), axis=1)
    return M, good, refs


def apply(M: np.ndarray, u: np.ndarray, v: np.ndarray):
    """Map image pixels (u, v) per frame through the frame's 2x3 transform."""
    return M[:, 0, 0] * u + M[:, 0, 1] * v + M[:, 0, 2], M[:, 1, 0] * u + M[:, 1, 1] * v + M[:, 1, 2]
