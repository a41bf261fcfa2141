# %% [markdown]
# # Minimum-resistance patrol boat: a gradient-based hull-form optimisation with diffhull
#
# The hull is the patrol boat of Pérez & Clemente (2011), Sec. 4.1 (`diffhull.presets.patrol_boat()`).
# We minimise its calm-water resistance per unit weight at a design speed over Table 1
# parameters, twice:
#
# 1. with **fair curves** (`DesignOptions(curves="fair")`: fairness-optimal SAC and waterline that
#    meet the same constraints, `diffhull._fair`), over seven parameters, displacement and LCB
#    among them, each free within ±10 % of the preset;
# 2. with **the paper's curves** (the 2 × 2 root solves of Secs. 3.1–3.2) over the five
#    parameters and the narrow bounds in which that method still finds ship-like roots
#    (SPEC trap 4: moving LCB alone by 0.5 % loses them).
#
# **Objective** — the resistance-to-weight ratio `R_T / (ρ g ∇)` at the design speed V, with
# the thin-ship total resistance `R_T = (1 + k1) R_F + R_W`:
# * `R_F`: ITTC-1957 friction on the wetted area of the B-spline surface (`diffhull.hydrostatics`),
# * `1 + k1`: Holtrop & Mennen's (1982) form factor from the hull's particulars,
# * `R_W`: Michell's wave resistance integrated on the surface (`diffhull.resistance.michell`),
# * `∇`: the displaced volume of the surface. Dividing by the weight keeps a free displacement
#   from buying a lower resistance with a smaller ship.
#
# Every term is a JAX function of the surface, so JAX's automatic differentiation gives the
# gradient w.r.t. the Table 1 parameters through the whole pipeline (the SAC and waterline
# solves, stations, constrained fits, loft, hydrostatics, Michell's integral).
#
# This notebook is also `examples/optimise_patrol_boat.py` (the same cells; the notebook is
# written and executed by `python examples/to_notebook.py examples/optimise_patrol_boat.py
# notebooks/optimise_patrol_boat.ipynb`). `tests/test_notebook.py --slow` runs it with
# `DIFFHULL_QUICK=1`: three iterations per optimiser run and 4 × 4 sweeps.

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

QUICK = os.environ.get("DIFFHULL_QUICK") == "1"  # few iterations, small sweeps
base = dh.presets.patrol_boat()
L = float(base.lwl)
FROUDE = 0.35
SPEED = FROUDE * np.sqrt(9.81 * L)  # m/s
WEIGHT = 1025.0 * 9.81  # ρ g of sea water, N/m³ (the resistance modules' ρ)
print(f"LWL = {L} m, design speed V = {SPEED:.3f} m/s = {SPEED / 0.5144:.2f} kn (Fn = {FROUDE})")


def resistance(hull, speed, hydro=None):
    """R_T = (1 + k1) R_F + R_W in newtons (see the introduction), and its three terms."""
    hydro = dh.hydrostatics(hull) if hydro is None else hydro
    form = holtrop_mennen_of(hull, speed, hydrostatics=hydro).form_factor
    r_f = frictional_resistance(hydro, speed)
    r_w = michell(hull, speed)
    return form * r_f + r_w, (r_f, form, r_w)


def specific_resistance(hull, speed, hydro=None):
    """R_T / (ρ g ∇), dimensionless, with ∇ the displaced volume of the surface."""
    hydro = dh.hydrostatics(hull) if hydro is None else hydro
    return resistance(hull, speed, hydro)[0] / (WEIGHT * hydro.displacement)


# %% [markdown]
# ## Two studies: free variables, bounds and options
#
# With fair curves every parameter gets the same ±10 % box, and the stations are fitted with
# 13 control points instead of the preset's 9 (the scan below shows why). The paper-method
# bounds are inside the ranges where every stage succeeds when each parameter moves alone
# (1-D scans of 41 values over ±10 %).

# %%
FAIR_NAMES = ("displacement", "lcb", "x_max", "sac_angle_aft", "awp", "wl_angle_aft", "wl_angle_fore")
STUDIES = {
    "fair": (
        dh.DesignOptions(curves="fair", n_ctrl=13),
        {n: (0.9 * float(getattr(base, n)), 1.1 * float(getattr(base, n))) for n in FAIR_NAMES},
    ),
    "paper": (
        dh.DesignOptions(),  # the preset's sizes: 21 stations, cubic fits with 9 control points
        {"x_max": (7.58, 7.68), "sac_angle_aft": (15.5, 17.5), "awp": (81.0, 82.6),
         "wl_angle_aft": (12.8, 15.2), "wl_angle_fore": (55.0, 62.0)},
    ),
}
for label, (options, free) in STUDIES.items():
    print(f"{label}: curves={options.curves!r}, n_ctrl={options.n_ctrl}")
    for n, (lo, hi) in free.items():
        print(f"  {n:15s} {float(getattr(base, n)):9.4f} in [{lo:.4f}, {hi:.4f}]")

# %% [markdown]
# Displacement alone over ±10 % with fair curves: the status of each design (0: a hull,
# 7: a station misses the 2 mm fit tolerance, 11: no fair curves keep every station
# buildable), with 9 and with 13 control points per station.

# %%
scan = np.linspace(0.9, 1.1, 11)
row = dh.batch(base, displacement=float(base.displacement) * scan)
print("displacement / preset's:", " ".join(f"{s:5.2f}" for s in scan))
for n_ctrl in (9, 13):
    status = dh.sweep(row, dh.DesignOptions(curves="fair", n_ctrl=n_ctrl), hydrostatics=False,
                      progress=False).status
    print(f"status, n_ctrl = {n_ctrl:2d}:   ", " ".join(f"{int(s):5d}" for s in status))

# %% [markdown]
# ## Constraints
#
# Besides the bounds, a valid hull needs every station fitted within the 2 mm tolerance (the
# constraint asks for 1.98 mm) and curves the method can build. Both are differentiable
# functions of the variables (piecewise, with fair curves: see "Optimise"), so they are given
# to the optimiser as inequality constraints `c(x) ≥ 0` with their Jacobians, rather than
# discovered by failing:
#
# * both studies: `tolerance − fit distance` of each station;
# * fair curves: each interior station's exponent q of Eq. (17) inside the range the fair SAC
#   keeps it in (`options.station_q`, here 5 % inside it). While no station is at that bound
#   every station is Eq. (17)'s and the fair curves' QP is feasible; fuller, a station's
#   bottom flattens (the fair curves' default flat sections) and fuller still there are no
#   fair curves (status `curves_infeasible`), where the optimiser would see only a failure;
# * the paper's curves: realistic SAC and waterline roots (control abscissae increasing
#   inside [0, LWL], ordinates ≥ 0).
#
# The trial designs use a looser fit tolerance (5 mm), so that a trial point slightly outside
# the 2 mm constraint is still a hull to measure. A trial point of SLSQP's line search for
# which the method builds no hull at all has no resistance; it is given twice the start's
# objective and every constraint −1, so that the line search steps back.

# %%
TOLERANCE = 0.99 * dh.DesignOptions().tolerance  # 20 µm inside: SLSQP may end a hair outside


def study_functions(options, names):
    trial = dataclasses.replace(options, tolerance=2.5 * options.tolerance)
    q_lo, q_hi = 1.05 * options.station_q[0], 0.95 * options.station_q[1]

    def evaluate(x):
        params = dataclasses.replace(base, **{n: x[i] for i, n in enumerate(names)})
        hull = dh.design(params, trial, throw=False)
        c = [(TOLERANCE - hull.fits.max_distance) / TOLERANCE]
        if options.curves == "fair":
            q = hull.stations.q[1:-1]
            c += [(q_hi - q) / q_hi, (q - q_lo) / q_lo]
        else:
            sac, wl = hull.sac.control_points, hull.waterline.control_points
            c += [(jnp.diff(sac[:, 0]) - 1e-3) / L, (jnp.diff(wl[:, 0]) - 1e-3) / L,
                  sac[1:-1, 1] / float(base.sac_area_aft), wl[1:-1, 1] / float(base.wl_halfbreadth_aft)]
        built = (hull.status == dh.STATUS.successful) | (hull.status == dh.STATUS.fit_tolerance)
        objective = jax.lax.cond(built, lambda h: 1e3 * specific_resistance(h, SPEED),
                                 lambda h: jnp.asarray(jnp.nan), hull)  # no surface: no resistance
        return jnp.concatenate([objective[None], *c]), hull.status

    # few variables: forward mode is cheapest
    return jax.jit(evaluate), jax.jit(jax.jacfwd(lambda x: evaluate(x)[0]))


# %% [markdown]
# ## Optimise
#
# `scipy.optimize.minimize(method="SLSQP")` with the bounds, the constraints and the
# Jacobian of both from diffhull (forward mode through the whole pipeline: the curve solves
# by the implicit function theorem, the fits, the loft, the hydrostatics and Michell's
# integral). The variables are scaled to [0, 1]. The objective is printed as
# 1000 R_T / (ρ g ∇).
#
# The design is a smooth function of the parameters only piecewise: where one of the fair
# curves' discrete choices switches (the waterline's widest point on a grid of candidates,
# the stations' above-water shape, the joint SAC and waterline solve), the stations and
# with them the fit distances jump. SLSQP's merit function accepts iterates outside the
# constraints, and across such a jump its linearisation is wrong, so it can wander. The
# study therefore keeps the best valid hull of every point it evaluates, restarts SLSQP once
# from it if the first run ends without converging, and reports that hull.

# %%
def optimise(label):
    options, free = STUDIES[label]
    names = list(free)
    lower, upper = (np.array([free[n][i] for n in names]) for i in (0, 1))
    x0 = np.array([float(getattr(base, n)) for n in names])
    evaluate, jacobian = study_functions(options, names)
    scale = upper - lower
    history, cache, refused, best = [], {}, [], {}

    def values(z):
        key = tuple(np.asarray(z))
        if key not in cache:
            v, status = evaluate(jnp.asarray(lower + np.asarray(z) * scale))
            v = np.asarray(v)
            if not np.all(np.isfinite(v)):  # no hull (the start is one)
                refused.append(status)
                v = np.concatenate([[2.0 * cache[None][0][0]], -np.ones(v.size - 1)])
            cache[key] = (v, int(status))
            if v[1:].min() >= 0 and v[0] < best.get("f", np.inf):  # a valid hull, the best yet
                best.update(f=v[0], z=np.array(z, dtype=float))
        return cache[key]

    def jac(z):
        return np.asarray(jacobian(jnp.asarray(lower + np.asarray(z) * scale))) * scale[None]

    def record(z):
        v, status = values(z)
        history.append((v[0], v[1:].min()))
        print(f"  iteration {len(history):2d}: 1000 R_T/W = {v[0]:.5f}, smallest constraint "
              f"{v[1:].min():+.4f}, status {status}")

    t = time.perf_counter()
    cache[None] = values((x0 - lower) / scale)
    v0, s0 = cache[None]
    print(f"{label}: start 1000 R_T/W = {v0[0]:.5f}, status {s0}, smallest constraint {v0[1:].min():.3f} "
          f"(compiled in {time.perf_counter() - t:.0f} s)")
    t = time.perf_counter()
    f0 = float(v0[0])  # SLSQP sees f / f(start): its first step is the gradient's length
    for run in (1, 2):
        res = scipy.optimize.minimize(
            lambda z: values(z)[0][0] / f0, best.get("z", (x0 - lower) / scale), jac=lambda z: jac(z)[0] / f0, method="SLSQP",
            bounds=[(0.0, 1.0)] * len(names),
            constraints=[{"type": "ineq", "fun": lambda z: values(z)[0][1:], "jac": lambda z: jac(z)[1:]}],
            options={"maxiter": 3 if QUICK else 40, "ftol": 1e-10}, callback=record,
        )
        print(f"{label}, run {run}: {res.message} after {res.nit} iterations, {res.nfev} evaluations; "
              f"{len(refused)} trial points so far with no hull (status {sorted(set(map(int, refused)))})")
        if res.success and values(res.x)[0][1:].min() >= 0:
            break
        print(f"{label}: restarting from the best valid hull yet (1000 R_T/W = {best['f']:.5f})")
    x_opt = lower + best["z"] * scale
    print(f"{label}: best valid hull 1000 R_T/W = {best['f']:.5f} after {len(history)} iterations, "
          f"{len(cache) - 1} evaluations, {time.perf_counter() - t:.0f} s")
    for n, a, b, lo, hi in zip(names, x0, x_opt, lower, upper):
        at = " (at a bound)" if min(b - lo, hi - b) < 1e-6 * (hi - lo) else ""
        print(f"  {n:15s} {a:9.4f} -> {b:9.4f}   bounds [{lo:.4f}, {hi:.4f}]{at}")
    return {"names": names, "x0": x0, "x_opt": x_opt, "f_opt": float(best["f"]), "history": history, "v0": v0,
            "evaluate": evaluate, "jacobian": jacobian, "options": options}


fair = optimise("fair")
paper = optimise("paper")


# %% [markdown]
# ## The optima are valid hulls
#
# Each optimum is designed again with the 2 mm tolerance (`throw=True`: it raises unless the
# hull is valid). The curves meet displacement and LCB to their solver tolerance whatever the
# free variables are; the surface (a 2 mm least-squares fit of the stations) carries them to
# about 1e-4 relative.

# %%
def hull_of(study, x):
    params = dataclasses.replace(base, **{n: x[i] for i, n in enumerate(study["names"])})
    return params, dh.design(params, study["options"])


rows = {}
for label, study in (("fair", fair), ("paper", paper)):
    for which in ("x0", "x_opt"):
        params, hull = hull_of(study, jnp.asarray(study[which]))
        h = dh.hydrostatics(hull)
        r_t, (r_f, form, r_w) = resistance(hull, SPEED, h)
        rows[label, which] = (hull, float(r_t / (WEIGHT * h.displacement)))
        print(
            f"{label:5s} {'start' if which == 'x0' else 'optimum':7s} status {int(hull.status)}  "
            f"curve residual {np.abs(np.asarray(hull.sac.residual)).max():.1e}  "
            f"surface Disp {float(h.displacement):.3f} m³ (target {float(params.displacement):.3f})  "
            f"LCB {float(h.lcb):.3f} m (target {float(params.lcb):.3f})  "
            f"fit {1e3 * float(hull.max_fit_distance):.3f} mm\n"
            f"{'':13s} R_T {float(r_t) / 1e3:.4f} kN = (1 + k1) {float(form):.4f} × R_F "
            f"{float(r_f) / 1e3:.4f} kN + R_W {float(r_w) / 1e3:.4f} kN;  "
            f"1000 R_T/W = {1e3 * rows[label, which][1]:.5f}"
        )
for label in ("fair", "paper"):
    change = 100 * (rows[label, "x_opt"][1] / rows[label, "x0"][1] - 1)
    print(f"R_T/W change, {label} curves: {change:+.2f} %")
print(f"fair optimum against the paper-method optimum: "
      f"{100 * (rows['fair', 'x_opt'][1] / rows['paper', 'x_opt'][1] - 1):+.2f} %")

# %% [markdown]
# ## Lines plans: the preset with fair curves and the two optima

# %%
import io  # noqa: E402


def lines_image(hull):
    buf = io.BytesIO()
    figure = dh.plot_lines(hull)
    figure.savefig(buf, format="png", dpi=60)
    plt.close(figure)
    buf.seek(0)
    return plt.imread(buf)


fig, axes = plt.subplots(1, 3, figsize=(24, 6), layout="constrained")
for ax, key, title in zip(axes, (("fair", "x0"), ("paper", "x_opt"), ("fair", "x_opt")),
                          ("preset, fair curves (the fair study's start)", "paper-method optimum",
                           "fair-curve optimum")):
    ax.imshow(lines_image(rows[key][0]))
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
for key, label, colour in ((("paper", "x0"), "preset", "C0"), (("paper", "x_opt"), "paper optimum", "C1"),
                           (("fair", "x_opt"), "fair optimum", "C2")):
    hull = rows[key][0]
    weight = WEIGHT * dh.hydrostatics(hull).displacement
    r_t, (r_f, form, r_w) = jax.vmap(lambda v, h=hull: resistance(h, v))(speeds)
    hm = jax.vmap(lambda v, h=hull: holtrop_mennen_of(h, v).total)(speeds)
    fn = speeds / np.sqrt(9.81 * L)
    ax.plot(fn, 1e3 * r_t / weight, colour, label=f"{label}: (1+k1) R_F + R_W (Michell)")
    ax.plot(fn, 1e3 * r_w / weight, colour, ls="--", label=f"{label}: R_W (Michell)")
    ax.plot(fn, 1e3 * hm / weight, colour, ls=":", label=f"{label}: Holtrop & Mennen total")
ax.axvline(FROUDE, color="k", lw=0.8)
ax.set_xlabel("Froude number")
ax.set_ylabel("1000 R / (ρ g ∇)")
ax.legend(fontsize=8)
plt.show()

# %% [markdown]
# ## Convergence

# %%
fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11, 4), layout="constrained")
for label, study, colour in (("fair", fair, "C2"), ("paper", paper, "C1")):
    it = np.arange(1, len(study["history"]) + 1)
    ax.plot(it, [h[0] for h in study["history"]], "o-", color=colour, label=f"{label} curves")
    ax2.plot(it, [h[1] for h in study["history"]], "o-", color=colour, label=f"{label} curves")
ax.axhline(float(fair["v0"][0]), color="C2", lw=0.8, ls=":", label="start (fair)")
ax.axhline(float(paper["v0"][0]), color="C1", lw=0.8, ls=":", label="start (paper)")
ax.set_xlabel("SLSQP iteration")
ax.set_ylabel("1000 R_T / (ρ g ∇)")
ax.legend(fontsize=8)
ax2.axhline(0.0, color="k", lw=0.8)
ax2.set_xlabel("SLSQP iteration")
ax2.set_ylabel("smallest constraint c(x) (≥ 0 is valid)")
ax2.legend(fontsize=8)
plt.show()

# %% [markdown]
# ## The gradient against central finite differences
#
# The forward-mode gradient the optimiser used, against central differences of the
# objective, variable by variable, at the fair study's start. (Reverse mode through the same
# pipeline is checked against finite differences in `tests/test_hydro_gradients.py`.)
#
# At the fair optimum a central difference is no check: the optimum lies on one of the
# jumps described above (the objective falls towards it, and beyond it the stations change
# and a station misses the fit constraint), so for some variables one neighbour is on the
# other side. The objective at x − h, x and x + h shows it.

# %%
def neighbours(study, x):
    """Per variable: the step h and the objective at x − h and x + h."""
    rows = []
    for i in range(x.size):
        h = 1e-5 * max(abs(x[i]), 1.0)
        e = np.zeros_like(x)
        e[i] = h
        rows.append((h, *(float(study["evaluate"](jnp.asarray(x + s * e))[0][0]) for s in (-1, 1))))
    return rows


gradient = np.asarray(fair["jacobian"](jnp.asarray(fair["x0"])))[0]
print(f"{'variable':15s} {'diffhull':>12s} {'central FD':>12s}  rel. error   at the fair start")
for n, g, (h, fm, fp) in zip(fair["names"], gradient, neighbours(fair, fair["x0"])):
    fd = (fp - fm) / (2 * h)
    print(f"{n:15s} {g:12.6g} {fd:12.6g}  {abs(g - fd) / max(abs(fd), 1e-12):.1e}")
print(f"\n{'variable':15s} {'f(x - h)':>10s} {'f(x)':>10s} {'f(x + h)':>10s}   at the fair optimum")
for n, (_, fm, fp) in zip(fair["names"], neighbours(fair, fair["x_opt"])):
    print(f"{n:15s} {fm:10.5f} {fair['f_opt']:10.5f} {fp:10.5f}")

# %% [markdown]
# ## Vmapped sweeps: where each method builds a hull, over LCB × XMAX (±10 %)
#
# `diffhull.sweep` designs a grid of hulls in vmapped, chunked batches; failed designs come
# back as NaN with their status. The other parameters are the preset's. With the paper's
# curves the SAC has a ship-like root only in a narrow diagonal band of (LCB, XMAX) (SPEC
# trap 4). The status codes of the designs that are not valid hulls are counted below them.

# %%
n_grid = 4 if QUICK else 15
lcbs = float(base.lcb) * np.linspace(0.9, 1.1, n_grid)
xmaxs = float(base.x_max) * np.linspace(0.9, 1.1, n_grid)
LCB, XMAX = np.meshgrid(lcbs, xmaxs, indexing="ij")
grid = dh.batch(base, lcb=LCB.ravel(), x_max=XMAX.ravel())
results = {}
for label in ("paper", "fair"):
    t = time.perf_counter()
    result = dh.sweep(grid, STUDIES[label][0],
                      objective=lambda hull, hydro: 1e3 * specific_resistance(hull, SPEED, hydro),
                      progress=False)
    ok = np.asarray(result.status) == 0
    codes, counts = np.unique(np.asarray(result.status)[~ok], return_counts=True)
    print(f"{label} curves: {LCB.size} designs in {time.perf_counter() - t:.0f} s; {int(ok.sum())} valid; "
          f"the others by status: {dict(zip(codes.tolist(), counts.tolist()))}")
    R = np.where(ok, result.objective, np.nan).reshape(LCB.shape)
    if ok.any():
        i = np.unravel_index(np.nanargmax(R), R.shape)
        print(f"  1000 R_T/W of the valid designs: {np.nanmin(R):.3f} … {np.nanmax(R):.3f} "
              f"(the largest at LCB {LCB[i]:.3f} m, XMAX {XMAX[i]:.3f} m)")
    results[label] = R
valid = np.concatenate([r[np.isfinite(r)] for r in results.values()])
lo, hi = np.percentile(valid, [2, 98]) if valid.size else (0.0, 1.0)
fig, axes = plt.subplots(1, 2, figsize=(13, 5), layout="constrained", sharey=True)
for ax, (label, R) in zip(axes, results.items()):
    cs = ax.pcolormesh(XMAX, LCB, R, shading="nearest", vmin=lo, vmax=hi)
    ax.scatter(XMAX[np.isnan(R)], LCB[np.isnan(R)], s=6, c="0.6", label="no valid design")
    ax.plot(float(base.x_max), float(base.lcb), "r*", ms=12, label="preset")
    ax.set_title(f"{label} curves (n_ctrl {STUDIES[label][0].n_ctrl})")
    ax.set_xlabel("XMAX (m)")
    ax.legend(fontsize=8, loc="upper left")
fig.colorbar(cs, ax=axes, label="1000 R_T / (ρ g ∇) (2nd–98th percentile; beyond: end colours)",
             extend="both")
axes[0].set_ylabel("LCB (m)")
plt.show()
