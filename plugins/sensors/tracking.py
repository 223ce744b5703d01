"""Kalman tracking of the laser spot (filterpy, constant-velocity model).

* ``AimTracker``: online tracker for a continuous-laser aim trace. Each
  camera frame is a predict to that frame's time, then an update when the
  spot was seen; a dropped frame (or a frame with no spot) is a predict only.
* ``smooth_trace``: the same model run forward over a whole recording and
  smoothed backwards (Rauch-Tung-Striebel), for offline aim analysis.
* ``refine_pulse``: a pulse's frames smoothed back to its first frame: the
  refined onset position with its 1-sigma uncertainty.

State ``[x, y, vx, vy]`` (px, px/s). The process noise is white
acceleration with spectral density ``accel_psd`` ((px/s^2)^2 per Hz).
filterpy 2.0.0's ``batch_filter`` breaks on measurements shaped (n, 2), so
they go in as a list of (2, 1) columns (None where there is none).
"""

from __future__ import annotations

import numpy as np
from filterpy.kalman import KalmanFilter

H_POS = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0]])


def transition(dt: float) -> np.ndarray:
    F = np.eye(4)
    F[0, 2] = F[1, 3] = dt
    return F


def process_noise(dt: float, accel_psd: float) -> np.ndarray:
    """Discrete white-noise-acceleration covariance for one step of ``dt`` s."""
    q = np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]]) * accel_psd
    Q = np.zeros((4, 4))
    for i in (0, 1):
        Q[np.ix_([i, i + 2], [i, i + 2])] = q
    return Q


def _new_filter(z0, meas_sd: float, v_sd: float) -> KalmanFilter:
    kf = KalmanFilter(dim_x=4, dim_z=2)
    kf.x = np.array([[z0[0]], [z0[1]], [0.0], [0.0]])
    kf.P = np.diag([meas_sd**2, meas_sd**2, v_sd**2, v_sd**2])
    kf.H = H_POS.copy()
    kf.R = np.eye(2) * meas_sd**2
    return kf


class AimTracker:
    """Online constant-velocity tracker; ``step(t_s, z)`` with z = (x, y) or None."""

    def __init__(self, meas_sd: float = 0.3, accel_psd: float = 5e5, v_sd: float = 500.0):
        self.meas_sd, self.accel_psd, self.v_sd = meas_sd, accel_psd, v_sd
        self.kf: KalmanFilter | None = None
        self.t: float | None = None
        self._fq: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # camera frames repeat a few dt values

    def _model(self, dt: float):
        key = int(round(dt * 1e6))
        fq = self._fq.get(key)
        if fq is None:
            if len(self._fq) > 64:
                self._fq.clear()
            fq = self._fq[key] = (transition(dt), process_noise(dt, self.accel_psd))
        return fq

    def step(self, t_s: float, z=None, meas_sd: float | None = None) -> np.ndarray | None:
        """Advance to ``t_s``; update with ``z`` if given. Returns [x, y, vx, vy] or None before the first spot."""
        if self.kf is None:
            if z is None:
                return None
            self.kf = _new_filter(z, meas_sd or self.meas_sd, self.v_sd)
            self.t = t_s
            return self.kf.x[:, 0].copy()
        dt = t_s - self.t
        if dt > 0:
            F, Q = self._model(dt)
            self.kf.predict(F=F, Q=Q)
            self.t = t_s
        if z is not None:
            R = None if meas_sd is None else np.eye(2) * meas_sd**2
            self.kf.update(np.asarray(z, float).reshape(2, 1), R=R)
        return self.kf.x[:, 0].copy()

    @property
    def position_sd(self) -> float:
        return float(np.sqrt(0.5 * (self.kf.P[0, 0] + self.kf.P[1, 1]))) if self.kf is not None else float("inf")


def smooth_trace(times_s, zs, meas_sd: float = 0.3, accel_psd: float = 5e5, v_sd: float = 500.0):
    """Forward Kalman filter + RTS smoother over a trace.

    ``zs``: N x 2 with NaN rows where the spot was not seen (dropped frames
    are predicted through). Returns (smoothed states N x 4, position sd N).
    """
    times_s = np.asarray(times_s, float)
    zs = np.asarray(zs, float).reshape(-1, 2)
    seen = np.isfinite(zs).all(axis=1)
    if not seen.any():
        raise ValueError("smooth_trace: no measurement in the trace")
    i0 = int(np.argmax(seen))
    kf = _new_filter(zs[i0], meas_sd, v_sd)
    n = len(times_s)
    dts = np.diff(times_s, prepend=times_s[i0])
    dts[: i0 + 1] = 0.0
    Fs = [transition(max(dt, 0.0)) for dt in dts]
    Qs = [process_noise(max(dt, 0.0), accel_psd) for dt in dts]
    meas = [zs[i].reshape(2, 1) if seen[i] and i >= i0 else None for i in range(n)]
    mu, cov, _, _ = kf.batch_filter(meas, Fs=Fs, Qs=Qs)
    xs, Ps, _, _ = kf.rts_smoother(mu, cov, Fs=Fs, Qs=Qs)
    xs = xs[:, :, 0] if xs.ndim == 3 else xs
    sd = np.sqrt(0.5 * (Ps[:, 0, 0] + Ps[:, 1, 1]))
    xs[:i0] = np.nan
    sd[:i0] = np.nan
    return xs, sd


def refine_pulse(track, accel_psd: float = 50.0, v_sd: float = 3.0):
    """Refined onset of a pulse from its per-frame observations.

    ``track``: [(t_ns, x, y, sd_px), ...] oldest first (``Hit.track``).
    Returns (x, y, position sd px, t_ns) at the first frame. A pulse held
    still averages down its frames' noise: during a 30-100 ms pulse the aim
    moves well under a pixel, hence the tight velocity prior (``v_sd`` px/s).
    Recoil-smeared frames are not in ``Hit.track`` (the latch leaves them out).
    """
    t = np.array([o[0] for o in track], float) * 1e-9
    zs = np.array([[o[1], o[2]] for o in track], float)
    sds = np.array([o[3] for o in track], float)
    if len(track) == 1:
        return float(zs[0, 0]), float(zs[0, 1]), float(sds[0]), int(track[0][0])
    kf = _new_filter(zs[0], float(sds[0]), v_sd)
    Fs, Qs, mu, cov = [], [], [], []
    for i in range(len(t)):
        dt = t[i] - t[i - 1] if i else 0.0
        F, Q = transition(dt), process_noise(dt, accel_psd)
        if i:
            kf.predict(F=F, Q=Q)
        kf.update(zs[i].reshape(2, 1), R=np.eye(2) * sds[i] ** 2)
        Fs.append(F)
        Qs.append(Q)
        mu.append(kf.x.copy())
        cov.append(kf.P.copy())
    xs, Ps, _, _ = kf.rts_smoother(np.array(mu), np.array(cov), Fs=Fs, Qs=Qs)
    x0 = xs[0].reshape(-1)
    sd = float(np.sqrt(0.5 * (Ps[0, 0, 0] + Ps[0, 1, 1])))
    return float(x0[0]), float(x0[1]), sd, int(track[0][0])
