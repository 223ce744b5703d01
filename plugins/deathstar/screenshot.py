"""Save what the Death Star target projects, from a real display window.

    xvfb-run -s "-screen 0 1280x720x24" python -m deathstar.screenshot OUT.png [--t 1.65] [--hit 1@0.5 ...]

Opens a window with pygame's default video driver (a real X display, e.g.
Xvfb), renders the target at trial time ``--t`` after the given hits
(``PLATE@T``, plate 4 at 0 by default; ``--rest`` for the pose before motion,
with the activator), flips and saves the *display* surface. Useful to check a
projector set-up: the file is what the window shows.
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("SDL_AUDIODRIVER", "dummy")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Save a screenshot of the Death Star target window.")
    ap.add_argument("out")
    ap.add_argument("--t", type=float, default=1.65, help="trial time to show (s)")
    ap.add_argument("--hit", action="append", default=None, help="PLATE@T: a hit on a plate at trial time T (default 4@0, 1@0.5)")
    ap.add_argument("--rest", action="store_true", help="show the target before motion (activator visible)")
    ap.add_argument("--size", default="1280x720")
    args = ap.parse_args(argv)
    import pygame

    from .target import DeathStarTarget

    w, h = (int(v) for v in args.size.split("x"))
    pygame.display.init()
    screen = pygame.display.set_mode((w, h))
    pygame.display.set_caption("Death Star target")
    tg = DeathStarTarget()
    tg.reset({}, 0)
    if not args.rest:
        hits = sorted((float(t), int(p)) for p, t in (s.split("@") for s in (args.hit or ["4@0", "1@0.5"])))
        k = 0
        while k / 60.0 <= args.t + 1e-9:
            t = k / 60.0
            tg.step(t)
            while hits and hits[0][0] <= t:
                th, plate = hits.pop(0)
                tg.apply_hit(f"plate{plate}", th)
            k += 1
    tg.render(screen, 0.0 if args.rest else args.t)
    pygame.display.flip()
    pygame.image.save(screen, args.out)
    print(f"saved {args.out} ({pygame.display.get_driver()} driver, {w}x{h})")
    pygame.quit()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
