"""Reading session logs, torn or whole.

A log whose writer died has no footer and usually a torn last chunk.
``mcap.reader.make_reader`` refuses such a file; ``StreamReader`` yields
every complete record and then raises at the torn end, which we catch.
Everything here therefore works on complete and torn files alike.

A tear is not corruption. A complete chunk whose CRC does not match (or
that does not decompress) is: it is left out whole, and the messages its
message indexes list are counted by topic (``Salvage.dropped``), as are
JSON messages that do not decode (:func:`drop_undecodable`).
"""

from __future__ import annotations

import json
import os
from collections import Counter
from dataclasses import dataclass, field
from typing import Any, Iterator

from mcap.exceptions import InvalidMagic
from mcap.records import Attachment, Channel, Chunk, Footer, Header, Message, MessageIndex, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

from ..errors import BadInput

MCAP_MAGIC = b"\x89MCAP0\r\n"


@dataclass
class Salvage:
    """Every complete record of a (possibly torn) MCAP file, in file order."""

    path: str
    header: Header | None = None
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: list[Message] = field(default_factory=list)
    metadata: list[Metadata] = field(default_factory=list)
    attachments: list[Attachment] = field(default_factory=list)
    complete: bool = False  # True when the footer was reached
    torn_reason: str = ""
    dropped_chunks: int = 0  # complete chunks left out: CRC mismatch or not decompressible
    dropped_by_channel: Counter = field(default_factory=Counter)  # their messages, by channel id
    undecodable: Counter = field(default_factory=Counter)  # topic -> JSON messages left out (drop_undecodable)

    @property
    def dropped(self) -> dict[str, int]:
        """topic -> messages left out with a corrupt chunk (channel id where no channel record survived)."""
        out: Counter = Counter()
        for cid, n in self.dropped_by_channel.items():
            out[self.channels[cid].topic if cid in self.channels else f"channel {cid}"] += n
        return dict(sorted(out.items()))

    def topic(self, msg: Message) -> str:
        return self.channels[msg.channel_id].topic

    def decoded(self, topic: str | None = None) -> Iterator[tuple[str, int, dict[str, Any]]]:
        """(topic, log_time_ns, decoded JSON) for every message, optionally of one topic."""
        for m in self.messages:
            t = self.channels[m.channel_id].topic
            if topic is None or t == topic:
                yield t, m.log_time, json.loads(m.data)

    def metadata_dict(self, name: str) -> dict[str, str] | None:
        for md in self.metadata:
            if md.name == name:
                return dict(md.metadata)
        return None


def check_is_mcap(path: str | os.PathLike) -> None:
    """Raise BadInput unless ``path`` is an existing file that starts with the MCAP magic."""
    if not os.path.exists(path):
        raise BadInput(f"{path}: no such file; give the path of a session log (.mcap) written by `platform run`")
    if not os.path.isfile(path):
        raise BadInput(f"{path}: is a directory, not a session log; give a .mcap file")
    try:
        with open(path, "rb") as fh:
            head = fh.read(len(MCAP_MAGIC))
    except OSError as exc:
        raise BadInput(f"{path}: cannot read it ({exc.strerror or exc}); give a readable session log (.mcap)") from None
    if not head:
        raise BadInput(f"{path}: not an MCAP file: it is empty (0 bytes); its writer died before anything "
                       "reached the disk, so there is nothing to load or salvage")
    if head != MCAP_MAGIC:
        raise BadInput(f"{path}: not an MCAP file (it does not start with the MCAP magic bytes); "
                       "give a session log (.mcap) written by `platform run`")


def salvage(path: str | os.PathLike) -> Salvage:
    """Read every complete record; stop quietly at a torn end. BadInput if not MCAP."""
    path = os.fspath(path)
    check_is_mcap(path)
    out = Salvage(path=path)
    size = os.path.getsize(path)
    with open(path, "rb") as fh:
        # A torn length field can claim gigabytes; nothing real is larger than the file.
        reader = StreamReader(fh, record_size_limit=max(size, 1024), emit_chunks=True)
        after_bad_chunk = False  # message indexes follow their chunk
        try:
            for rec in reader.records:
                if isinstance(rec, MessageIndex):
                    if after_bad_chunk:
                        out.dropped_by_channel[rec.channel_id] += len(rec.records)
                    continue
                after_bad_chunk = False
                if isinstance(rec, Chunk):
                    try:
                        inner = breakup_chunk(rec, validate_crc=True)
                    except Exception:  # a complete chunk that fails its CRC or does not decompress: corrupt
                        out.dropped_chunks += 1
                        after_bad_chunk = True
                        continue
                    for r in inner:
                        _take(out, r)
                else:
                    _take(out, rec)
        except InvalidMagic as exc:
            if out.header is None:
                raise BadInput(f"{path}: not an MCAP file ({exc})") from exc
            out.torn_reason = f"bad trailing magic: {exc}"
        except Exception as exc:  # the torn end: EOF inside a record, bad length, bad chunk
            out.torn_reason = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
    return out


def _take(out: Salvage, rec) -> None:
    if isinstance(rec, Message):
        if rec.channel_id in out.channels:
            out.messages.append(rec)
    elif isinstance(rec, Schema):
        out.schemas[rec.id] = rec
    elif isinstance(rec, Channel):
        out.channels[rec.id] = rec
    elif isinstance(rec, Metadata):
        out.metadata.append(rec)
    elif isinstance(rec, Attachment):
        out.attachments.append(rec)
    elif isinstance(rec, Header):
        out.header = rec
    elif isinstance(rec, Footer):
        out.complete = True


def drop_undecodable(s: Salvage) -> Salvage:
    """Leave out JSON messages that do not decode (counted by topic in ``s.undecodable``); returns s."""
    keep = []
    for m in s.messages:
        ch = s.channels[m.channel_id]
        if ch.message_encoding == "json":
            try:
                json.loads(m.data)
            except ValueError:
                s.undecodable[ch.topic] += 1
                continue
        keep.append(m)
    s.messages = keep
    return s


@dataclass
class RecoverySummary:
    source: str
    output: str
    complete: bool
    torn_reason: str
    messages_per_topic: dict[str, int]
    first_ns: int | None
    last_ns: int | None
    metadata: list[str]
    attachments: list[str]
    schemas: int
    channels: int
    dropped_chunks: int = 0
    dropped_per_topic: dict[str, int] = field(default_factory=dict)  # in corrupt chunks
    undecodable_per_topic: dict[str, int] = field(default_factory=dict)  # JSON that does not decode

    @property
    def messages(self) -> int:
        return sum(self.messages_per_topic.values())

    @property
    def corrupt(self) -> bool:
        """Something complete was left out (a tear alone is not corruption)."""
        return bool(self.dropped_chunks or self.undecodable_per_topic)


def write_salvage(s: Salvage, out_path: str | os.PathLike) -> None:
    """Write the salvaged records as a valid, indexed MCAP file (same schemas, channels, times)."""
    from mcap.writer import CompressionType, Writer

    with open(out_path, "wb") as fh:
        w = Writer(fh, chunk_size=1024 * 1024, compression=CompressionType.ZSTD)
        w.start(profile=s.header.profile if s.header else "", library=(s.header.library if s.header else "") or "motorlab recover")
        schema_ids = {sid: w.register_schema(sc.name, sc.encoding, sc.data) for sid, sc in s.schemas.items()}
        channel_ids = {}
        for cid, ch in s.channels.items():
            channel_ids[cid] = w.register_channel(
                topic=ch.topic, message_encoding=ch.message_encoding, schema_id=schema_ids.get(ch.schema_id, 0), metadata=dict(ch.metadata)
            )
        for md in s.metadata:
            w.add_metadata(md.name, dict(md.metadata))
        for a in s.attachments:
            w.add_attachment(create_time=a.create_time, log_time=a.log_time, name=a.name, media_type=a.media_type, data=a.data)
        for m in s.messages:
            w.add_message(channel_ids[m.channel_id], log_time=m.log_time, data=m.data, publish_time=m.publish_time, sequence=m.sequence)
        w.finish()


def recover(src: str | os.PathLike, dst: str | os.PathLike) -> RecoverySummary:
    """Rewrite ``src`` (possibly torn) into a valid MCAP file ``dst``; say what was saved."""
    src, dst = os.fspath(src), os.fspath(dst)
    if os.path.abspath(src) == os.path.abspath(dst):
        raise BadInput(f"-o {dst}: the output must differ from the input (the input is the only copy of the data)")
    s = drop_undecodable(salvage(src))
    tmp = dst + ".tmp"
    try:
        write_salvage(s, tmp)
        os.replace(tmp, dst)
    except OSError as exc:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise BadInput(f"-o {dst}: cannot write the recovered log ({exc.strerror or exc}); "
                       "give a writable file path in an existing directory") from None
    return summarise(s, dst)


def summarise(s: Salvage, output: str = "") -> RecoverySummary:
    counts = Counter(s.channels[m.channel_id].topic for m in s.messages)
    times = [m.log_time for m in s.messages]
    return RecoverySummary(
        source=s.path,
        output=output,
        complete=s.complete,
        torn_reason=s.torn_reason,
        messages_per_topic=dict(sorted(counts.items())),
        first_ns=min(times) if times else None,
        last_ns=max(times) if times else None,
        metadata=[m.name for m in s.metadata],
        attachments=[a.name for a in s.attachments],
        schemas=len(s.schemas),
        channels=len(s.channels),
        dropped_chunks=s.dropped_chunks,
        dropped_per_topic=s.dropped,
        undecodable_per_topic=dict(sorted(s.undecodable.items())),
    )


def trial_events(s: Salvage) -> list[dict[str, Any]]:
    """Decoded /trial messages in file order."""
    return [msg for _, _, msg in s.decoded("/trial")]


def finished_trials(s: Salvage) -> dict[int, dict[str, Any]]:
    """trial_index -> its end/aborted event, for every trial whose end reached the file.

    A trial counts as finished when its ``end`` or ``aborted`` event was
    flushed; anything the salvage can read was flushed.
    """
    done: dict[int, dict[str, Any]] = {}
    for ev in trial_events(s):
        if ev.get("event") in ("end", "aborted"):
            done[int(ev["trial_index"])] = ev
    return done
