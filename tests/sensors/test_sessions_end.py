"""Every session ends (issue 11): no endless wait for the activator.

Short seeded sessions run through the real scheduler (SessionRunner,
TrialRunner), the Death Star and the simulated rig, on a virtual clock, with a
camera that misses shots (30 % of frames dropped, 20 % flinches). Before the
fix the shooter took the activator as done from ground truth, so a hit the
camera dropped left the host waiting forever.
"""

import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import pytest

from motorlab.logging.reader import finished_trials, salvage, trial_events
from motorlab.scheduler.resume import prepare_resume
from motorlab.scheduler.rig import TargetView
from sensors.simrig.session import RigSession
from sensors.simrig.virtual_sessions import run_short_session

NS = 1_000_000_000


def test_short_sessions_with_missed_shots_each_end_by_their_end_condition(tmp_path):
    outcomes = [run_short_session(tmp_path / str(seed), seed) for seed in range(5)]
    for o in outcomes:
        assert o.status == "completed", (o.seed, o.status)
        assert o.session_s <= o.bound_s, "within the bound validate prints"
        # every planned trial started and ended by its end condition: none waited out its activator
        assert [t["index"] for t in o.trials] == [0, 1, 2], o.trials
        assert all(t["status"] == "end" and t["end_reason"] in ("all_down", "timeout") for t in o.trials), o.trials
    # The runs did meet the hang's cause: activator pulses inside the ring the host never registered.
    assert sum(o.lost_activator_hits for o in outcomes) >= 1


def test_no_activator_hit_in_time_is_not_started_repeated_and_left_for_resume(tmp_path):
    # The shooter needs 2 s to react; the activator waits 0.5 s: no trial can start.
    o = run_short_session(tmp_path, 11, trials=2, activator_timeout_s=0.5, activator_repeats=1,
                          settings={"reaction_median_s": 2.0, "reaction_sigma": 0.0})
    assert o.status == "completed"
    assert [(t["index"], t["status"]) for t in o.trials] == [(0, "not_started")] * 2 + [(1, "not_started")] * 2
    assert all("activator_timeout_s = 0.5 s" in t["reason"] for t in o.trials)
    log = tmp_path / "session-11.mcap"
    events = trial_events(salvage(log))
    shown = [e["t_ns"] for e in events if e["event"] == "activator_shown"]
    gave_up = [e for e in events if e["event"] == "not_started"]
    assert len(shown) == len(gave_up) == 4
    for t0, e in zip(shown, gave_up):
        assert 0.5 <= (e["t_ns"] - t0) / NS < 0.5 + 2 / 60  # the wait ends within a frame of the timeout
        assert "activator_timeout_s" in e["reason"]
    assert finished_trials(salvage(log)) == {}, "a trial that was not started is not finished"
    from motorlab_analysis import load_session
    from motorlab_analysis.summary import trial_summary

    table = trial_summary(load_session([log]))
    assert list(table["status"]) == ["not_started"] * 4 and list(table["attempt"]) == [1, 2, 1, 2]
    assert table["abort_reason"].str.contains("activator_timeout_s").all()

    class Spec:
        def __init__(self, index, key, seed):
            self.index, self.key, self.seed = index, key, seed

    prepared = [e for e in events if e["event"] == "prepare"]
    plan = [Spec(e["trial_index"], e["trial_key"], e["seed"]) for e in prepared[::2]]
    st = prepare_resume(log, "P01", plan)
    assert st.finished == {} and st.next_path.name == "session-11.part2.mcap"


def test_the_activator_disappears_once_the_host_registers_its_hit():
    import pygame
    from deathstar.target import DeathStarTarget

    tg = DeathStarTarget()
    tg.reset({}, 0)
    view = TargetView()
    view.set(tg, "activator")
    assert [s.active for s in view() if s.id == "activator"] == [True]
    surface = pygame.Surface((1280, 720))
    ax, ay = int(tg.p["activator_x_px"]), int(tg.p["activator_y_px"])
    tg.render(surface, 0.0)
    yellow = tuple(surface.get_at((ax, ay)))[:3]
    assert yellow == (0xFF, 0xD4, 0x00)  # color_activator
    tg.apply_hit("activator", 0.0)  # what TrialRunner does on the registered hit
    view.set(tg, "delay")
    assert [s.active for s in view() if s.id == "activator"] == [False]
    surface.fill((0, 0, 0))
    tg.render(surface, 0.0)
    assert tuple(surface.get_at((ax, ay)))[:3] != yellow


class _Host:
    """A host that shows the activator until it registers a hit (or never, when deaf)."""

    def __init__(self, deaf: bool):
        from motorlab.api import Shape

        self.deaf, self.registered = deaf, False
        self.activator = Shape("activator", 1100.0, 560.0, 40.0)

    def view(self, t=None):
        from dataclasses import replace

        return [replace(self.activator, active=not self.registered)]


@pytest.mark.parametrize("deaf", [False, True])
def test_the_shooter_shoots_the_activator_again_while_it_is_still_shown(deaf):
    host = _Host(deaf)
    rig = RigSession({"drop_rate": 0.0, "lapse_rate": 0.0}, host.view, seed=5)
    pulses = []
    for k in range(int(6.0 * 60)):
        now = int(k * NS / 60)
        rig.on_main(now)
        rig.on_camera(now)
        for ev in rig.drain():
            if ev.kind == "truth":
                pulses.append(ev.t_ns / NS)
            if ev.kind == "hit" and not host.deaf:
                host.registered = True
    if not deaf:
        assert len(pulses) == 1  # it saw the activator go and stopped
    else:
        # the camera saw every shot but the host never registered one: the shooter keeps trying,
        # each time after confirming the miss (confirm_s 0.45 s) and reacting (~0.25 s)
        assert len(pulses) >= 5
        gaps = [b - a for a, b in zip(pulses, pulses[1:])]
        assert min(gaps) > 0.45 + 0.1 and max(gaps) < 1.5, gaps
