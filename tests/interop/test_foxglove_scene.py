"""The session as Foxglove sees it: official schemas, the scene images, the shipped layout."""

from __future__ import annotations

import base64
import json
import re
from pathlib import Path

import cv2
import jsonschema
import numpy as np
import pytest

from motorlab.logging import foxglove as fg
from motorlab.logging.schemas import SCHEMAS

REPO = Path(__file__).resolve().parents[2]
OFFICIAL = REPO / "tests" / "data" / "foxglove_schemas"
assert OFFICIAL.is_dir(), f"{OFFICIAL} is missing: the official schemas ship in tests/data"


def _official(name: str) -> jsonschema.Draft7Validator:
    schema = json.loads((OFFICIAL / f"{name.split('.', 1)[1]}.json").read_text())
    assert schema["title"] == name
    return jsonschema.Draft7Validator(schema)  # they declare no $schema: draft-07


def test_every_foxglove_typed_message_is_valid_against_the_official_schema(interop_messages):
    typed = {}
    for topic, messages in interop_messages.items():
        names = {schema for _, schema, _ in messages}
        assert len(names) == 1
        (name,) = names
        if name.startswith("foxglove."):
            typed[topic] = name
    want = {"/log": "foxglove.Log", "/scene/image": "foxglove.CompressedImage", "/scene/annotations": "foxglove.ImageAnnotations"}
    assert typed.items() >= want.items()  # and any a sensor logs (camera audit images), all checked below
    for topic, name in typed.items():
        official, ours = _official(name), jsonschema.Draft7Validator(SCHEMAS[name])
        for _, _, msg in interop_messages[topic]:
            errors = [e.message for e in official.iter_errors(msg)] + [e.message for e in ours.iter_errors(msg)]
            assert not errors, (topic, errors[:3])


def test_the_log_registers_the_official_schemas_unchanged():
    for name in ("foxglove.CompressedImage", "foxglove.ImageAnnotations"):
        assert SCHEMAS[name] == json.loads((OFFICIAL / f"{name.split('.', 1)[1]}.json").read_text())


def test_the_official_schema_rejects_what_foxglove_would_not_draw():
    """The check above can fail: a float time or a string enum is refused."""
    bad_time = fg.compressed_image(5, "projector", b"x")
    bad_time["timestamp"]["nsec"] = 1.5
    assert list(_official("foxglove.CompressedImage").iter_errors(bad_time))
    bad_kind = fg.image_annotations(points_=[fg.points(0, [(0, 0)], fg.color(1, 0, 0), "line_list")])
    bad_kind["points"][0]["type"] = "LINE_LIST"
    assert list(_official("foxglove.ImageAnnotations").iter_errors(bad_kind))


def _decode(msg) -> np.ndarray:
    assert msg["format"] == "jpeg" and msg["frame_id"] == "projector"
    img = cv2.imdecode(np.frombuffer(base64.b64decode(msg["data"]), np.uint8), cv2.IMREAD_COLOR)
    assert img is not None
    return img[:, :, ::-1]  # RGB


def test_scene_images_decode_and_show_the_logged_target_state(interop_messages):
    images = interop_messages["/scene/image"]
    shapes = {t: m for t, _, m in interop_messages["/target/shapes"]}  # log time = the frame's deadline, as the image's
    frames = [(t, m) for t, _, m in images if t in shapes and shapes[t]["t"] > 0.2]
    assert len(frames) >= 5
    checked = 0
    for t, msg in frames[:: max(1, len(frames) // 6)]:
        img = _decode(msg)
        assert img.shape == (360, 640, 3)  # 1280x720 projector at image_width 640
        assert msg["timestamp"] == fg.timestamp(t)
        for s in shapes[t]["shapes"]:
            if s["id"] == "activator" or not s["active"]:
                continue  # the activator is gone in motion; a hit plate may already have left the star
            x, y, r = round(s["x"] / 2), round(s["y"] / 2), s["radius"] / 2
            centre = img[y - 2:y + 3, x - 2:x + 3].reshape(-1, 3).astype(float).mean(axis=0)
            # white plates, plate 4 orange, on black: the image has the plate where the logged state puts it
            want = np.array([255, 122, 0]) if s["id"] == "plate4" else np.array([255, 255, 255])
            assert np.linalg.norm(centre - want) < 60, (t, s["id"], centre)
            outside = img[max(0, y - round(2.5 * r)), x].astype(float)  # well outside the plate, above it
            assert np.linalg.norm(outside - want) > np.linalg.norm(centre - want)
            checked += 1
    assert checked >= 10


def test_annotations_are_the_logged_shapes_in_image_pixels(interop_messages):
    shapes = {t: m for t, _, m in interop_messages["/target/shapes"]}
    pairs = [(shapes[t], m) for t, _, m in interop_messages["/scene/annotations"] if t in shapes]
    assert len(pairs) > 100
    for logged, ann in pairs[::25]:
        want = sorted((round(s["x"] / 2, 2), round(s["y"] / 2, 2), round(s["radius"], 2))
                      for s in logged["shapes"] if s["id"] != "activator" or s["active"])
        got = sorted((c["position"]["x"], c["position"]["y"], round(c["diameter"], 2)) for c in ann["circles"])
        np.testing.assert_allclose(got, want, atol=0.011)  # diameter at half scale is the radius


def test_hits_are_marked_on_the_scene(interop_messages):
    hits = [(t, m) for t, _, m in interop_messages["/hits"] if m["phase"] == "motion"]  # t: when it was resolved
    marks = [(t, m) for t, _, m in interop_messages["/scene/annotations"] if m["points"]]
    assert hits and marks
    logged, hit = hits[0]
    after = next(m for t, m in marks if t > logged)  # the next frame drawn
    xs = [p["x"] for mark in after["points"] for p in mark["points"]]
    ys = [p["y"] for mark in after["points"] for p in mark["points"]]
    assert min(xs) <= hit["x"] / 2 <= max(xs) and min(ys) <= hit["y"] / 2 <= max(ys)


def _layout_topics(layout: dict) -> set[str]:
    topics = set()

    def walk(node):
        if isinstance(node, dict):
            for key, value in node.items():
                if key in ("imageTopic", "topicPath", "topicToRender") and isinstance(value, str):
                    topics.add(value)
                elif key == "annotations" and isinstance(value, dict):
                    topics.update(value)
                elif key == "value" and isinstance(value, str) and value.startswith("/"):
                    topics.add(re.split(r"[.\[{]", value, maxsplit=1)[0])  # message path: topic, then fields
                walk(value)
        elif isinstance(node, list):
            for v in node:
                walk(v)

    walk(layout)
    return topics


def test_the_layout_references_only_topics_that_exist(interop_messages):
    layout = json.loads((REPO / "docs" / "foxglove" / "layout.json").read_text())
    topics = _layout_topics(layout["configById"])
    assert {"/scene/image", "/scene/annotations", "/target/state", "/hits", "/log"} <= topics
    assert topics <= set(interop_messages)
    # every panel placed in the layout tree is configured, and the other way round
    placed = set(re.findall(r'"([A-Za-z]+![A-Za-z0-9_-]+)"', json.dumps(layout["layout"])))
    assert placed == set(layout["configById"])
    # the plotted fields exist in the messages
    state = interop_messages["/target/state"][0][2]
    for path in ("/target/state.state.theta1", "/target/state.state.theta2"):
        assert path in json.dumps(layout)
        node = state
        for part in path.split(".")[1:]:
            node = node[part]
        assert isinstance(node, float)


@pytest.mark.parametrize("t_ns", [0, 1, 999_999_999, 1_000_000_000, 12_345_678_901])
def test_timestamp(t_ns):
    ts = fg.timestamp(t_ns)
    assert ts["sec"] * 1_000_000_000 + ts["nsec"] == t_ns and 0 <= ts["nsec"] < 1_000_000_000
