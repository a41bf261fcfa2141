"""Holtrop & Mennen (1982) and the ITTC-1957 friction line.

The oracle is the paper's own numerical example (Holtrop & Mennen, ISP 29, 1982, the
last section: L = 205 m, 25 kn). The paper itself was not available here; its printed
values are taken from three independent re-implementations that quote them:

- [O] 5777-wq/OpenHull, ``tests/test_holtrop.py`` and the docstring of
  ``openhull/holtrop.py`` ("transcribed from rendered page images of the archived paper,
  pp. 166-170"): every value below except Fn, c4 and Fn_T.
- [Y] ydeos/ydeos_hydrodynamics, ``tests/test_holtrop_mennen.py`` ("test values from the
  last page of ... Holtrop Mennen - 1982.pdf"), which notes each printed value its
  implementation misses ("... in publi").
- [X] naval-group/LOTUSim-Xdyn (xdyn), ``code/force_models/unit_tests/src/
  HoltropMennenForceModelTest.cpp``, test ``numerical_example_1982``: S, i_E, 1+k1 and
  the resistance components.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import diffhull as dh
from diffhull.resistance import (
    HoltropMennen,
    frictional_resistance,
    holtrop_mennen,
    holtrop_mennen_of,
    ittc57_cf,
)

KNOT = 1852.0 / 3600.0
EXAMPLE = dict(
    lwl=205.0, beam=32.0, draught_fore=10.0, draught_aft=10.0, displacement=37500.0,
    lcb_percent=-0.75, cm=0.98, cwp=0.75, speed=25 * KNOT, abt=20.0, hb=4.0, at=16.0,
    sapp=50.0, k2=1.5, c_stern=10.0,
)  # fmt: skip
"""The paper's example ship (rho = 1025, nu = 1.1883e-6, g = 9.81: the defaults)."""
# Two more ships through the other branches of c7, c12, c15, c16, λ, c4 and c6.
SLENDER = dict(
    lwl=150.0, beam=12.0, draught_fore=2.4, draught_aft=2.6, displacement=2430.0,
    lcb_percent=-1.0, cm=0.9, cwp=0.7, speed=10.0, abt=0.0, hb=5.0, at=0.0, sapp=20.0,
    k2=2.0, c_stern=-10.0,
)  # fmt: skip
FULL = dict(
    lwl=100.0, beam=30.0, draught_fore=8.2, draught_aft=7.8, displacement=20196.0,
    lcb_percent=3.0, cm=0.99, cwp=0.9, speed=6.0, abt=10.0, hb=3.0, at=20.0, sapp=30.0,
    k2=2.0, c_stern=0.0,
)  # fmt: skip
WATER = dict(rho=1025.0, nu=1.1883e-6, g=9.81)

# (field, printed value, printed decimals, sources): ours must round to it,
# i.e. |ours - printed| <= half a unit of the last printed digit.
PRINTED = [
    ("froude", 0.2868, 4, "Y"),
    ("lr", 81.385, 3, "O Y"),
    ("wetted_area", 7381.45, 2, "O Y X"),
    ("c12", 0.5102, 4, "O Y"),
    ("c13", 1.030, 3, "O Y"),
    ("form_factor", 1.156, 3, "O Y X"),  # 1 + k1
    ("c_f", 0.001390, 6, "O Y"),
    ("i_e", 12.08, 2, "O X"),
    ("c7", 0.1561, 4, "O Y"),
    ("c1", 1.398, 3, "O Y"),
    ("c3", 0.02119, 5, "O Y"),
    ("c2", 0.7595, 4, "O Y"),
    ("c5", 0.9592, 4, "O Y"),
    ("m1", -2.1274, 4, "O Y"),
    ("c15", -1.69385, 5, "O Y"),  # [Y]: the publication prints +1.69385 (a sign slip)
    ("m2", -0.17087, 5, "O Y"),
    ("lam", 0.6513, 4, "O Y"),
    ("p_b", 0.6261, 4, "O Y"),
    ("c4", 0.04, 2, "Y"),
    ("c_a", 0.000352, 6, "O Y"),
    ("bulb", 49.0, 0, "O Y X"),  # R_B = 0.049 kN [O], 49 N [Y X]
    ("transom", 0.0, 0, "O Y X"),  # Fn_T > 5, so c6 = 0
]

# Printed values we miss in their last digit (measured relative gap in the comment):
# the paper's own arithmetic, not transcription — the printed intermediates above all
# round correctly.
PRINTED_LOOSE = [
    ("frictional", 869.63e3, 2e-5, "O Y X"),  # ours 869.640 kN (1.1e-5)
    ("fn_i", 1.5084, 5e-5, "O Y"),  # ours 1.50835 (3.5e-5); [Y] 1.5083 too
    ("fn_t", 5.433, 3e-4, "Y"),  # ours 5.4320 (1.8e-4); [Y] 5.432 too
    ("appendage", 8.83e3, 1e-3, "O Y X"),  # ours 8.836 kN (7e-4): = R_F/S·S_APP·1.5
    # ours 556.84 kN (4.9e-4); [Y] gets 556.79 with C_P = 0.5833; even the printed
    # rounded c1, c2, c5, m1, m2, λ, Fn give 557.05, not 557.11
    ("wave", 557.11e3, 6e-4, "O Y X"),
    # ours 220.57 kN (6.4e-3): the printed R_A does not follow from the printed C_A and S,
    # ½ρV²·S·C_A = 220.26 kN with S = 7381.45, C_A = 0.000352 ([Y] 220.572, [X] "a
    # rounding error in the reference paper")
    ("correlation", 221.98e3, 7e-3, "O Y X"),
    # ours 1791.98 kN (7.1e-4): the printed total is the sum of the printed components
    # with 1 + k1 rounded to 1.156; the gap is R_A (-1.41 kN), R_W (-0.27 kN), R_F(1+k1)
    # (+0.40 kN)
    ("total", 1793.26e3, 8e-4, "O X"),
]


@pytest.fixture(scope="module")
def example() -> HoltropMennen:
    return holtrop_mennen(**EXAMPLE)


@pytest.mark.parametrize("field, printed, decimals, sources", PRINTED, ids=[p[0] for p in PRINTED])
def test_worked_example_printed_precision(example, field, printed, decimals, sources):
    ours = float(getattr(example, field))
    assert abs(ours - printed) <= 0.5 * 10.0**-decimals + 1e-12, (field, ours, printed)


@pytest.mark.parametrize(
    "field, printed, rel, sources", PRINTED_LOOSE, ids=[p[0] for p in PRINTED_LOOSE]
)
def test_worked_example_printed_components(example, field, printed, rel, sources):
    ours = float(getattr(example, field))
    assert abs(ours - printed) <= rel * abs(printed), (field, ours, printed)


def test_worked_example_consistency(example):
    r = example
    v = EXAMPLE["speed"]
    q = 0.5 * 1025.0 * v**2
    parts = r.frictional * r.form_factor + r.appendage + r.wave + r.bulb + r.transom + r.correlation
    np.testing.assert_allclose(r.total, parts, rtol=1e-14)
    np.testing.assert_allclose(r.correlation, q * r.wetted_area * r.c_a, rtol=1e-14)
    np.testing.assert_allclose(r.appendage, q * 50.0 * 1.5 * r.c_f, rtol=1e-14)
    # P_E = 23063 kW printed [O]: ours 23046.9 kW, the gap of R_total
    assert abs(float(r.effective_power) - 23063e3) <= 8e-4 * 23063e3
    # the paper's C_A is the 1982 one: T_F/L = 0.0488 > 0.04, so c4 = 0.04 and its last
    # term vanishes, C_A = 0.006 (L + 100)^-0.16 - 0.00205
    np.testing.assert_allclose(r.c_a, 0.006 * 305.0**-0.16 - 0.00205, rtol=1e-14)
    # the paper's S as input changes nothing at printed precision
    r2 = holtrop_mennen(**EXAMPLE, wetted_area=7381.45)
    np.testing.assert_allclose(r2.total, r.total, rtol=1e-6)


def test_branches_by_hand():
    """The other branches of c7, c12, c15, c16, λ, c4, c6 against the printed formulas."""
    slender = holtrop_mennen(
        lwl=150.0, beam=12.0, draught_fore=2.5, draught_aft=2.5, displacement=2430.0,
        lcb_percent=-1.0, cm=0.9, cwp=0.7, speed=10.0, c_stern=-10.0,
    )  # fmt: skip
    cp = 2430.0 / (150 * 12 * 2.5 * 0.9)
    np.testing.assert_allclose(
        slender.c7, 0.229577 * (12 / 150) ** 0.33333, rtol=1e-14
    )  # B/L < 0.11
    np.testing.assert_allclose(slender.c12, 0.479948, rtol=1e-14)  # T/L < 0.02
    np.testing.assert_allclose(slender.lam, 1.446 * cp - 0.36, rtol=1e-14)  # L/B > 12
    ratio = 150.0 / 2430.0 ** (1 / 3)  # 512 < L³/∇ = 1389 < 1727
    np.testing.assert_allclose(slender.c15, -1.69385 + (ratio - 8.0) / 2.36, rtol=1e-14)
    np.testing.assert_allclose(slender.c4, 2.5 / 150, rtol=1e-14)  # T_F/L < 0.04
    assert slender.bulb == 0 and slender.transom == 0 and slender.c2 == 1 and slender.fn_t == np.inf
    # without a bulb hb is ignored (and, in the gradient test, its derivative is 0, not NaN)
    assert holtrop_mennen(**{**SLENDER, "hb": 0.0}).total == holtrop_mennen(**SLENDER).total

    full = holtrop_mennen(
        lwl=100.0, beam=30.0, draught_fore=8.2, draught_aft=7.8, displacement=20196.0,
        lcb_percent=3.0, cm=0.99, cwp=0.9, speed=6.0, abt=10.0, hb=3.0, at=20.0,
    )  # fmt: skip
    cp = 20196.0 / (100 * 30 * 8 * 0.99)
    np.testing.assert_allclose(full.c7, 0.5 - 0.0625 * 100 / 30, rtol=1e-14)  # B/L > 0.25
    np.testing.assert_allclose(full.c16, 1.73014 - 0.7067 * cp, rtol=1e-14)  # C_P > 0.8
    np.testing.assert_allclose(full.c12, 0.08**0.2228446, rtol=1e-14)  # T/L > 0.05
    fn_t = 6.0 / math.sqrt(2 * 9.81 * 20 / (30 + 30 * 0.9))  # < 5
    np.testing.assert_allclose(full.c6, 0.2 * (1 - 0.2 * fn_t), rtol=1e-14)
    np.testing.assert_allclose(full.transom, 0.5 * 1025 * 36 * 20 * full.c6, rtol=1e-14)


def test_branches_continuous():
    """Jumps of the piecewise coefficients at their boundaries, as printed (rounded
    constants): c7 7.9e-7 at B/L = 0.11, c12 3.2e-7 at T/L = 0.05, c16 2.7e-6 at
    C_P = 0.8; c7 at B/L = 0.25, c12 at T/L = 0.02, λ at L/B = 12 and c15 (a clip) at
    L³/∇ = 512 and at its ramp's end are continuous."""
    two = jnp.array([1 - 1e-12, 1 + 1e-12])

    def at(lwl, beam, t, cp):
        return holtrop_mennen(
            lwl=lwl, beam=beam, draught_fore=t, draught_aft=t, lcb_percent=0.0, cm=0.95,
            cwp=0.75, speed=5.0, displacement=cp * 0.95 * lwl * beam * t,
        )  # fmt: skip

    def jump(r, name):
        return abs(float(getattr(r, name)[1] - getattr(r, name)[0]))

    assert jump(at(100.0, 11.0 * two, 2.0, 0.6), "c7") < 1e-6
    assert jump(at(100.0, 25.0 * two, 2.0, 0.6), "c7") < 1e-11
    assert jump(at(100.0, 10.0, 2.0 * two, 0.6), "c12") < 1e-11
    assert jump(at(100.0, 10.0, 5.0 * two, 0.6), "c12") < 1e-6
    assert jump(at(120.0 * two, 10.0, 2.0, 0.6), "lam") < 1e-11
    for ratio in (8.0, 8 + 2.36 * 1.69385):  # L/∇^(1/3) at L³/∇ = 512 and 1726.9
        beam = (100.0 / ratio) ** 3 / (0.6 * 0.95 * 100.0 * 2.0)
        assert jump(at(100.0, beam * two, 2.0, 0.6), "c15") < 1e-11
    assert jump(at(100.0, 10.0, 2.0, 0.8 * two), "c16") < 1e-5


# ---------------------------------------------------------------- gradients, vmap, jit


@pytest.mark.parametrize("case", [EXAMPLE, SLENDER, FULL], ids=["example", "slender", "full"])
@pytest.mark.parametrize("given_s", [False, True], ids=["formula_S", "given_S"])
def test_grad_matches_central_differences(case, given_s):
    p = {k: jnp.asarray(v) for k, v in {**case, **WATER}.items()}
    if given_s:
        p["wetted_area"] = 0.95 * holtrop_mennen(**case).wetted_area
    total = lambda q: holtrop_mennen(**q).total  # noqa: E731
    grad = jax.grad(total)(p)
    for name, x in p.items():
        g = float(grad[name])
        assert np.isfinite(g), name
        if float(x) == 0.0:  # abt = 0 or at = 0: the edge of the domain, one-sided
            continue
        h = 1e-5 * abs(float(x))
        fd = (float(total({**p, name: x + h})) - float(total({**p, name: x - h}))) / (2 * h)
        # relative 1e-6; the floor (100x the rounding noise ~1e-11 R/x of the differences)
        # only relaxes derivatives smaller than 1e-3 R/x
        scale = float(total(p)) / abs(float(x))
        assert abs(g - fd) <= 1e-6 * abs(fd) + 1e-9 * scale, (name, g, fd)


def test_vmap_loop_jit_agree():
    speeds = jnp.linspace(8.0, 16.0, 5)
    batched = jax.vmap(lambda v: holtrop_mennen(**{**EXAMPLE, "speed": v}))(speeds)
    direct = holtrop_mennen(**{**EXAMPLE, "speed": speeds})
    jitted = jax.jit(lambda p: holtrop_mennen(**p))({**EXAMPLE, "speed": speeds})
    for i, v in enumerate(speeds):
        one = holtrop_mennen(**{**EXAMPLE, "speed": float(v)})
        for name in HoltropMennen.__dataclass_fields__:
            for other in (batched, direct, jitted):
                np.testing.assert_allclose(getattr(other, name)[i], getattr(one, name), rtol=1e-13)


def test_input_errors():
    bad = [
        (dict(cwp=1.0), "cwp=1"),
        (dict(cm=1.2), "cm=1.2"),
        (dict(k2=0.5), "k2=0.5"),
        (dict(speed=0.0), "speed=0"),
        (dict(speed=jnp.array([5.0, -1.0])), "speed=-1"),
        (dict(lwl=-205.0), "lwl=-205"),
        (dict(displacement=62000.0), "C_P"),
        (dict(lcb_percent=20.0), "lcb_percent=20"),
        (dict(at=400.0), "at=400"),
        (dict(hb=9.5), "hb=9.5"),
        (dict(c_stern=-400.0), "c_stern=-400"),
        (dict(wetted_area=-1.0), "wetted_area=-1"),
    ]
    for change, match in bad:
        with pytest.raises(ValueError, match=match):
            holtrop_mennen(**{**EXAMPLE, **change})
    # traced: a non-positive speed fails at run time instead of returning NaN
    with pytest.raises(Exception, match="speed must be > 0"):
        jax.jit(lambda v: holtrop_mennen(**{**EXAMPLE, "speed": v}).total)(-1.0).block_until_ready()


@pytest.mark.parametrize(
    "change, match",
    [
        (dict(lwl=-205.0), "lwl must be > 0"),
        (dict(wetted_area=-1.0), "wetted_area must be > 0"),
        (dict(cm=1.2), "cm must satisfy"),
        (dict(k2=0.5), "k2 must be >= 1"),
        (dict(lcb_percent=-17.0), "positive length of run"),
        (dict(at=400.0), "at must be <="),
        (dict(hb=9.5), "hb must be <"),
        (dict(displacement=62000.0), "C_P"),
    ],
)
def test_traced_out_of_range_inputs_raise_not_nan(change, match):
    """Under jit the eager range checks cannot run; the same ranges fail at run time."""
    args = {**EXAMPLE, "wetted_area": 7381.45, **change}
    with pytest.raises(Exception, match=match):
        jax.block_until_ready(jax.jit(lambda a: holtrop_mennen(**a).total)(args))
    jax.block_until_ready(jax.jit(lambda a: holtrop_mennen(**a).total)({**EXAMPLE}))  # in range


# ---------------------------------------------------------------- ITTC-1957 friction


def test_ittc57_hand_values():
    np.testing.assert_allclose(ittc57_cf(1e7), 0.075 / 25, rtol=1e-15)  # log10 Re - 2 = 5
    np.testing.assert_allclose(
        ittc57_cf(jnp.array([1e6, 1e9])), [0.075 / 16, 0.075 / 49], rtol=1e-15
    )
    with pytest.raises(ValueError, match="reynolds=100"):
        ittc57_cf(100.0)


def test_frictional_resistance(example):
    re = 2.0 * 10.0 / 1e-6
    hand = 1.2 * 0.075 / (math.log10(re) - 2) ** 2 * 0.5 * 1025.0 * 2.0**2 * 100.0
    ours = frictional_resistance(100.0, 2.0, length=10.0, form_factor=0.2, nu=1e-6)
    np.testing.assert_allclose(ours, hand, rtol=1e-14)
    # the viscous part of Holtrop & Mennen is (1 + k1) C_F ½ρV²S
    s, v = example.wetted_area, EXAMPLE["speed"]
    r = frictional_resistance(s, v, length=205.0, form_factor=example.form_factor - 1)
    np.testing.assert_allclose(r, example.viscous, rtol=1e-14)
    # vmap over speed, jit, and d/dV = 2R/V + (dC_F/dRe)(Re/V)·R/C_F by central differences
    speeds = jnp.array([1.0, 2.0, 3.0])
    f = lambda u: frictional_resistance(100.0, u, length=10.0, form_factor=0.2)  # noqa: E731
    np.testing.assert_allclose(jax.vmap(f)(speeds), [f(float(u)) for u in speeds], rtol=1e-14)
    np.testing.assert_allclose(jax.jit(f)(speeds), f(speeds), rtol=1e-14)
    h = 1e-5
    np.testing.assert_allclose(jax.grad(f)(2.0), (f(2.0 + h) - f(2.0 - h)) / (2 * h), rtol=1e-8)
    for kwargs, match in (
        (dict(form_factor=1.156), "form_factor=1.156"),
        (dict(speed=-2.0), "speed=-2"),
        (dict(nu=0.0), "nu=0"),
    ):
        kwargs = {"speed": 2.0, "length": 10.0, **kwargs}
        with pytest.raises(ValueError, match=match):
            frictional_resistance(100.0, kwargs.pop("speed"), **kwargs)
    with pytest.raises(ValueError, match="length is required"):
        frictional_resistance(100.0, 2.0)


# ---------------------------------------------------------------- on a designed hull


def test_holtrop_mennen_of_designed_hull(patrol_hull):
    hull = patrol_hull
    hs = dh.hydrostatics(hull)
    v = 5.0  # Fn = 0.39
    ours = holtrop_mennen_of(hull, v)
    by_hand = holtrop_mennen(
        lwl=hs.lwl, beam=hs.bwl, draught_fore=hs.draught, draught_aft=hs.draught,
        displacement=hs.displacement, lcb_percent=(hs.lcb - hs.lwl / 2) / hs.lwl * 100,
        cm=hs.cm, cwp=hs.cwp, speed=v, wetted_area=hs.wetted_area,
        at=hull.params.sac_area_aft,
    )  # fmt: skip
    given = holtrop_mennen_of(hull, v, hydrostatics=hs)  # the same, without re-measuring
    for name in HoltropMennen.__dataclass_fields__:
        np.testing.assert_allclose(getattr(ours, name), getattr(by_hand, name), rtol=1e-13)
        np.testing.assert_allclose(getattr(given, name), getattr(ours, name), rtol=1e-15)
    assert float(ours.transom) > 0  # the patrol boat's 2 m² transom is immersed
    np.testing.assert_allclose(
        frictional_resistance(hull, v),
        frictional_resistance(hs.wetted_area, v, length=hs.lwl),
        rtol=1e-14,
    )
    no_transom = holtrop_mennen_of(hull, v, at=0.0, sapp=1.0, k2=2.0)
    assert no_transom.transom == 0 and no_transom.c5 == 1
    np.testing.assert_allclose(no_transom.appendage, 0.5 * 1025 * v**2 * 2.0 * ours.c_f, rtol=1e-14)
    total = lambda u: holtrop_mennen_of(hull, u).total  # noqa: E731
    g = float(jax.grad(total)(v))
    h = 1e-5
    fd = (float(total(v + h)) - float(total(v - h))) / (2 * h)
    assert np.isfinite(g) and g > 0
    np.testing.assert_allclose(g, fd, rtol=1e-6)
