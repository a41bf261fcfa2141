"""diffhull: differentiable constrained hull design (Pérez & Clemente, CAD 43, 2011)."""

import jax as _jax

_jax.config.update("jax_enable_x64", True)

from . import presets as presets
from ._bspline import BSplineCurve as BSplineCurve, BSplineSurface as BSplineSurface, basis as basis
from ._check import Problem as Problem, check as check
from ._design import choose_n_ctrl as choose_n_ctrl, design as design
from ._hull import Hull as Hull
from ._errors import (
    STATUS as STATUS,
    ConditioningWarning as ConditioningWarning,
    DesignError as DesignError,
    FitError as FitError,
    LoftError as LoftError,
    ParameterError as ParameterError,
    SACError as SACError,
    StationError as StationError,
    WaterlineError as WaterlineError,
)
from ._cad import write_step as write_step
from ._fit import StationFits as StationFits
from ._hydrostatics import Hydrostatics as Hydrostatics, hydrostatics as hydrostatics
from ._iges import write_iges as write_iges
from ._mesh import hull_mesh as hull_mesh, write_stl as write_stl
from ._offsets import offsets as offsets, write_offsets as write_offsets
from ._output import report as report, write_outputs as write_outputs
from ._paramfile import load_params as load_params, params_toml as params_toml, parse_params as parse_params
from ._plots import plot_hull as plot_hull, plot_lines as plot_lines
from ._params import DesignOptions as DesignOptions, HullParameters as HullParameters, Profile as Profile
from ._sac import SAC as SAC
from ._stations import Stations as Stations
from ._sweep import SweepResult as SweepResult, batch as batch, design_of_experiments as design_of_experiments, sweep as sweep
from ._waterline import Waterline as Waterline
from . import resistance as resistance

from ._version import __version__ as __version__
