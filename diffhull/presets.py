"""The paper's two examples (Table 2), completed with the inputs the paper omits.

Table 2 gives Disp, LCB, XMAX, the SAC angles, LWL, AWP, LCF, the waterline angles and T.
It gives no end areas, end half-breadths, centreline, deckline, dead-rise or deck
angles: those below are our choices, made to resemble Figs. 9–14 and to meet the
bounding boxes only roughly. Every station is planar at its x over [0, LWL], so the
hull is as long as its waterline; the paper's boxes include overhangs this method
cannot produce (the sailing ship's box is 24.06 m against its 20.3 m waterline).
"""

from __future__ import annotations

from ._params import HullParameters, Profile


def _along(x_metres, values, lwl):
    """A `Profile` written in metres from the aft end, stored as fractions of ``lwl``."""
    return Profile([x / lwl for x in x_metres], values)


def patrol_boat() -> HullParameters:
    """Fast patrol boat of Sec. 4.1 (Table 2, Figs. 9–11).

    Assumptions not in the paper:

    - Transom: ``sac_area_aft = 2.0`` m² and ``wl_halfbreadth_aft = 2.5`` m. With zero
      end values neither the SAC nor the waterline has a realistic root (SPEC trap 4).
      Realistic SAC roots exist only for a transom area of about 2.00–2.02 m²; across
      that band XP1 moves from 3.07 m to 6.2 m (a fold), so derivatives through the SAC
      are large here. 2.0 m² gives XP1 = 3.07 m, the most even control polygon.
    - Bow closed: ``sac_area_fore = 0``, ``wl_halfbreadth_fore = 0``; the station at
      x = LWL is the stem, a vertical line in the centreplane.
    - Boundary curves tuned for the fit: the centreline, dead-rise, deckline and deck
      angle below were found by a gradient search (Adam through the library on a soft
      maximum of the sample-to-curve distances of the 21 stations, first with N = 9,
      then continued with N = 8; penalties keep the curves inside the bounding box,
      the keel at or above the baseline, and q ≥ 2 at every non-degenerate station).
      Measured with ``DesignOptions(n_ctrl=N)``: every station fits within 2 mm for
      N = 9 (largest distance 1.377 mm, status 0) and N = 8 (1.272 mm, status 0; both
      re-measured after the underwater sampling's linear term became √(1 + k²)·b); min
      q = 2.73. With fewer control points the 2 mm tolerance is NOT met
      (measured: N = 7 2.57 mm, N = 6 8.09 mm, N = 5 16.9 mm, status 7).
    - Centreline: keel on the baseline at x = 8 m (the interpolant dips at most 3 mm
      below it nearby), rising to 0.31 m at the transom, 0.38 m at x = 15.5 m and 0.64 m
      at the stem. The raised ends keep the section fill S/(B·T_n) high so that q ≥ 2
      (Eq. 17 has a vertical keel tangent when q < 1 and a large keel curvature for q
      near 1).
    - Dead-rise β: 3.36° from the transom to x = 13 m, rising to 18.36° at the stem,
      i.e. larger forward than aft ("diminishing towards the stern", Sec. 3).
    - Deckline: half-breadth 3.28 m at the transom, 3.33 m at x = 5 m (the box's
      6.69 m beam is a 3.345 m half-breadth), 3.09 m at 10 m, 2.50 m at 14 m, closing
      to 0 at the stem; height 1.46 m at the transom, 1.99 m at x = 8 m (under the
      box's 2.0 m) and 1.71 m at the bow (the sheer drops 0.28 m towards the bow; the
      search found a higher bow fits worse).
    - Deck angle δ: 109° from the transom to x = 6 m (tumblehome aft: the search found
      that continuing the bilge curvature fits better than a wall side or flare,
      which puts an inflection at the waterline C1), 85° at 11 m and 75° at 14.5 m
      (flare forward), and 109° at the stem node. At the stem station itself (zero
      breadth) the fit uses the stem line's direction, so that node only shapes the
      interpolant between 14.5 m and the stem (the station at x = 15.9 m); it is a
      search result, not a design intent.
    """
    return HullParameters(
        displacement=46.6,
        lcb=7.41,
        x_max=7.65,
        sac_angle_aft=17.0,
        sac_angle_fore=32.0,
        lwl=16.7,
        awp=81.8,
        lcf=7.29,
        wl_angle_aft=14.0,
        wl_angle_fore=60.0,
        draught=0.89,
        sac_area_aft=2.0,
        sac_area_fore=0.0,
        wl_halfbreadth_aft=2.5,
        wl_halfbreadth_fore=0.0,
        centreline=_along([0.0, 3.0, 8.0, 13.0, 15.5, 16.7], [0.3082, 0.1885, 0.0, 0.1262, 0.3833, 0.6369], 16.7),
        deadrise_angle=_along([0.0, 8.0, 13.0, 16.7], [3.3576, 3.3576, 3.3576, 18.3576], 16.7),
        deckline_halfbreadth=_along([0.0, 5.0, 10.0, 14.0, 16.7], [3.2802, 3.3289, 3.0895, 2.5001, 0.0], 16.7),
        deckline_height=_along([0.0, 8.0, 16.7], [1.4613, 1.9851, 1.7064], 16.7),
        deck_angle=_along([0.0, 6.0, 11.0, 14.5, 16.7], [108.6259, 108.6377, 84.6002, 74.5379, 109.2275], 16.7),
    )


def sailing_ship() -> HullParameters:
    """Sailing ship of Sec. 4.2 (Table 2, Figs. 12–14).

    Assumptions not in the paper:

    - Zero end areas and half-breadths (a canoe body closed at both ends); SPEC trap 3
      gives the unique realistic roots, which this preset reproduces.
    - Boundary curves tuned for the fit: the centreline, deckline and deck angle below
      were found by a gradient search (Adam through the library on a soft maximum of
      the sample-to-curve distances of the 21 stations with N = 9, with penalties
      keeping the curves inside the bounding box, the keel at or above the baseline,
      and q ≥ 1.5 at every non-degenerate station). With ``DesignOptions(n_ctrl=9)``
      every station fits within 2 mm: measured largest distance 1.31 mm, status 0,
      min q = 1.71. With fewer control points the 2 mm tolerance is NOT met
      (measured: N = 8 2.48 mm, N = 7 2.96 mm, N = 6 4.82 mm, N = 5 12.5 mm,
      status 7). The paper's "6 control
      points" is not reproduced.
    - Centreline: keel on the baseline at x = 10 m (the interpolant dips at most 4 mm
      below it nearby), rising to 1.2 m at the stern post and at the stem, i.e. cut-away ends; this raises the local section fill so that
      q ≥ 1.7 at every station (round sections, no keel singularity).
    - Dead-rise β = 0 everywhere ("zero for most of the stations").
    - Deckline: half-breadth 0 at both ends (stern post and stem), 2.18 m at x = 2 m,
      2.74 m at 7 m, 2.63 m at 13 m (under the box's 5.873 m beam, 2.94 m
      half-breadth), 1.66 m at x = 18.3 m; height 2.32 m aft, 2.44 m amidships,
      2.90 m at the bow (under the box's 3 m; the sheer rises towards the bow).
    - Deck angle δ: 108° at the stern, 106° at x = 4 m, 104° at 10 m (slight
      tumblehome, which continues the bilge curvature and fits better than flare,
      which puts an inflection at the waterline), 78° at x = 16 m (flare forward),
      81° at the stem, where (zero breadth) the fit uses the stem line's direction and
      δ has no effect.
    """
    return HullParameters(
        displacement=49.1,
        lcb=9.47,
        x_max=9.13,
        sac_angle_aft=16.0,
        sac_angle_fore=8.0,
        lwl=20.3,
        awp=72.5,
        lcf=9.1,
        wl_angle_aft=67.0,
        wl_angle_fore=36.0,
        draught=1.26,
        sac_area_aft=0.0,
        sac_area_fore=0.0,
        wl_halfbreadth_aft=0.0,
        wl_halfbreadth_fore=0.0,
        centreline=_along([0.0, 3.0, 6.5, 10.0, 14.0, 17.5, 20.3], [1.2, 0.7127, 0.2707, 0.0, 0.1882, 0.6042, 1.2], 20.3),
        deadrise_angle=Profile([0.0], [0.0]),
        deckline_halfbreadth=_along([0.0, 2.0, 7.0, 13.0, 18.3, 20.3], [0.0, 2.1802, 2.7394, 2.6348, 1.6572, 0.0], 20.3),
        deckline_height=_along([0.0, 10.0, 20.3], [2.3213, 2.4372, 2.8988], 20.3),
        deck_angle=_along([0.0, 4.0, 10.0, 16.0, 20.3], [108.4242, 105.6275, 103.8059, 78.0423, 80.6608], 20.3),
    )
