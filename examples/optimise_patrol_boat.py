# %% [markdown]
# # Minimum-resistance patrol boat: a gradient-based hull-form optimisation with diffhull
#
# The hull is the patrol boat of Pérez & Clemente (2011), Sec. 4.1 (`diffhull.presets.patrol_boat()`).
# We minimise its calm-water resistance at a design speed over some of the free Table 1
# parameters. Displacement, LCB, length and draught are *inputs* of the method, met exactly by the
# SAC (Eqs. 6–10), so they stay fixed by construction: the optimiser cannot buy a lower resistance
# with a smaller ship.
#
# **Objective** — thin-ship total resistance at the design speed V:
# `R_T = (1 + k1) R_F + R_W`, with
# * `R_F`: ITTC-1957 friction on the wetted area of the B-spline surface (`diffhull.hydrostatics`),
# * `1 + k1`: Holtrop & Mennen's (1982) form factor from the hull's particulars,
# * `R_W`: Michell's wave resistance integrated on the surface (`diffhull.resistance.michell`).
#
# Every term is a JAX function of the surface, so JAX's automatic differentiation gives the
# gradient w.r.t. the Table 1 parameters through the whole pipeline (SAC and waterline root
# solves, stations, constrained fits, loft, hydrostatics, Michell's integral).
#
# This notebook is also `examples/optimise_patrol_boat.py` (the same cells; the notebook is
# written and executed by `python examples/to_notebook.py examples/optimise_patrol_boat.py
# notebooks/optimise_patrol_boat.ipynb`). CI runs it with `DIFFHULL_QUICK=1`: three
# optimiser iterations and a 4 × 4 sweep.

# %%
import dataclasses
import os
import time

import jax
import jax.numpy as jnp
import matplotlib.pyplot as plt
import numpy as np
import scipy.optimize

import diffhull as dh
from diffhull.resistance import frictional_resistance, holtrop_mennen_of, michell

QUICK = os.environ.get("DIFFHULL_QUICK") == "1"  # CI: few iterations, a small sweep
base = dh.presets.patrol_boat()
options = dh.DesignOptions()  # the preset's sizes: 21 stations, cubic fits with 9 control points
L = float(base.lwl)
FROUDE = 0.35
SPEED = FROUDE * np.sqrt(9.81 * L)  # m/s
print(f"LWL = {L} m, design speed V = {SPEED:.3f} m/s = {SPEED / 0.5144:.2f} kn (Fn = {FROUDE})")

# %% [markdown]
# ## Free variables and bounds
#
# The patrol boat sits in a narrow band of parameters for which the SAC has a realistic
# (ship-like) root (SPEC trap 4): moving LCB alone by 0.5 % loses it. So LCB stays at the
# preset's value and XMAX moves only within the band. The bounds below are inside the ranges
# where every stage succeeds when each parameter moves alone (measured by a 1-D sweep of each,
# 41 values over ±10 %); jointly, the constraints below keep the hull valid.

# %%
FREE = {  # name: (lower, upper)
    "x_max": (7.58, 7.68),
    "sac_angle_aft": (15.5, 17.5),
    "awp": (81.0, 82.6),
    "wl_angle_aft": (12.8, 15.2),
    "wl_angle_fore": (55.0, 62.0),
}
names = list(FREE)
lower = np.array([FREE[n][0] for n in names])
upper = np.array([FREE[n][1] for n in names])
x0 = np.array([float(getattr(base, n)) for n in names])


def with_free(x):
    return dataclasses.replace(base, **{n: x[i] for i, n in enumerate(names)})


def resistance(hull, speed, hydro=None):
    """R_T = (1 + k1) R_F + R_W in newtons (see the introduction), and its three terms."""
    hydro = dh.hydrostatics(hull) if hydro is None else hydro
    form = holtrop_mennen_of(hull, speed, hydrostatics=hydro).form_factor
    r_f = frictional_resistance(hydro, speed)
    r_w = michell(hull, speed)
    return form * r_f + r_w, (r_f, form, r_w)


# %% [markdown]
# ## Constraints
#
# Besides the bounds, a valid hull needs realistic SAC and waterline roots (control abscissae
# increasing inside [0, LWL], ordinates ≥ 0) and every station fitted within the 2 mm
# tolerance (the constraint asks for 1.98 mm). Both are smooth functions of the variables, so they are given to the optimiser as
# inequality constraints `c(x) ≥ 0` with their Jacobians, rather than discovered by failing:
# `c = [tolerance − fit distance of each station, steps of the SAC and waterline control
# abscissae − 1 mm, inner SAC and waterline ordinates]`. The designs use a looser fit tolerance
# (5 mm) so that a trial point slightly outside the 2 mm constraint is still a hull to measure.

# %%
TOLERANCE = 0.99 * options.tolerance  # 20 µm inside it: SLSQP may end a hair outside a constraint
trial_options = dataclasses.replace(options, tolerance=2.5 * options.tolerance)


def evaluate(x):
    hull = dh.design(with_free(x), trial_options, throw=False)
    r_t, _ = resistance(hull, SPEED)
    sac, wl = hull.sac.control_points, hull.waterline.control_points
    c = jnp.concatenate([
        (TOLERANCE - hull.fits.max_distance) / TOLERANCE,
        (jnp.diff(sac[:, 0]) - 1e-3) / L,
        (jnp.diff(wl[:, 0]) - 1e-3) / L,
        sac[1:-1, 1] / float(base.sac_area_aft),
        wl[1:-1, 1] / float(base.wl_halfbreadth_aft),
    ])
    return jnp.concatenate([(r_t / 1e3)[None], c]), hull.status


evaluate_jit = jax.jit(evaluate)
jacobian = jax.jit(jax.jacfwd(lambda x: evaluate(x)[0]))  # 5 variables: forward mode is cheapest
t = time.perf_counter()
v0, s0 = evaluate_jit(jnp.asarray(x0))
print(f"start: R_T = {float(v0[0]):.4f} kN, status {int(s0)}, smallest constraint {float(v0[1:].min()):.3f} "
      f"(compiled in {time.perf_counter() - t:.0f} s)")

# %% [markdown]
# ## Optimise
#
# `scipy.optimize.minimize(method="SLSQP")` with the bounds, the constraints and the
# Jacobian of both from diffhull (forward mode through the whole pipeline: the SAC and
# waterline root solves by the implicit function theorem, the fits, the loft, the
# hydrostatics and Michell's integral). The variables are scaled to [0, 1].

# %%
scale = upper - lower
history = []
cache = {}


def values(z):
    key = tuple(np.asarray(z))
    if key not in cache:
        x = jnp.asarray(lower + np.asarray(z) * scale)
        v, status = evaluate_jit(x)
        cache[key] = (np.asarray(v), int(status), x)
    return cache[key]


def jac(z):
    v, status, x = values(z)
    return np.asarray(jacobian(x)) * scale[None]


def record(z):
    v, status, _ = values(z)
    history.append((v[0], v[1:].min(), status))
    print(f"  iteration {len(history):2d}: R_T = {v[0]:.5f} kN, smallest constraint {v[1:].min():+.4f}, "
          f"status {status}")


t = time.perf_counter()
res = scipy.optimize.minimize(
    lambda z: values(z)[0][0], (x0 - lower) / scale, jac=lambda z: jac(z)[0], method="SLSQP",
    bounds=[(0.0, 1.0)] * len(names),
    constraints=[{"type": "ineq", "fun": lambda z: values(z)[0][1:], "jac": lambda z: jac(z)[1:]}],
    options={"maxiter": 3 if QUICK else 30, "ftol": 1e-9}, callback=record,
)
x_opt = lower + res.x * scale
print(f"{res.message} after {res.nit} iterations, {res.nfev} evaluations, {time.perf_counter() - t:.0f} s")
for n, a, b, lo, hi in zip(names, x0, x_opt, lower, upper):
    print(f"  {n:15s} {a:9.4f} -> {b:9.4f}   bounds [{lo}, {hi}]")


# %% [markdown]
# ## The optimum is a valid hull with the same displacement
#
# The SAC meets displacement and LCB to its solver tolerance whatever the free variables are;
# the surface (a 2 mm least-squares fit of the stations) carries them to about 1e-4 relative.

# %%
start = dh.design(with_free(jnp.asarray(x0)), options)  # throw=True: raises unless valid
best = dh.design(with_free(jnp.asarray(x_opt)), options)  # with the 2 mm tolerance
for label, hull in (("start", start), ("optimum", best)):
    h = dh.hydrostatics(hull)
    r_t, (r_f, form, r_w) = resistance(hull, SPEED)
    print(
        f"{label:8s} status {int(hull.status)}  SAC residual {np.abs(np.asarray(hull.sac.residual)).max():.1e}  "
        f"surface Disp {float(h.displacement):.4f} m³ (target {float(base.displacement)})  "
        f"LCB {float(h.lcb):.4f} m  fit {1e3 * float(hull.max_fit_distance):.3f} mm\n"
        f"{'':8s} R_T {float(r_t) / 1e3:.4f} kN = (1 + k1) {float(form):.4f} × R_F {float(r_f) / 1e3:.4f} kN "
        f"+ R_W {float(r_w) / 1e3:.4f} kN"
    )
print(f"R_T change: {100 * (float(resistance(best, SPEED)[0]) / float(resistance(start, SPEED)[0]) - 1):+.2f} %")

# %% [markdown]
# ## Lines plans, start and optimum

# %%
import io  # noqa: E402


def lines_image(hull):
    buf = io.BytesIO()
    dh.plot_lines(hull).savefig(buf, format="png", dpi=60)
    buf.seek(0)
    return plt.imread(buf)


fig, axes = plt.subplots(1, 2, figsize=(18, 6), layout="constrained")
for ax, hull, title in zip(axes, (start, best), ("start (preset)", "optimum")):
    ax.imshow(lines_image(hull))
    ax.set_title(title)
    ax.axis("off")
plt.show()

# %% [markdown]
# ## Resistance over speed
#
# Michell's integral and the friction line, vmapped over speeds; Holtrop & Mennen's total
# (from the same particulars) for comparison. Holtrop's regression was fitted to displacement
# ships up to Fn ≈ 0.5; Michell's thin-ship theory is the cruder the fuller the hull.

# %%
speeds = jnp.linspace(0.2, 0.6, 5 if QUICK else 11) * np.sqrt(9.81 * L)
fig, ax = plt.subplots(figsize=(8, 5))
for hull, label, colour in ((start, "start", "C0"), (best, "optimum", "C1")):
    r_t, (r_f, form, r_w) = jax.vmap(lambda v, h=hull: resistance(h, v))(speeds)
    hm = jax.vmap(lambda v, h=hull: holtrop_mennen_of(h, v).total)(speeds)
    fn = speeds / np.sqrt(9.81 * L)
    ax.plot(fn, r_t / 1e3, colour, label=f"{label}: (1+k1) R_F + R_W (Michell)")
    ax.plot(fn, r_w / 1e3, colour, ls="--", label=f"{label}: R_W (Michell)")
    ax.plot(fn, hm / 1e3, colour, ls=":", label=f"{label}: Holtrop & Mennen total")
ax.axvline(FROUDE, color="k", lw=0.8)
ax.set_xlabel("Froude number")
ax.set_ylabel("resistance (kN)")
ax.legend(fontsize=8)
plt.show()

# %% [markdown]
# ## Convergence

# %%
fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11, 4), layout="constrained")
r_hist = [h[0] for h in history]
ax.plot(np.arange(1, len(history) + 1), r_hist, "o-")
ax.axhline(float(v0[0]), color="0.5", lw=0.8, label="start")
ax.set_xlabel("SLSQP iteration")
ax.set_ylabel("R_T (kN)")
ax.legend()
ax2.plot(np.arange(1, len(history) + 1), [h[1] for h in history], "o-")
ax2.axhline(0.0, color="k", lw=0.8)
ax2.set_xlabel("SLSQP iteration")
ax2.set_ylabel("smallest constraint c(x) (≥ 0 is valid)")
plt.show()

# %% [markdown]
# ## The gradient at the optimum against central finite differences
#
# At a constrained optimum the gradient is not zero: it is balanced by the active constraints.
# The forward-mode gradient the optimiser used, against central differences of the objective,
# variable by variable. (Reverse mode through the same pipeline is checked against finite
# differences in `tests/test_hydro_gradients.py`; with five variables forward mode is cheaper.)

# %%
x_best = jnp.asarray(x_opt)
g_fwd = np.asarray(jacobian(x_best))[0]
print(f"{'variable':15s} {'diffhull':>12s} {'central FD':>12s}  rel. error")
for i, n in enumerate(names):
    h = 1e-5 * max(abs(x_opt[i]), 1.0)
    e = np.zeros_like(x_opt)
    e[i] = h
    fp, sp = evaluate_jit(jnp.asarray(x_opt + e))
    fm, sm = evaluate_jit(jnp.asarray(x_opt - e))
    fd = (float(fp[0]) - float(fm[0])) / (2 * h)
    err = abs(g_fwd[i] - fd) / max(abs(fd), 1e-12)
    print(f"{n:15s} {g_fwd[i]:12.6g} {fd:12.6g}  {err:.1e}"
          f"{'' if int(sp) == int(sm) == 0 else '  (a neighbour is not a valid hull)'}")

# %% [markdown]
# ## A vmapped sweep: resistance over LCB × XMAX (a map of the valid band)
#
# `diffhull.sweep` designs a grid of hulls in vmapped, chunked batches; failed designs come back
# as NaN with their status. The other parameters are the preset's. The map shows why LCB was
# held fixed: the SAC has a realistic root only in a narrow diagonal band of (LCB, XMAX)
# (SPEC trap 4), and the band moves when the other parameters do.

# %%
n_grid = 4 if QUICK else 12
lcbs = np.linspace(7.37, 7.43, n_grid)
xmaxs = np.linspace(7.2, 7.8, n_grid)
LCB, XMAX = np.meshgrid(lcbs, xmaxs, indexing="ij")
grid = jax.tree_util.tree_map(lambda a: jnp.broadcast_to(a, (LCB.size,) + jnp.shape(a)), base)
grid = dataclasses.replace(grid, lcb=jnp.asarray(LCB.ravel()), x_max=jnp.asarray(XMAX.ravel()))
t = time.perf_counter()
result = dh.sweep(grid, options, objective=lambda hull, hydro: resistance(hull, SPEED, hydro)[0] / 1e3,
                  progress=False)
print(f"{LCB.size} designs in {time.perf_counter() - t:.0f} s; {int(np.sum(result.status == 0))} valid")
R = np.where(result.status == 0, result.objective, np.nan).reshape(LCB.shape)
fig, ax = plt.subplots(figsize=(7, 5))
cs = ax.pcolormesh(XMAX, LCB, R, shading="nearest")  # cells: the valid band is narrow
fig.colorbar(cs, label="R_T (kN)")
ax.scatter(XMAX[np.isnan(R)], LCB[np.isnan(R)], s=4, c="0.7", label="no valid design")
ax.plot(float(base.x_max), float(base.lcb), "r*", ms=12, label="preset (the start)")
ax.set_xlabel("XMAX (m)")
ax.set_ylabel("LCB (m)")
ax.legend(fontsize=8)
plt.show()
