"""Shot detection on synthetic range audio with echoes, rings and background noise."""

from __future__ import annotations

import numpy as np
import pytest

from deathstar.video.audio import detect_shots
from deathstar.video.soundtrack import SoundSettings, synthesize


@pytest.mark.parametrize("seed", range(6))
def test_every_shot_found_to_a_few_ms_and_no_echo_counted(seed):
    rng = np.random.default_rng(seed)
    gaps = rng.uniform(0.18, 0.9, size=4)  # fast shooting: some shots closer than the last echo
    shots = 0.4 + np.concatenate([[0.0], np.cumsum(gaps)])
    sound = SoundSettings(noise_rms=0.02, chatter_rms=0.04, echo_gains=(0.6, 0.4, 0.2))
    x = synthesize(shots, shots[-1] + 1.0, sound, seed=seed)
    rep = detect_shots(x, sound.sample_rate)
    found = np.array([s.t for s in rep.shots])
    assert found.size == shots.size, f"found {found}, true {shots}"
    assert np.max(np.abs(found - shots)) < 0.003
    # Whatever crossed the threshold and was not a shot must be one of the echoes.
    echo_times = (shots[:, None] + np.array(sound.echo_delays_s)[None, :]).ravel()
    for e in rep.echoes_rejected:
        assert np.min(np.abs(echo_times - e.t)) < 0.01


def test_plain_threshold_without_echo_test_would_count_echoes():
    """The echo test matters: with it off (ratio 0) the same track yields extra 'shots'."""
    from dataclasses import replace

    from deathstar.video.audio import ShotSettings

    sound = SoundSettings(echo_gains=(0.6, 0.4, 0.2))
    shots = np.array([0.5, 1.5])
    x = synthesize(shots, 2.5, sound, seed=1)
    naive = detect_shots(x, sound.sample_rate, settings=replace(ShotSettings(), echo_ratio=0.0, refractory_s=0.05))
    good = detect_shots(x, sound.sample_rate)
    assert len(naive.shots) > shots.size
    assert len(good.shots) == shots.size


def test_offset_puts_times_on_the_video_clock():
    sound = SoundSettings()
    x = synthesize(np.array([0.3]), 1.0, sound, seed=2)
    rep = detect_shots(x, sound.sample_rate, offset_s=-0.25)
    assert abs(rep.shots[0].t - 0.05) < 0.003


def test_silence_gives_no_shots():
    rng = np.random.default_rng(0)
    x = rng.normal(0, 0.01, 48000)
    rep = detect_shots(x, 48000)
    # A noise-only track: the threshold sits at k_noise sigmas above the floor, nothing crosses it.
    assert rep.shots == []
