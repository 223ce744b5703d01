"""Crash-safe MCAP session log writer.

Crash safety comes from small chunks plus frequent flushes: mcap's default
1 MiB chunk with no flush lost a whole file to kill -9 on these machines.
Here a chunk is closed and the OS buffer flushed at least every
``flush_interval_s`` and on ``checkpoint()`` (called at every trial end, with
fsync), so a kill -9 loses at most ~``flush_interval_s`` and never a
finished trial.

Two modes with one interface: ``threaded=False`` (the default, used by the
runtime) serialises and writes in the caller's thread; ``threaded=True``
hands messages to a writer thread. Measured (benchmarks/bench_logging.py,
bench_frame_loop.py --load [--threaded-log]): both cost ~0.7 % of a core at
pilot load, but the writer thread competes for the GIL with the real-time
frame loop and dropped more frames, so the main loop writes. fsync (trial
ends) runs in a small helper thread since it blocks for milliseconds.
"""

from __future__ import annotations

import json
import math
import os
import queue
import threading
import time
from typing import Any

from mcap.writer import CompressionType, Writer

from .schemas import SCHEMAS, schema_name_for

DEFAULT_CHUNK_BYTES = 128 * 1024
DEFAULT_FLUSH_INTERVAL_S = 0.5


def _finite(obj: Any) -> Any:
    """Replace NaN/inf by None: JSON has no NaN and Foxglove rejects it."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    return obj


def encode(msg: dict[str, Any]) -> bytes:
    try:
        return json.dumps(msg, separators=(",", ":"), allow_nan=False).encode()
    except ValueError:
        return json.dumps(_finite(msg), separators=(",", ":"), allow_nan=False).encode()


class _McapSink:
    """The mcap Writer plus lazily registered channels. Not thread-safe by itself."""

    def __init__(self, path: str, chunk_bytes: int, compression: CompressionType):
        self.path = path
        self._fh = open(path, "wb")
        self._w = Writer(self._fh, chunk_size=chunk_bytes, compression=compression)
        self._w.start(profile="", library="motorlab")
        self._schema_ids: dict[str, int] = {}
        self._channel_ids: dict[str, int] = {}
        self._closed = False
        # fsync takes milliseconds (a dropped frame if done in the frame loop); the data is
        # already in the OS after flush(), which is all kill -9 needs, so fsync runs beside it.
        self._fsync_due = threading.Event()
        self._fsync_stop = False
        self._fsync_thread = threading.Thread(target=self._fsync_loop, name="motorlab-log-fsync", daemon=True)
        self._fsync_thread.start()

    def _fsync_loop(self) -> None:
        while True:
            self._fsync_due.wait()
            self._fsync_due.clear()
            if self._fsync_stop:
                return
            try:
                os.fsync(self._fh.fileno())
            except (OSError, ValueError):
                return

    def channel(self, topic: str) -> int:
        cid = self._channel_ids.get(topic)
        if cid is None:
            name = schema_name_for(topic)
            sid = self._schema_ids.get(name)
            if sid is None:
                sid = self._w.register_schema(name=name, encoding="jsonschema", data=json.dumps(SCHEMAS[name]).encode())
                self._schema_ids[name] = sid
            cid = self._w.register_channel(topic=topic, message_encoding="json", schema_id=sid)
            self._channel_ids[topic] = cid
        return cid

    def message(self, topic: str, log_time_ns: int, data: bytes, seq: int) -> None:
        self._w.add_message(self.channel(topic), log_time=log_time_ns, data=data, publish_time=log_time_ns, sequence=seq)

    def metadata(self, name: str, data: dict[str, str]) -> None:
        self._w.add_metadata(name, data)
        self._fh.flush()

    def attachment(self, name: str, media_type: str, data: bytes, log_time_ns: int, create_time_ns: int) -> None:
        self._w.add_attachment(create_time=create_time_ns, log_time=log_time_ns, name=name, media_type=media_type, data=data)
        self._fh.flush()

    def flush(self, fsync: bool = False) -> None:
        self._w.flush()
        if fsync:
            self._fsync_due.set()

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._fsync_stop = True
            self._fsync_due.set()
            self._fsync_thread.join()
            self._w.finish()
            self._fh.flush()
            os.fsync(self._fh.fileno())
            self._fh.close()


class SessionLog:
    """One MCAP file of a participant session.

    ``write(topic, msg, log_time_ns)`` logs a JSON message; topics and schemas
    are those of ``motorlab.logging.schemas``. Call ``tick()`` from the main
    loop (it flushes when the flush interval has passed) and ``checkpoint()``
    at trial ends. ``close()`` writes the footer and index.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        chunk_bytes: int = DEFAULT_CHUNK_BYTES,
        flush_interval_s: float = DEFAULT_FLUSH_INTERVAL_S,
        threaded: bool = False,
        compression: str = "zstd",
    ):
        comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}[compression]
        self.path = os.fspath(path)
        self._sink = _McapSink(self.path, chunk_bytes, comp)
        self._flush_interval_ns = int(flush_interval_s * 1e9)
        self._last_flush = time.perf_counter_ns()
        self._seq = 0
        self.message_count = 0
        self._threaded = threaded
        self._taps: tuple = ()
        self._lock = threading.Lock()  # guards the sink in unthreaded mode against sensor-thread writes
        self._queue: queue.SimpleQueue | None = None
        self._thread: threading.Thread | None = None
        self._error: BaseException | None = None
        if threaded:
            self._queue = queue.SimpleQueue()
            self._thread = threading.Thread(target=self._run, name="motorlab-log-writer", daemon=True)
            self._thread.start()

    # -- writing -------------------------------------------------------------
    def add_tap(self, tap: Any) -> None:
        """Also hand every message to ``tap(topic, msg, log_time_ns)``, in the writing thread.

        For live consumers of what is logged (the LSL marker outlet, the scene's hit marks),
        so they see exactly the logged events without each caller telling them. A tap must be
        quick and must not raise; it must not modify ``msg``.
        """
        self._taps = (*self._taps, tap)

    def remove_tap(self, tap: Any) -> None:
        self._taps = tuple(t for t in self._taps if t is not tap)

    def write(self, topic: str, msg: dict[str, Any], log_time_ns: int) -> None:
        self.message_count += 1
        for tap in self._taps:
            tap(topic, msg, log_time_ns)
        if self._queue is not None:
            self._raise_pending()
            self._queue.put(("m", topic, msg, int(log_time_ns)))
            return
        data = encode(msg)
        with self._lock:
            self._seq += 1
            self._sink.message(topic, int(log_time_ns), data, self._seq)

    def metadata(self, name: str, data: dict[str, Any]) -> None:
        """A metadata record; non-string values are stored as JSON text (MCAP metadata is str -> str)."""
        as_text = {k: (v if isinstance(v, str) else json.dumps(_finite(v))) for k, v in data.items()}
        self._call("metadata", name, as_text)

    def attach(self, name: str, media_type: str, data: bytes, log_time_ns: int = 0) -> None:
        self._call("attachment", name, media_type, bytes(data), int(log_time_ns), time.time_ns())

    def log_line(self, level: str, message: str, log_time_ns: int, wall_time_ns: int, name: str = "motorlab", file: str = "", line: int = 0) -> None:
        """A human-readable line on /log (foxglove.Log; timestamp is wall-clock time)."""
        from .schemas import LOG_LEVELS

        self.write(
            "/log",
            {
                "timestamp": {"sec": wall_time_ns // 1_000_000_000, "nsec": wall_time_ns % 1_000_000_000},
                "level": LOG_LEVELS.get(level, 0),
                "message": message,
                "name": name,
                "file": file,
                "line": int(line),
            },
            log_time_ns,
        )

    # -- durability ----------------------------------------------------------
    def tick(self) -> None:
        """Flush if the flush interval has passed (cheap to call every frame)."""
        if self._queue is not None:
            return  # the writer thread keeps its own interval
        now = time.perf_counter_ns()
        if now - self._last_flush >= self._flush_interval_ns:
            self._last_flush = now
            with self._lock:
                self._sink.flush()

    def checkpoint(self) -> None:
        """Trial end: everything written so far reaches the OS now (safe from kill -9), fsync follows in the background."""
        self._call("flush", True)

    def close(self) -> None:
        if self._queue is not None and self._thread is not None:
            done = threading.Event()
            self._queue.put(("close", done))
            done.wait()
            self._thread.join()
            self._queue = None
            self._raise_pending()
            return
        with self._lock:
            self._sink.close()

    def __enter__(self) -> "SessionLog":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- internals -----------------------------------------------------------
    def _call(self, method: str, *args: Any) -> None:
        if self._queue is not None:
            self._raise_pending()
            done = threading.Event()
            self._queue.put(("c", method, args, done))
            done.wait()
            self._raise_pending()
            return
        with self._lock:
            getattr(self._sink, method)(*args)

    def _raise_pending(self) -> None:
        if self._error is not None:
            err, self._error = self._error, None
            raise RuntimeError(f"session log writer for {self.path} failed: {err}") from err

    def _run(self) -> None:
        assert self._queue is not None
        q = self._queue
        timeout = self._flush_interval_ns / 1e9
        last = time.perf_counter_ns()
        while True:
            try:
                item = q.get(timeout=timeout)
            except queue.Empty:
                item = None
            try:
                if item is not None:
                    if item[0] == "m":
                        _, topic, msg, t = item
                        self._seq += 1
                        self._sink.message(topic, t, encode(msg), self._seq)
                    elif item[0] == "c":
                        _, method, args, done = item
                        try:
                            getattr(self._sink, method)(*args)
                        finally:
                            done.set()
                    elif item[0] == "close":
                        try:
                            self._sink.close()
                        finally:
                            item[1].set()
                        return
                now = time.perf_counter_ns()
                if now - last >= self._flush_interval_ns:
                    last = now
                    self._sink.flush()
            except BaseException as exc:  # surfaced to the caller on its next call
                self._error = exc
                if item is not None and item[0] in ("c", "close"):
                    item[-1].set()
