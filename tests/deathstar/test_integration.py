"""Event timing, batch/single agreement and accuracy against a DOP853 reference."""


import numpy as np
import pytest

from deathstar import dynamics
from deathstar.live import LiveStar
from deathstar.reference import rms, solve_reference
from deathstar.sweeps import FIG11_KNIFE_EDGE_SHOTS

REFERENCE_SHOTS = [(-0.1, 4), (0.38, 1), (0.8, 5), (1.27, 2), (1.71, 3)]
INF = np.inf


def _sim(dep, t, **kw):
    return dynamics.simulate(t, dynamics.PlateSchedule(np.atleast_2d(dep), np.zeros(1)), kw.pop("params", dynamics.StarParams()), **kw)[0]


def test_public_reference_default_method_within_1e_4(simulate_reference):
    ref = np.loadtxt(simulate_reference / "reference.csv", delimiter=",", skiprows=1)
    x = dynamics.simulate_events(REFERENCE_SHOTS, ref[:, 0])
    err = np.sqrt(np.mean((x[:, [0, 2]] - ref[:, 1:]) ** 2))
    assert err < 1e-4
    assert err < 1e-8  # what it actually achieves (~4e-10); a regression would show here first


@pytest.mark.parametrize("fps", [60, 120, 240, 600])
def test_mass_change_lands_on_its_time_whatever_the_step(fps):
    """A departure between grid points: the exact-timing run matches the piecewise reference to
    the integrator's own accuracy, and moving it to the grid ("frame") is much worse."""
    t_dep = 0.123456789  # on no grid
    dep = np.array([INF, INF, INF, 0.0, t_dep])
    t = np.linspace(0.0, 2.0, 201)
    ref = solve_reference(t, dep)
    exact = _sim(dep, t, dt=1.0 / fps)
    frame = _sim(dep, t, dt=1.0 / fps, event_timing="frame")
    e_exact, e_frame = rms(exact, ref), rms(frame, ref)
    assert e_exact < 2e-3 * (60.0 / fps) ** 4  # RK4: fourth order in the step
    assert e_frame > 20 * e_exact
    # The step ends exactly on the departure: the state there equals the reference at t_dep.
    at = _sim(dep, np.array([t_dep]), dt=1.0 / fps)[0]
    ref_at = solve_reference(np.array([t_dep]), dep)[0]
    assert np.abs(at - ref_at).max() < 1e-6 * (60.0 / fps) ** 4 + 1e-11


@pytest.mark.parametrize("fps", [30, 60, 75, 144])
def test_live_trial_is_independent_of_the_frame_rate(fps):
    """The real-time integrator advances on its own step grid: displaying at any frame rate
    (and learning of hits whenever) gives the same trajectory, equal to the offline simulation."""
    dep = dynamics.departure_times(REFERENCE_SHOTS, 0.1)
    t_check = np.arange(0, 3.0 + 1e-9, 0.25)
    offline = _sim(dep, t_check)
    live = LiveStar(dynamics.StarParams())
    pending = sorted((d, i + 1) for i, d in enumerate(dep))
    got = []
    frames = np.arange(0, int(3.0 * fps) + 2) / fps
    j = 0
    for tf in frames:
        live.advance(tf)
        while pending and pending[0][0] - 0.04 <= tf:  # each hit is heard 60 ms after it happened
            d, plate = pending.pop(0)
            assert live.schedule_departure(plate, d) == d
        while j < len(t_check) and t_check[j] <= tf:
            got.append(live.state_at(t_check[j]))
            j += 1
    got = np.array(got)
    # Between grid points the live history interpolates (cubic Hermite in the angles).
    assert np.abs(got[:, [0, 2]] - offline[:, [0, 2]]).max() < 1e-7


def test_live_equals_offline_on_grid_points_exactly():
    dep = dynamics.departure_times(REFERENCE_SHOTS, 0.1)
    t = np.arange(0, 5 * 240 + 1) / 240.0
    offline = _sim(dep, t)
    live = LiveStar(dynamics.StarParams())
    for i, d in enumerate(dep):
        live.schedule_departure(i + 1, d)
    out = []
    for tf in t:
        live.advance(tf)
        out.append(live.state_at(tf))
    assert np.abs(np.array(out) - offline).max() < 1e-12


def test_batch_and_single_agree_to_1e_12():
    rng = np.random.default_rng(11)
    n = 12
    shots = [[(-0.1, 4)] + [(float(tt), pl) for tt, pl in zip(np.sort(rng.uniform(0.2, 2.0, 4)), rng.permutation([1, 2, 3, 5]))] for _ in range(n)]
    dep = np.stack([dynamics.departure_times(s, 0.1) for s in shots])
    params = dynamics.StarParams(b1=rng.uniform(0.5, 1.5, n), m_plate=rng.uniform(2, 3, n), tau_c1=rng.uniform(0, 0.5, n), arm_mass=rng.uniform(0, 2, n))
    ramp = rng.uniform(0, 0.05, n) * (rng.random(n) < 0.5)
    t = np.linspace(0, 3, 301)
    for method in ("rk4", "heun"):
        batch = dynamics.simulate(t, dynamics.PlateSchedule(dep, ramp), params, method=method)
        batch_np = dynamics.simulate(t, dynamics.PlateSchedule(dep, ramp), params, method=method, backend="numpy")
        assert np.abs(batch - batch_np).max() < 1e-12  # compiled and vectorised numpy paths
        for i in range(n):
            p_i = dynamics.StarParams(**{k: (v[i] if np.ndim(v) else v) for k, v in params.as_dict().items()})
            single = dynamics.simulate(t, dynamics.PlateSchedule(dep[i : i + 1], ramp[i : i + 1]), p_i, method=method)[0]
            assert np.abs(batch[i] - single).max() < 1e-12


def test_knife_edge_accuracy_table_claims():
    """The README's claims on the Fig. 11 knife-edge sequence (plates 4, 3, 2)."""
    dep = dynamics.departure_times(FIG11_KNIFE_EDGE_SHOTS, 0.1)
    t = np.linspace(0.0, 5.0, 501)
    ref = solve_reference(t, dep)
    assert rms(_sim(dep, t, method="rk4", dt=1 / 60), ref) < 1e-5
    assert rms(_sim(dep, t, method="rk4", dt=1 / 60, event_timing="frame"), ref) > 1e-2
    assert rms(_sim(dep, t, method="heun", dt=1 / 60, event_timing="frame"), ref) > 0.1  # the paper's scheme
    assert rms(_sim(dep, t, method="heun", dt=1 / 60), ref) > 1e-2
    assert rms(_sim(dep, t), ref) < 1e-6  # the default meets the 1e-4 contract with margin
