"""The compiled integrators (numba): the one kernel of deathstar.eom, on scalars.

A numpy call costs ~1 us whatever its size, so the numpy reference
integrator is dominated by Python overhead for small N and by memory traffic
for large N. Here numba compiles the kernel itself (no second copy of the
EOM) into two integrators:

- :func:`step_c`, one step of one trial, the real-time path (deathstar.live);
- :func:`_block_c`, the step/sample loop of a batch: a block of trials
  advances in lockstep on the shared step grid, each taking exactly its own
  sub-steps (split at its own departures). The loop over the block's trials
  has no calls in it (polynomial sin/cos, deathstar.sincos), so LLVM
  vectorises it; libm's sin/cos cannot be. Blocks run in parallel.

Without numba the decorators do nothing and everything runs as Python
(correct, slow); :func:`deathstar.integrate.simulate` then prefers the numpy
path. Both integrators agree to round-off.
"""

from __future__ import annotations

import math
import threading
from collections import namedtuple

import numpy as np

from . import eom, schedule, sincos, stepping
from .eom import ARM_COS, ARM_SIN, N_PLATES
from .params import EXTRA_TORQUE_FIELDS, PARAM_VECTOR, ROW, StarConsts, param_vector, star_consts
from .sincos import SINCOS_POLY_MAX
from .stepping import EPS_T, METHOD_CODES

try:  # pragma: no cover - exercised by whichever branch is installed
    import numba as _numba

    # numba's default error model checks every division for zero (to raise
    # ZeroDivisionError), and that branch stops vectorisation; the numpy model
    # gives inf/nan instead, which the divergence check then reports.
    _njit = _numba.njit(cache=True, fastmath=False, error_model="numpy")
    _njit_inline = _numba.njit(cache=True, fastmath=False, error_model="numpy", inline="always")
    _njit_parallel = _numba.njit(cache=True, fastmath=False, error_model="numpy", parallel=True)
    _prange = _numba.prange
    HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    HAVE_NUMBA = False

    def _njit(fn):
        return fn

    _njit_inline = _njit_parallel = _njit
    _prange = range

BLOCK = 64  # trials advanced in lockstep by one thread
_kernel = _njit(eom.accel_kernel)
_viscous = _njit(eom.viscous_torques)
_extra = _njit(eom.extra_torques)
_M_PLATE = ROW.m_plate  # the parameter matrix's row of the plate mass
_EXTRA_ROWS = np.array([getattr(ROW, f) for f in EXTRA_TORQUE_FIELDS], dtype=np.int64)
sincos_c = _njit(sincos.sincos_poly)
_mass_fraction = _njit(schedule.mass_fraction)
_hermite_weights = _njit(stepping.hermite_weights)


# ---------------------------------------------------------------------------
# One trial: right-hand side and one step (scalars and tuples only: arrays
# would bring reference counting into the batch loop and stop vectorisation)
# ---------------------------------------------------------------------------


@_njit_inline
def _deriv(x, sums, k, poly, extra):
    """dx/dt of state x = (th1, th1', th2, th2') with plate sums (P0, A, B), parameters k (StarConsts).

    ``poly``: the polynomial sin/cos instead of libm's (same to 2 ulp);
    ``extra``: add the torques beyond the viscous ones (Coulomb, drag, star bearing: eom.extra_torques;
    tanh is a third of the cost, so they are skipped when all are zero).
    """
    th1, w1, th2, w2 = x
    d = th1 - th2
    if poly:
        s1, c1 = sincos_c(th1)
        sd, cd = sincos_c(d)
    else:
        s1, c1 = math.sin(th1), math.cos(th1)
        sd, cd = math.sin(d), math.cos(d)
    Q1, Q2 = _viscous(w1, w2, k)
    if extra:
        q1, q2 = _extra(w1, w2, k)
        Q1 += q1
        Q2 += q2
    a1, a2 = _kernel((c1, s1, cd, sd), w1, w2, sums, (Q1, Q2), k)
    return w1, a1, w2, a2


@_njit
def _plate_sums(t_stage, t_mid, deps, row, ramp, m_plate):
    """(P0, A, B) of trial ``row`` of deps (N, 5) with the masses in effect at (t_stage, t_mid)
    (a row index, not a row view: a view costs an allocation on every call)."""
    P0 = 0.0
    A = 0.0
    B = 0.0
    for q in range(N_PLATES):
        m = m_plate * _mass_fraction(t_stage, t_mid, deps[row, q], ramp)
        P0 += m
        A += m * ARM_COS[q]
        B += m * ARM_SIN[q]
    return P0, A, B


@_njit
def _stage_sums(t, h, deps, row, ramp, m_plate):
    """Plate sums at a sub-step's start, middle and end. Instant drops are decided at the
    middle (a sub-step ending exactly on a departure keeps the old mass), so the three are
    equal unless the mass ramps."""
    t_mid = t + 0.5 * h
    start = _plate_sums(t, t_mid, deps, row, ramp, m_plate)
    if ramp > 0.0:
        return start, _plate_sums(t_mid, t_mid, deps, row, ramp, m_plate), _plate_sums(t + h, t_mid, deps, row, ramp, m_plate)
    return start, start, start


@_njit_inline
def _axpy(x, c, f):
    return x[0] + c * f[0], x[1] + c * f[1], x[2] + c * f[2], x[3] + c * f[3]


@_njit
def step_c(x, t, h, deps, ramp, k, method):
    """One step of one trial from (t, x), 4-tuples: returns (x_new, f(t, x)).

    ``deps`` (1, 5) departure start times, ``k`` a StarConsts. The step must
    not straddle a departure (split it there, as the integrators do). The
    schemes of deathstar.stepping on scalars, as :func:`_steps_block` writes
    them across a block: the batch cannot use this per-trial form (a loop
    taking each trial through whole steps does not vectorise: ~2x slower per
    CPU-second), and the live path on a block of one compiled ~5x slower
    cold (29 s against 6 s under load) for no gain.
    """
    extra = _consts_have_extra(k)
    s_start, s_mid, s_end = _stage_sums(t, h, deps, 0, ramp, k.m_plate)
    k1 = _deriv(x, s_start, k, False, extra)
    if method == 0:  # rk4
        hh = 0.5 * h
        k2 = _deriv(_axpy(x, hh, k1), s_mid, k, False, extra)
        k3 = _deriv(_axpy(x, hh, k2), s_mid, k, False, extra)
        k4 = _deriv(_axpy(x, h, k3), s_end, k, False, extra)
        h6 = h / 6.0
        return (x[0] + h6 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]), x[1] + h6 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
                x[2] + h6 * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]), x[3] + h6 * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3])), k1
    k2 = _deriv(_axpy(x, h, k1), s_end, k, False, extra)  # heun
    hh = 0.5 * h
    return (x[0] + hh * (k1[0] + k2[0]), x[1] + hh * (k1[1] + k2[1]), x[2] + hh * (k1[2] + k2[2]), x[3] + hh * (k1[3] + k2[3])), k1


def substep(x: np.ndarray, t: float, h: float, departures: np.ndarray, ramp: float, prm: np.ndarray, method: str = "rk4") -> np.ndarray:
    """:func:`step_c` from Python: ``x`` (4,), ``departures`` (5,), ``prm`` from
    :func:`deathstar.params.param_vector`. Returns the new state (4,)."""
    deps = np.ascontiguousarray(departures, dtype=float).reshape(1, N_PLATES)
    new, _ = step_c(tuple(float(v) for v in x), float(t), float(h), deps, float(ramp), star_consts(prm), METHOD_CODES[method])
    return np.array(new)


# ---------------------------------------------------------------------------
# A block of trials in lockstep: the step/sample loop
# ---------------------------------------------------------------------------


# Work arrays of a block's step: step lengths h (W,), a zero slope Z and the stage slopes
# K1..K4 and new states Yn (4, W).
_Work = namedtuple("_Work", "h Z K1 K2 K3 K4 Yn")


@_njit
def _work(n):
    return _Work(np.zeros(n), np.zeros((4, n)), np.empty((4, n)), np.empty((4, n)), np.empty((4, n)), np.empty((4, n)), np.empty((4, n)))


@_njit_inline
def _consts(P, i):
    """Trial i's parameters from the (len(PARAM_VECTOR), W) matrix (row r holds StarConsts field r)."""
    return StarConsts(P[0, i], P[1, i], P[2, i], P[3, i], P[4, i], P[5, i], P[6, i], P[7, i], P[8, i], P[9, i], P[10, i],
                      P[11, i], P[12, i], P[13, i], P[14, i], P[15, i])


assert len(PARAM_VECTOR) == 16, "_consts lists every row of the parameter matrix by hand (numba takes no *args here)"


@_njit
def step_live(x0, x1, x2, x3, t, h, deps, ramp, P, method):
    """:func:`step_c` for the live path (deathstar.live): floats and arrays in, the new state out.

    ``P`` is the (len(PARAM_VECTOR), 1) parameter matrix. numba types a tuple
    argument in Python on every call (the 16-field StarConsts ~1 us, the
    returned pair of tuples more); floats and arrays it types in C.
    """
    return step_c((x0, x1, x2, x3), t, h, deps, ramp, _consts(P, 0), method)[0]


@_njit_inline
def _consts_have_extra(k):
    """Does a trial (StarConsts) use any torque beyond the viscous ones (EXTRA_TORQUE_FIELDS)?"""
    return (k.tau_c1 != 0.0 or k.tau_c2 != 0.0 or k.drag1 != 0.0 or k.drag2 != 0.0
            or k.bearing_b != 0.0 or k.bearing_tau_c != 0.0 or k.bearing_drag != 0.0)


assert EXTRA_TORQUE_FIELDS == ("tau_c1", "tau_c2", "drag1", "drag2", "bearing_b", "bearing_tau_c", "bearing_drag")


@_njit_inline
def _has_extra(P, i):
    """Does trial i use any torque beyond the viscous ones (rows of EXTRA_TORQUE_FIELDS)?"""
    for r in _EXTRA_ROWS:
        if P[r, i] != 0.0:
            return True
    return False


@_njit_inline
def _stage_loop(Y, Kp, frac, h, S, s_row, P, Kout, poly, extra):
    """Kout = f(Y + frac * h * Kp) for every trial of a block; plate sums in rows s_row.. of S."""
    for i in range(Y.shape[1]):
        c = frac * h[i]
        x = (Y[0, i] + c * Kp[0, i], Y[1, i] + c * Kp[1, i], Y[2, i] + c * Kp[2, i], Y[3, i] + c * Kp[3, i])
        sums = (S[s_row, i], S[s_row + 1, i], S[s_row + 2, i])
        Kout[0, i], Kout[1, i], Kout[2, i], Kout[3, i] = _deriv(x, sums, _consts(P, i), poly, extra)


@_njit
def _stage_fast(Y, Kp, frac, h, S, s_row, P, Kout):
    """:func:`_stage_loop` in the common case, flags as constants: the compiler drops the
    branches and vectorises (a loop with runtime flags would be if-converted, and every
    trial would pay for libm and tanh)."""
    _stage_loop(Y, Kp, frac, h, S, s_row, P, Kout, True, False)


@_njit
def _stage_any(Y, Kp, frac, h, S, s_row, P, Kout, poly, extra):
    _stage_loop(Y, Kp, frac, h, S, s_row, P, Kout, poly, extra)


@_njit_inline
def _stage(Y, Kp, frac, h, S, s_row, P, Kout, poly, extra):
    if poly and not extra:
        _stage_fast(Y, Kp, frac, h, S, s_row, P, Kout)
    else:
        _stage_any(Y, Kp, frac, h, S, s_row, P, Kout, poly, extra)


@_njit
def _steps_block(Y, S, P, W, method, poly, extra, ramps):
    """W.Yn = one step (length W.h) of every trial of the block, W.K1 = f at its start.

    S (9, W): plate sums at the stage times (start, middle, end; :func:`_stage_sums`);
    without ramps (``ramps`` False) only the first three rows, the same at every stage.
    The schemes of deathstar.stepping, one stage at a time across the block: a loop
    that takes each trial through a whole step instead does not vectorise (measured
    2.1x slower per CPU-second on the batch benchmark).
    """
    h, Z, K1, K2, K3, K4, Yn = W
    mid, end = (3, 6) if ramps else (0, 0)
    _stage(Y, Z, 0.0, h, S, 0, P, K1, poly, extra)
    if method == 0:  # rk4
        _stage(Y, K1, 0.5, h, S, mid, P, K2, poly, extra)
        _stage(Y, K2, 0.5, h, S, mid, P, K3, poly, extra)
        _stage(Y, K3, 1.0, h, S, end, P, K4, poly, extra)
        for c in range(4):
            for i in range(Y.shape[1]):
                Yn[c, i] = Y[c, i] + h[i] / 6.0 * (K1[c, i] + 2.0 * K2[c, i] + 2.0 * K3[c, i] + K4[c, i])
    else:  # heun
        _stage(Y, K1, 1.0, h, S, end, P, K2, poly, extra)
        for c in range(4):
            for i in range(Y.shape[1]):
                Yn[c, i] = Y[c, i] + 0.5 * h[i] * (K1[c, i] + K2[c, i])


@_njit
def _start_block(t_out, bps, x0, Y, ptr, jj, out):
    """State at t = 0; breakpoints at or before 0 have happened; samples at t <= 0 are x0."""
    for i in range(x0.shape[0]):
        while ptr[i] < bps.shape[1] and bps[i, ptr[i]] <= 0.0:
            ptr[i] += 1
        for c in range(4):
            Y[c, i] = x0[i, c]
        while jj[i] < t_out.size and t_out[jj[i]] <= 0.0:
            for c in range(4):
                out[i, jj[i], c] = x0[i, c]
            jj[i] += 1


@_njit
def _check_finite(Y, alive, ok, out, jj):
    """Mark trials whose state is non-finite (rest of their samples NaN); True when every
    live trial has all its samples."""
    done = True
    for i in range(Y.shape[1]):
        if alive[i]:
            if not (math.isfinite(Y[0, i]) and math.isfinite(Y[1, i]) and math.isfinite(Y[2, i]) and math.isfinite(Y[3, i])):
                out[i, jj[i]:, :] = np.nan
                ok[i] = False
                alive[i] = False
            elif jj[i] < out.shape[1]:
                done = False
    return done


@_njit
def _use_poly(poly_trig, Y, alive):
    """Polynomial trig for the whole block unless a live trial's angle has left its range."""
    if not poly_trig:
        return False
    for i in range(Y.shape[1]):
        if alive[i] and not (abs(Y[0, i]) < SINCOS_POLY_MAX and abs(Y[0, i] - Y[2, i]) < SINCOS_POLY_MAX):
            return False
    return True


@_njit
def _block_sums(S, t, h, deps, ramps, P, ramped):
    """Plate sums of every trial's sub-step (t, t + h): at its start, middle and end in rows 0-8
    of S with ramps, else rows 0-2 (the same at every stage). One call per sub-step for the block."""
    for i in range(t.size):
        if ramped:
            (S[0, i], S[1, i], S[2, i]), (S[3, i], S[4, i], S[5, i]), (S[6, i], S[7, i], S[8, i]) = _stage_sums(
                t[i], h[i], deps, i, ramps[i], P[_M_PLATE, i])
        else:
            S[0, i], S[1, i], S[2, i] = _plate_sums(t[i], t[i] + 0.5 * h[i], deps, i, 0.0, P[_M_PLATE, i])


@_njit
def _block_c(t_out, bps, deps, ramps, x0, prms, method, dt, out, ok, poly_trig):
    """Integrate the trials of one block in lockstep on the grid k*dt, each splitting its
    steps at its own breakpoints bps (n, 10); fills out (n, M, 4) and ok (n,)."""
    # The per-trial sub-step and sample loops are written out here, not in helpers: a helper taking
    # the block's arrays pays their reference counts per trial and sub-step (measured:
    # 17-25 % less batch throughput, single-thread A/B against the inline loop).
    W = deps.shape[0]
    m = t_out.size
    nb = bps.shape[1]
    P = np.ascontiguousarray(prms.T)
    extra = False
    ramped = False
    for i in range(W):
        extra = extra or _has_extra(P, i)
        ramped = ramped or ramps[i] > 0.0
    ptr = np.zeros(W, dtype=np.int64)
    jj = np.zeros(W, dtype=np.int64)
    alive = np.ones(W, dtype=np.bool_)
    Y = np.empty((4, W))
    _start_block(t_out, bps, x0, Y, ptr, jj, out)
    t = np.zeros(W)
    S = np.empty((9, W))
    work = _work(W)
    h, K1, Yn = work.h, work.K1, work.Yn
    n_steps = int(math.ceil(t_out[m - 1] / dt - 1e-9))
    for k in range(n_steps):
        t_next = (k + 1) * dt
        poly = _use_poly(poly_trig, Y, alive)
        while True:
            active = False
            for i in range(W):
                h[i] = 0.0
                if alive[i]:
                    bp = bps[i, ptr[i]] if ptr[i] < nb else np.inf
                    hi = min(bp, t_next) - t[i]
                    if hi > 0.0:
                        h[i] = hi
                        active = True
            if not active:
                break
            _block_sums(S, t, h, deps, ramps, P, ramped)
            _steps_block(Y, S, P, work, method, poly, extra, ramped)
            for i in range(W):
                if not h[i] > 0.0:
                    continue
                stop = t[i] + h[i]
                hi = h[i]
                j = jj[i]
                have_f1 = False
                f10 = f11 = f12 = f13 = 0.0
                while j < m and t_out[j] <= stop + EPS_T:
                    if abs(stop - t_out[j]) <= EPS_T:
                        for c in range(4):
                            out[i, j, c] = Yn[c, i]
                    else:
                        if not have_f1:
                            kk = _consts(P, i)
                            sums = _plate_sums(stop, t[i] + 0.5 * hi, deps, i, ramps[i], P[_M_PLATE, i])
                            f10, f11, f12, f13 = _deriv((Yn[0, i], Yn[1, i], Yn[2, i], Yn[3, i]), sums, kk, poly, extra)
                            have_f1 = True
                        s = min(max((t_out[j] - t[i]) / hi, 0.0), 1.0)
                        h00, h10, h01, h11 = _hermite_weights(s, hi)
                        out[i, j, 0] = h00 * Y[0, i] + h10 * K1[0, i] + h01 * Yn[0, i] + h11 * f10
                        out[i, j, 1] = h00 * Y[1, i] + h10 * K1[1, i] + h01 * Yn[1, i] + h11 * f11
                        out[i, j, 2] = h00 * Y[2, i] + h10 * K1[2, i] + h01 * Yn[2, i] + h11 * f12
                        out[i, j, 3] = h00 * Y[3, i] + h10 * K1[3, i] + h01 * Yn[3, i] + h11 * f13
                    j += 1
                jj[i] = j
                for c in range(4):
                    Y[c, i] = Yn[c, i]
                t[i] = stop
                while ptr[i] < nb and bps[i, ptr[i]] <= t[i]:
                    ptr[i] += 1
        if _check_finite(Y, alive, ok, out, jj):
            break


@_njit_parallel
def _blocks_c(t_out, bps, deps, ramps, x0, prms, method, dt, out, ok, poly_trig, block):
    n_blocks = (deps.shape[0] + block - 1) // block
    for b in _prange(n_blocks):
        lo = b * block
        hi = min(lo + block, deps.shape[0])
        _block_c(t_out, bps[lo:hi], deps[lo:hi], ramps[lo:hi], x0[lo:hi], prms[lo:hi], method, dt, out[lo:hi], ok[lo:hi], poly_trig)


def use_threads(n: int | None) -> int:
    """Let this thread's parallel batch calls use at most ``n`` numba threads (None: leave as is);
    returns the number in effect. A Dask worker's share of its machine's cores (motorlab.cluster):
    the setting is per calling thread, and a worker runs its tasks in its own thread."""
    if not HAVE_NUMBA:
        return 1
    if n:
        _numba.set_num_threads(max(1, min(int(n), _numba.config.NUMBA_NUM_THREADS)))
    return int(_numba.get_num_threads())


# numba's default (workqueue) thread pool must not be entered from two threads at
# once; the host, sensors and analysis may all simulate, so parallel calls queue here.
_PARALLEL_LOCK = threading.Lock()
_PARALLEL_MIN_TRIALS = 4  # below this, starting the thread pool costs more than it saves


def simulate_compiled(t_out, sched, p, x, method_code, dt, lockstep=True):
    """States (N, M, 4) and a finite-flag per trial (N,). ``lockstep``: blocks of BLOCK trials
    with polynomial trig (vectorised, the default for N >= 4); False: blocks of one trial
    with libm (the benchmark's baseline layout)."""
    n = sched.n
    out = np.empty((n, t_out.size, 4))
    ok = np.ones(n, dtype=np.bool_)
    deps = np.ascontiguousarray(sched.departures, dtype=float)
    ramps = np.ascontiguousarray(np.broadcast_to(sched.ramp, (n,)), dtype=float)
    bps = np.ascontiguousarray(schedule.PlateSchedule(deps, ramps).breakpoints())
    args = (t_out, bps, deps, ramps, np.ascontiguousarray(x), np.ascontiguousarray(param_vector(p)), method_code, dt, out, ok)
    if n < _PARALLEL_MIN_TRIALS:
        _block_c(*args, False)
    else:
        with _PARALLEL_LOCK:
            _blocks_c(*args, lockstep, BLOCK if lockstep else 1)
    return out, ok
