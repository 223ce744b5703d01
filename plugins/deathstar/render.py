"""The minimal projected image of the paper's simulator (Section 4, Fig. 9).

Star arms, hub and hinge arm; the plates still on the star, plate 4 in its
own colour; the activator while it can be hit; the elapsed time in the
upper-left corner with a reset target beside it. Nothing else, "to prevent
visual distraction". Works on any pygame surface, including under
``SDL_VIDEODRIVER=dummy``.
"""

from __future__ import annotations

from typing import Any

_FONTS: dict[int, Any] = {}


def _font(size: int):
    import pygame

    if not pygame.font.get_init():
        pygame.font.init()
    if size not in _FONTS:
        _FONTS[size] = pygame.font.Font(None, size)  # pygame's bundled default font: no system fonts needed
    return _FONTS[size]


def draw_target(target: Any, surface: Any, t: float) -> None:
    """Draw a :class:`deathstar.target.DeathStarTarget` as it is (or was) at time t."""
    import pygame

    p, c = target.p, target.colors
    surface.fill(c["color_background"])
    geo = target.geometry_at(t)
    px_per_m = float(p["px_per_m"])
    r_plate = max(1, round(float(p["plate_radius_m"]) * px_per_m))
    arm_w = max(2, round(0.03 * px_per_m))
    pivot = tuple(round(v) for v in geo["pivot"])
    centre = tuple(round(v) for v in geo["centre"])

    pygame.draw.line(surface, c["color_star"], pivot, centre, max(1, arm_w // 2))  # hinge arm, thinner than the star
    pygame.draw.circle(surface, c["color_star"], pivot, max(2, arm_w))
    for (x, y) in geo["plates"]:
        pygame.draw.line(surface, c["color_star"], centre, (round(x), round(y)), arm_w)
    pygame.draw.circle(surface, c["color_star"], centre, max(3, round(0.08 * px_per_m)))
    for i, (x, y) in enumerate(geo["plates"]):
        if geo["masses"][i] <= 0.0:
            continue  # gone
        colour = c["color_plate4"] if i + 1 == 4 else c["color_plate"]
        pygame.draw.circle(surface, colour, (round(x), round(y)), r_plate)

    if target.activator_shown():
        pygame.draw.circle(surface, c["color_activator"], (round(p["activator_x_px"]), round(p["activator_y_px"])), round(p["activator_radius_px"]))

    # Elapsed time in the upper-left corner, and the reset target beside it.
    text = _font(36).render(f"{t:5.2f} s", True, c["color_text"])
    surface.blit(text, (12, 10))
    if p["show_reset_target"]:
        cx, cy, r = 12 + text.get_width() + 30, 10 + text.get_height() // 2, 14
        pygame.draw.circle(surface, c["color_text"], (cx, cy), r, 2)
        pygame.draw.line(surface, c["color_text"], (cx - r + 4, cy), (cx + r - 4, cy), 2)
        pygame.draw.line(surface, c["color_text"], (cx, cy - r + 4), (cx, cy + r - 4), 2)
