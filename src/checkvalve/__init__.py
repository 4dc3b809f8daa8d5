"""checkvalve: identify, calibrate and simulate a hydraulic piston pump and its disc check valves.

The model and the measurement methods are those of the paper "Modelling and experimental validation of
the displacement of a check valve in a hydraulic piston pump" (equation numbers are cited throughout;
the copy we have prints no authors, journal or year). The discharge-coefficient correlation (Eqs. 27
and 28) is that of Wu, D., Burton, R. and Schoenau, G., 2002. An empirical discharge coefficient model
for orifice flow. International Journal of Fluid Power, 3 (3), 13-19. Layers, bottom up: ``errors``,
``units``, ``choices``, ``physics`` -> ``parameters``, ``io`` -> ``model`` -> ``simulation`` -> ``cli``.

The Python API (:mod:`checkvalve.api`, importable from here; each function loads what it needs when
called, so ``import checkvalve`` stays fast) runs each calibration step and returns its result, which a
notebook shows as a table and whose ``plot()`` draws the report's figures (run from the checkout):

>>> import checkvalve
>>> pset = checkvalve.load_parameters()
>>> pset.pump.crank_radius  # [m]
0.0056
>>> fit = checkvalve.fit_cd("datasets/cd_runs.csv", pset)
>>> [round(float(c), 3) for c in fit.coefficients]  # Cd_inf, A, B, C of Eq. 27
[0.795, -0.881, 0.104, 0.954]
>>> fig = fit.plot("residuals")  # a matplotlib Figure
>>> steady = checkvalve.simulate("baseline", ["reports/cd/cd_runs/cd_overlay.toml"])  # doctest: +SKIP
>>> steady.plot().savefig("baseline.png")  # doctest: +SKIP
"""

from __future__ import annotations

__version__ = "0.1.0"

#: the API's functions, imported from :mod:`checkvalve.api` on first use
_API = (
    "load_parameters",
    "load_condition",
    "simulate",
    "fit_cd",
    "read_traces",
    "fit_contact",
    "import_recording",
    "propagate",
    "run_report",
    "design_cd",
    "design_contact",
)

__all__ = ["__version__", *_API]


def __getattr__(name: str):
    if name in _API:
        from checkvalve import api

        return getattr(api, name)
    raise AttributeError(f"module 'checkvalve' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_API])
