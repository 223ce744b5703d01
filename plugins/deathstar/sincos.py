"""sin and cos as plain arithmetic, so the compiled batch loop can vectorise them.

Used by deathstar.compiled (the lockstep batch path) in place of libm's
opaque calls; tests/deathstar/test_batch_lockstep.py holds it to 2 ulp of libm.
"""

from __future__ import annotations

import math

# Cody-Waite split of pi/2 (fdlibm's pio2_1, pio2_2, pio2_3: 33 significant bits
# each, so n * pio2_1 and n * pio2_2 are exact for |n| < 2**20) and fdlibm's
# minimax coefficients of sin and cos on [-pi/4, pi/4] (error < 1 ulp there).
_TWO_OVER_PI = 6.36619772367581382433e-01
_PIO2_1 = 1.57079632673412561417e00
_PIO2_2 = 6.07710050630396597660e-11
_PIO2_3 = 2.02226624871116645580e-21
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11
SINCOS_POLY_MAX = 1.0e5  # rad; beyond (and for inf/nan) libm is used


def sincos_poly(x):
    """(sin x, cos x) from one range reduction and two polynomials, branch-free.

    libm's sin and cos are opaque calls LLVM cannot vectorise; this plain
    arithmetic (fastmath off: no reassociation) vectorises across trials in
    the compiled batch loop. Within 2 ulp of libm for |x| < SINCOS_POLY_MAX;
    callers use libm beyond that (inf/nan give nan, as libm does).
    """
    n = math.floor(x * _TWO_OVER_PI + 0.5)
    r = ((x - n * _PIO2_1) - n * _PIO2_2) - n * _PIO2_3
    z = r * r
    sin_r = r + r * z * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))))
    hz = 0.5 * z
    w = 1.0 - hz
    cos_r = w + (((1.0 - w) - hz) + z * z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6))))))
    # Quadrant q = n mod 4 picks (+-sin_r, +-cos_r). Blended with weights that are
    # exactly 0 or 1 (so no rounding) rather than branches, which would stop vectorisation.
    q = n - 4.0 * math.floor(0.25 * n)
    odd = q - 2.0 * math.floor(0.5 * q)  # 1 in quadrants 1, 3
    sign_s = 1.0 - 2.0 * math.floor(0.5 * q)  # - in quadrants 2, 3
    q1 = q + 1.0
    sign_c = 1.0 - 2.0 * math.floor(0.5 * (q1 - 4.0 * math.floor(0.25 * q1)))  # - in quadrants 1, 2
    s = sign_s * (odd * cos_r + (1.0 - odd) * sin_r)
    c = sign_c * (odd * sin_r + (1.0 - odd) * cos_r)
    return s, c
