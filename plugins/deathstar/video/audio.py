"""Shot times from a sound track: envelope, threshold, refractory period, echo test, onset.

The paper found shots with "a simple volume thresholding algorithm". On a
range a plain threshold also fires on echoes (the same blast arriving again
60-400 ms later, quieter) and on the plate's ring. So:

1. high-pass (removes wind rumble and handling noise) and take a 1 ms RMS
   envelope, centred so it does not lag;
2. threshold at the larger of ``k_noise`` robust noise sigmas above the
   noise floor and ``rel_peak`` of the loudest blast;
3. after a detection ignore the envelope for ``refractory_s``;
4. a candidate that arrives within ``echo_window_s`` of an earlier shot and
   peaks below ``echo_ratio`` of it is that shot's echo, not a shot (shots by
   one shooter at one target are about equally loud);
5. the onset is refined backwards from the threshold crossing to where the
   envelope first rose above the noise floor (a few samples at 48 kHz).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import butter, sosfiltfilt

MAD_TO_SIGMA = 1.4826


@dataclass(frozen=True)
class ShotSettings:
    highpass_hz: float = 100.0  # above wind rumble and handling noise, below most of the blast
    envelope_ms: float = 1.0
    k_noise: float = 8.0
    rel_peak: float = 0.25
    refractory_s: float = 0.1
    echo_window_s: float = 0.6
    echo_ratio: float = 0.6
    onset_k_noise: float = 4.0
    max_onset_search_ms: float = 15.0


@dataclass(frozen=True)
class Shot:
    t: float  # onset, seconds on the clock of the samples (plus offset)
    peak: float  # envelope peak, full scale = 1


@dataclass(frozen=True)
class ShotReport:
    shots: list[Shot]
    echoes_rejected: list[Shot]
    threshold: float
    noise_floor: float


def envelope(x: np.ndarray, rate: int, s: ShotSettings) -> np.ndarray:
    sos = butter(4, s.highpass_hz, btype="high", fs=rate, output="sos")
    y = sosfiltfilt(sos, np.asarray(x, dtype=float))
    win = max(1, int(round(s.envelope_ms * 1e-3 * rate)))
    kernel = np.ones(win) / win
    return np.sqrt(np.convolve(y * y, kernel, mode="same"))


def detect_shots(x: np.ndarray, rate: int, offset_s: float = 0.0, settings: ShotSettings = ShotSettings()) -> ShotReport:
    """Shots in mono samples ``x`` at ``rate`` Hz; times are ``offset_s + i / rate``."""
    s = settings
    env = envelope(x, rate, s)
    if env.size == 0:
        return ShotReport([], [], float("nan"), float("nan"))
    floor = float(np.median(env))
    sigma = MAD_TO_SIGMA * float(np.median(np.abs(env - floor))) + 1e-12
    thr = max(floor + s.k_noise * sigma, s.rel_peak * float(env.max()))
    above = env > thr
    rises = np.flatnonzero(above[1:] & ~above[:-1]) + 1
    if above[0]:
        rises = np.concatenate([[0], rises])
    refractory = int(round(s.refractory_s * rate))
    peak_span = int(round(0.02 * rate))
    onset_level = floor + s.onset_k_noise * sigma
    max_back = int(round(s.max_onset_search_ms * 1e-3 * rate))

    shots: list[tuple[int, float]] = []
    echoes: list[tuple[int, float]] = []
    last = -refractory - 1
    for i in rises:
        if i - last <= refractory:
            continue
        peak = float(env[i : i + peak_span].max())
        louder_before = [p for j, p in shots if 0 < i - j <= s.echo_window_s * rate and peak < s.echo_ratio * p]
        last = i
        # Walk back from the crossing to where the envelope left the noise floor.
        j = i
        stop = max(0, i - max_back)
        while j > stop and env[j - 1] > onset_level:
            j -= 1
        if louder_before:
            echoes.append((j, peak))
        else:
            shots.append((j, peak))

    def as_shots(items):
        return [Shot(offset_s + j / rate, p) for j, p in items]

    return ShotReport(as_shots(shots), as_shots(echoes), thr, floor)
