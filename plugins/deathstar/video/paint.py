"""The target's paint scheme and the HSV ranges that segment it.

One place for both, so the synthetic renderer paints exactly what the
tracker's defaults look for, and a user filming a differently painted target
overrides only the ranges (``--hsv-star`` etc.). HSV is OpenCV's: H in 0..179,
S and V in 0..255.
"""

from __future__ import annotations

from dataclasses import dataclass

from motorlab.errors import BadInput

# BGR paint colours used by the renderer (the real target: high-contrast paint).
STAR_BGR = (20, 200, 235)  # yellow star body, hub and four arms
ARM_BGR = (200, 90, 20)  # blue "activator" arm, the one holding plate 4
PLATE_BGR = (235, 235, 235)  # white steel plates
PLATE4_BGR = (30, 110, 240)  # orange plate 4 (the coloured plate)
ANCHOR_BGR = (200, 40, 210)  # magenta anchor posts fixed on the range
FRAME_BGR = (55, 55, 60)  # dark grey stand and hinge arm
HULL_BGR = (30, 30, 190)  # red spent shotgun hulls
SMOKE_BGR = (205, 205, 200)  # grey-white smoke
DUST_BGR = (90, 125, 150)  # brown dust


@dataclass(frozen=True)
class HSVRange:
    """An inclusive box in OpenCV HSV space; ``h_lo > h_hi`` wraps through red."""

    h_lo: int
    h_hi: int
    s_lo: int
    s_hi: int
    v_lo: int
    v_hi: int

    def as_text(self) -> str:
        return f"{self.h_lo},{self.h_hi},{self.s_lo},{self.s_hi},{self.v_lo},{self.v_hi}"


DEFAULT_STAR = HSVRange(22, 38, 100, 255, 110, 255)
DEFAULT_ARM = HSVRange(100, 125, 60, 255, 80, 255)
DEFAULT_ANCHOR = HSVRange(140, 165, 120, 255, 80, 255)
DEFAULT_PLATE = HSVRange(0, 179, 0, 40, 200, 255)


def parse_hsv(text: str, option: str) -> HSVRange:
    """``"h_lo,h_hi,s_lo,s_hi,v_lo,v_hi"`` -> HSVRange, or BadInput naming the option."""
    parts = [p.strip() for p in str(text).split(",")]
    usage = f"{option} takes six integers h_lo,h_hi,s_lo,s_hi,v_lo,v_hi (OpenCV HSV: H 0..179, S and V 0..255), got {text!r}"
    if len(parts) != 6:
        raise BadInput(usage)
    try:
        vals = [int(p) for p in parts]
    except ValueError:
        raise BadInput(usage) from None
    h_lo, h_hi, s_lo, s_hi, v_lo, v_hi = vals
    if not (0 <= h_lo <= 179 and 0 <= h_hi <= 179):
        raise BadInput(f"{option}: hue bounds must lie in 0..179, got {h_lo},{h_hi}")
    for name, lo, hi in (("saturation", s_lo, s_hi), ("value", v_lo, v_hi)):
        if not (0 <= lo <= hi <= 255):
            raise BadInput(f"{option}: {name} bounds must satisfy 0 <= lo <= hi <= 255, got {lo},{hi}")
    return HSVRange(*vals)
