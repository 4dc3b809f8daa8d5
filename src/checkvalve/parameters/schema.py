"""The parameter schema: frozen dataclasses whose fields carry unit, symbol, description and bounds.

Every numeric field is stored in SI (the ``unit`` of its :class:`Spec`); ``display`` is the unit used
when it is printed. The tree is::

    ParameterSet
      fluid      Fluid          rho, mu, beta, gamma, air_fraction, P_atm
      pump       Pump           d_piston, crank_radius, rod_length, V_tdc
      disc       Disc           mass, k_spring, x_preload, d_port, d_valve, damping_length, film_thickness
      inlet      ValveContact   k_seat, c_seat, x_stop, k_stop, c_stop
      delivery   ValveContact   (same fields)
      circuit    Circuit        P_tank, V_charge, V_line, C_meter, C_filter
      discharge  Discharge      Cd_inf, wu_A, wu_B, wu_C        (Eq. 27; Eq. 28 by default)
      model      ModelOptions   contact_law, stiction, steady_flow_force, transient_flow_force,
                                contact_width, dp_width

In TOML the two contact blocks live under ``[valve.inlet]`` and ``[valve.delivery]``, the shared disc
under ``[valve]`` and the shared stop under ``[valve.stop]`` (see :mod:`checkvalve.parameters.loader`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

from checkvalve.choices import VALVES
from checkvalve.physics.kinematics import circle_area
from checkvalve.physics.valve import CONTACT_LAWS

__all__ = [
    "Spec",
    "Fluid",
    "Pump",
    "Disc",
    "ValveContact",
    "Circuit",
    "Discharge",
    "ModelOptions",
    "ParameterSet",
    "BLOCKS",
    "spec_of",
    "quantity",
]


@dataclass(frozen=True)
class Spec:
    """What a field means: SI unit, paper symbol, description, display unit and allowed range."""

    unit: str
    symbol: str
    description: str
    display: str
    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    choices: tuple[str, ...] | None = None
    #: whether +inf is an admissible value (an open upper end)
    allow_inf: bool = False

    def range_text(self) -> str:
        """The allowed range as text, e.g. ``"0 < value <= 1"`` (``"value"`` when unbounded)."""
        lo = f"{self.gt} < " if self.gt is not None else f"{self.ge} <= " if self.ge is not None else ""
        hi = f" < {self.lt}" if self.lt is not None else f" <= {self.le}" if self.le is not None else ""
        return f"{lo}value{hi}"

    def describe_violation(self, key: str, value: float) -> str:
        """``key = value unit is outside the allowed range ...`` for error messages.

        Parameters
        ----------
        key : str
            The dotted key of the field.
        value : float
            The rejected SI value.

        Returns
        -------
        str
            The sentence, with the SI unit and :meth:`range_text`.
        """
        unit = f" {self.unit}" if self.unit not in ("", "1") else ""
        return f"{key} = {value:g}{unit} is outside the allowed range {self.range_text()}"

    def admits(self, value: float) -> bool:
        """Whether ``value`` is inside the allowed range.

        NaN is never admitted, infinity only as an open upper end (``allow_inf`` and positive).

        Parameters
        ----------
        value : float
            The SI value to check.

        Returns
        -------
        bool
            True when every bound (``gt``, ``ge``, ``lt``, ``le``) holds.
        """
        if math.isnan(value) or (math.isinf(value) and not (self.allow_inf and value > 0)):
            return False
        return not (
            (self.gt is not None and not value > self.gt)
            or (self.ge is not None and not value >= self.ge)
            or (self.lt is not None and not value < self.lt)
            or (self.le is not None and not value <= self.le)
        )


def quantity(unit, symbol, description, display=None, *, default=dataclasses.MISSING, **bounds):
    """A dataclass field holding an SI value, with its :class:`Spec` in the metadata.

    Parameters
    ----------
    unit : str
        SI unit of the value (a :mod:`pint` expression, ``"1"`` for dimensionless).
    symbol : str
        The paper's symbol, or ``""``.
    description : str
        What the value is, for messages and the report.
    display : str or None, optional
        Unit used when the value is shown or written to TOML; None for ``unit``.
    default : object, optional
        The field's default; none when omitted (the field is required).
    **bounds
        ``gt``, ``ge``, ``lt``, ``le``, ``choices`` or ``allow_inf`` of :class:`Spec`.

    Returns
    -------
    dataclasses.Field
        The field, with ``metadata["spec"]`` set.
    """
    spec = Spec(unit, symbol, description, display or unit, **bounds)
    return field(default=default, metadata={"spec": spec})


def _opt(description, choices=None):
    return field(metadata={"spec": Spec("", "", description, "", choices=choices)})


def spec_of(f: dataclasses.Field) -> Spec:
    """The :class:`Spec` of a dataclass field.

    Parameters
    ----------
    f : dataclasses.Field
        A field made by :func:`quantity` (or the options helper).

    Returns
    -------
    Spec
        ``f.metadata["spec"]``.

    Raises
    ------
    KeyError
        If the field carries no spec.
    """
    return f.metadata["spec"]


@dataclass(frozen=True)
class Fluid:
    """Hydraulic oil and its entrained air (Table 1)."""

    rho: float = quantity("kg/m^3", "rho", "hydraulic oil density", gt=0)
    mu: float = quantity("Pa*s", "mu", "hydraulic oil dynamic viscosity", gt=0)
    beta: float = quantity("Pa", "beta", "bulk modulus of air-free oil", "GPa", gt=0)
    gamma: float = quantity("1", "gamma", "ratio of specific heats of air and nitrogen", gt=1)
    air_fraction: float = quantity("1", "R", "air volume fraction at atmospheric pressure (Eq. 2)", ge=0, lt=1)
    P_atm: float = quantity("Pa", "P_o", "atmospheric pressure", "kPa", gt=0)


@dataclass(frozen=True)
class Pump:
    """Crank-slider piston pump geometry (Table 1)."""

    d_piston: float = quantity("m", "d_piston", "piston diameter", "mm", gt=0)
    crank_radius: float = quantity("m", "r", "crank radius", "mm", gt=0)
    rod_length: float = quantity("m", "l", "connecting-rod length", "mm", gt=0)
    V_tdc: float = quantity("m^3", "V_tdc", "cylinder volume at top dead centre", "cc", gt=0)

    @property
    def A_piston(self) -> float:
        """Piston area [m^2]."""
        return circle_area(self.d_piston)


@dataclass(frozen=True)
class Disc:
    """The valve disc and spring, the same part in both valves (Table 1)."""

    mass: float = quantity("kg", "m", "disc mass", "g", gt=0)
    k_spring: float = quantity("N/m", "k", "valve spring stiffness", ge=0)
    x_preload: float = quantity("m", "x_pre", "valve spring preload", "mm", ge=0)
    d_port: float = quantity("m", "d_port", "valve port diameter", "mm", gt=0)
    d_valve: float = quantity("m", "d_valve", "valve face (disc) diameter", "mm", gt=0)
    damping_length: float = quantity("m", "L", "damping length of the transient flow force (Eq. 19)", "mm", ge=0)
    film_thickness: float = quantity("m", "h", "minimum oil-film thickness of the stiction force (Eq. 16)", "um", gt=0)

    @property
    def A_valve(self) -> float:
        """Disc face area ``pi/4 d_valve^2`` [m^2] (Eqs. 13, 23, 24)."""
        return circle_area(self.d_valve)

    @property
    def A_port(self) -> float:
        """Port area ``pi/4 d_port^2`` [m^2] (Eq. 18)."""
        return circle_area(self.d_port)


@dataclass(frozen=True)
class ValveContact:
    """Seat and stop of one valve (Eq. 15); the stop values are shared unless a valve overrides them."""

    k_seat: float = quantity("N/m", "k_seat", "seat stiffness", gt=0)
    c_seat: float = quantity("N*s/m", "c_seat", "seat damping coefficient", ge=0)
    x_stop: float = quantity("m", "x_stop", "maximum valve opening", "mm", gt=0)
    k_stop: float = quantity("N/m", "k_stop", "stop stiffness", gt=0)
    c_stop: float = quantity("N*s/m", "c_stop", "stop damping coefficient", ge=0)


@dataclass(frozen=True)
class Circuit:
    """Tank, accumulator and load line (Table 1); the charge pressure and VO area are per condition."""

    P_tank: float = quantity("Pa", "P_tank", "tank pressure", "kPa", gt=0)
    V_charge: float = quantity("m^3", "V_charge", "accumulator (gas) volume at the charge pressure", "L", gt=0)
    V_line: float = quantity("m^3", "V_line", "oil volume of the load line (not in the paper)", "cc", gt=0)
    C_meter: float = quantity("Pa*s^2/m^6", "C_meter", "flow meter pressure-drop coefficient (Eq. 7)", ge=0)
    C_filter: float = quantity("Pa*s^2/m^6", "C_filter", "filter pressure-drop coefficient (Eq. 7)", ge=0)


@dataclass(frozen=True)
class Discharge:
    """Coefficients of the Wu et al. discharge-coefficient form, Eq. (27); Eq. (28) by default."""

    Cd_inf: float = quantity("1", "Cd_inf", "discharge coefficient at high Reynolds number", gt=0)
    wu_A: float = quantity("1", "A", "Wu coefficient A (Eq. 27)")
    wu_B: float = quantity("1", "B", "Wu coefficient B (Eq. 27)", gt=0)
    wu_C: float = quantity("1", "C", "Wu coefficient C (Eq. 27)", gt=0)
    re_min: float = quantity("1", "Re_min", "lowest Reynolds number of the data behind the correlation", ge=0)
    re_max: float = quantity(
        "1", "Re_max", "highest Reynolds number of the data behind the correlation (inf: unknown)", gt=0, allow_inf=True
    )


@dataclass(frozen=True)
class ModelOptions:
    """Which forces are in the dynamics and how the non-smooth parts are treated (build-time options)."""

    contact_law: str = _opt("Eq. 15 as printed (kelvin_voigt) or a push-only contact (unilateral)", CONTACT_LAWS)
    stiction: bool = _opt("include the stiction force of Eq. 16 in the dynamics")
    steady_flow_force: bool = _opt("include the steady flow force of Eq. 18 in the dynamics")
    transient_flow_force: bool = _opt("include the transient flow force of Eq. 19 in the dynamics")
    contact_width: float = quantity(
        "m", "", "width of the tanh switch of the contact damping (0: hard switch)", "nm", ge=0
    )
    dp_width: float = quantity("Pa", "", "width of the smooth |dP| in the valve and VO flows", gt=0)


@dataclass(frozen=True)
class ParameterSet:
    """A complete, validated parameter set. Build it with :func:`checkvalve.parameters.load_parameters`."""

    fluid: Fluid
    pump: Pump
    disc: Disc
    inlet: ValveContact
    delivery: ValveContact
    circuit: Circuit
    discharge: Discharge
    model: ModelOptions
    #: where each value came from, by dotted key ("paper Table 1", "overlay cd.toml", "--set")
    sources: tuple[tuple[str, str], ...] = ()

    def valve(self, name: str) -> ValveContact:
        """The contact block of ``"inlet"`` or ``"delivery"``.

        Parameters
        ----------
        name : {"inlet", "delivery"}
            The valve.

        Returns
        -------
        ValveContact
            Its seat and stop values (Eq. 15).

        Raises
        ------
        ValueError
            If ``name`` is not a valve.
        """
        if name not in VALVES:
            raise ValueError(f"valve must be {' or '.join(map(repr, VALVES))}, not {name!r}")
        return getattr(self, name)

    def source(self, key: str) -> str:
        """Where the entry ``key`` came from ("paper Table 1", an overlay's name, ``--set``).

        Parameters
        ----------
        key : str
            Dotted key, e.g. ``"valve.inlet.k_seat"``.

        Returns
        -------
        str
            The recorded source, or ``""`` when none was recorded.
        """
        return dict(self.sources).get(key, "")

    def flat(self) -> dict[str, Any]:
        """Every field by its dotted TOML key (``"fluid.rho"``, ``"valve.inlet.k_seat"``), in SI."""
        out: dict[str, Any] = {}
        for attr, (block, _) in BLOCKS.items():
            obj = getattr(self, attr)
            for f in dataclasses.fields(obj):
                out[f"{block}.{f.name}"] = getattr(obj, f.name)
        return out


#: ParameterSet attribute -> (TOML block, dataclass). The contact blocks sit under ``[valve]``.
BLOCKS: dict[str, tuple[str, type]] = {
    "fluid": ("fluid", Fluid),
    "pump": ("pump", Pump),
    "disc": ("valve", Disc),
    "inlet": ("valve.inlet", ValveContact),
    "delivery": ("valve.delivery", ValveContact),
    "circuit": ("circuit", Circuit),
    "discharge": ("discharge", Discharge),
    "model": ("model", ModelOptions),
}
