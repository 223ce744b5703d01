"""One short pilot session, run in this process, that exercises every interoperability path at once.

While it runs, this process is the rest of a lab: it publishes two LSL
streams of one name (an "EMG" stream at 100 Hz, source ``emg-A``, that stops
0.5 s into the first trial's motion, and an irregular stream of strings,
source ``emg-B``) which the session's ``lsl_inlet`` sensor records, and it records the session's own
marker stream with a plain pylsl inlet. The session clock is captured, so
the send times here are the truth the recorded times are checked against.
"""

from __future__ import annotations

import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
os.environ.setdefault("MPLBACKEND", "Agg")

import json  # noqa: E402
import threading  # noqa: E402
import time  # noqa: E402
import uuid  # noqa: E402
from dataclasses import dataclass, field  # noqa: E402
from pathlib import Path  # noqa: E402
from unittest import mock  # noqa: E402

import pytest  # noqa: E402
import yaml  # noqa: E402

import pylsl  # noqa: E402  (a dependency of motorlab: a missing pylsl is a failure, never a skip)

REPO = Path(__file__).resolve().parents[2]
DATA = REPO / "tests" / "data"
EMG_HZ = 100.0
MOTION_TIMEOUT_S = 3.0


@dataclass
class InteropRun:
    log: Path
    study: str
    emg_name: str
    clock: object  # the session's SessionClock
    sent: list[tuple[float, int, int, list[float]]]  # EMG: (LSL stamp, perf_counter_ns just before and after taking it, values)
    stopped_perf_ns: int
    strings_sent: list[str]  # emg-B
    markers: list[tuple[float, dict]] = field(default_factory=list)  # (LSL stamp, decoded JSON)


def _protocol(folder: Path, study: str, emg: str) -> Path:
    p = yaml.safe_load((REPO / "protocols" / "pilot.yaml").read_text())
    p["study"] = study
    p["participants"] = {"count": 1, "prefix": "P"}
    # end on timeout: every trial lasts MOTION_TIMEOUT_S, so the stream stops inside one
    p["trial"].update({"iti_s": 0.2, "timeout_s": MOTION_TIMEOUT_S, "end_condition": "timeout"})
    for screen in p["screens"].values():
        screen["duration_s"] = 0.1
    main = next(b for b in p["blocks"] if b["name"] == "main")
    main["repetitions"] = 1
    main["conditions"] = [c for c in main["conditions"] if c["name"] in ("short-delay", "high-damping")]
    p["blocks"] = [main]
    p["sensors"] = [
        {"plugin": "simulated_rig", "settings": {}},
        {"plugin": "lsl_inlet", "settings": {"name": emg, "resolve_timeout_s": 5.0}},
    ]
    p["lsl"] = {"markers": True, "wait_for_recorder_s": 20.0}
    path = folder / "interop.yaml"
    path.write_text(yaml.safe_dump(p))
    return path


class _LslPeers:
    """The other side of the session's LSL: an EMG amplifier (numeric samples with a string
    marker now and then) that goes silent 0.5 s into motion, and a recorder of the session's markers."""

    def __init__(self, study: str, emg: str):
        self.study = study
        self.emg_outlet = pylsl.StreamOutlet(pylsl.StreamInfo(emg, "EMG", 2, EMG_HZ, pylsl.cf_float32, "emg-A"))
        self.strings = pylsl.StreamOutlet(pylsl.StreamInfo(emg, "Markers", 1, pylsl.IRREGULAR_RATE, pylsl.cf_string, "emg-B"))
        self.sent: list = []
        self.strings_sent: list[str] = []
        self.markers: list = []
        self.motion_seen = threading.Event()
        self.done = threading.Event()
        self.stopped_perf_ns = 0

    def send_emg(self) -> None:
        k = 0
        next_t = time.perf_counter()
        stop_at = None
        while not self.done.is_set():
            if self.motion_seen.is_set() and stop_at is None:
                stop_at = time.perf_counter() + 0.5
            if stop_at is not None and time.perf_counter() >= stop_at:
                self.stopped_perf_ns = time.perf_counter_ns()
                return  # the stream goes silent mid-trial
            values = [float(k), float(-k) / 2]
            before = time.perf_counter_ns()  # the stamp's instant lies between these two (this thread may lose the GIL)
            stamp = pylsl.local_clock()
            after = time.perf_counter_ns()
            self.emg_outlet.push_sample(values, stamp)
            self.sent.append((stamp, before, after, values))
            if k % 20 == 0:
                self.strings.push_sample([f"tick {k}"])
                self.strings_sent.append(f"tick {k}")
            k += 1
            next_t += 1 / EMG_HZ
            time.sleep(max(0.0, next_t - time.perf_counter()))

    def record_markers(self) -> None:
        found = pylsl.resolve_byprop("name", f"motorlab-{self.study}", 1, 60.0)
        if not found:
            return
        inlet = pylsl.StreamInlet(found[0])
        inlet.open_stream(timeout=10.0)
        while True:
            sample, stamp = inlet.pull_sample(timeout=0.2)
            if sample is None:
                if self.done.is_set():
                    return
                continue
            msg = json.loads(sample[0])
            self.markers.append((stamp, msg))
            if msg["event"] == "motion_start":
                self.motion_seen.set()
            if msg["event"] == "session_end":
                return


@pytest.fixture(scope="session")
def interop_run(tmp_path_factory) -> InteropRun:
    from motorlab.cli import main
    from motorlab.scheduler import session as session_module

    folder = tmp_path_factory.mktemp("interop")
    uid = uuid.uuid4().hex[:8]  # LSL is network-wide: other test runs on this machine must not be matched
    study, emg = f"interop{uid}", f"EMG-{uid}"
    protocol = _protocol(folder, study, emg)
    peers = _LslPeers(study, emg)
    clocks = []

    class RecordedClock(session_module.SessionClock):
        def __init__(self, *a, **k):
            super().__init__(*a, **k)
            clocks.append(self)

    threads = [threading.Thread(target=peers.send_emg, daemon=True), threading.Thread(target=peers.record_markers, daemon=True)]
    for t in threads:
        t.start()
    try:
        with mock.patch.object(session_module, "SessionClock", RecordedClock), mock.patch("os.fsync"):
            code = main(["run", str(protocol), "--out", str(folder), "--headless", "--no-realtime"])
    finally:
        peers.done.set()
        for t in threads:
            t.join(timeout=5)
    assert code == 0
    (log,) = sorted(folder.rglob("*.mcap"))
    return InteropRun(log, study, emg, clocks[0], peers.sent, peers.stopped_perf_ns, peers.strings_sent, peers.markers)


@pytest.fixture(scope="session")
def interop_messages(interop_run):
    """topic -> [(log_time_ns, schema name, decoded JSON)], read with mcap's own seeking reader."""
    from mcap.reader import make_reader

    out: dict[str, list] = {}
    with open(interop_run.log, "rb") as fh:
        for schema, channel, message in make_reader(fh).iter_messages(log_time_order=False):
            out.setdefault(channel.topic, []).append((message.log_time, schema.name, json.loads(message.data)))
    return out
