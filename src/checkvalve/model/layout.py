"""State and parameter layouts shared by every CasADi Function of the model.

The parameter vector ``p`` holds every numeric entry of a :class:`~checkvalve.parameters.ParameterSet`
except the build-time ``model.*`` options, by its dotted TOML key and in the order of
:func:`parameter_names`, followed by the three operating-condition entries
``condition.speed`` [rad/s], ``condition.charge_pressure`` [Pa] and ``condition.vo_area`` [m^2].
All values are SI.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from checkvalve.parameters.conditions import OperatingCondition
from checkvalve.parameters.schema import ParameterSet

__all__ = [
    "STATE_NAMES",
    "STATE_UNITS",
    "STATE_SCALE",
    "CONDITION_KEYS",
    "parameter_names",
    "parameter_vector",
    "ParameterView",
]

#: The pump state: cylinder and load pressure, position and velocity of each disc.
STATE_NAMES = ("P_cyl", "P_load", "x_inlet", "v_inlet", "x_delivery", "v_delivery")
STATE_UNITS = ("Pa", "Pa", "m", "m/s", "m", "m/s")
#: Typical magnitudes, used to scale the states to order one inside the solvers.
STATE_SCALE = np.array([1e6, 1e6, 1e-3, 1.0, 1e-3, 1.0])

CONDITION_KEYS = ("condition.speed", "condition.charge_pressure", "condition.vo_area")


def parameter_names(pset: ParameterSet) -> tuple[str, ...]:
    """Names of the entries of the parameter vector, in order.

    Parameters
    ----------
    pset : ParameterSet
        The parameter set; its numeric entries other than the build-time ``model.*`` options are taken.

    Returns
    -------
    tuple of str
        Dotted TOML keys in the order of :meth:`ParameterSet.flat`, followed by :data:`CONDITION_KEYS`.
    """
    numeric = [k for k, v in pset.flat().items() if not k.startswith("model.") and isinstance(v, float)]
    return (*numeric, *CONDITION_KEYS)


def parameter_vector(pset: ParameterSet, condition: OperatingCondition, vo_area: float | None = None) -> np.ndarray:
    """The numeric parameter vector for ``pset`` at ``condition``.

    ``vo_area`` overrides the condition's ``(Cd A)_vo`` (needed when the condition fixes a target
    load pressure instead, and the simulator is solving for it).

    Parameters
    ----------
    pset : ParameterSet
        The parameter set (SI values).
    condition : OperatingCondition
        The operating condition: speed [rad/s], charge pressure [Pa] and, unless overridden, ``vo_area``.
    vo_area : float or None, optional
        ``(Cd A)_vo`` of the variable orifice [m^2]; None takes the condition's.

    Returns
    -------
    numpy.ndarray
        Shape ``(len(parameter_names(pset)),)``, float, in the order of :func:`parameter_names`.

    Raises
    ------
    ValueError
        If neither ``vo_area`` nor the condition gives a VO area.
    """
    area = vo_area if vo_area is not None else condition.vo_area
    if area is None:
        raise ValueError(f"condition {condition.name!r} fixes no vo_area: pass one")
    flat = pset.flat()
    values = [flat[k] for k in parameter_names(pset)[: -len(CONDITION_KEYS)]]
    return np.array([*values, condition.speed, condition.charge_pressure, area], dtype=float)


@dataclass(frozen=True)
class ParameterView:
    """Named access to the entries of a (symbolic or numeric) parameter vector: ``view["fluid.rho"]``."""

    vector: ca.SX | ca.MX | np.ndarray
    names: tuple[str, ...]

    def __getitem__(self, key: str):
        return self.vector[self.names.index(key)]

    def valve(self, valve: str, key: str):
        """A contact entry of one valve: ``view.valve("inlet", "k_seat")``.

        Parameters
        ----------
        valve : {"inlet", "delivery"}
            Which valve.
        key : str
            The contact entry, e.g. ``"k_seat"``, ``"c_stop"``, ``"x_stop"``.

        Returns
        -------
        casadi.SX, casadi.MX or float
            The entry ``valve.<valve>.<key>`` of the vector.

        Raises
        ------
        ValueError
            If the vector has no such entry.
        """
        return self[f"valve.{valve}.{key}"]
