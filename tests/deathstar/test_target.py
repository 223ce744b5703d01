"""The real-time target plugin: API contract, latency-compensated hit tests, departures, rendering."""

import math

import numpy as np
import pytest

from motorlab.errors import BadInput

from deathstar import dynamics
from deathstar.target import DeathStarTarget


def _target(**params):
    tg = DeathStarTarget()
    tg.reset(params, seed=1)
    return tg


def _run_to(tg, t_end, fps=60.0, t_start=0.0):
    for k in range(int(round(t_start * fps)), int(round(t_end * fps)) + 1):
        tg.step(k / fps)


def test_passes_core_check_target():
    checks = pytest.importorskip("motorlab.checks")
    rep = checks.check_target(DeathStarTarget)
    assert not rep.warnings, rep.warnings
    rep = checks.check_target(DeathStarTarget, params={"activator": False, "integrator": "heun"})
    assert any("render" in p for p in rep.passed)


def test_parameters_validated_with_named_errors():
    # one message (motorlab.api.resolve, the one resolution path) in the sensors' form: owner, field, valid values
    with pytest.raises(BadInput, match=r"target deathstar: unknown parameter\(s\) plate_radius;.*did you mean 'plate_radius_m'"):
        _target(plate_radius=0.1)
    with pytest.raises(BadInput, match=r"parameter L1=-1.0 is below the minimum"):
        _target(L1=-1.0)
    with pytest.raises(BadInput, match=r"parameter color_plate4='red' is not a #rrggbb colour"):
        _target(color_plate4="red")
    with pytest.raises(BadInput) as exc:  # every problem at once
        _target(L1=-1.0, color_plate4="red", plate_radius=0.1)
    assert all(w in str(exc.value) for w in ("L1=-1.0", "color_plate4='red'", "plate_radius"))


def test_shapes_follow_world_to_projector_mapping():
    tg = _target(px_per_m=250.0, origin_x_px=600.0, origin_y_px=100.0, plate_radius_m=0.08)
    tg.apply_hit("plate4", 0.0)
    _run_to(tg, 1.0)
    x = tg.live.state_at(1.0)
    (_, _), (xp, yp) = dynamics.positions(x[0], x[2])
    shapes = {s.id: s for s in tg.shapes(1.0)}
    for i in range(5):
        s = shapes[f"plate{i + 1}"]
        assert s.x == pytest.approx(600.0 + 250.0 * xp[i], abs=1e-9)
        assert s.y == pytest.approx(100.0 - 250.0 * yp[i], abs=1e-9)
        assert s.radius == pytest.approx(20.0)
    # At rest plate 1 points straight up from the star centre and plate 4 is bottom right.
    rest = {s.id: s for s in _target(px_per_m=250.0, origin_x_px=600.0, origin_y_px=100.0).shapes(0.0)}
    assert rest["plate1"].x == pytest.approx(600.0) and rest["plate1"].y == pytest.approx(100.0 + 250 * (0.80 - 0.73))
    assert rest["plate4"].x > 600.0 and rest["plate4"].y > 100.0 + 250 * 0.80


def test_hit_test_at_a_past_time_uses_the_past_position():
    tg = _target()
    tg.apply_hit("plate4", 0.0)
    _run_to(tg, 1.5)
    # Where plate 2 was at t = 1.0, from an independent offline simulation of the same departure.
    ref = dynamics.simulate(np.array([1.0, 1.5]), dynamics.PlateSchedule(np.array([[np.inf, np.inf, np.inf, 0.1, np.inf]]), np.zeros(1)), dynamics.StarParams())[0]
    (_, _), (xp, yp) = dynamics.positions(ref[0, 0], ref[0, 2])
    px, py = tg.to_px(xp[1], yp[1])
    then = tg.hit_test(float(px), float(py), 1.0)
    assert then.target_id == "plate2" and then.miss_distance_px == pytest.approx(-tg.shapes(1.0)[2].radius, abs=0.05)
    now = tg.hit_test(float(px), float(py), 1.5)  # the same point against the target as it is now
    (_, _), (xq, yq) = dynamics.positions(ref[1, 0], ref[1, 2])
    qx, qy = tg.to_px(xq, yq)
    r = tg.shapes(1.5)[1].radius
    d_now = np.hypot(qx - px, qy - py) - r
    active = [i for i in range(5) if i != 3]
    assert now.target_id is None
    assert now.miss_distance_px == pytest.approx(min(d_now[active]), abs=0.05)
    assert now.nearest_id == f"plate{active[int(np.argmin(d_now[active]))] + 1}"


def test_departure_is_hit_time_plus_delay_and_matches_offline():
    tg = _target(shot_to_departure_s=0.1)
    hits = {4: 0.0, 1: 0.48, 5: 0.9}
    for k in range(0, 181):
        t = k / 60
        tg.step(t)
        for plate, th in hits.items():
            if th + 0.05 <= t < th + 0.05 + 1 / 60:  # heard 50 ms after the shot
                tg.apply_hit(f"plate{plate}", th)
    st = tg.state()
    assert st["departures"] == [pytest.approx(0.58), None, None, pytest.approx(0.1), pytest.approx(1.0)]
    dep = np.array([0.58, np.inf, np.inf, 0.1, 1.0])
    off = dynamics.simulate(np.array([3.0]), dynamics.PlateSchedule(dep[None], np.zeros(1)), dynamics.StarParams())[0, 0]
    assert [st["theta1"], st["omega1"], st["theta2"], st["omega2"]] == pytest.approx(list(off), abs=1e-12)
    assert st["plates_down"] == [1, 4, 5] and st["masses"][0] == 0.0 and st["masses"][1] == 2.5


def test_departure_in_the_past_is_applied_now_and_logged(caplog):
    tg = _target(shot_to_departure_s=0.1)
    tg.apply_hit("plate4", 0.0)
    _run_to(tg, 1.0)
    with caplog.at_level("INFO", logger="deathstar.target"):
        tg.apply_hit("plate2", 0.7)  # heard 0.3 s late: 0.8 s is already shown
    assert tg.state()["departures"][1] == pytest.approx(1.0)
    assert tg.late_departures == [{"plate": 2, "t_hit": 0.7, "wanted": pytest.approx(0.8), "applied": 1.0}]
    assert "already past" in caplog.text


def test_activator_only_before_motion_and_plate4_rule():
    tg = _target(require_plate4_first=True)
    act = next(s for s in tg.shapes(0.0) if s.id == "activator")
    assert act.active
    assert tg.hit_test(act.x, act.y, 0.0).target_id == "activator"
    p1 = next(s for s in tg.shapes(0.0) if s.id == "plate1")
    assert not p1.active  # plate 4 first
    tg.step(0.0)
    tg.step(1 / 60)
    assert not next(s for s in tg.shapes() if s.id == "activator").active
    tg.apply_hit("plate1", 0.01)  # ignored: plate 4 not yet down
    assert tg.state()["plates_hit"] == []
    tg.apply_hit("plate4", 0.02)
    assert next(s for s in tg.shapes(0.03) if s.id == "plate1").active
    assert not tg.finished()
    for i in (1, 2, 3, 5):
        tg.apply_hit(f"plate{i}", 0.03)
    assert tg.finished()


def test_paper_mode_colored_plate_is_the_activator():
    tg = _target(activator=False)
    assert [s.id for s in tg.shapes(0.0) if s.active] == ["plate4"]
    assert "activator" not in [s.id for s in tg.shapes(0.0)]
    _run_to(tg, 1.0)
    st = tg.state()
    assert st["departures"][3] == 0.0 and st["plates_down"] == [4] and abs(st["theta1"]) > 0.05


def test_initial_hinge_angle_releases_a_balanced_swing():
    tg = _target(initial_hinge_deg=20.0)
    assert tg.live.state_at(0.0)[2] == pytest.approx(math.pi / 2 + math.radians(20))
    _run_to(tg, 2.0)
    th2 = np.array([tg.live.state_at(t)[2] for t in np.linspace(0, 2, 41)])
    assert th2.min() < math.pi / 2 - math.radians(15)  # swung through to the other side
    assert abs(tg.state()["theta1"]) < 1e-12  # balanced: the star does not turn


def test_a_plate_shot_while_the_star_is_held_leaves_before_the_release():
    """The activator delay: the star held 25 deg up, plate 4 shot 0.3 s before motion start. It
    leaves the held star (at 0, as t_hit + delay = -0.2 s is before anything can move), so the
    star is released unbalanced; the run is the one EOM from that raised pose with plate 4 gone at 0."""
    tg = _target(initial_hinge_deg=25.0, shot_to_departure_s=0.1)
    tg.apply_hit("activator", 0.0)
    effect = tg.apply_hit("plate4", -0.3)
    assert effect == {"departure_s": 0.0, "late_by_s": 0.0}  # not late: the star could not move before 0
    assert not next(s for s in tg.shapes(0.0) if s.id == "plate4").active
    assert tg.state()["t"] == 0.0 and tg.state()["omega2"] == 0.0  # held still until released
    late = tg.apply_hit("plate1", -0.05)  # its departure (0.05 s) is after the release
    assert late == {"departure_s": pytest.approx(0.05), "late_by_s": 0.0}
    _run_to(tg, 2.0)
    dep = np.array([0.05, np.inf, np.inf, 0.0, np.inf])
    x0 = np.array([0.0, 0.0, math.pi / 2 + math.radians(25.0), 0.0])
    off = dynamics.simulate(np.array([2.0]), dynamics.PlateSchedule(dep[None], np.zeros(1)), dynamics.StarParams(), x0=x0)[0, 0]
    st = tg.state()
    assert [st["theta1"], st["omega1"], st["theta2"], st["omega2"]] == pytest.approx(list(off), abs=1e-12)
    assert abs(st["theta1"]) > 0.05  # unbalanced from the release: the star turns


def test_render_draws_plates_colored_plate_and_time():
    pygame = pytest.importorskip("pygame")
    tg = _target()
    surf = pygame.Surface((1280, 720))
    tg.render(surf, 0.0)
    rest = {s.id: s for s in tg.shapes(0.0)}
    c4, c1 = rest["plate4"], rest["plate1"]
    assert tuple(surf.get_at((round(c4.x), round(c4.y))))[:3] == (0xFF, 0x7A, 0x00)
    assert tuple(surf.get_at((round(c1.x), round(c1.y))))[:3] == (0xFF, 0xFF, 0xFF)
    a = rest["activator"]
    assert tuple(surf.get_at((round(a.x), round(a.y))))[:3] == (0xFF, 0xD4, 0x00)
    corner = pygame.surfarray.array3d(surf)[:200, :60]
    assert corner.any()  # elapsed time and reset target in the upper-left corner
    # A departed plate is no longer drawn.
    tg.apply_hit("plate4", 0.0)
    _run_to(tg, 0.5)
    tg.render(surf, 0.5)
    c4 = {s.id: s for s in tg.shapes(0.5)}["plate4"]
    assert tuple(surf.get_at((round(c4.x), round(c4.y))))[:3] != (0xFF, 0x7A, 0x00)


def test_history_interpolates_between_steps():
    """Past queries between integrator steps: positions within 1e-3 px of the offline solution."""
    tg = _target()
    tg.apply_hit("plate4", 0.0)
    tg.apply_hit("plate1", 0.3)
    _run_to(tg, 2.0)
    times = np.array([0.4013, 0.77777, 1.23456, 1.9999])  # none on the 1/240 s grid
    dep = np.array([[0.4, np.inf, np.inf, 0.1, np.inf]])
    ref = dynamics.simulate(times, dynamics.PlateSchedule(dep, np.zeros(1)), dynamics.StarParams(), dt=1 / 2400)[0]
    for t, xr in zip(times, ref):
        (_, _), (xp, yp) = dynamics.positions(xr[0], xr[2])
        px, py = tg.to_px(xp, yp)
        got = tg.shapes(float(t))[1:]
        assert max(np.hypot(s.x - a, s.y - b) for s, a, b in zip(got, px, py)) < 1e-3
