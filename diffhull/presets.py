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
    - Centreline: keel on the baseline from x ≈ 4.5 m to 12.5 m, rising to 0.245 m at
      the transom and 0.55 m at the stem; chosen so that the section fill
      S/(B·T_n) stays above 0.5, which keeps q > 1 and the dead-rise line straight-ish
      at the keel (Eq. 17 has a vertical keel tangent when q < 1).
    - Dead-rise β: 10° at the transom rising to 28° at the bow ("diminishing towards
      the stern", Sec. 3), within the bound tan β < S/b² of every station.
    - Deckline: half-breadth 2.9 m at the transom, 3.345 m at x = 6 m (the box's
      6.69 m beam), closing to 0 at the stem; height 1.70 m aft rising to 2.0 m at the
      bow (the box's 2.0 m).
    - Deck angle δ: 90° (wall sided) at the transom to 50° (flare) at the bow, giving
      the concave fore sections of Fig. 9.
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
        centreline=Profile([0.0, 2.5, 4.5, 12.5, 14.2, 15.9, 16.7], [0.245, 0.10, 0.0, 0.0, 0.14, 0.39, 0.55]),
        deadrise_angle=Profile([0.0, 8.0, 14.0, 16.7], [10.0, 14.0, 20.0, 28.0]),
        deckline_halfbreadth=Profile([0.0, 6.0, 11.0, 14.5, 16.7], [2.9, 3.345, 3.2, 2.3, 0.0]),
        deckline_height=Profile([0.0, 8.0, 16.7], [1.70, 1.75, 2.0]),
        deck_angle=Profile([0.0, 8.0, 16.7], [90.0, 75.0, 50.0]),
    )


def sailing_ship() -> HullParameters:
    """Sailing ship of Sec. 4.2 (Table 2, Figs. 12–14).

    Assumptions not in the paper:

    - Zero end areas and half-breadths (a canoe body closed at both ends); SPEC trap 3
      gives the unique realistic roots, which this preset reproduces.
    - Centreline: keel on the baseline from x ≈ 7 m to 13 m, rising to 1.0 m at both
      ends (stern post and forefoot), so that the section fill stays near 0.6 (q > 1,
      round sections with the zero dead-rise tangent of Sec. 4.2).
    - Dead-rise β = 0 everywhere ("zero for most of the stations").
    - Deckline: half-breadth 2.94 m at its widest (the box's 5.873 m beam), closing to
      0 at both ends; height 2.6 m amidships rising to 3.0 m at the bow (the box's 3 m).
    - Deck angle δ: 90° amidships, 70° (flare) at the ends.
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
        centreline=Profile([0.0, 2.0, 4.0, 7.0, 10.0, 13.0, 16.0, 18.3, 20.3], [1.0, 0.76, 0.40, 0.02, 0.0, 0.02, 0.36, 0.70, 1.0]),
        deadrise_angle=Profile([0.0], [0.0]),
        deckline_halfbreadth=Profile([0.0, 1.5, 7.0, 14.0, 18.5, 20.3], [0.0, 1.9, 2.94, 2.6, 1.4, 0.0]),
        deckline_height=Profile([0.0, 10.0, 20.3], [2.7, 2.6, 3.0]),
        deck_angle=Profile([0.0, 4.0, 10.0, 16.0, 20.3], [70.0, 85.0, 90.0, 85.0, 70.0]),
    )
