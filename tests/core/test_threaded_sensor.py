"""motorlab.api.ThreadedSensor: start runs the thread, poll hands over what it emitted (each event
once, oldest first), stop wakes a waiting thread and leaves none running; a sensor written on it
passes check_sensor."""

from __future__ import annotations

import threading
import time

import pytest

from motorlab.api import SensorEvent, SensorHealth, ThreadedSensor
from motorlab.checks import check_sensor
from motorlab.clock import SessionClock


class Ticker(ThreadedSensor):
    """Emits one numbered 'tick' per millisecond of the session clock, waiting between them."""

    name = "ticker"
    version = "1"
    settings = ()

    def __init__(self) -> None:
        super().__init__()
        self.clock = None
        self.last_ns = None

    def configure(self, settings, context) -> None:
        self.clock = context.clock

    def prepare(self) -> None:
        if self.clock is None:
            raise RuntimeError("ticker: start() before configure()")

    def health(self) -> SensorHealth:
        return SensorHealth(self.running, "" if self.running else "not running", self.last_ns)

    def run_thread(self) -> None:
        k = 0
        while not self.stopping:
            now = self.clock.now_ns()
            self.emit(SensorEvent("tick", now, {"k": k}, t_arrival_ns=now))
            self.last_ns = now
            k += 1
            self.wait(0.001)


def _configured() -> Ticker:
    from motorlab.api import SensorContext

    t = Ticker()
    t.configure({}, SensorContext(clock=SessionClock()))
    return t


def test_events_are_handed_over_once_in_order_and_stop_leaves_no_thread():
    t = _configured()
    before = set(threading.enumerate())
    t.start()
    assert t.running
    got = []
    deadline = time.perf_counter() + 0.3
    while time.perf_counter() < deadline:
        got += t.poll()
        time.sleep(0.01)
    t.stop()
    got += t.poll()  # whatever the thread emitted before it saw stop()
    assert not t.running and t.poll() == []
    ks = [e.data["k"] for e in got]
    assert len(ks) > 10 and ks == list(range(len(ks)))  # none lost, none twice, oldest first
    assert not [th for th in set(threading.enumerate()) - before if th.is_alive()]


def test_stop_wakes_a_waiting_thread():
    class Sleeper(Ticker):
        def run_thread(self) -> None:
            self.wait(60.0)

    s = Sleeper()
    s.clock = SessionClock()
    s.start()
    a = time.perf_counter()
    s.stop()
    assert time.perf_counter() - a < 1.0 and not s.running


def test_prepare_refuses_before_the_thread_starts():
    t = Ticker()
    with pytest.raises(RuntimeError, match="before configure"):
        t.start()
    assert t._thread is None and not t.running


def test_a_threaded_sensor_passes_check_sensor():
    rep = check_sensor(Ticker, seconds=0.6)
    assert "stop() returned promptly and left no threads running" in rep.passed



def test_a_run_that_needs_no_thread_starts_none():
    class InPoll(Ticker):
        def threaded(self) -> bool:  # e.g. a virtual clock: the work is done inside poll()
            return False

    s = _configured()
    s.__class__ = InPoll
    before = set(threading.enumerate())
    s.start()
    assert s._thread is None and not s.running and set(threading.enumerate()) == before
    s.stop()
