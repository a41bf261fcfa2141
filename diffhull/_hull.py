"""The designed hull: every stage's result, the surface and a status code (a data type below
the stages' orchestration, so that every module that reads a hull imports it from here)."""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float, Int

from ._bspline import BSplineSurface
from ._fit import StationFits
from ._params import HullParameters
from ._sac import SAC
from ._stations import Stations
from ._waterline import Waterline


class Hull(eqx.Module):
    """A designed hull: every stage's result, the surface, and a status code."""

    params: HullParameters
    """The design's parameters, as given (the targets)."""
    curve_params: HullParameters
    """The parameters the SAC and waterline were built from: ``params`` itself, or with
    displacement, lcb, awp and lcf corrected when ``options.closure`` is on."""
    sac: SAC
    waterline: Waterline
    stations: Stations
    fits: StationFits
    surface: BSplineSurface
    station_v: Float[Array, " n_st"]
    """Surface parameter v of each station: ``surface.evaluate(u, station_v[i])`` is station i."""
    status: Int[Array, ""]
    """`STATUS` code, 0 when every stage succeeded."""

    @property
    def max_fit_distance(self) -> Float[Array, ""]:
        return jnp.max(self.fits.max_distance, axis=-1)
