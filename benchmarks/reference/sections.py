"""The stations' underwater family (``sections="eq17"`` or ``"flat"``), in NumPy/SciPy,
independent of ``diffhull._stations``: the areas come from the integrals of the deadrise
shape, computed here by `scipy.integrate.quad`.

Relative to the keel, z = k·b·w(s) + head·s^q, s = y/b, with w(s) = (1 − a)·s +
a·(1 − (1 − s)^(M+1))/(M+1) (w'(0) = 1: the keel tangent is β) and head = T_n − k·b·w(1),
so z = T_n at the waterline. Eq. (17) is a = 0."""

from __future__ import annotations

import numpy as np
import scipy.integrate

FLAT_POWER = 8


def deadrise_shape(s, a):
    """w(s) of the family at flattening ``a``."""
    m = FLAT_POWER
    return (1 - a) * s + a * (1 - (1 - s) ** (m + 1)) / (m + 1)


W_END = float(deadrise_shape(1.0, 1.0))  # w(1) at a = 1
W_INT = scipy.integrate.quad(lambda s: deadrise_shape(s, 1.0), 0.0, 1.0, epsabs=1e-14, epsrel=1e-14)[0]


def head(b, k, tn, a):
    """The power term's height T_n − k·b·w(1) at flattening ``a``."""
    return tn - k * b * ((1 - a) + a * W_END)


def full_area(b, k, tn, q, a):
    """Full underwater area 2·∫₀^b (T_n − z) dy of the section (q, a) with half-breadth b."""
    w_int, w_end = (1 - a) / 2 + a * W_INT, (1 - a) + a * W_END
    return 2 * b * (tn - k * b * w_int - (tn - k * b * w_end) / (q + 1))


def flat_section(S, b, k, tn, q_max):
    """``(q, a, ok)`` of ``sections="flat"`` for area S and half-breadth b (arrays): Eq.
    (17) while its q ≤ q_max, or at any q without deadrise; fuller, q = q_max and a from
    the area (which is linear in a); fuller than a = 1, a = 1 and q from the area. ``ok``
    where q > 0 and the power term's head is positive."""
    S, b, k, tn = np.broadcast_arrays(*(np.asarray(v, float) for v in (S, b, k, tn)))
    den = 2 * tn * b - S - k * b**2
    q17 = np.where(den > 0, (S - k * b**2) / np.where(den > 0, den, 1.0), np.inf)
    a0, a1 = full_area(b, k, tn, q_max, 0.0), full_area(b, k, tn, q_max, 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        # no deadrise (a1 = a0): flattening changes nothing, Eq. (17) at any q
        a = np.where((q17 <= q_max) | ~(a1 > a0), 0.0, np.clip((S - a0) / (a1 - a0), 0.0, 1.0))
        # a = 1: (T_n − k·b·W_END)/(q + 1) = T_n − k·b·W_INT − S/(2b)
        rest = tn - k * b * W_INT - S / (2 * b)
        q1 = (tn - k * b * W_END) / rest - 1
    q = np.where(a == 0, q17, np.where(S <= a1, q_max, q1))
    ok = np.isfinite(q) & (q > 0) & (S - k * b**2 > 0) & (head(b, k, tn, a) > 0) & ((a < 1) | (rest > 0))
    return np.where(ok, q, np.nan), a, ok


def flat_wedge(q_max):
    """(1 + q)·S ≤ 2q·T_n·b − wedge·k·b² at the fullest ``sections="flat"`` section (a = 1,
    q = q_max): wedge = 2·((q + 1)·W_INT − W_END) (Eq. (17)'s is q − 1)."""
    return 2 * ((q_max + 1) * W_INT - W_END)
