"""The checks of a recipe's values that need the model (free parameters, valves, phases, bounds, conditions,
losses, criteria), and its contact bounds in SI: :func:`checkvalve.workflow.recipes.load_recipe` runs them."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from checkvalve.choices import LOSSES, PHASES, VALVES

if TYPE_CHECKING:
    from checkvalve.workflow.recipes import Recipe

__all__ = ["check_values", "contact_bounds"]


def _choice(recipe: Recipe, key: str, value, valid) -> None:
    if value not in valid:
        raise recipe.error(key, f"unknown value {value!r}; valid: {', '.join(valid)}")


def _bound(recipe: Recipe, key: str, value, unit: str) -> float:
    """A bound in SI: a number (SI) or a string with a unit ("1e4 N/m")."""
    from checkvalve import units

    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    if isinstance(value, str):
        number, _, given = value.strip().partition(" ")
        given = given.strip() or unit
        try:
            if units.compatible(given, unit):
                return float(units.to_si(float(number), given))
        except ValueError:  # not a number, or a unit pint does not know
            pass
    raise recipe.error(key, f"expected a number in {unit} or a string such as '1e4 {unit}', not {value!r}")


def check_values(recipe: Recipe) -> None:
    """The checks that need the model: free parameters, valves, phases, bounds, conditions, losses, criteria.

    Parameters
    ----------
    recipe : Recipe
        A recipe whose keys and types :func:`~checkvalve.workflow.recipes.load_recipe` has checked.

    Raises
    ------
    checkvalve.errors.ParameterError
        A value the model does not know, naming the recipe's file and the key (with the valid values).
    """
    get = recipe.get
    if recipe.kind == "cd":
        from checkvalve.estimation.cd import CD_PARAMETER_NAMES

        free = get("fit.free", list(CD_PARAMETER_NAMES))
        for name in free:
            _choice(recipe, "fit.free", name, CD_PARAMETER_NAMES)
        if set(free) != set(CD_PARAMETER_NAMES):
            raise recipe.error(
                "fit.free", f"Eq. 27 is fitted with all four coefficients ({', '.join(CD_PARAMETER_NAMES)})"
            )
        _choice(recipe, "fit.loss", get("fit.loss", "linear"), LOSSES)
    elif recipe.kind == "contact":
        from checkvalve.estimation.contact import DEFAULT_FREE, FREE_PARAMETERS

        _choice(recipe, "fit.valve", get("fit.valve"), VALVES)
        if not recipe.files.get("inputs.traces") and not recipe.needs.get("inputs.traces_from"):
            raise recipe.error("inputs.traces", "missing: give trace files, or import recipes as inputs.traces_from")
        free = get("fit.free", list(DEFAULT_FREE))
        if not free:
            raise recipe.error("fit.free", "the list is empty")
        for name in free:
            _choice(recipe, "fit.free", name, FREE_PARAMETERS)
        _choice(recipe, "options.phases", get("options.phases", "firm"), PHASES)
        seating = get("options.seating_sigma_um", 2.0)
        if not (math.isfinite(seating) and seating >= 0):
            raise recipe.error("options.seating_sigma_um", f"expected a repeatability >= 0 [um], not {seating!r}")
        for name, pair in get("fit.bounds", {}).items():
            key = f"fit.bounds.{name}"
            if name not in free:
                raise recipe.error(key, f"{name!r} is not among fit.free ({', '.join(free)})")
            if not isinstance(pair, list) or len(pair) != 2:
                raise recipe.error(key, f"expected [lower, upper], not {pair!r}")
            lo, hi = (_bound(recipe, key, v, FREE_PARAMETERS[name].unit) for v in pair)
            if not lo < hi or (FREE_PARAMETERS[name].scale == "log" and lo <= 0):
                raise recipe.error(key, f"expected 0 < lower < upper for a parameter fitted in log space, not {pair!r}")
    elif recipe.kind == "design_cd":
        from checkvalve.design.optimal import CRITERIA
        from checkvalve.parameters import condition_names

        _choice(recipe, "design.criterion", get("design.criterion", "I"), CRITERIA)
        for c in get("design.conditions", []):
            _choice(recipe, "design.conditions", c, condition_names())
    elif recipe.kind == "design_contact":
        from checkvalve.estimation.contact import FREE_PARAMETERS

        _choice(recipe, "design.valve", get("design.valve"), VALVES)
        for name in get("design.free", []):
            _choice(recipe, "design.free", name, FREE_PARAMETERS)
        if get("design.target") is not None:
            _choice(recipe, "design.target", get("design.target"), get("design.free", list(FREE_PARAMETERS)))
    elif recipe.kind == "pump":
        from checkvalve.parameters import condition_names

        names = condition_names()
        for c in get("predictions.conditions"):
            _choice(recipe, "predictions.conditions", c, names)
        if get("predictions.samples", 2) < 2:
            raise recipe.error("predictions.samples", "at least 2 Monte Carlo samples")
    trials = get("options.trials")
    if trials is not None and trials < 2:
        raise recipe.error("options.trials", "at least 2 Monte Carlo trials (or leave it out: adaptive)")


def contact_bounds(recipe: Recipe) -> tuple[tuple[str, float, float], ...]:
    """The ``fit.bounds`` of a contact recipe in SI, for :class:`ContactSettings`.

    Parameters
    ----------
    recipe : Recipe
        A contact recipe; each bound is a number in SI or a string with a unit, such as ``"1e4 N/m"``.

    Returns
    -------
    tuple of (str, float, float)
        ``(parameter, lower, upper)`` per bounded parameter, in the parameter's SI unit.

    Raises
    ------
    ParameterError
        If a bound is neither a number nor a quantity in a unit compatible with the parameter's.
    """
    from checkvalve.estimation.contact import FREE_PARAMETERS

    out = []
    for name, pair in recipe.get("fit.bounds", {}).items():
        lo, hi = (_bound(recipe, f"fit.bounds.{name}", v, FREE_PARAMETERS[name].unit) for v in pair)
        out.append((name, lo, hi))
    return tuple(out)
