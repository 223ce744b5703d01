"""JSON Schemas of every channel in a session log (MCAP, JSON encoding).

These names and fields are a contract with the analysis layer and with
Foxglove: add optional fields if needed, never rename or remove one.
The table in docs/ARCHITECTURE.md mirrors this module.

Times: ``log_time`` of every MCAP message is session-clock ns; ``t`` /
``t_trial`` fields are trial seconds (0 at the start of motion).
"""

from __future__ import annotations

from typing import Any

from . import foxglove

_INT = {"type": "integer"}
_NUM = {"type": "number"}
_STR = {"type": "string"}
_BOOL = {"type": "boolean"}
_OBJ = {"type": "object"}
_OPT_INT = {"type": ["integer", "null"]}
_OPT_NUM = {"type": ["number", "null"]}
_OPT_STR = {"type": ["string", "null"]}


def _schema(title: str, description: str, properties: dict[str, Any], required: list[str]) -> dict[str, Any]:
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "description": description,
        "type": "object",
        "properties": properties,
        "required": required,
    }


SESSION_EVENTS = ("start", "resume", "end")
TRIAL_EVENTS = ("prepare", "activator_shown", "activator_hit", "motion_start", "end", "aborted", "not_started")

SESSION = _schema(
    "motorlab.Session",
    "Start, resume or end of a participant session (one log part).",
    {
        "event": {"enum": list(SESSION_EVENTS)},
        "study": _STR,
        "participant": _STR,
        "part": {**_INT, "description": "1 for the first log file of the session, 2.. after each --resume"},
        "planned_trials": _INT,
        "finished_trials": {"type": "array", "items": _INT, "description": "trial indices already finished (on resume: in earlier parts)"},
        "reason": {**_STR, "description": "on end: completed, interrupted or error text"},
    },
    ["event", "participant", "part"],
)

TRIAL_EVENT = _schema(
    "motorlab.TrialEvent",
    "A trial's life cycle: prepare, activator_shown, activator_hit, motion_start, then end or aborted; "
    "not_started when no activator hit came within activator_timeout_s (not finished: a repeat or --resume runs it again).",
    {
        "trial_index": _INT,
        "trial_key": _STR,
        "event": {"enum": list(TRIAL_EVENTS)},
        "participant": _STR,
        "block": _STR,
        "block_index": _INT,
        "condition": _STR,
        "practice": _BOOL,
        "repetition": _INT,
        "seed": _INT,
        "t_ns": {**_INT, "description": "session ns of the event (for activator_hit: the hit's own time)"},
        "params": {**_OBJ, "description": "on prepare: target plugin name, resolved target parameters, trial timing"},
        "outcome": {**_OBJ, "description": "on end: end_reason (all_down|timeout), duration_s, hits, misses, elements_down, first_hit_s"},
        "reason": {**_STR, "description": "on aborted and not_started: why"},
    },
    ["trial_index", "trial_key", "event", "participant", "t_ns"],
)

TARGET_STATE = _schema(
    "motorlab.TargetState",
    "The target's state() snapshot at every simulation step.",
    {"trial_index": _INT, "t": {**_NUM, "description": "trial time, s"}, "state": _OBJ},
    ["trial_index", "t", "state"],
)

SHAPE = {
    "type": "object",
    "properties": {"id": _STR, "x": _NUM, "y": _NUM, "radius": _NUM, "active": _BOOL},
    "required": ["id", "x", "y", "radius", "active"],
}

TARGET_SHAPES = _schema(
    "motorlab.TargetShapes",
    "Hittable elements (projector px) as drawn at every frame.",
    {"trial_index": _INT, "t": _NUM, "shapes": {"type": "array", "items": SHAPE}},
    ["trial_index", "t", "shapes"],
)

HIT = _schema(
    "motorlab.Hit",
    "A sensor hit resolved against the target as it was at the hit's own time.",
    {
        "trial_index": _INT,
        "phase": {"enum": ["activator", "delay", "motion"]},
        "t_ns": {**_INT, "description": "session ns of the hit (latency-compensated by the sensor)"},
        "t_trial": {**_NUM, "description": "trial s the hit was tested against"},
        "x": _NUM,
        "y": _NUM,
        "target_id": {**_OPT_STR, "description": "element hit, null for a miss"},
        "miss_distance_px": _NUM,
        "nearest_id": _OPT_STR,
        "sensor": _STR,
        "latency_s": {**_OPT_NUM, "description": "arrival minus occurrence"},
        "first_frame_s": {**_OPT_NUM, "description": "motion: trial s of the first display frame the hit could still change "
                          "(the first not yet shown when it arrived, or the newest one shown)"},
        "late_by_s": {**_OPT_NUM, "description": "motion: how much later than its own rule the target reacted (Death Star: "
                      "departure - (t_trial + shot_to_departure_s), 0 when that time was still to come); null: no reaction"},
        "departure_s": {**_OPT_NUM, "description": "Death Star: trial s the plate hit leaves the star"},
    },
    ["trial_index", "t_ns", "t_trial", "x", "y", "target_id", "miss_distance_px", "nearest_id", "sensor", "latency_s"],
)

SENSOR_EVENT = _schema(
    "motorlab.SensorEvent",
    "A raw event from a sensor plugin, with every clock it has.",
    {
        "sensor": _STR,
        "kind": _STR,
        "trial_index": _OPT_INT,
        "t_ns": _INT,
        "t_device_ns": _OPT_INT,
        "t_arrival_ns": _OPT_INT,
        "data": _OBJ,
    },
    ["sensor", "kind", "t_ns", "t_device_ns", "t_arrival_ns", "data"],
)

FRAME_TIMING = _schema(
    "motorlab.FrameTiming",
    "One displayed frame: flip time, interval since the previous flip, dropped (> 1.2 x period).",
    {
        "frame": _INT,
        "t_flip_ns": _INT,
        "t_deadline_ns": _INT,
        "interval_ns": _OPT_INT,
        "dropped": _BOOL,
        "trial_index": _OPT_INT,
        "prepare_ns": {**_OPT_INT, "description": "time spent simulating and drawing the frame (tells slow work from a late OS wake-up)"},
    },
    ["frame", "t_flip_ns", "interval_ns", "dropped"],
)

# Foxglove's own schema (exact field names) so the file opens in Foxglove.
LOG_LEVELS = {"unknown": 0, "debug": 1, "info": 2, "warning": 3, "error": 4, "fatal": 5}
FOXGLOVE_LOG = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "foxglove.Log",
    "description": "A log message",
    "type": "object",
    "properties": {
        "timestamp": {
            "type": "object",
            "title": "time",
            "properties": {"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}},
        },
        "level": {"title": "foxglove.LogLevel", "type": "integer", "oneOf": [{"title": k.upper(), "const": v} for k, v in LOG_LEVELS.items()]},
        "message": _STR,
        "name": _STR,
        "file": _STR,
        "line": {"type": "integer", "minimum": 0},
    },
    "required": ["timestamp", "level", "message", "name", "file", "line"],
}

LSL_SAMPLE = _schema(
    "motorlab.LslSample",
    "One sample of a recorded Lab Streaming Layer stream (docs/spec/lsl.md).",
    {
        "lsl_timestamp": {**_NUM, "description": "the sample's LSL time stamp as received (sender's clock), s"},
        "t_ns": {**_INT, "description": "the same instant on the session clock, through LSL's time_correction"},
        "values": {"type": "array", "items": {"type": ["number", "string"]}, "description": "the sample"},
        "time_correction_s": {**_NUM, "description": "the correction applied (sender clock -> this host's LSL clock)"},
        "t_arrival_ns": {**_INT, "description": "session ns when the sample was pulled"},
        "trial_index": _OPT_INT,
    },
    ["lsl_timestamp", "t_ns", "values"],
)

# schema name -> schema
SCHEMAS: dict[str, dict[str, Any]] = {
    s["title"]: s for s in (SESSION, TRIAL_EVENT, TARGET_STATE, TARGET_SHAPES, HIT, SENSOR_EVENT, FRAME_TIMING, FOXGLOVE_LOG, LSL_SAMPLE)
}
SCHEMAS.update(foxglove.schemas())  # the official text, unchanged (motorlab.logging.foxglove)

# Sensor event kinds whose data *is* a Foxglove message: logged as it is on
# /sensor/<name>/<kind> under the Foxglove schema, so Foxglove draws it.
FOXGLOVE_SENSOR_KINDS: dict[str, str] = {
    "camera_image": "foxglove.CompressedImage",
    "camera_annotations": "foxglove.ImageAnnotations",
}

# fixed topic -> schema name; sensor topics are /sensor/<name>/<kind>
TOPICS: dict[str, str] = {
    "/session": "motorlab.Session",
    "/trial": "motorlab.TrialEvent",
    "/target/state": "motorlab.TargetState",
    "/target/shapes": "motorlab.TargetShapes",
    "/hits": "motorlab.Hit",
    "/render/frames": "motorlab.FrameTiming",
    "/log": "foxglove.Log",
}
SENSOR_TOPIC_PREFIX = "/sensor/"
LSL_TOPIC_PREFIX = "/lsl/"  # /lsl/<stream name>[/<source id>]
# The projected scene as Foxglove draws it (motorlab.scheduler.scene): the image and what is drawn over it.
SCENE_TOPICS = {"/scene/image": "foxglove.CompressedImage", "/scene/annotations": "foxglove.ImageAnnotations"}


def sensor_topic(sensor: str, kind: str) -> str:
    return f"{SENSOR_TOPIC_PREFIX}{sensor}/{kind}"


def schema_name_for(topic: str) -> str:
    """The schema name of a topic; raises KeyError for a topic the log does not define."""
    if topic in TOPICS:
        return TOPICS[topic]
    if topic.startswith(SENSOR_TOPIC_PREFIX) and topic.count("/") == 3:
        return FOXGLOVE_SENSOR_KINDS.get(topic.rsplit("/", 1)[1], "motorlab.SensorEvent")
    if topic.startswith(LSL_TOPIC_PREFIX) and topic.count("/") in (2, 3) and not topic.endswith("/"):
        return "motorlab.LslSample"
    if topic in SCENE_TOPICS:
        return SCENE_TOPICS[topic]
    raise KeyError(f"unknown log topic {topic!r}; valid: {', '.join(TOPICS)}, {', '.join(SCENE_TOPICS)}, "
                   "/sensor/<name>/<kind> or /lsl/<stream>[/<source id>]")


def lsl_topic(stream_name: str, source_id: str | None = None) -> str:
    """Topic of a recorded LSL stream; with ``source_id`` when two streams share the name."""
    clean = lambda s: "".join(c if c.isalnum() or c in "-_." else "_" for c in s) or "_"  # noqa: E731
    return LSL_TOPIC_PREFIX + clean(stream_name) + (f"/{clean(source_id)}" if source_id else "")


# Metadata record names and attachment name (see docs/ARCHITECTURE.md).
METADATA_SESSION = "session"
METADATA_PROTOCOL = "protocol"
ATTACHMENT_PROTOCOL_YAML = "protocol.yaml"
