"""Save what the Death Star target projects, from a real display window.

    xvfb-run -s "-screen 0 1280x720x24" python -m deathstar.screenshot OUT.png [--t 1.65] [--hit 1@0.5 ...]

Opens a window with pygame's default video driver (a real X display, e.g.
Xvfb), renders the target at trial time ``--t`` after the given hits
(``PLATE@T``, plate 4 at 0 by default; ``--rest`` for the pose before motion,
with the activator), flips and saves the *display* surface. Useful to check a
projector set-up: the file is what the window shows. Without a real display
(SDL falls back to its offscreen or dummy driver) nothing is saved and it
exits 2, as it does for a bad ``--hit``, ``--size`` or output path.
"""

from __future__ import annotations

import argparse
import os

from motorlab.cli import fail_bad_input
from motorlab.cliargs import output_file
from motorlab.errors import BadInput

os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

NO_DISPLAY_DRIVERS = ("offscreen", "dummy")


def _hits(specs: list[str]) -> list[tuple[float, int]]:
    out = []
    for s in specs:
        plate, _, t = s.partition("@")
        try:
            out.append((float(t), int(plate)))
        except ValueError:
            raise BadInput(f"--hit {s!r}: not PLATE@T; valid: a plate number 1-5, '@', a trial time in s, e.g. 4@0") from None
        if not 1 <= out[-1][1] <= 5:
            raise BadInput(f"--hit {s!r}: no plate {plate}; valid: plates 1-5")
    return sorted(out)


def main(argv: list[str] | None = None) -> int:
    try:
        return _main(argv)
    except BadInput as exc:
        return fail_bad_input(str(exc))


def _main(argv: list[str] | None) -> int:
    ap = argparse.ArgumentParser(description="Save a screenshot of the Death Star target window.")
    ap.add_argument("out")
    ap.add_argument("--t", type=float, default=1.65, help="trial time to show (s)")
    ap.add_argument("--hit", action="append", default=None, help="PLATE@T: a hit on a plate at trial time T (default 4@0, 1@0.5)")
    ap.add_argument("--rest", action="store_true", help="show the target before motion (activator visible)")
    ap.add_argument("--size", default="1280x720")
    args = ap.parse_args(argv)
    out = output_file(args.out, "OUT", suffixes=(".png", ".bmp", ".tga", ".jpg", ".jpeg"))
    try:
        w, h = (int(v) for v in args.size.lower().split("x"))
        if not (16 <= w <= 16384 and 16 <= h <= 16384):
            raise ValueError
    except ValueError:
        raise BadInput(f"--size {args.size!r}: not WIDTHxHEIGHT; valid: e.g. 1280x720 (16-16384 px each)") from None
    hits = [] if args.rest else _hits(args.hit or ["4@0", "1@0.5"])
    import pygame

    from .target import DeathStarTarget

    pygame.display.init()
    driver = pygame.display.get_driver()
    if driver in NO_DISPLAY_DRIVERS:
        pygame.quit()
        raise BadInput(f"no display: SDL chose its {driver!r} video driver, so the file would not show what a "
                       "window shows; run under a real X server, e.g. xvfb-run -s \"-screen 0 1280x720x24\" "
                       "python -m deathstar.screenshot OUT.png")
    screen = pygame.display.set_mode((w, h))
    pygame.display.set_caption("Death Star target")
    tg = DeathStarTarget()
    tg.reset({}, 0)
    if not args.rest:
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
    pygame.image.save(screen, str(out))
    print(f"saved {out} ({driver} driver, {w}x{h})")
    pygame.quit()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
