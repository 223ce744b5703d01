"""Shared fixtures for the protocol tests: small fake plugins and a resolver for them.

The fake Death Star declares the StarParams names (Table 1 defaults, physical
ranges) like the real target plugin will; the fake rig declares a few
settings including a file reference. Tests pass ``fake_resolver`` to
load_protocol, or monkeypatch ``motorlab.registry.load`` for the CLI.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from motorlab import registry
from motorlab.api import Param
from motorlab.errors import PluginError

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

ROOT = Path(__file__).resolve().parents[2]
PILOT = ROOT / "protocols" / "pilot.yaml"
LAB = ROOT / "protocols" / "lab.yaml"

TABLE1 = {"L1": 0.73, "L2": 0.80, "b1": 1.03, "b2": 1.03, "m_st": 24.45, "m_plate": 2.50, "J_st": 1.26,
          "g": 9.81, "shot_to_departure_s": 0.1}


class FakeStar:
    name = "deathstar"
    version = "0"
    parameters = tuple(Param(n, v, low=0.0, high=100.0) for n, v in TABLE1.items()) + (
        Param("plate_radius_px", 40, kind="int", low=5, high=400),
        Param("colour", "white", kind="choice", choices=("white", "orange")),
        Param("initial_hinge_deg", 0.0, unit="deg", low=-80.0, high=80.0),  # pilot.yaml raises the star
    )


class FakeRig:
    name = "simulated_rig"
    version = "0"
    settings = (
        Param("hit_rate_hz", 2.0, unit="Hz", low=0.1, high=50.0),
        Param("aim_sd_px", 10.0, unit="px", low=0.0, high=500.0),
        Param("script", "", kind="str"),
    )


class FakeCamera:
    name = "nir_camera"
    version = "0"
    settings = (Param("source", "0", kind="str"), Param("mask", "mask.png", kind="path"))


FAKES = {("target", "deathstar"): FakeStar, ("sensor", "simulated_rig"): FakeRig,
         ("sensor", "nir_camera"): FakeCamera}


def fake_resolver(kind: str, name: str):
    try:
        return FAKES[(kind, name)]
    except KeyError:
        names = [n for k, n in FAKES if k == kind]
        raise PluginError(f"unknown {kind} plugin {name!r}{registry.did_you_mean(name, names)}; "
                          f"installed: {', '.join(names)}") from None


@pytest.fixture
def fake_plugins(monkeypatch):
    """Route the real resolver (registry.load) to the fakes, e.g. for the CLI."""
    monkeypatch.setattr(registry, "load", fake_resolver)
    return fake_resolver
