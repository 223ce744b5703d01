"""The synthetic shooter: movement profile, noise model, cadence, strategies, determinism."""

import math
import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import numpy as np
import pytest

from motorlab.api import Shape
from sensors.simrig import min_jerk
from sensors.simrig.shooter import ShooterConfig, SyntheticShooter


# -- minimum jerk ----------------------------------------------------------------


@pytest.mark.parametrize("amp,T", [(300.0, 0.25), (40.0, 0.6)])
def test_min_jerk_ends_at_rest_and_peaks_at_1_875_amp_over_T(amp, T):
    t = np.linspace(0.0, T, 20001)
    x = min_jerk.point((0.0, 0.0), (amp, 0.0), t, T)[:, 0]
    dt = t[1] - t[0]
    v = np.gradient(x, dt)  # finite differences of the position, not the analytic speed
    a = np.gradient(v, dt)
    assert x[0] == pytest.approx(0.0, abs=1e-9) and x[-1] == pytest.approx(amp, rel=1e-12)
    assert abs(v[0]) < 1e-3 * amp / T and abs(v[-1]) < 1e-3 * amp / T
    assert abs(a[1]) < 2e-2 * amp / T**2 and abs(a[-2]) < 2e-2 * amp / T**2
    assert v.max() == pytest.approx(1.875 * amp / T, rel=1e-4)
    assert t[np.argmax(v)] == pytest.approx(T / 2, abs=2 * dt)
    assert np.all(np.diff(x) >= -1e-12)  # never overshoots backwards
    # the analytic helpers agree with the finite differences
    assert np.allclose(amp * min_jerk.speed_factor(t, T)[100:-100], v[100:-100], rtol=1e-4, atol=1e-6 * amp / T)


# -- a static or moving shape source -------------------------------------------------


def plates_at(positions, radius=35.0, moving=None):
    """view(t) for plates at fixed positions (or moving with velocity ``moving[id]``)."""
    down = set()

    def view(t):
        out = []
        for pid, (x, y) in positions.items():
            vx, vy = (moving or {}).get(pid, (0.0, 0.0))
            out.append(Shape(pid, x + vx * t, y + vy * t, radius, active=pid not in down))
        return out

    view.down = down
    return view


def fire_all(shooter, view, t_end=8.0, dt=1 / 60, remove_hits=True):
    """Drive the shooter; a pulse within the radius at its onset knocks the plate down."""
    pulses = []
    t = 0.0
    while t < t_end:
        for p in shooter.advance(t, view):
            pulses.append(p)
            if remove_hits:
                s = {s.id: s for s in view(p.t_on_s)}[p.intended]
                if math.hypot(p.x - s.x, p.y - s.y) <= s.radius:
                    view.down.add(p.intended)
        t += dt
    return pulses


FIVE = {"plate1": (640, 150), "plate2": (820, 280), "plate3": (750, 500), "plate4": (530, 500), "plate5": (460, 280)}


def test_same_seed_same_shots_other_seed_other_shots():
    def run(seed):
        return [(round(p.t_on_s, 9), round(p.x, 6), round(p.y, 6), p.intended)
                for p in fire_all(SyntheticShooter(ShooterConfig(), seed=seed), plates_at(FIVE))]

    a, b, c = run(11), run(11), run(12)
    assert a == b and len(a) >= 5
    assert a != c


def test_highest_plate_first_engages_in_order_of_height():
    rng = np.random.default_rng(5)
    for trial in range(5):
        pos = {f"plate{i}": (float(rng.uniform(200, 1000)), float(rng.uniform(100, 600))) for i in range(1, 6)}
        cfg = ShooterConfig(strategy="highest_first", plate4_first=False, noise_floor_px=0.0, noise_gain=0.0)
        pulses = fire_all(SyntheticShooter(cfg, seed=trial), plates_at(pos))
        order = [p.intended for p in pulses]
        assert order == sorted(pos, key=lambda k: pos[k][1])  # smallest y = highest on the screen


def test_plate4_first_rule_then_strategy():
    cfg = ShooterConfig(strategy="highest_first", plate4_first=True, noise_floor_px=0.0, noise_gain=0.0)
    order = [p.intended for p in fire_all(SyntheticShooter(cfg, seed=1), plates_at(FIVE))]
    assert order[0] == "plate4"
    rest = [k for k in sorted(FIVE, key=lambda k: (FIVE[k][1], k)) if k != "plate4"]
    assert order[1:] == rest


def test_fixed_order_and_nearest():
    cfg = ShooterConfig(strategy="fixed_order", order=("plate3", "plate1", "plate5", "plate2", "plate4"),
                        plate4_first=False, noise_floor_px=0.0, noise_gain=0.0)
    assert [p.intended for p in fire_all(SyntheticShooter(cfg, seed=2), plates_at(FIVE))] == list(cfg.order)
    cfg = ShooterConfig(strategy="nearest", plate4_first=False, noise_floor_px=0.0, noise_gain=0.0)
    rest = (640.0, 600.0)
    pulses = fire_all(SyntheticShooter(cfg, seed=2, rest_aim=rest), plates_at(FIVE))
    nearest = min(FIVE, key=lambda k: math.hypot(FIVE[k][0] - rest[0], FIVE[k][1] - rest[1]))
    assert pulses[0].intended == nearest
    for prev, nxt in zip(pulses, pulses[1:]):  # each next plate is the nearest of those left
        left = [k for k in FIVE if k not in {p.intended for p in pulses[: pulses.index(nxt)]}]
        d = {k: math.hypot(FIVE[k][0] - prev.x, FIVE[k][1] - prev.y) for k in left}
        assert nxt.intended == min(d, key=d.get)


def test_cadence_limit_is_respected_and_binds():
    cfg = ShooterConfig(min_shot_interval_s=0.4, decision_median_s=0.001, fitts_a_s=0.02, fitts_b_s=0.0,
                        trigger_s=0.0, correction_s=0.01, noise_floor_px=0.0, noise_gain=0.0, plate4_first=False)
    pulses = fire_all(SyntheticShooter(cfg, seed=3), plates_at(FIVE))
    gaps = np.diff([p.t_on_s for p in pulses])
    assert len(gaps) == 4
    assert gaps.min() >= 0.4 - 1e-9
    assert np.any(gaps < 0.45)  # the limit, not the movement time, set the pace


def test_reaction_time_is_lognormal_around_the_median():
    cfg = ShooterConfig(reaction_median_s=0.25, reaction_sigma=0.2, plate4_first=False)
    first = []
    for seed in range(300):
        sh = SyntheticShooter(cfg, seed=seed)
        view = plates_at({"plate1": (640, 300)})
        pulses = fire_all(sh, view, t_end=2.0)
        first.append(pulses[0].t_planned_s)  # the swing starts after the reaction time
    rt = np.array(first)
    assert np.median(rt) == pytest.approx(0.25, rel=0.05)
    assert np.std(np.log(rt)) == pytest.approx(0.2, rel=0.15)


def test_endpoint_noise_grows_with_swing_amplitude():
    """Harris & Wolpert: SD = floor + gain * amplitude, measured from the scatter."""
    cfg = ShooterConfig(noise_floor_px=2.0, noise_gain=0.03, plate4_first=False, reaction_sigma=0.0)
    rest = (100.0, 360.0)
    sds = {}
    for amp in (100.0, 800.0):
        err = []
        for seed in range(250):
            view = plates_at({"plate1": (rest[0] + amp, rest[1])}, radius=1e6)
            p = fire_all(SyntheticShooter(cfg, seed=seed, rest_aim=rest), view, t_end=1.5)[0]
            err.append((p.x - (rest[0] + amp), p.y - rest[1]))
        sds[amp] = float(np.std(np.asarray(err)))  # per-axis SD, pooled
    for amp, sd in sds.items():
        assert sd == pytest.approx(2.0 + 0.03 * amp, rel=0.15)
    assert sds[800.0] / sds[100.0] > 3.0


def test_lead_on_a_constant_velocity_plate_and_misses_from_noise_and_lapses():
    moving = {"plate1": (300.0, -120.0)}
    exact = ShooterConfig(noise_floor_px=0.0, noise_gain=0.0, plate4_first=False)
    for seed in range(5):
        view = plates_at({"plate1": (200, 500)}, moving=moving)
        p = fire_all(SyntheticShooter(exact, seed=seed), view, remove_hits=False, t_end=1.5)[0]
        s = view(p.t_on_s)[0]
        assert math.hypot(p.x - s.x, p.y - s.y) < 1e-6  # constant velocity is predicted exactly
    lapsing = ShooterConfig(noise_floor_px=0.0, noise_gain=0.0, plate4_first=False, lapse_rate=1.0)
    view = plates_at({"plate1": (640, 300)})
    pulses = fire_all(SyntheticShooter(lapsing, seed=0), view, t_end=3.0)
    assert len(pulses) >= 3 and all(p.lapse for p in pulses)
    assert not view.down  # every lapse misses, so the plate is engaged again and again
    noisy = ShooterConfig(noise_floor_px=30.0, noise_gain=0.05, plate4_first=False)
    view = plates_at(FIVE)
    pulses = fire_all(SyntheticShooter(noisy, seed=4), view, t_end=15.0)
    assert len(pulses) > 5  # misses happened and were retried
    assert len(view.down) == 5
