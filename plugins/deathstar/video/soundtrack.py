"""Synthetic range audio: gunshots with echoes, steel rings and background noise.

Used to give rendered videos a sound track whose true shot onsets are known,
so shot detection can be tested against ground truth. The echoes are the
hard part for a detector: delayed, quieter, low-passed copies of each shot
arriving 60-400 ms later (berms, the stand, buildings).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import butter, sosfilt


@dataclass(frozen=True)
class SoundSettings:
    sample_rate: int = 48000
    shot_peak: float = 0.8  # full scale = 1
    shot_peak_jitter: float = 0.15  # relative spread of loudness between shots
    echo_delays_s: tuple[float, ...] = (0.07, 0.16, 0.31)
    echo_gains: tuple[float, ...] = (0.45, 0.3, 0.15)  # amplitude relative to the blast, before low-pass
    ring_delay_s: float = 0.1  # steel plate rings when the pellets arrive
    ring_gain: float = 0.12
    noise_rms: float = 0.01  # background hiss + wind
    chatter_rms: float = 0.02  # crowd and announcer: slow, loud-ish bursts


def _gunshot(sr: int, rng: np.random.Generator) -> np.ndarray:
    """One muzzle blast: instant rise, N-wave, then a ~20 ms decaying noise tail."""
    n = int(0.25 * sr)
    t = np.arange(n) / sr
    nwave = np.where(t < 0.0015, 1.0 - 2.0 * t / 0.0015, 0.0)
    tail = rng.normal(0.0, 1.0, n) * np.exp(-t / 0.02) * 0.6
    pulse = nwave + tail
    return pulse / np.max(np.abs(pulse))


def synthesize(shot_times: np.ndarray, duration_s: float, settings: SoundSettings = SoundSettings(), seed: int = 0) -> np.ndarray:
    """Mono samples in [-1, 1] for ``duration_s`` with shots whose sound starts at ``shot_times``."""
    sr = settings.sample_rate
    rng = np.random.default_rng(seed)
    n = int(round(duration_s * sr))
    out = np.zeros(n)
    lowpass = butter(2, 2500.0, btype="low", fs=sr, output="sos")

    def add(sig: np.ndarray, t0: float) -> None:
        i0 = int(round(t0 * sr))
        if i0 >= n or i0 + sig.size <= 0:
            return
        a, b = max(i0, 0), min(i0 + sig.size, n)
        out[a:b] += sig[a - i0 : b - i0]

    for t_shot in np.asarray(shot_times, dtype=float):
        gain = settings.shot_peak * (1.0 + settings.shot_peak_jitter * rng.uniform(-1, 1))
        blast = _gunshot(sr, rng) * gain
        add(blast, t_shot)
        for delay, g in zip(settings.echo_delays_s, settings.echo_gains):
            add(sosfilt(lowpass, blast) * g, t_shot + delay)
        tr = np.arange(int(0.6 * sr)) / sr
        ring = np.sin(2 * np.pi * rng.uniform(700, 1100) * tr) * np.exp(-tr / 0.15) * settings.ring_gain
        add(ring, t_shot + settings.ring_delay_s)

    # Background: white hiss, low wind rumble, and slowly modulated chatter.
    out += rng.normal(0.0, settings.noise_rms, n)
    wind = sosfilt(butter(2, 40.0, btype="low", fs=sr, output="sos"), rng.normal(0.0, 1.0, n))
    out += wind / (np.std(wind) + 1e-12) * settings.noise_rms
    chatter = sosfilt(butter(2, [300.0, 3000.0], btype="band", fs=sr, output="sos"), rng.normal(0.0, 1.0, n))
    swell = 0.5 + 0.5 * np.sin(2 * np.pi * 0.7 * np.arange(n) / sr + rng.uniform(0, 6.28))
    out += chatter / (np.std(chatter) + 1e-12) * settings.chatter_rms * swell
    return np.clip(out, -1.0, 1.0)
