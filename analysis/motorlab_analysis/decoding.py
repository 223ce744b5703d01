"""Read the records of a session log, salvaging a torn one.

A session log is MCAP with JSON-encoded messages (docs/ARCHITECTURE.md).
mcap ships no JSON decoder, so :class:`JsonDecoderFactory` supplies one.
We read with mcap's sequential :class:`~mcap.stream_reader.StreamReader`
rather than the seeking reader: ``make_reader`` refuses a file whose writer
died (no footer), whereas the stream reader yields every complete record
and then raises at the torn end, which we catch and report as ``torn``.
One pass collects messages, metadata and attachments together (a
non-seeking reader allows only one query, which would lose the metadata).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Collection

from mcap.decoder import DecoderFactory
from mcap.records import Attachment, Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from motorlab.logging.reader import check_is_mcap


class JsonDecoderFactory(DecoderFactory):
    """Decodes channels whose message encoding is ``json`` into Python objects."""

    def decoder_for(self, message_encoding: str, schema: Schema | None) -> Callable[[bytes], Any] | None:
        if message_encoding == "json":
            return json.loads
        return None


@dataclass
class DecodedMessage:
    topic: str
    schema_name: str
    log_time_ns: int
    publish_time_ns: int
    sequence: int
    data: Any


@dataclass
class LogRecords:
    """Everything complete that one log file holds."""

    path: Path
    messages: list[DecodedMessage] = field(default_factory=list)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)
    torn: bool = False  # the file ended before its footer (writer died)
    torn_reason: str = ""
    undecodable: int = 0  # messages whose bytes were not valid JSON / had no decoder


def read_log(path: str | Path, factories: tuple[DecoderFactory, ...] = (JsonDecoderFactory(),),
             topics: Collection[str] | None = None) -> LogRecords:
    """Read every complete record of ``path``; a torn end is noted, not fatal.

    With ``topics``, messages on other topics are skipped before decoding
    (metadata and attachments are always read).
    """
    path = Path(path)
    check_is_mcap(path)
    out = LogRecords(path=path)
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    decoders: dict[int, Callable[[bytes], Any] | None] = {}
    with path.open("rb") as fh:
        records = StreamReader(fh).records
        while True:
            try:
                record = next(records)
            except StopIteration:
                break
            except Exception as exc:  # the torn end of a log whose writer died
                out.torn = True
                out.torn_reason = f"{type(exc).__name__}: {exc}"
                break
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message):
                channel = channels.get(record.channel_id)
                if channel is None:
                    out.undecodable += 1
                    continue
                if topics is not None and channel.topic not in topics:
                    continue
                schema = schemas.get(channel.schema_id)
                if record.channel_id not in decoders:
                    decoders[record.channel_id] = _decoder(factories, channel, schema)
                decode = decoders[record.channel_id]
                try:
                    data = decode(record.data) if decode else None
                except ValueError:
                    data = None
                if data is None:
                    out.undecodable += 1
                    continue
                out.messages.append(
                    DecodedMessage(
                        topic=channel.topic,
                        schema_name=schema.name if schema else "",
                        log_time_ns=record.log_time,
                        publish_time_ns=record.publish_time,
                        sequence=record.sequence,
                        data=data,
                    )
                )
            elif isinstance(record, Metadata):
                # A resumed session may write a record name twice; later values win.
                out.metadata.setdefault(record.name, {}).update(record.metadata)
            elif isinstance(record, Attachment):
                out.attachments[record.name] = record.data
    return out


def _decoder(factories, channel: Channel, schema: Schema | None):
    for factory in factories:
        decode = factory.decoder_for(channel.message_encoding, schema)
        if decode is not None:
            return decode
    return None


def parse_metadata_value(key: str, value: str) -> Any:
    """Metadata values are strings in MCAP; JSON objects/lists and times are decoded.

    Only keys that name a time (``*_ns``, ``*_s``) or a seed become numbers, so
    identifiers such as participant "007" or a git revision stay strings.
    """
    text = value.strip()
    if text[:1] in "{[":
        try:
            return json.loads(text)
        except ValueError:
            return value
    if key.endswith(("_ns", "_s")) or "seed" in key:
        for convert in (int, float):
            try:
                return convert(text)
            except ValueError:
                pass
    return value
