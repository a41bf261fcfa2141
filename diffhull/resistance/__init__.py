"""Resistance objectives: Michell thin-ship wave resistance, ITTC-1957 friction, Holtrop & Mennen.

Every function is a pure JAX function of the hull's surface or its hydrostatic
particulars, so it can be jitted, vmapped over speeds or designs and differentiated
back to the Table 1 parameters. Forces in newtons, speeds in m/s, SI throughout.
"""

from ._friction import frictional_resistance as frictional_resistance, ittc57_cf as ittc57_cf
from ._holtrop import (
    HoltropMennen as HoltropMennen,
    holtrop_mennen as holtrop_mennen,
    holtrop_mennen_of as holtrop_mennen_of,
)
from ._michell import (
    MICHELL_ACCURACY as MICHELL_ACCURACY,
    MichellCurve as MichellCurve,
    michell as michell,
    michell_curve as michell_curve,
)
