"""Fair SAC and waterline (``curves="fair"``) in NumPy/SciPy, independent of ``diffhull._fair``.

The same formulation: explicit cubic B-splines y(x) on clamped knots graded to the ends
(`graded_knots`) with the x control points at the Greville abscissae, ordinates minimising ∫y''² under the Table 1
equalities, with y ≥ 0 and one maximum (at XMAX for the SAC; for the waterline the fairest of the
unconstrained optimum and the same grid of widest points that has one maximum) sampled at
the same points, and the waterline inside the same per-station
half-breadth bounds. Its own solver: a least-distance programme by SciPy's NNLS (Lawson &
Hanson), then an active-set refinement on the KKT system (NumPy least squares) until the
multipliers are ≥ 0 and every constraint holds.
The station bounds are found by `scipy.optimize.brentq`.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
import scipy.optimize
from scipy.interpolate import BSpline

from . import sections as _sections

SAMPLES, SIDE, SAC_SIDE = 48, 40, 80  # samples: along x; least slope samples each side of the WL's / SAC's maximum
WIDEST = np.linspace(0.15, 0.85, 15)
HEAD_MARGIN = 0.02
LEG = (0.35, 0.15)  # the above-water Bézier's legs from C1 and C2, fractions of the chord
GRADING = 0.9


def graded_knots(n):
    """Clamped cubic knots, n control points, interior knots s − GRADING·sin(2πs)/(2π) of
    uniform s on (0, 1)."""
    s = np.arange(1, n - 3) / (n - 3)
    return np.concatenate([np.zeros(4), s - GRADING * np.sin(2 * np.pi * s) / (2 * np.pi), np.ones(4)])


def _basis(knots, t, deriv=0):
    n = len(knots) - 4
    return BSpline(knots, np.eye(n), 3)(t, nu=deriv)


def _static(n):
    knots = graded_knots(n)
    greville = np.array([knots[i + 1 : i + 4].mean() for i in range(n)])
    integral = np.array([BSpline(knots, np.eye(n)[i], 3).integrate(0, 1) for i in range(n)])
    # ∫t·N_i dt and ∫N_i''·N_j'' dt: 6-point Gauss–Legendre per span, exact for them
    g, w = np.polynomial.legendre.leggauss(6)
    br = np.unique(knots)
    a, b = br[:-1, None], br[1:, None]
    tq = (0.5 * (b - a) * g + 0.5 * (a + b)).ravel()
    wq = (0.5 * (b - a) * w).ravel()
    moment = (wq * tq) @ _basis(knots, tq)
    d2 = _basis(knots, tq, 2)
    gram = (d2 * wq[:, None]).T @ d2
    return knots, greville, integral, moment, gram


def _least_distance(H, A, b, G, h):
    """min ½cᵀHc, A c = b, G c ≤ h with the equalities eliminated (c = c₀ + Z w) and the
    reduced Hessian factored (ZᵀHZ = RᵀR): a least-distance programme in u = R w + R⁻ᵀZᵀHc₀,
    solved by NNLS (Lawson & Hanson, *Solving Least Squares Problems*, Ch. 23). Returns
    ``(c, ok)``: ``ok`` False, and ``c`` the equalities' least-squares solution, where the
    constraints are incompatible."""
    c0 = np.linalg.lstsq(A, b, rcond=None)[0]
    _, s, vt = np.linalg.svd(A)
    Z = vt[int(np.sum(s > 1e-12 * s[0])):].T
    R = np.linalg.cholesky(Z.T @ H @ Z).T
    g = scipy.linalg.solve_triangular(R, Z.T @ H @ c0, trans="T")
    E = scipy.linalg.solve_triangular(R, (G @ Z).T, trans="T").T
    f = h - G @ c0 + E @ g  # E u ≤ f
    norm = np.linalg.norm(E, axis=1)
    live = norm > 1e-10 * norm.max()  # rows constant on A c = b (implied by the equalities)
    if np.any(f[~live] < -1e-9):
        return c0, False
    E, f = E[live] / norm[live, None], f[live] / norm[live]
    M = np.vstack([-E.T, -f[None]])
    e = np.zeros(M.shape[0])
    e[-1] = 1.0
    v, _ = scipy.optimize.nnls(M, e, maxiter=50 * M.shape[1])
    r = M @ v - e
    if abs(r[-1]) < 1e-12:
        return c0, False
    return c0 + Z @ scipy.linalg.solve_triangular(R, -r[:-1] / r[-1] - g), True


def _qp(H, A, b, G, h):
    """min ½cᵀHc, A c = b, G c ≤ h: `_scaled_qp` in c = d·ĉ, d = diag(H)^(-1/2) (the graded
    knots' end spans make H's diagonal span orders of magnitude)."""
    d = 1.0 / np.sqrt(np.diag(H))
    c, ok = _scaled_qp(H * d[:, None] * d, A * d, b, *_unit(G * d, h))
    return d * c, ok


def _scaled_qp(H, A, b, G, h):
    """min ½cᵀHc, A c = b, G c ≤ h: `_least_distance`, then the KKT system of its active set,
    refined until the multipliers are ≥ 0 and every constraint holds."""
    n = H.shape[0]
    c, ok = _least_distance(H, A, b, G, h)
    if not ok:
        return c, False
    active = list(np.nonzero(G @ c - h > -1e-7)[0])
    for _ in range(4 * G.shape[0]):
        Ga = G[active]
        k = np.block([[H, A.T, Ga.T], [A, np.zeros((A.shape[0], A.shape[0] + len(active)))],
                      [Ga, np.zeros((len(active), A.shape[0] + len(active)))]])
        rhs = np.concatenate([np.zeros(n), b, h[active]])
        sol = np.linalg.lstsq(k, rhs, rcond=None)[0]
        c, lam = sol[:n], sol[n + A.shape[0]:]
        viol = G @ c - h
        if lam.size and lam.min() < -1e-10:
            active.pop(int(np.argmin(lam)))
        elif viol.max() > 1e-10:
            active.append(int(np.argmax(viol)))
        else:
            return c, True
    return c, False


def _unit(rows, rhs):
    s = np.max(np.abs(rows), axis=-1)
    s = np.where(s > 0, s, 1.0)
    return rows / s[:, None], rhs / s


def sides(n):
    """Slope samples each side of the WL's and the SAC's maximum: 3 and 6 per knot span, at
    least SIDE and SAC_SIDE."""
    return max(SIDE, 3 * (n - 3)), max(SAC_SIDE, 6 * (n - 3))


def _shape_rows(knots, t_split, side):
    tp = np.linspace(0, 1, SAMPLES + 1)
    frac = np.linspace(0, 1, side + 2)[1:-1]
    return np.concatenate([-_basis(knots, tp), -_basis(knots, t_split * frac, 1),
                           _basis(knots, t_split + (1 - t_split) * frac, 1)])


def _equalities(n, L, y0, y1, s0, s1, area, moment, scale):
    knots, _, integral, mom, _ = _static(n)
    ends = _basis(knots, np.array([0.0, 1.0]), 1)
    A = np.stack([np.eye(n)[0], np.eye(n)[-1], ends[0], ends[1], integral, mom])
    b = np.array([y0, y1, s0 * L, s1 * L, area / L, moment / L**2]) / scale
    return A, b


def sac_equalities(p, n):
    """The fair SAC's Table 1 equalities ``A c = b`` on its scaled ordinates (end areas and
    angles, displacement, LCB, zero slope at XMAX); returns ``(A, b, scale)``."""
    knots = _static(n)[0]
    L, disp = p.lwl, p.displacement
    scale = disp / L
    A, b = _equalities(n, L, p.sac_area_aft, p.sac_area_fore, np.tan(np.radians(p.sac_angle_aft)),
                       -np.tan(np.radians(p.sac_angle_fore)), disp, disp * p.lcb, scale)
    A = np.concatenate([A, _basis(knots, np.array([p.x_max / L]), 1)])
    return A, np.concatenate([b, [0.0]]), scale


def waterline_equalities(p, n):
    """The fair waterline's equalities (end half-breadths and angles, AWP, LCF); returns
    ``(A, b, scale)``."""
    scale = p.awp / (2 * p.lwl)
    A, b = _equalities(n, p.lwl, p.wl_halfbreadth_aft, p.wl_halfbreadth_fore, np.tan(np.radians(p.wl_angle_aft)),
                       -np.tan(np.radians(p.wl_angle_fore)), 0.5 * p.awp, 0.5 * p.awp * p.lcf, scale)
    return A, b, scale


def fair_sac(p, n) -> np.ndarray:
    """Control polygon (n, 2) of the fair SAC."""
    knots, greville, _, _, gram = _static(n)
    L = p.lwl
    A, b, scale = sac_equalities(p, n)
    tau = p.x_max / L
    G = _shape_rows(knots, tau, sides(n)[1])
    c, ok = _qp(gram, *_unit(A, b), *_unit(G, np.zeros(G.shape[0])))
    c = c * scale
    c[0], c[-1] = p.sac_area_aft, p.sac_area_fore
    return np.stack([L * greville, c], -1), ok


def breadth_bounds(p, area, xi, q_range, profile, meet=True, sections="eq17"):
    """Per-station half-breadth bounds: q of Eq. (17) in ``q_range`` (``sections="flat"``:
    fuller up to the fully flattened section of `benchmarks.reference.sections` at
    q_max), T_n > k·b, b no wider
    than the deckline and, with ``meet``, the above-water tangents meeting at a point whose
    legs from C1 and C2 are at least LEG of the chord C1C2 (the point found by a 2×2 solve;
    the feasible interval by a grid over b, its ends by `scipy.optimize.brentq`)."""
    k = np.tan(np.radians(profile("deadrise_angle", xi)))
    tn = p.draught - profile("centreline", xi)
    yd, zd = profile("deckline_halfbreadth", xi), profile("deckline_height", xi)
    delta = np.radians(profile("deck_angle", xi))
    q_min, q_max = q_range
    lo, hi, ok = [], [], []
    for i in range(xi.size):
        S, kk, t = area[i], k[i], tn[i]
        d2 = np.array([np.cos(delta[i]), np.sin(delta[i])])
        c2 = np.array([yd[i], zd[i]])

        def q(bb):
            den = 2 * t * bb - S - kk * bb**2
            return (S - kk * bb**2) / den if den > 0 else np.inf

        def margin(bb):
            """≥ 0 where b = bb is allowed (apart from q ≥ q_min and the head bound)."""
            if sections == "flat":
                qq, aa, good = (float(v) for v in _sections.flat_section(S, bb, kk, t, q_max))
                if not good:
                    return -1.0
                m = 1 - S / _sections.full_area(bb, kk, t, q_max, 1.0)
                head = _sections.head(bb, kk, t, aa)
            else:
                qq, aa, head = q(bb), 0.0, t - kk * bb
                if not np.isfinite(qq):
                    return -1.0
                m = 1 - qq / q_max
            if meet:
                d1 = np.array([bb, (1 - aa) * kk * bb + qq * head])
                d1 /= np.linalg.norm(d1)
                chord = c2 - np.array([bb, p.draught])
                if d1[0] * d2[1] - d1[1] * d2[0] <= 0:
                    return -1.0
                sa, ra = np.linalg.solve(np.stack([d1, d2], 1), chord)
                length = np.linalg.norm(chord)
                m = min(m, sa / length - LEG[0], ra / length - LEG[1])
            return m

        top = (1 - HEAD_MARGIN) * t / kk if kk > 0 else np.inf
        cap = min(top, 1e3 * max(p.lwl, 1.0))
        if q(cap) - q_min < 0:
            top = min(top, scipy.optimize.brentq(lambda bb: q(bb) - q_min, 1e-9, cap, xtol=1e-15, rtol=1e-15))
        # q is defined above the smaller root b0 of 2·T_n·b − S − k·b²
        b0 = S / (2 * t) if kk == 0 else (t - np.sqrt(max(t * t - kk * S, 0.0))) / kk
        if sections == "flat":  # fuller sections reach below it
            b0 = S / (2 * t)
        end = min(top, cap)
        grid = np.linspace(b0 * (1 + 1e-12) + 1e-15, end, 2001)
        good = np.array([margin(bb) >= 0 for bb in grid])
        if not good.any():
            lo.append(end)
            hi.append(min(end, yd[i]))
            ok.append(False)
            continue
        first = int(np.argmax(good))
        last = first + int(np.argmin(good[first:])) - 1 if not good[first:].all() else grid.size - 1

        def edge(j_out, j_in):
            return scipy.optimize.brentq(margin, grid[j_out], grid[j_in], xtol=1e-15, rtol=1e-15)

        lo.append(grid[first] if first == 0 else edge(first - 1, first))
        hi.append(min(top if last == grid.size - 1 else edge(last + 1, last), yd[i]))
        ok.append(lo[-1] <= hi[-1])
    return np.array(lo), np.array(hi), np.array(ok)


def _grid(n):
    """The ship-shape test's grid: 8 points per WL slope sample."""
    return np.linspace(0, 1, 8 * sides(n)[0] + 1)


def _one_maximum(c, knots, t_split):
    t = _grid(len(knots) - 4)
    y, d = _basis(knots, t) @ c, _basis(knots, t, 1) @ c
    ty, td = 1e-3 * np.max(np.abs(y)), 1e-3 * np.max(np.abs(d))
    near = np.abs(t - t_split) <= t[1]
    ok_d = np.where(t < t_split, d >= -td, d <= td) | near
    return bool(np.all(y >= -ty) and np.all(ok_d))


def fair_waterline(p, area, n, n_stations, q_range, profile, sections="eq17"):
    """Control polygon (n, 2) of the fair waterline for the SAC's station ``area``."""
    knots, greville, _, _, gram = _static(n)
    L = p.lwl
    A, b, scale = waterline_equalities(p, n)
    A, b = _unit(A, b)
    xi = np.linspace(0, 1, n_stations)[1:-1]
    # the station bounds with the above-water tangents meeting first, then without them
    for meet in (True, False):
        c, ok = _waterline_in_bounds(p, area, xi, q_range, profile, meet, knots, gram, A, b, scale, sections)
        if ok:
            break
    c = c * scale
    c[0], c[-1] = p.wl_halfbreadth_aft, p.wl_halfbreadth_fore
    return np.stack([L * greville, c], -1), ok


def _waterline_in_bounds(p, area, xi, q_range, profile, meet, knots, gram, A, b, scale, sections):
    """Ordinates (scaled) of the fairest one-maximum waterline inside `breadth_bounds`."""
    lo, hi, possible = breadth_bounds(p, area, xi, q_range, profile, meet, sections)
    rows = _basis(knots, xi)
    fin = np.isfinite(hi)
    tp = np.linspace(0, 1, SAMPLES + 1)
    G0 = np.concatenate([-_basis(knots, tp), -rows, rows[fin]])
    h0 = np.concatenate([np.zeros(tp.size), -lo / scale, hi[fin] / scale])
    G0, h0 = _unit(G0, h0)
    n = len(knots) - 4
    tt, side = _grid(n), sides(n)[0]
    best = None
    for ts in [None, *WIDEST]:
        G, h = G0, h0
        if ts is not None:
            G = np.concatenate([G0, _unit(_shape_rows(knots, ts, side)[SAMPLES + 1:], np.zeros(2 * side))[0]])
            h = np.concatenate([h0, np.zeros(2 * side)])
        ci, oki = _qp(gram, A, b, G, h)
        # one widest point about the candidate's own largest ordinate
        if oki and _one_maximum(ci, knots, tt[np.argmax(_basis(knots, tt) @ ci)]):
            if best is None or ci @ gram @ ci < best[0]:
                best = (ci @ gram @ ci, ci)
    ok = best is not None
    return (best[1] if ok else ci), ok and bool(np.all(possible))


def fair_joint(p, n, n_stations, q_range, profile, sections="eq17"):
    """The SAC and waterline solved together (where the waterline for the SAC alone cannot
    keep every station buildable): both curves' equalities and shape rows, y ≥ 0 for the
    waterline, T_n > k·b, b no wider than the deckline, and Eq. (17)'s q in ``q_range``,
    (1 + q)·S ≶ 2q·T_n·b − (q − 1)·k·b² (with ``sections="flat"`` the q_max side's wedge is
    `benchmarks.reference.sections.flat_wedge`); the fairest pair with one widest point over the
    same candidates. Each candidate: `_qp` with the concave right side replaced by its
    tangent at the previous solution's half-breadths (from b = 0) until they stop moving,
    where the KKT conditions are the exact ones; the exact constraints checked at the end.
    Returns ``(sac_cp, wl_cp, ok)``."""
    knots, greville, _, _, gram = _static(n)
    L = p.lwl
    s_sac, s_wl = p.displacement / L, p.awp / (2 * L)
    a_s, b_s, _ = sac_equalities(p, n)
    tau = p.x_max / L
    a_w, b_w, _ = waterline_equalities(p, n)
    (a_s, b_s), (a_w, b_w) = _unit(a_s, b_s), _unit(a_w, b_w)
    zero = np.zeros_like
    A = np.block([[a_s, zero(a_s)], [zero(a_w), a_w]])
    b = np.concatenate([b_s, b_w])
    H = np.block([[gram, zero(gram)], [zero(gram), gram]]) / np.max(np.abs(gram))
    xi = np.linspace(0, 1, n_stations)[1:-1]
    R = _basis(knots, xi)
    k = np.tan(np.radians(profile("deadrise_angle", xi)))
    tn = p.draught - profile("centreline", xi)
    tp = np.linspace(0, 1, SAMPLES + 1)
    g_sac = _shape_rows(knots, tau, sides(n)[1])
    lin_G = np.block([[g_sac, zero(g_sac)], [np.zeros((tp.size, n)), -_basis(knots, tp)],
                      [np.zeros((xi.size, n)), k[:, None] * s_wl * R], [np.zeros((xi.size, n)), s_wl * R]])
    lin_h = np.concatenate([np.zeros(g_sac.shape[0] + tp.size), (1 - HEAD_MARGIN) * tn,
                            profile("deckline_halfbreadth", xi)])
    q_min, q_max = q_range
    sign = np.concatenate([np.ones(xi.size), -np.ones(xi.size)])
    qq = np.concatenate([np.full(xi.size, q_max), np.full(xi.size, q_min)])
    wedge_max = _sections.flat_wedge(q_max) if sections == "flat" else q_max - 1
    wedge = np.concatenate([np.full(xi.size, wedge_max), np.full(xi.size, q_min - 1)])
    kk, tt, RR = np.tile(k, 2), np.tile(tn, 2), np.vstack([R, R])

    def station_rows(b0):
        """The station constraints with their right side's tangent at half-breadths ``b0``."""
        bb = np.tile(b0, 2)
        G = sign[:, None] * np.hstack([((1 + qq) * s_sac)[:, None] * RR,
                                       ((-2 * qq * tt + 2 * wedge * kk * bb) * s_wl)[:, None] * RR])
        return G, sign * wedge * kk * bb**2

    def exact(z):
        S, bb = s_sac * RR @ z[:n], s_wl * RR @ z[n:]
        return sign * ((1 + qq) * S - 2 * qq * tt * bb + wedge * kk * bb**2) / (tt * s_wl + s_sac)

    def solve(G, h):
        b0 = np.zeros(xi.size)
        for _ in range(50):
            g_st, h_st = station_rows(b0)
            z, ok = _qp(H, A, b, *_unit(np.vstack([G, g_st]), np.concatenate([h, h_st])))
            b1 = s_wl * R @ z[n:]
            if not ok or np.max(np.abs(b1 - b0)) <= 1e-12 * np.max(np.abs(b1)):
                break
            b0 = b1
        return z, ok and np.max(exact(z)) <= 1e-9

    tt_grid, side = _grid(n), sides(n)[0]
    split_free = np.zeros((0, 2 * n))
    best = None
    for ts in [None, *WIDEST]:
        extra = split_free if ts is None else np.hstack(
            [np.zeros((2 * side, n)), _unit(_shape_rows(knots, ts, side)[SAMPLES + 1:], np.zeros(2 * side))[0]])
        G, h = _unit(np.vstack([lin_G, extra]), np.concatenate([lin_h, np.zeros(extra.shape[0])]))
        z, ok = solve(G, h)
        cw = z[n:]
        if ok and _one_maximum(cw, knots, tt_grid[np.argmax(_basis(knots, tt_grid) @ cw)]) and _one_maximum(z[:n], knots, tau):
            if best is None or z @ H @ z < best[0]:
                best = (z @ H @ z, z)
    if best is None:
        return None, None, False
    z = best[1]
    c_sac, c_wl = z[:n] * s_sac, z[n:] * s_wl
    c_sac[0], c_sac[-1] = p.sac_area_aft, p.sac_area_fore
    c_wl[0], c_wl[-1] = p.wl_halfbreadth_aft, p.wl_halfbreadth_fore
    return np.stack([L * greville, c_sac], -1), np.stack([L * greville, c_wl], -1), True
