"""The numeric EOM against an independent symbolic derivation.

sympy builds the Lagrangian from the paper's Eqs. 4-6 (positions, potential
and kinetic energy; velocities by differentiating the positions, not from
Eq. 7/8) with five arbitrary plate masses, adds the spec's extension terms
(hinge arm as a uniform rod; Coulomb friction) and its library terms
(quadratic drag, star-bearing terms in th1' - th2'), and applies Lagrange's
equations with the Eq. 3 damping. Mass matrix and remaining terms are
evaluated at random states, masses and parameters and the 2x2 system is
solved numerically; dynamics.accelerations must agree to ~1e-10.
"""

import math

import numpy as np
import pytest
import sympy as sp

from deathstar import dynamics

N_PLATES = 5


@pytest.fixture(scope="module")
def symbolic():
    t = sp.symbols("t")
    L1, L2, m_st, J, g, m_arm, b1, b2, tc1, tc2 = sp.symbols("L1 L2 m_st J_st g m_arm b1 b2 tau_c1 tau_c2", real=True)
    dr1, dr2, bb, btc, bdr = sp.symbols("drag1 drag2 bearing_b bearing_tau_c bearing_drag", real=True)
    m = sp.symbols("m1:6", real=True)
    th1, th2 = sp.Function("th1")(t), sp.Function("th2")(t)
    alpha = 2 * sp.pi / 5
    x_st, y_st = -L2 * sp.cos(th2), -L2 * sp.sin(th2)
    xs = [x_st - L1 * sp.sin(th1 + i * alpha) for i in range(N_PLATES)]
    ys = [y_st + L1 * sp.cos(th1 + i * alpha) for i in range(N_PLATES)]
    d = lambda e: sp.diff(e, t)  # noqa: E731
    T = sp.Rational(1, 2) * J * d(th1) ** 2 + sp.Rational(1, 2) * m_st * (d(x_st) ** 2 + d(y_st) ** 2)
    T += sum(sp.Rational(1, 2) * m[i] * (d(xs[i]) ** 2 + d(ys[i]) ** 2) for i in range(N_PLATES))
    T += sp.Rational(1, 2) * (m_arm * L2**2 / 3) * d(th2) ** 2  # spec: arm_inertia
    V = m_st * g * y_st + sum(m[i] * g * ys[i] for i in range(N_PLATES)) - m_arm * g * (L2 / 2) * sp.sin(th2)
    Lag = T - V
    eps = dynamics.COULOMB_EPS
    Q = [-b1 * d(th1) - tc1 * sp.tanh(d(th1) / eps), -(b1 + b2) * d(th2) - tc2 * sp.tanh(d(th2) / eps)]
    # library terms, from the spec's table: drag on each coordinate, and the star bearing in w = th1' - th2'
    Q = [Q[0] - dr1 * d(th1) * sp.Abs(d(th1)), Q[1] - dr2 * d(th2) * sp.Abs(d(th2))]
    w = d(th1) - d(th2)
    B = bb * w + btc * sp.tanh(w / eps) + bdr * w * sp.Abs(w)
    Q = [Q[0] - B, Q[1] + B]
    q = [th1, th2]
    EL = [d(sp.diff(Lag, d(qk))) - sp.diff(Lag, qk) - Qk for qk, Qk in zip(q, Q)]
    a1s, a2s, w1s, w2s, q1s, q2s = sp.symbols("a1 a2 w1 w2 q1 q2")
    subs = {sp.diff(th1, t, 2): a1s, sp.diff(th2, t, 2): a2s}
    EL = [e.subs(subs) for e in EL]
    subs = {d(th1): w1s, d(th2): w2s}
    EL = [e.subs(subs) for e in EL]
    EL = [e.subs({th1: q1s, th2: q2s}) for e in EL]
    M = sp.Matrix([[sp.diff(e, a) for a in (a1s, a2s)] for e in EL])
    rest = sp.Matrix([e.subs({a1s: 0, a2s: 0}) for e in EL])
    args = (q1s, w1s, q2s, w2s, *m, L1, L2, m_st, J, g, m_arm, b1, b2, tc1, tc2, dr1, dr2, bb, btc, bdr)
    energy = (T + V).subs({d(th1): w1s, d(th2): w2s}).subs({th1: q1s, th2: q2s})
    return sp.lambdify(args, M, "numpy"), sp.lambdify(args, rest, "numpy"), sp.lambdify(args, energy, "numpy")


def _random_case(rng):
    x = np.array([rng.uniform(-4, 4), rng.uniform(-6, 6), rng.uniform(-1, 4), rng.uniform(-6, 6)])
    masses = rng.uniform(0, 5, N_PLATES) * (rng.random(N_PLATES) < 0.7)
    p = dynamics.StarParams(
        L1=rng.uniform(0.3, 1.2), L2=rng.uniform(0.3, 1.5), b1=rng.uniform(0, 3), b2=rng.uniform(0, 3),
        m_st=rng.uniform(5, 40), m_plate=1.0, J_st=rng.uniform(0.1, 3), g=rng.uniform(5, 12),
        tau_c1=rng.uniform(0, 1) * (rng.random() < 0.5), tau_c2=rng.uniform(0, 1) * (rng.random() < 0.5),
        arm_mass=rng.uniform(0, 5) * (rng.random() < 0.5),
        drag1=rng.uniform(0, 0.5) * (rng.random() < 0.5), drag2=rng.uniform(0, 2) * (rng.random() < 0.5),
        bearing_b=rng.uniform(0, 2) * (rng.random() < 0.5), bearing_tau_c=rng.uniform(0, 1) * (rng.random() < 0.5),
        bearing_drag=rng.uniform(0, 0.5) * (rng.random() < 0.5),
    )
    return x, masses, p


def _sym_args(x, masses, p):
    return (*x, *masses, p.L1, p.L2, p.m_st, p.J_st, p.g, p.arm_mass, p.b1, p.b2, p.tau_c1, p.tau_c2,
            p.drag1, p.drag2, p.bearing_b, p.bearing_tau_c, p.bearing_drag)


def test_numeric_eom_equals_symbolic_derivation(symbolic):
    M_f, rest_f, _ = symbolic
    rng = np.random.default_rng(20160718)
    worst = 0.0
    for _ in range(200):
        x, masses, p = _random_case(rng)
        args = _sym_args(x, masses, p)
        M = np.array(M_f(*args), dtype=float)
        rest = np.array(rest_f(*args), dtype=float).ravel()
        a_sym = np.linalg.solve(M, -rest)
        a1, a2 = dynamics.accelerations(x[None, :], masses[None, :], p)
        a_num = np.array([a1[0], a2[0]])
        scale = np.abs(a_sym).max() + 1.0
        worst = max(worst, float(np.abs(a_num - a_sym).max() / scale))
    assert worst < 1e-10, f"numeric EOM differ from the symbolic derivation by {worst:.2e} (relative)"


def test_compiled_path_equals_symbolic_derivation(symbolic):
    """The numba step path runs the same kernel: its derivative through substep agrees too."""
    M_f, rest_f, _ = symbolic
    rng = np.random.default_rng(7)
    for _ in range(50):
        x, masses, p = _random_case(rng)
        # The compiled path has one m_plate per trial: attached plates all get the same mass.
        mp = float(masses.max()) if masses.max() > 0 else 1.0
        on = masses > 0
        masses_eq = np.where(on, mp, 0.0)
        args = _sym_args(x, masses_eq, p)
        a_sym = np.linalg.solve(np.array(M_f(*args), float), -np.array(rest_f(*args), float).ravel())
        dep = np.where(on, np.inf, -1.0)
        prm = dynamics.param_vector(p.with_(m_plate=mp))
        h = 1e-8  # one tiny Heun step: (x_new - x) / h -> f(x) + O(h)
        xn = dynamics.substep(x, 0.0, h, dep, 0.0, prm, "heun")
        slope = (xn - x) / h
        assert np.allclose(slope[[1, 3]], a_sym, rtol=1e-5, atol=1e-5 * (np.abs(a_sym).max() + 1))


def test_energy_equals_symbolic_T_plus_V(symbolic):
    _, _, E_f = symbolic
    rng = np.random.default_rng(3)
    for _ in range(50):
        x, masses, p = _random_case(rng)
        e_sym = float(E_f(*_sym_args(x, masses, p)))
        e_num = float(dynamics.energy(x[None, :], masses[None, :], p)[0])
        assert math.isclose(e_num, e_sym, rel_tol=1e-11, abs_tol=1e-9 * (abs(e_sym) + 1))
