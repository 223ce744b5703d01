"""The protocol schema: pydantic models, strict, unknown keys forbidden.

These models check shape, types and ranges of the core's own fields. Plugin
parameters (``target.params``, ``conditions[].params``, ``sensors[].settings``)
are free-form here and checked against the plugin's declared ``Param``s in
``motorlab.protocol.plugins``; cross-field rules live in
``motorlab.protocol.loader``. docs/protocols.md documents every field.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, StringConstraints, model_validator

# Names end up in trial keys ("P01/main/r1/c-low-delay/t003") and file paths.
NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$"
Name = Annotated[str, StringConstraints(pattern=NAME_PATTERN)]
Seconds = Annotated[float, Field(ge=0, le=3600)]

DEFAULT_OUTPUT = "runs/{study}/{participant}/session-{session}.mcap"
OUTPUT_FIELDS = ("study", "participant", "session")
BREAK_FIELDS = ("next_block", "blocks_done", "blocks_total")
DEFAULT_ACTIVATOR_TIMEOUT_S = 30.0  # a participant who has not shot the activator by then: trial not started


class _Model(BaseModel):
    # strict: "5" is not 5 and 1 is not true; YAML already gives real types.
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True, allow_inf_nan=False)


class Display(_Model):
    fullscreen: bool = False
    projector_size: Annotated[list[Annotated[int, Field(ge=64, le=16384)]], Field(min_length=2, max_length=2)] = [
        1280,
        720,
    ]
    fps: int = Field(60, ge=1, le=480)
    display_index: int = Field(0, ge=0, le=16)


class SceneLog(_Model):
    """What the log keeps of the projected scene for Foxglove (motorlab.scheduler.scene)."""

    image_hz: float = Field(5.0, ge=0, le=60)  # 0: no images, annotations only
    image_width: int = Field(640, ge=16, le=16384)
    jpeg_quality: int = Field(75, ge=10, le=100)


class Lsl(_Model):
    """Lab Streaming Layer: the marker outlet of the platform's events (docs/spec/lsl.md)."""

    markers: bool = False
    wait_for_recorder_s: float = Field(0.0, ge=0, le=600)  # before the session starts, wait this long for a recorder


class TargetSpec(_Model):
    plugin: Name
    params: dict[str, Any] = Field(default_factory=dict)


class SensorSpec(_Model):
    plugin: Name
    settings: dict[str, Any] = Field(default_factory=dict)
    # Relative to the protocol file; the runner loads it into SensorContext.calibration.
    calibration: str | None = None


class Participants(_Model):
    ids: Annotated[list[Name], Field(min_length=1, max_length=10000)] | None = None
    count: int | None = Field(None, ge=1, le=10000)
    prefix: Annotated[str, StringConstraints(pattern=r"^[A-Za-z0-9_.-]{0,16}$")] = "P"
    digits: int = Field(2, ge=1, le=6)

    @model_validator(mode="after")
    def _one_way(self) -> "Participants":
        if (self.ids is None) == (self.count is None):
            raise ValueError("give either 'ids: [P01, P02, ...]' or 'count: N' (with optional prefix/digits), not both or neither")
        if self.ids is not None and len(set(self.ids)) != len(self.ids):
            dup = sorted({i for i in self.ids if self.ids.count(i) > 1})
            raise ValueError(f"participant ids must be unique; repeated: {', '.join(dup)}")
        return self


class Counterbalance(_Model):
    method: Literal["fixed", "latin_square", "random"] = "fixed"
    # Blocks whose order is counterbalanced; default: every non-practice block.
    blocks: list[Name] | None = None


class TrialSettings(_Model):
    activator_delay_s: float = Field(0.5, ge=0, le=60)
    # No activator hit within this long: the trial is recorded as not started and the session goes on.
    activator_timeout_s: float = Field(DEFAULT_ACTIVATOR_TIMEOUT_S, gt=0, le=3600)
    activator_repeats: int = Field(0, ge=0, le=10)  # extra attempts of a trial that was not started
    timeout_s: float = Field(10.0, gt=0, le=600)
    iti_s: float = Field(1.0, ge=0, le=600)
    end_condition: Literal["all_down", "timeout"] = "all_down"


class TrialOverrides(_Model):
    activator_delay_s: float | None = Field(None, ge=0, le=60)
    activator_timeout_s: float | None = Field(None, gt=0, le=3600)
    activator_repeats: int | None = Field(None, ge=0, le=10)
    timeout_s: float | None = Field(None, gt=0, le=600)
    iti_s: float | None = Field(None, ge=0, le=600)
    end_condition: Literal["all_down", "timeout"] | None = None


class ScreenSpec(_Model):
    text: Annotated[str, StringConstraints(min_length=1, max_length=5000)]
    duration_s: float | None = Field(None, gt=0, le=3600)
    wait_for_hit: bool = False

    @model_validator(mode="after")
    def _how_it_ends(self) -> "ScreenSpec":
        if (self.duration_s is None) == (not self.wait_for_hit):
            raise ValueError("a screen ends either after 'duration_s: S' or on 'wait_for_hit: true'; give exactly one")
        return self


class Screens(_Model):
    welcome: ScreenSpec | None = None
    between_blocks: ScreenSpec | None = None
    end: ScreenSpec | None = None


class Condition(_Model):
    name: Name
    params: dict[str, Any] = Field(default_factory=dict)
    activator_delay_s: float | None = Field(None, ge=0, le=60)
    weight: int = Field(1, ge=1, le=1000)


class Block(_Model):
    name: Name
    practice: bool = False
    repetitions: int = Field(1, ge=1, le=1000)
    order: Literal["fixed", "random"] = "fixed"
    conditions: Annotated[list[Condition], Field(min_length=1, max_length=1000)] = Field(
        default_factory=lambda: [Condition(name="default")]
    )
    trial: TrialOverrides = Field(default_factory=TrialOverrides)
    instructions: ScreenSpec | None = None


class Protocol(_Model):
    study: Name
    description: str = ""
    seed: int = Field(ge=0, le=2**53 - 1)  # written to logs: exact in JavaScript readers
    output: Annotated[str, StringConstraints(min_length=1, max_length=500)] = DEFAULT_OUTPUT
    display: Display = Field(default_factory=Display)
    scene: SceneLog = Field(default_factory=SceneLog)
    lsl: Lsl = Field(default_factory=Lsl)
    target: TargetSpec
    sensors: Annotated[list[SensorSpec], Field(min_length=1, max_length=16)]
    participants: Participants
    counterbalance: Counterbalance = Field(default_factory=Counterbalance)
    trial: TrialSettings = Field(default_factory=TrialSettings)
    screens: Screens = Field(default_factory=Screens)
    blocks: Annotated[list[Block], Field(min_length=1, max_length=1000)]

    # Filled by load_protocol: where it came from and what the plugins declared.
    _source_path: Path | None = PrivateAttr(default=None)
    _source_text: str | None = PrivateAttr(default=None)
    _declared: dict[str, Any] = PrivateAttr(default_factory=dict)

    @property
    def source_path(self) -> Path | None:
        """Absolute path of the YAML file (None when built in code)."""
        return self._source_path

    @property
    def source_text(self) -> str | None:
        """The raw YAML, for the session log's attachment."""
        return self._source_text

    @property
    def base_dir(self) -> Path:
        """Directory that relative file references (calibration) are resolved against."""
        return self._source_path.parent if self._source_path else Path.cwd()

    def calibration_path(self, sensor_index: int) -> Path | None:
        ref = self.sensors[sensor_index].calibration
        return None if ref is None else (self.base_dir / ref).resolve()

    def block(self, name: str) -> Block:
        for b in self.blocks:
            if b.name == name:
                return b
        raise KeyError(name)

    def resolved(self) -> dict[str, Any]:
        """JSON-ready form of the protocol, for the session log's metadata."""
        return self.model_dump(mode="json")
