"""`platform calibrate`: fit the camera -> projector mapping from a projected ChArUco board.

    platform calibrate --board-out BOARD.png [--projector-size 1280x720]
        write the board to project (e.g. with any image viewer, full screen)
    platform calibrate --image PHOTO.png -o CAL.json [--distortion]
        calibrate from a camera image of the projected board
    platform calibrate --camera 0 -o CAL.json [--distortion]
        show the board full screen, grab camera frames, calibrate

The result (3x3 homography, optional lens distortion, residual, metadata)
is written only if it passes the checks; otherwise the command exits 2 and
says why (too few corners, poor coverage, outliers, residual too large).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from motorlab.command_spec import Arg, Command, OneOf
from motorlab.cliargs import output_file
from motorlab.errors import BadInput


def _size(text: str) -> tuple[int, int]:
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text or "")
    if not m or int(m.group(1)) < 64 or int(m.group(2)) < 64:
        raise BadInput(f"--projector-size {text!r}: expected WIDTHxHEIGHT in pixels, e.g. 1280x720")
    return int(m.group(1)), int(m.group(2))


def _read_image(path: str) -> np.ndarray:
    import cv2

    p = Path(path)
    if not p.is_file():
        raise BadInput(f"--image {p}: file not found")
    img = cv2.imread(str(p), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise BadInput(f"--image {p}: not an image OpenCV can read (PNG, JPEG, TIFF, BMP...)")
    return img


def _grab_live(camera: int, board: np.ndarray, n_frames: int = 8) -> np.ndarray:
    """Show the board full screen and return the median of a few camera frames."""
    import time

    from ..camera import CameraSource

    import os

    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    try:
        import pygame

        pygame.display.init()
        screen = pygame.display.set_mode(board.shape[::-1], pygame.FULLSCREEN)
    except Exception as exc:  # no display: the user must project the board another way
        raise BadInput(f"--camera {camera}: cannot open a full-screen display to project the board ({exc}); "
                       "write it with --board-out, project it, and calibrate from a photo with --image") from None
    try:
        surf = pygame.surfarray.make_surface(np.repeat(board.T[:, :, None], 3, axis=2))
        screen.blit(surf, (0, 0))
        pygame.display.flip()
        with CameraSource(camera) as src:
            t_end = time.monotonic() + 1.0  # let auto-exposure and the projector settle
            while time.monotonic() < t_end:
                pygame.event.pump()
                src.read()
            frames = [f.image for f in (src.read() for _ in range(n_frames)) if f is not None]
    finally:
        pygame.display.quit()
    if not frames:
        raise BadInput(f"--camera {camera}: the camera delivered no frames")
    return np.median(np.stack(frames), axis=0).astype(np.uint8)


def run(args) -> int:
    import cv2

    from ..calibration import BoardLayout, CalibrationLimits, calibrate_from_image

    layout = BoardLayout(projector_size=_size(args.projector_size))
    if args.board_out:
        if not cv2.imwrite(args.board_out, layout.image()):
            raise BadInput(f"--board-out {args.board_out}: cannot write an image there (directory? extension .png?)")
        print(f"board ({layout.squares[0]}x{layout.squares[1]} squares of {layout.square_px} px) -> {args.board_out}")
        if args.image is None and args.camera is None:
            return 0
    if args.image is None and args.camera is None:
        raise BadInput("calibrate: give --image PHOTO or --camera INDEX (or only --board-out to write the board)")
    if not args.out:
        raise BadInput("calibrate: -o CAL.json is required to save the calibration")
    out = output_file(args.out)
    if args.image is not None:
        img, source = _read_image(args.image), str(args.image)
    else:
        img, source = _grab_live(args.camera, layout.image()), f"camera {args.camera}"
    limits = CalibrationLimits(max_mean_px=args.max_mean_px, max_p95_px=args.max_p95_px)
    res = calibrate_from_image(img, layout, distortion=args.distortion, limits=limits, source=source)
    res.mapping.save(out)
    print(f"calibration OK: {res.n_corners} corners, coverage {res.coverage * 100:.0f}%, residual "
          f"{res.mean_px:.2f} px mean / {res.p95_px:.2f} px p95 (projector px)"
          + (", camera upside down" if res.upside_down else "") + f" -> {out}")
    return 0


COMMAND = Command(
    "calibrate",
    help="calibrate camera -> projector pixels with a projected ChArUco board",
    description=__doc__.split("\n\n")[0],
    run=run,
    args=(
        OneOf(
            Arg("--image", metavar="PHOTO", help="camera image of the projected board"),
            Arg("--camera", type=int, metavar="INDEX", help="camera device index (projects the board itself)"),
        ),
        Arg("-o", "--out", metavar="CAL.json", help="calibration file to write"),
        Arg("--board-out", metavar="BOARD.png", help="write the board image to project"),
        Arg("--projector-size", default="1280x720", help="projector resolution WxH (default 1280x720)"),
        Arg("--distortion", action="store_true", help="also fit radial lens distortion (k1, k2)"),
        Arg("--max-mean-px", type=float, default=1.0, help="refuse above this mean residual (projector px)"),
        Arg("--max-p95-px", type=float, default=2.0, help="refuse above this 95th-percentile residual"),
    ),
)
register = COMMAND.register
