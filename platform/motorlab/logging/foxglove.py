"""Foxglove-typed messages: the official JSON schemas and one builder per message.

Every channel the platform logs for Foxglove to draw (camera images, their
annotations, ...) is built here, so field names, time format and colour
conventions live in one place. Foxglove recognises a JSON channel by its
schema's exact name (``foxglove.CompressedImage``); the schema text is the
official one, vendored unchanged in ``foxglove_schemas/`` (from
github.com/foxglove/schemas, ``schemas/jsonschema``, MIT licence, commit
dd8b4f38, the sources of ``@foxglove/schemas`` 1.6.6). In JSON encoding
bytes are base64 and times ``{sec, nsec}``.

Times given to the builders are session-clock ns (the log time of the
message), so an image and its annotations share one timestamp and
Foxglove pairs them.
"""

from __future__ import annotations

import base64
import json
from functools import lru_cache
from pathlib import Path
from typing import Any, Iterable, Sequence

_SCHEMA_DIR = Path(__file__).with_name("foxglove_schemas")
# schema name -> file in foxglove_schemas/
SCHEMA_FILES = {
    "foxglove.CompressedImage": "CompressedImage.json",
    "foxglove.ImageAnnotations": "ImageAnnotations.json",
}
POINTS_TYPES = {"unknown": 0, "points": 1, "line_loop": 2, "line_strip": 3, "line_list": 4}

Color = dict[str, float]


@lru_cache(maxsize=None)
def _schema_text(name: str) -> str:
    return (_SCHEMA_DIR / SCHEMA_FILES[name]).read_text(encoding="utf-8")


def schema(name: str) -> dict[str, Any]:
    """The official JSON schema of a Foxglove message (a fresh copy)."""
    return json.loads(_schema_text(name))


def schemas() -> dict[str, dict[str, Any]]:
    return {name: schema(name) for name in SCHEMA_FILES}


def timestamp(t_ns: int) -> dict[str, int]:
    t_ns = max(int(t_ns), 0)  # Foxglove times are unsigned
    return {"sec": t_ns // 1_000_000_000, "nsec": t_ns % 1_000_000_000}


def color(r: float, g: float, b: float, a: float = 1.0) -> Color:
    """RGBA in [0, 1]."""
    return {"r": float(r), "g": float(g), "b": float(b), "a": float(a)}


def point(x: float, y: float) -> dict[str, float]:
    return {"x": float(x), "y": float(y)}


# -- images ---------------------------------------------------------------------


def encode_jpeg(image: Any, quality: int = 90) -> bytes:
    """JPEG bytes of a uint8 grey or BGR image (OpenCV)."""
    import cv2

    ok, buf = cv2.imencode(".jpg", image, [int(cv2.IMWRITE_JPEG_QUALITY), int(quality)])
    if not ok:
        raise ValueError(f"JPEG encoding failed for an image of shape {getattr(image, 'shape', '?')}")
    return buf.tobytes()


def compressed_image(t_ns: int, frame_id: str, data: bytes, fmt: str = "jpeg") -> dict[str, Any]:
    """foxglove.CompressedImage: ``data`` is the compressed file's bytes."""
    return {"timestamp": timestamp(t_ns), "frame_id": str(frame_id), "data": base64.b64encode(data).decode("ascii"), "format": fmt}


def image_bytes(message: dict[str, Any]) -> bytes:
    """The compressed bytes of a logged foxglove.CompressedImage (JSON encoding)."""
    return base64.b64decode(message["data"])


# -- annotations --------------------------------------------------------------------


def circle(t_ns: int, x: float, y: float, diameter: float, outline: Color, thickness: float = 1.0,
           fill: Color | None = None) -> dict[str, Any]:
    """A foxglove.CircleAnnotation; (x, y) in image px, origin at the top-left pixel's corner."""
    return {"timestamp": timestamp(t_ns), "position": point(x, y), "diameter": float(diameter),
            "thickness": float(thickness), "fill_color": fill or color(0, 0, 0, 0), "outline_color": outline}


def points(t_ns: int, pts: Iterable[Sequence[float]], outline: Color, kind: str = "line_loop",
           thickness: float = 1.0, fill: Color | None = None) -> dict[str, Any]:
    """A foxglove.PointsAnnotation (``kind``: points, line_loop, line_strip, line_list)."""
    return {"timestamp": timestamp(t_ns), "type": POINTS_TYPES[kind], "points": [point(x, y) for x, y in pts],
            "outline_color": outline, "outline_colors": [], "fill_color": fill or color(0, 0, 0, 0),
            "thickness": float(thickness)}


def text(t_ns: int, x: float, y: float, label: str, color_: Color, font_size: float = 10.0,
         background: Color | None = None) -> dict[str, Any]:
    """A foxglove.TextAnnotation; (x, y) is the label's bottom-left corner."""
    return {"timestamp": timestamp(t_ns), "position": point(x, y), "text": str(label), "font_size": float(font_size),
            "text_color": color_, "background_color": background or color(0, 0, 0, 0.6)}


def image_annotations(circles: Iterable[dict] = (), points_: Iterable[dict] = (), texts: Iterable[dict] = ()) -> dict[str, Any]:
    """foxglove.ImageAnnotations."""
    return {"circles": list(circles), "points": list(points_), "texts": list(texts)}
