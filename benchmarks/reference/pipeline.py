"""A NumPy/SciPy reference implementation of the Pérez & Clemente (2011) pipeline.

Independent of diffhull's own stages: it reads a `diffhull.HullParameters` and
`diffhull.DesignOptions` (converted to floats once, by `as_numpy`), and uses nothing
else from diffhull. The basis functions are `benchmarks.reference.bspline` (NURBS
Book A2.1–A2.3 in NumPy), the SAC and waterline systems are solved by MINPACK's Powell
hybrid (`scipy.optimize.fsolve`, as the paper did), the station fits by
`scipy.optimize.least_squares` from a Lagrange (KKT) linear fit (P&T §9.4.2, solved by
`numpy.linalg.solve`), and the loft by
`scipy.linalg.solve`.

What is shared with diffhull on purpose (so that the two pick the same roots and the
same fits; conventions of diffhull, not of the paper):

- reduced unknowns (XP1, YP2) of the SAC and (x1, x2) of the waterline, their
  non-dimensional residuals, the starting points, the realism test and the rule
  that picks, among the converged realistic roots, the one nearest the first start;
- the profile interpolant (C¹ Hermite, slopes of the three-point parabolas);
- the station sampling (underwater samples evenly spaced in the length of the linear
  and power terms, ``√(1 + k²)·b·s + (T_n − k·b)·s^q``; the Bézier samples evenly in
  its parameter), stem handling, tangent choices and the feasibility codes;
- the fit's objective (anchored point distances, ``fit_anchor``; centripetal anchors,
  chord length for straight stations; its own solver, MINPACK's Levenberg–Marquardt on
  the joint unknowns) and the final projection (``projection_steps`` Newton steps of the
  foot points, tanh-limited to half a knot span);
- the loft: centripetal v averaged over the control-point rows, averaged knots.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.linalg
import scipy.optimize

from . import sections
from .bspline import averaged_knots, basis_matrices, clamped_uniform_knots, curve_derivatives

SAC_KNOTS = np.array([0.0, 0.0, 0.0, 0.0, 0.5, 1.0, 1.0, 1.0, 1.0])
WL_KNOTS = np.array([0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0])
CURVE_DEGREE = 3

SCALARS = (
    "displacement", "lcb", "x_max", "sac_angle_aft", "sac_angle_fore", "lwl", "awp", "lcf",
    "wl_angle_aft", "wl_angle_fore", "draught", "sac_area_aft", "sac_area_fore",
    "wl_halfbreadth_aft", "wl_halfbreadth_fore",
)
PROFILES = ("centreline", "deadrise_angle", "deckline_halfbreadth", "deckline_height", "deck_angle")


# --------------------------------------------------------------------------- inputs

@dataclasses.dataclass(frozen=True)
class RefParams:
    """`HullParameters` as Python floats; profiles as (x, value) NumPy arrays."""

    scalars: dict
    profiles: dict

    def __getattr__(self, name):
        try:
            return self.scalars[name]
        except KeyError:
            raise AttributeError(name) from None


def as_numpy(params) -> RefParams:
    """Convert a `diffhull.HullParameters` (or pass a `RefParams` through)."""
    if isinstance(params, RefParams):
        return params
    scalars = {n: float(getattr(params, n)) for n in SCALARS}
    profiles = {
        n: (np.asarray(getattr(params, n).x, float), np.asarray(getattr(params, n).value, float))
        for n in PROFILES
    }
    return RefParams(scalars, profiles)


@dataclasses.dataclass(frozen=True)
class RefOptions:
    n_stations: int = 21
    fit_degree: int = 3
    n_ctrl: int = 9
    n_samples_under: int = 40
    n_samples_above: int = 20
    fit_anchor: float = 0.07
    projection_steps: int = 3
    tolerance: float = 0.002
    loft_degree: int = 3
    solver_rtol: float = 1e-13
    solver_atol: float = 1e-13
    max_steps: int = 64
    curves: str = "paper"
    curve_ctrl: int = 16
    station_q: tuple = (1.0, 10.0)
    sections: str = "auto"

    @property
    def section_family(self) -> str:
        """``"auto"``: flat sections with the fair curves, Eq. (17) with the paper's."""
        if self.sections != "auto":
            return self.sections
        return "flat" if self.curves == "fair" else "eq17"


def as_options(options) -> RefOptions:
    """Read the fields of a `diffhull.DesignOptions` (or defaults for ``None``)."""
    if options is None:
        return RefOptions()
    if isinstance(options, RefOptions):
        return options
    if getattr(options, "closure", False):
        raise NotImplementedError("the reference implements the plain pipeline (closure=False)")
    return RefOptions(**{f.name: getattr(options, f.name) for f in dataclasses.fields(RefOptions)})


def profile_eval(xs: np.ndarray, ys: np.ndarray, x: np.ndarray) -> np.ndarray:
    """C¹ piecewise-cubic Hermite interpolant of (xs, ys); node slopes from the parabola
    through each node and its neighbours (one-sided at the ends); constant outside."""
    n = xs.shape[0]
    if n == 1:
        return np.full_like(x, ys[0], dtype=float)
    h = np.diff(xs)
    d = np.diff(ys) / h
    if n == 2:
        m = np.array([d[0], d[0]])
    else:
        m = np.empty(n)
        m[1:-1] = (h[1:] * d[:-1] + h[:-1] * d[1:]) / (h[:-1] + h[1:])
        m[0] = ((2 * h[0] + h[1]) * d[0] - h[0] * d[1]) / (h[0] + h[1])
        m[-1] = ((2 * h[-1] + h[-2]) * d[-1] - h[-1] * d[-2]) / (h[-1] + h[-2])
    xc = np.clip(x, xs[0], xs[-1])
    i = np.clip(np.searchsorted(xs, xc, side="right") - 1, 0, n - 2)
    hi = xs[i + 1] - xs[i]
    s = (xc - xs[i]) / hi
    s2, s3 = s * s, s * s * s
    return ((2 * s3 - 3 * s2 + 1) * ys[i] + (s3 - 2 * s2 + s) * hi * m[i]
            + (-2 * s3 + 3 * s2) * ys[i + 1] + (s3 - s2) * hi * m[i + 1])


# --------------------------------------------------------------------------- SAC and waterline

_GL_X, _GL_W = np.polynomial.legendre.leggauss(5)  # exact to degree 9 per span; X·Y·X' is 8


def _quadrature(knots):
    br = np.unique(knots)
    a, b = br[:-1, None], br[1:, None]
    t = (0.5 * (b - a) * _GL_X + 0.5 * (a + b)).ravel()
    w = (0.5 * (b - a) * _GL_W).ravel()
    n = basis_matrices(knots, CURVE_DEGREE, t, 1)
    return w, n[0], n[1]


_SAC_QUAD = _quadrature(SAC_KNOTS)
_WL_QUAD = _quadrature(WL_KNOTS)


class _Curve:
    """A 2×2 system: control points affine in the unknowns u, ``cp(u) = c0 + u0·c1 + u1·c2``,
    and non-dimensional area / moment residuals with their exact Jacobian.

    X, Y and X' at the Gauss nodes are affine in u too: ``[X; Y; X'] = G @ (1, u0, u1)``
    with G computed once, so a residual costs a few small array operations."""

    def __init__(self, c0, c1, c2, quad, area_scale, area_target, moment_target, moment_norm):
        self.c0, self.c1, self.c2 = c0, c1, c2
        w, b0, b1 = quad
        cps = np.stack([c0, c1, c2], -1)  # (n, 2, 3)
        self.g = np.concatenate([b0 @ cps[:, 0], b0 @ cps[:, 1], b1 @ cps[:, 0]], 0)  # (3 n_q, 3)
        self.nq = w.shape[0]
        self.w = w * area_scale
        self.a_t, self.m_t, self.m_n = area_target, moment_target, moment_norm

    def control_points(self, u):
        return self.c0 + u[0] * self.c1 + u[1] * self.c2

    def _terms(self, u):
        v = self.g @ np.array([1.0, u[0], u[1]])
        return v[: self.nq], v[self.nq : 2 * self.nq], v[2 * self.nq :]

    def residual(self, u):
        x, y, dx = self._terms(u)
        ydx = y * dx
        area, moment = self.w @ ydx, self.w @ (x * ydx)
        return np.array([(area - self.a_t) / self.a_t, (moment - self.m_t) / self.m_n])

    def jacobian(self, u):
        x, y, dx = self._terms(u)
        n = self.nq
        gx, gy, gdx = self.g[:n, 1:], self.g[n : 2 * n, 1:], self.g[2 * n :, 1:]  # (n_q, 2)
        dydx = gy * dx[:, None] + y[:, None] * gdx  # ∂(Y X')/∂u at the nodes
        da = self.w @ dydx
        dm = self.w @ (gx * (y * dx)[:, None] + x[:, None] * dydx)
        return np.stack([da / self.a_t, dm / self.m_n])


def sac_system(p: RefParams) -> _Curve:
    """Eqs. (2)–(5), (6), (8): unknowns (XP1, YP2); P0 = (0, A_aft), P4 = (LWL, A_fore)."""
    ta, tf = np.tan(np.deg2rad(p.sac_angle_aft)), np.tan(np.deg2rad(p.sac_angle_fore))
    a0, a4, L, xm = p.sac_area_aft, p.sac_area_fore, p.lwl, p.x_max
    # at u = 0: YP1 = YP3 = A_aft, XP3 = L − (A_aft − A_fore)/tan αF, XP2 = 2·XMAX − XP3/2
    xp3 = L - (a0 - a4) / tf
    c0 = np.array([[0.0, a0], [0.0, a0], [2 * xm - 0.5 * xp3, 0.0], [xp3, a0], [L, a4]])
    dxp3 = -ta / tf  # ∂XP3/∂XP1 through YP3 = YP1 = A_aft + tan αI·XP1
    c1 = np.array([[0.0, 0.0], [1.0, ta], [-0.5 * (1.0 + dxp3), 0.0], [dxp3, ta], [0.0, 0.0]])
    c2 = np.zeros((5, 2))
    c2[2, 1] = 1.0
    d = p.displacement
    return _Curve(c0, c1, c2, _SAC_QUAD, 1.0, d, d * p.lcb, d * L)


def wl_system(p: RefParams) -> _Curve:
    """Eqs. (12)–(15): unknowns (x1, x2); AWP = 2∫y dx, AWP·LCF = 2∫x y dx."""
    ta, tf = np.tan(np.deg2rad(p.wl_angle_aft)), np.tan(np.deg2rad(p.wl_angle_fore))
    y0, y3, L = p.wl_halfbreadth_aft, p.wl_halfbreadth_fore, p.lwl
    c0 = np.array([[0.0, y0], [0.0, y0], [0.0, y3 + tf * L], [L, y3]])
    c1 = np.array([[0.0, 0.0], [1.0, ta], [0.0, 0.0], [0.0, 0.0]])
    c2 = np.array([[0.0, 0.0], [0.0, 0.0], [1.0, -tf], [0.0, 0.0]])
    return _Curve(c0, c1, c2, _WL_QUAD, 2.0, p.awp, p.awp * p.lcf, p.awp * L)


def sac_starts(p: RefParams) -> np.ndarray:
    mean = p.displacement / p.lwl
    grid = [(0.25 * p.lwl, 0.5 * p.lwl)]
    grid += [(fx * p.lwl, fy * mean) for fx in (0.1, 0.25, 0.4) for fy in (1.0, 1.5, 2.5)]
    return np.array(grid)


def wl_starts(p: RefParams) -> np.ndarray:
    grid = [(0.25, 0.75)] + [(a, b) for a in (0.1, 0.25, 0.4) for b in (0.6, 0.75, 0.9)]
    return p.lwl * np.array(grid)


def realism(cp: np.ndarray, length: float) -> bool:
    """x control points strictly increasing inside [0, L], ordinates ≥ 0, all finite."""
    x, y = cp[:, 0], cp[:, 1]
    scale = max(length, 1.0)
    with np.errstate(invalid="ignore"):
        ok = (
            np.all(np.diff(x) > 1e-9 * scale)
            and np.all((x >= -1e-12 * scale) & (x <= length * (1 + 1e-12)))
            and np.all(y >= -1e-12 * max(np.max(np.abs(y)), 1.0))
        )
    return bool(ok and np.all(np.isfinite(cp)))


def _root(curve: _Curve, u0: np.ndarray, opts: RefOptions):
    """MINPACK's Powell hybrid (``fsolve``, i.e. hybrj with the exact Jacobian) with
    ``xtol = solver_rtol`` and ``maxfev = 3·max_steps``; then, where fsolve got the
    residual under 1e-6, Newton steps (at most 8) until a step is under
    ``solver_atol + solver_rtol·|u|`` or the residual stops decreasing (its rounding
    floor: near a fold, e.g. the patrol boat's SAC, the 1e-13 step test is below the
    attainable accuracy and the steps stall at ~1e-12). Returns (u, r, converged, info)."""
    u, info, ier, _ = scipy.optimize.fsolve(
        curve.residual, u0, fprime=curve.jacobian, full_output=True,
        xtol=opts.solver_rtol, maxfev=3 * opts.max_steps,
    )
    steps, small = 0, bool(ier == 1)
    r = curve.residual(u)
    if np.all(np.isfinite(r)) and np.max(np.abs(r)) < 1e-6:
        for steps in range(1, 9):
            try:
                step = np.linalg.solve(curve.jacobian(u), r)
            except np.linalg.LinAlgError:
                break
            u_new = u - step
            r_new = curve.residual(u_new)
            if not np.max(np.abs(r_new)) <= np.max(np.abs(r)):
                break  # rounding floor reached: keep u
            u, r = u_new, r_new
            small = bool(np.all(np.abs(step) <= opts.solver_atol + opts.solver_rtol * np.abs(u)))
            if small or np.max(np.abs(r)) == 0.0:
                break
    converged = bool(np.all(np.isfinite(r)) and np.all(np.abs(r) < 1e-9))
    return u, r, converged, {"ier": int(ier), "nfev": int(info["nfev"]), "newton_steps": steps,
                             "step_tolerance_met": small}


def solve_curve(curve: _Curve, starts: np.ndarray, length: float, opts: RefOptions):
    """Every start, keep converged realistic roots, take the one nearest ``starts[0]``
    (distance in units of ``length``), solve again from it."""
    best, best_d = None, np.inf
    for u0 in starts:
        u, _, conv, _ = _root(curve, u0, opts)
        if conv and realism(curve.control_points(u), length):
            d = np.sum(((u - starts[0]) / length) ** 2)
            if d < best_d:
                best, best_d = u, d
    u, r, conv, info = _root(curve, starts[0] if best is None else best, opts)
    cp = curve.control_points(u)
    return {
        "unknowns": u, "control_points": cp, "residual": r, "converged": conv,
        "realistic": realism(cp, length), "info": info,
    }


# --------------------------------------------------------------------------- stations

def _safe_newton(f_df, target, t0, lo, hi, iterations=60):
    """Bracketed Newton on the increasing f: a bisection step wherever Newton leaves
    (lo, hi); stops once every step is below 4 ulp."""
    t = t0.copy()
    for _ in range(iterations):
        f, d = f_df(t)
        f = f - target
        lo = np.where(f < 0, t, lo)
        hi = np.where(f > 0, t, hi)
        with np.errstate(divide="ignore", invalid="ignore"):
            tn = t - f / d
        ok = (d > 0) & (tn >= lo) & (tn <= hi)
        tn = np.where(f == 0, t, np.where(ok, tn, 0.5 * (lo + hi)))
        done = np.all(np.abs(tn - t) <= 4 * np.finfo(float).eps * np.maximum(np.abs(t), 1e-300))
        t = tn
        if done:
            break
    return t


def param_at_x(cp: np.ndarray, knots: np.ndarray, x: np.ndarray) -> np.ndarray:
    """t with X(t) = x on a curve with X increasing; exact at the ends."""
    cx = cp[:, 0]
    xs = np.clip(x, cx[0], cx[-1])

    def f_df(t):
        x_t, dx_t = curve_derivatives(knots, CURVE_DEGREE, t, cp[:, :1], 1)[:, 0]
        return x_t, dx_t

    t0 = np.clip((xs - cx[0]) / (cx[-1] - cx[0]), 0.0, 1.0)
    t = _safe_newton(f_df, xs, t0, np.zeros_like(xs), np.ones_like(xs))
    return np.where(xs <= cx[0], 0.0, np.where(xs >= cx[-1], 1.0, t))


def _curve_y(cp, knots, t):
    return curve_derivatives(knots, CURVE_DEGREE, t, cp[:, 1:])[0, 0]


def _cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def even_length_params(lin, head, q, n):
    """s_j ∈ [0, 1), j = 0..n−1, with ℓ(s_j) = (j/n)·ℓ(1), ℓ(s) = lin·s + head·s^q."""
    frac = np.arange(n) / n
    lin, head, q = lin[:, None], head[:, None], q[:, None]
    target = frac[None] * (lin + head)

    def f_df(s):
        pos = s > 0
        sp = np.where(pos, s, 1.0)
        return (lin * s + head * np.where(pos, sp**q, 0.0),
                lin + head * q * np.where(pos, sp ** (q - 1), 0.0))

    s0 = np.broadcast_to(frac[None], target.shape).copy()
    s = _safe_newton(f_df, target, s0, np.zeros_like(s0), np.ones_like(s0))
    s[:, 0] = 0.0
    return s


def build_stations(p: RefParams, sac_cp, wl_cp, opts: RefOptions, sac_knots=SAC_KNOTS,
                   wl_knots=WL_KNOTS) -> dict:
    """Sec. 3.3 at ``n_stations`` evenly spaced x in [0, LWL] (Eq. 17, or with
    ``sections="flat"`` the family of `benchmarks.reference.sections`, and the Bézier)."""
    n = opts.n_stations
    xi = np.linspace(0.0, 1.0, n)
    x = p.lwl * xi
    area = _curve_y(sac_cp, sac_knots, param_at_x(sac_cp, sac_knots, x))
    b = _curve_y(wl_cp, wl_knots, param_at_x(wl_cp, wl_knots, x))
    prof = {k: profile_eval(*v, xi) for k, v in p.profiles.items()}
    zk = prof["centreline"]
    tn = p.draught - zk
    k = np.tan(np.deg2rad(prof["deadrise_angle"]))
    yd, zd = prof["deckline_halfbreadth"], prof["deckline_height"]
    delta = np.deg2rad(prof["deck_angle"])
    scale = max(p.lwl, 1.0)

    degenerate = b <= 1e-9 * scale
    bs = np.where(degenerate, 1.0, b)
    ss = np.where(degenerate, 1.0, area)
    # q = (4S − k·B²)/(4·T_n·B − 4S − k·B²) with B = 2b, divided by 4
    num = ss - k * bs**2
    den = 2 * tn * bs - ss - k * bs**2
    q_ok = (num > 0) & (den > 0)
    q = np.where(degenerate | ~q_ok, 1.0, num / np.where(q_ok, den, 1.0))
    a = np.zeros_like(q)
    head = tn - k * b
    if opts.section_family == "flat":
        qf, a, q_ok = sections.flat_section(ss, bs, k, tn, opts.station_q[1])
        a = np.where(degenerate, 0.0, a)
        q = np.where(degenerate | ~q_ok, 1.0, qf)
        head = sections.head(b, k, tn, a)
    head_ok = head > 0
    head_s = np.where(head_ok, head, 1.0)
    pp = np.where(degenerate, 0.0, head_s / bs**q)

    nu, na = opts.n_samples_under, opts.n_samples_above
    s = even_length_params(np.sqrt(1 + k**2) * b, head_s, q, nu)
    s_pow = np.where(s > 0, np.where(s > 0, s, 1.0) ** q[:, None], 0.0)
    y_under = s * b[:, None]
    z_under = zk[:, None] + k[:, None] * b[:, None] * sections.deadrise_shape(s, a[:, None]) + head[:, None] * s_pow

    c1 = np.stack([b, np.full_like(b, p.draught)], -1)
    c2 = np.stack([yd, zd], -1)
    d1 = np.stack([b, (1 - a) * k * b + q * head], -1)  # ∝ (1, k·w'(1) + p·q·b^(q−1))
    d1[degenerate] = (0.0, 1.0)
    d1 = d1 / np.linalg.norm(d1, axis=-1, keepdims=True)
    d2 = np.stack([np.cos(delta), np.sin(delta)], -1)
    chord = c2 - c1
    det = _cross(d1, d2)
    det_ok = np.abs(det) > 1e-12
    det_s = np.where(det_ok, det, 1.0)
    sa = _cross(chord, d2) / det_s
    ra = _cross(d1, chord) / det_s
    meet = det_ok & (sa > 0) & (ra >= 0)
    collinear = ~det_ok & (np.abs(_cross(d1, chord)) <= 1e-9 * scale) & (np.sum(d1 * chord, -1) > 0)
    mid = np.where(collinear[:, None], c2, c1 + np.where(meet, sa, 0.0)[:, None] * d1)
    tau = np.linspace(0.0, 1.0, na)[None, :, None]
    above = (1 - tau) ** 2 * c1[:, None] + 2 * tau * (1 - tau) * mid[:, None] + tau**2 * c2[:, None]
    # tangents that do not meet between C1 and C2: the cubic with handles |C2 - C1|/3
    cubic = ~collinear & ~meet
    hl = np.linalg.norm(chord, axis=-1)[:, None] / 3
    p1, p2 = c1 + hl * d1, c2 - hl * d2
    bez3 = ((1 - tau) ** 3 * c1[:, None] + 3 * tau * (1 - tau) ** 2 * p1[:, None]
            + 3 * tau**2 * (1 - tau) * p2[:, None] + tau**3 * c2[:, None])
    above = np.where(cubic[:, None, None], bez3, above)
    points = np.concatenate([np.stack([y_under, z_under], -1), above], axis=1)

    beta = np.arctan(k)
    keel_dir = np.stack([np.cos(beta), np.sin(beta)], -1)
    tangent_keel = np.where(degenerate[:, None], [0.0, 1.0], keel_dir)
    straight = degenerate & (np.abs(yd) <= 1e-9 * scale)
    clen = np.linalg.norm(chord, axis=-1)
    chord_dir = chord / np.where(clen > 0, clen, 1.0)[:, None]
    tangent_deck = np.where(straight[:, None], chord_dir, d2)

    finite = np.all(np.isfinite(points), axis=(1, 2))
    problem = np.select(
        [~finite, degenerate & (area > 1e-9 * scale**2), ~degenerate & ~q_ok,
         ~degenerate & ~head_ok, zd <= p.draught],
        [6, 5, 1, 2, 4], 0,
    )
    return {
        "x": x, "area": area, "halfbreadth": b, "keel_z": zk, "local_draught": tn, "k": k,
        "p": pp, "q": q, "flattening": a, "deck": c2, "bezier_mid": mid, "points": points,
        "tangent_keel": tangent_keel, "tangent_deck": tangent_deck, "degenerate": degenerate,
        "straight": straight, "problem": problem, "feasible": problem == 0,
    }


# --------------------------------------------------------------------------- fit

def centripetal(points: np.ndarray, exponent: float = 0.5) -> np.ndarray:
    """Cumulative |ΔQ|^exponent, normalised to [0, 1], per station (axis -2)."""
    d = np.linalg.norm(np.diff(points, axis=-2), axis=-1) ** exponent
    c = np.concatenate([np.zeros(d.shape[:-1] + (1,)), np.cumsum(d, axis=-1)], axis=-1)
    return c / c[..., -1:]


class ConstrainedLSQ:
    """Every station at once: min Σ_j |C(t_j) − Q_j|² over the control points P and the
    tangent lengths α, γ subject to P_0 = Q_0, P_N = Q_n, P_1 = Q_0 + α·d0 and
    P_{N−1} = Q_n − γ·d1, by the Lagrange (KKT) system of P&T §9.4.2,

        [ AᵀA⊗I₂  0  Eᵀ ] [vec P]   [vec AᵀQ]
        [   0     0     ] [α, γ ] = [   0   ]
        [      E      0 ] [  λ  ]   [   h   ],

    one batched ``numpy.linalg.solve``. The constraint rows E, h do not change between
    sweeps and are built once; only the AᵀA and AᵀQ blocks are refilled."""

    def __init__(self, points, d0, d1, knots, degree, n_ctrl):
        n_st = points.shape[0]
        self.points, self.knots, self.degree, self.n = points, knots, degree, n_ctrl
        nv = 2 * n_ctrl + 2  # P (x, y interleaved), then α, γ
        self.nv = nv
        e = np.zeros((n_st, 8, nv))
        h = np.zeros((n_st, 8))
        last, ia, ig = n_ctrl - 1, 2 * n_ctrl, 2 * n_ctrl + 1
        for c in range(2):
            e[:, c, c] = 1.0  # P_0 = Q_0
            h[:, c] = points[:, 0, c]
            e[:, 2 + c, 2 * last + c] = 1.0  # P_N = Q_n
            h[:, 2 + c] = points[:, -1, c]
            e[:, 4 + c, 2 + c] = 1.0  # P_1 − α·d0 = Q_0
            e[:, 4 + c, ia] = -d0[:, c]
            h[:, 4 + c] = points[:, 0, c]
            e[:, 6 + c, 2 * (last - 1) + c] = 1.0  # P_{N−1} + γ·d1 = Q_n
            e[:, 6 + c, ig] = d1[:, c]
            h[:, 6 + c] = points[:, -1, c]
        self.kkt = np.zeros((n_st, nv + 8, nv + 8))
        self.kkt[:, nv:, :nv] = e
        self.kkt[:, :nv, nv:] = np.swapaxes(e, 1, 2)
        self.rhs = np.zeros((n_st, nv + 8, 1))
        self.rhs[:, nv:, 0] = h

    def __call__(self, t):
        n = self.n
        a = basis_matrices(self.knots, self.degree, t)[0]  # (n_st, n_pts, n_ctrl)
        at = np.swapaxes(a, 1, 2)
        ata = at @ a
        self.kkt[:, 0 : 2 * n : 2, 0 : 2 * n : 2] = ata
        self.kkt[:, 1 : 2 * n : 2, 1 : 2 * n : 2] = ata
        self.rhs[:, : 2 * n, 0] = (at @ self.points).reshape(a.shape[0], -1)
        z = np.linalg.solve(self.kkt, self.rhs)[..., 0]
        return z[:, : 2 * n].reshape(a.shape[0], n, 2)


def project(t, points_yz, ctrl, knots, degree, steps):
    """Newton steps on (C(t) − Q)·C'(t) = 0 for every sample of every station; each step
    limited to ``h·tanh(step/h)``, h half a knot span; then t = 0, 1 at the ends.
    ``points_yz``: the samples with the coordinate first, shape (2, n_st, n_pts)."""
    h = 0.5 / (ctrl.shape[1] - degree)
    (qy, qz) = points_yz
    for _ in range(steps):
        (cy, cz), (c1y, c1z), (c2y, c2z) = curve_derivatives(knots, degree, t, ctrl, 2)
        ry, rz = cy - qy, cz - qz
        f = ry * c1y + rz * c1z
        df = c1y * c1y + c1z * c1z + ry * c2y + rz * c2z
        step = np.where(df > 0, f / np.where(df > 0, df, 1.0), 0.0)
        t = np.clip(t - h * np.tanh(step / h), 0.0, 1.0)
    t = t.copy()
    t[:, 0], t[:, -1] = 0.0, 1.0
    return t


def anchored_fit(points, d0, d1, s, mu, ctrl0, knots, degree, polish=8):
    """One station: ``min Σ|C(t_k) − Q_k|² + μ Σ(t_k − s_k)²`` over the constrained control
    points (``P_1 = Q_0 + α·d0``, ``P_{N−1} = Q_n − γ·d1``, the interior ones free; ends
    held) and the interior samples' ``t_k``: ``scipy.optimize.least_squares`` (MINPACK's
    Levenberg–Marquardt, ``method="lm"``, analytic Jacobian) from the linear fit ``ctrl0``
    at ``t = s``, then up to ``polish`` full Newton steps with the dense exact Hessian
    ``JᵀJ + Σ r·∇²r`` (LM's Gauss–Newton model converges only linearly on a problem with
    residuals, and its stopping tests leave ~1e-9 m there). Returns the control points,
    ``t``, and whether MINPACK succeeded and the last Newton step was below 1e-13."""
    n, m = ctrl0.shape[0], points.shape[0]
    q0, qn = points[0], points[-1]
    root_mu = np.sqrt(mu)
    nu = 2 * n - 6

    def unpack(x):
        ctrl = np.empty((n, 2))
        ctrl[0], ctrl[-1] = q0, qn
        ctrl[1], ctrl[-2] = q0 + x[0] * d0, qn - x[1] * d1
        ctrl[2:-2] = x[2:nu].reshape(n - 4, 2)
        t = np.concatenate([[0.0], x[nu:], [1.0]])
        return ctrl, t

    def dz_rows(a):
        """∂(a @ ctrl)/∂z for each coordinate c: (2, m, nu)."""
        out = np.zeros((2, a.shape[0], nu))
        for c in range(2):
            out[c, :, 0] = a[:, 1] * d0[c]
            out[c, :, 1] = -a[:, n - 2] * d1[c]
            out[c, :, 2 + c : nu : 2] = a[:, 2 : n - 2]
        return out

    def residual(x):
        ctrl, t = unpack(x)
        r = basis_matrices(knots, degree, t)[0] @ ctrl - points
        return np.concatenate([r[:, 0], r[:, 1], root_mu * (t[1:-1] - s[1:-1])])

    def jacobian(x):
        ctrl, t = unpack(x)
        a, a1 = basis_matrices(knots, degree, t, 1)
        c1 = a1 @ ctrl
        jac = np.zeros((3 * m - 2, nu + m - 2))
        jz = dz_rows(a)
        for c in range(2):
            jac[c * m : (c + 1) * m, :nu] = jz[c]
            jac[c * m + np.arange(1, m - 1), nu + np.arange(m - 2)] = c1[1:-1, c]
        jac[2 * m + np.arange(m - 2), nu + np.arange(m - 2)] = root_mu
        return jac

    def newton_step(x):
        ctrl, t = unpack(x)
        a, a1, a2 = basis_matrices(knots, degree, t, 2)
        r = a @ ctrl - points
        jac, res = jacobian(x), residual(x)
        hess = jac.T @ jac
        k = np.arange(1, m - 1)
        hess[nu + k - 1, nu + k - 1] += np.sum(r[k] * (a2 @ ctrl)[k], -1)  # r·C''
        cross = np.einsum("kc,ckz->kz", r, dz_rows(a1))[k]  # r·∂C'(t_k)/∂z
        hess[nu + k - 1, :nu] += cross
        hess[:nu, nu + k - 1] += cross.T
        return np.linalg.solve(hess, -jac.T @ res)

    alpha = (ctrl0[1] - q0) @ d0 / (d0 @ d0)
    gamma = (qn - ctrl0[-2]) @ d1 / (d1 @ d1)
    x0 = np.concatenate([[alpha, gamma], ctrl0[2:-2].ravel(), s[1:-1]])
    sol = scipy.optimize.least_squares(residual, x0, jac=jacobian, method="lm",
                                       xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=2000)  # fmt: skip
    x, step = sol.x, np.inf
    for _ in range(polish):
        dx = newton_step(x)
        x, step = x + dx, np.max(np.abs(dx))
        if step < 1e-13:
            break
    ctrl, t = unpack(x)
    return ctrl, t, bool(sol.status > 0 and step < 1e-13)


def fit_stations(st: dict, opts: RefOptions) -> dict:
    """Sec. 3.4 with the anchored objective, station by station (`anchored_fit`): anchors
    ``s`` centripetal (chord length for straight stations), ``μ = (w·L)²`` with ``L`` the
    sample polygon's length; then the foot points on the fitted curve (``projection_steps``
    Newton steps from the fit's ``t``) and the sample-to-curve distances."""
    degree, n_ctrl = opts.fit_degree, opts.n_ctrl
    knots = clamped_uniform_knots(n_ctrl, degree)
    pts, straight = st["points"], st["straight"][:, None]
    lsq = ConstrainedLSQ(pts, st["tangent_keel"], st["tangent_deck"], knots, degree, n_ctrl)
    pts_yz = np.ascontiguousarray(np.moveaxis(pts, -1, 0))
    s = np.where(straight, centripetal(pts, 1.0), centripetal(pts))
    ctrl0 = lsq(s)
    length = np.sum(np.linalg.norm(np.diff(pts, axis=1), axis=-1), -1)
    ctrl, t, converged = np.empty_like(ctrl0), np.empty_like(s), np.empty(pts.shape[0], bool)
    for i in range(pts.shape[0]):
        ctrl[i], t[i], converged[i] = anchored_fit(
            pts[i], st["tangent_keel"][i], st["tangent_deck"][i], s[i],
            (opts.fit_anchor * length[i]) ** 2, ctrl0[i], knots, degree)  # fmt: skip
    t = project(t, pts_yz, ctrl, knots, degree, opts.projection_steps)
    r = curve_derivatives(knots, degree, t, ctrl)[0] - pts_yz
    dist = np.sqrt(np.sum(r**2, 0))
    x = np.broadcast_to(st["x"][:, None, None], ctrl.shape[:2] + (1,))
    return {
        "control_points": np.concatenate([x, ctrl], -1), "knots": knots, "degree": degree,
        "params": t, "distances": dist, "max_distance": dist.max(-1), "converged": converged,
    }


# --------------------------------------------------------------------------- loft

def loft(fit_cp: np.ndarray, degree_v: int) -> dict:
    """Interpolate the stations' control points in v (Eq. 23): centripetal v averaged over
    the control-point rows, averaged knots, one LU solve for all right-hand sides."""
    n_st = fit_cp.shape[0]
    degree_v = min(degree_v, n_st - 1)
    step = np.sqrt(np.linalg.norm(np.diff(fit_cp, axis=0), axis=-1))  # (n_st − 1, n_ctrl)
    c = np.concatenate([np.zeros((1, step.shape[1])), np.cumsum(step, 0)], 0)
    v = np.mean(c / c[-1], axis=-1)
    knots_v = averaged_knots(v, degree_v)
    mat = basis_matrices(knots_v, degree_v, v)[0]
    w = scipy.linalg.solve(mat, fit_cp.reshape(n_st, -1), check_finite=False).reshape(fit_cp.shape)
    return {
        "control_points": np.swapaxes(w, 0, 1), "knots_v": knots_v, "degree_v": degree_v,
        "station_v": v,
    }


# --------------------------------------------------------------------------- all

def _profile_of(p: RefParams):
    def profile(name, x):
        return profile_eval(*p.profiles[name], x)

    return profile


def fair_sequential(params, options=None):
    """The fair SAC, then the fair waterline for its station areas (`benchmarks.reference.fair`):
    ``(sac_control_points, sac_ok, wl_control_points, wl_ok)``."""
    from . import fair

    p, opts = as_numpy(params), as_options(options)
    sac_cp, sac_ok = fair.fair_sac(p, opts.curve_ctrl)
    knots = fair.graded_knots(opts.curve_ctrl)
    xi = np.linspace(0.0, 1.0, opts.n_stations)[1:-1]
    area = _curve_y(sac_cp, knots, xi)  # X(t) = LWL·t
    wl_cp, wl_ok = fair.fair_waterline(p, area, opts.curve_ctrl, opts.n_stations, opts.station_q, _profile_of(p), opts.section_family)
    return sac_cp, sac_ok, wl_cp, wl_ok


def fair_curves(p: RefParams, opts: RefOptions):
    """The fair SAC and waterline (`benchmarks.reference.fair`), as `solve_curve`'s dicts."""
    from . import fair

    sac_cp, sac_ok, wl_cp, wl_ok = fair_sequential(p, opts)
    knots = fair.graded_knots(opts.curve_ctrl)
    if sac_ok and not wl_ok:  # the waterline for this SAC leaves a station unbuildable: both together
        sac_j, wl_j, ok = fair.fair_joint(p, opts.curve_ctrl, opts.n_stations, opts.station_q, _profile_of(p), opts.section_family)
        if ok:
            sac_cp, wl_cp, wl_ok = sac_j, wl_j, True
    sac = {"control_points": sac_cp, "converged": sac_ok, "realistic": sac_ok, "knots": knots}
    wl = {"control_points": wl_cp, "converged": wl_ok, "realistic": wl_ok, "knots": knots}
    return sac, wl


def reference_design(params, options=None) -> dict:
    """SAC → waterline → stations → fits → loft, in NumPy/SciPy.

    ``params``: a `diffhull.HullParameters` (or `RefParams`); ``options``: a
    `diffhull.DesignOptions` (or `RefOptions`, or ``None`` for the defaults;
    ``closure=True`` is not implemented). Returns a dict of NumPy arrays and flags.
    """
    p, opts = as_numpy(params), as_options(options)
    if opts.curves == "fair":
        sac, wl = fair_curves(p, opts)
    else:
        sac = solve_curve(sac_system(p), sac_starts(p), p.lwl, opts)
        wl = solve_curve(wl_system(p), wl_starts(p), p.lwl, opts)
    knots = {} if opts.curves != "fair" else {"sac_knots": sac["knots"], "wl_knots": wl["knots"]}
    st = build_stations(p, sac["control_points"], wl["control_points"], opts, **knots)
    fits = fit_stations(st, opts)
    surf = loft(fits["control_points"], opts.loft_degree)
    return {
        "sac": sac,
        "waterline": wl,
        "stations": st,
        "fits": fits,
        "surface": surf,
        "sac_control_points": sac["control_points"],
        "wl_control_points": wl["control_points"],
        "sac_realistic": sac["realistic"],
        "wl_realistic": wl["realistic"],
        "fit_control_points": fits["control_points"],
        "fit_max_distance": fits["max_distance"],
        "surface_control_points": surf["control_points"],
        "station_v": surf["station_v"],
    }
