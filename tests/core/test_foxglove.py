"""Foxglove-typed messages: built to the official schemas, logged under them, and the images decode."""

from __future__ import annotations

import json

import cv2
import jsonschema
import numpy as np
import pytest
from mcap.reader import make_reader

from motorlab.logging import SCHEMAS, SessionLog, schema_name_for
from motorlab.logging import foxglove as fg


def _validator(name):
    schema = fg.schema(name)
    jsonschema.Draft7Validator.check_schema(schema)  # Foxglove's schemas declare no $schema: draft-07
    return jsonschema.Draft7Validator(schema)


def test_vendored_schemas_are_the_official_ones_by_name_and_fields():
    img = fg.schema("foxglove.CompressedImage")
    assert img["title"] == "foxglove.CompressedImage"
    assert set(img["properties"]) == {"timestamp", "frame_id", "data", "format"}
    assert img["properties"]["data"]["contentEncoding"] == "base64"
    ann = fg.schema("foxglove.ImageAnnotations")
    assert set(ann["properties"]) == {"circles", "points", "texts"}
    assert SCHEMAS["foxglove.CompressedImage"] == img and SCHEMAS["foxglove.ImageAnnotations"] == ann


def test_builders_validate_and_a_wrong_type_does_not():
    rng = np.random.default_rng(0)
    frame = np.clip(40 + rng.normal(0, 2, (48, 64)), 0, 255).astype(np.uint8)  # a dark NIR background
    frame[20:23, 30:33] = 250
    img = fg.compressed_image(1_500_000_123, "camera/rig", fg.encode_jpeg(frame))
    v = _validator("foxglove.CompressedImage")
    v.validate(img)
    assert img["timestamp"] == {"sec": 1, "nsec": 500_000_123}
    decoded = cv2.imdecode(np.frombuffer(fg.image_bytes(img), np.uint8), cv2.IMREAD_GRAYSCALE)
    assert decoded.shape == frame.shape and np.abs(decoded.astype(int) - frame).mean() < 3
    assert np.unravel_index(np.argmax(decoded), decoded.shape)[0] in (20, 21, 22)
    with pytest.raises(jsonschema.ValidationError):
        v.validate({**img, "data": 5})
    red = fg.color(1, 0, 0)
    ann = fg.image_annotations(
        circles=[fg.circle(7, 31.5, 21.5, 8.0, red, thickness=2)],
        points_=[fg.points(7, [(0, 0), (10, 0), (10, 10)], red, kind="line_strip")],
        texts=[fg.text(7, 2, 12, "hit 0 onset", red)],
    )
    va = _validator("foxglove.ImageAnnotations")
    va.validate(ann)
    bad = json.loads(json.dumps(ann))
    bad["points"][0]["type"] = 9  # not one of Foxglove's PointsAnnotationType values
    with pytest.raises(jsonschema.ValidationError):
        va.validate(bad)


def test_sensor_kinds_that_are_foxglove_messages_get_foxglove_schemas(tmp_path):
    assert schema_name_for("/sensor/rig/camera_image") == "foxglove.CompressedImage"
    assert schema_name_for("/sensor/rig/camera_annotations") == "foxglove.ImageAnnotations"
    assert schema_name_for("/sensor/rig/hit") == "motorlab.SensorEvent"
    frame = np.full((32, 32), 40, np.uint8)
    msg = fg.compressed_image(10, "camera/rig", fg.encode_jpeg(frame))
    path = tmp_path / "f.mcap"
    with SessionLog(path) as log:
        log.write("/sensor/rig/camera_image", msg, 10)
    with open(path, "rb") as fh:
        (sc, ch, m), = list(make_reader(fh).iter_messages())
    assert sc.name == "foxglove.CompressedImage" and json.loads(sc.data) == fg.schema(sc.name)
    got = json.loads(m.data)
    _validator(sc.name).validate(got)
    assert cv2.imdecode(np.frombuffer(fg.image_bytes(got), np.uint8), cv2.IMREAD_GRAYSCALE).shape == (32, 32)
