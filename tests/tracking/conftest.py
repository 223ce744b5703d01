"""Synthetic videos rendered once per test session (they are the slow part)."""

from __future__ import annotations

import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import pytest

from deathstar.video.renderer import RenderSettings, render_trial

# Plate 4 first at t = -0.1 (the measured-data convention), then a fast string.
SHOTS = [(-0.1, 4), (0.35, 1), (0.7, 5), (1.0, 2), (1.3, 3)]


@pytest.fixture(scope="session")
def shots():
    """The shot string of ``video_240`` and ``video_24``."""
    return list(SHOTS)


@pytest.fixture(scope="session")
def video_240(tmp_path_factory):
    """240 fps with shake, smoke, hulls, blur and one dense smoke puff right over the star."""
    path = tmp_path_factory.mktemp("v240") / "trial.mkv"
    return render_trial(SHOTS, path, t_end=2.2, settings=RenderSettings(fps=240.0, gross_occlusions_s=(1.7,), seed=3))


@pytest.fixture(scope="session")
def video_24(tmp_path_factory):
    """Television rate (23.976 fps): long exposures, strong motion blur, big steps between frames."""
    path = tmp_path_factory.mktemp("v24") / "trial.mkv"
    return render_trial(SHOTS, path, t_end=3.5, settings=RenderSettings(fps=24000 / 1001, gross_occlusions_s=(2.0,), seed=4))


@pytest.fixture(scope="session")
def video_24_shaky(tmp_path_factory):
    """Hand-held camera: strong wobble, big recoil kicks and a degree of roll, with Coulomb friction."""
    from deathstar.dynamics import StarParams

    path = tmp_path_factory.mktemp("v24s") / "trial.mkv"
    shots = [(-0.1, 4), (0.6, 2), (1.5, 3), (2.2, 1), (2.9, 5)]
    settings = RenderSettings(fps=24000 / 1001, shake_px=4.0, recoil_px=8.0, shake_roll_deg=1.0, gross_occlusions_s=(1.0,), seed=5)
    return render_trial(shots, path, StarParams(tau_c1=0.5, tau_c2=0.5), t_end=4.0, settings=settings)
