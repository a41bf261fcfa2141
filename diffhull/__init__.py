"""diffhull: differentiable constrained hull design (Pérez & Clemente, CAD 43, 2011)."""

import jax as _jax

_jax.config.update("jax_enable_x64", True)

from . import presets as presets
from ._bspline import BSplineCurve as BSplineCurve, BSplineSurface as BSplineSurface, basis as basis
from ._design import Hull as Hull, choose_n_ctrl as choose_n_ctrl, design as design
from ._errors import (
    STATUS as STATUS,
    DesignError as DesignError,
    FitError as FitError,
    LoftError as LoftError,
    ParameterError as ParameterError,
    SACError as SACError,
    StationError as StationError,
    WaterlineError as WaterlineError,
)
from ._fit import StationFits as StationFits
from ._hydrostatics import Hydrostatics as Hydrostatics, hydrostatics as hydrostatics
from ._params import DesignOptions as DesignOptions, HullParameters as HullParameters, Profile as Profile
from ._sac import SAC as SAC
from ._stations import Stations as Stations
from ._waterline import Waterline as Waterline

__version__ = "0.1.0"
