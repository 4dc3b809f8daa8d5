"""Calibration recipes: TOML files that say what one calibration reads, fits and how.

A recipe is ``calibration/<name>.toml``; its name is the file stem, and other recipes refer to its
result by that name. Layout::

    [recipe]   kind = "import" | "refractive" | "lts" | "cd" | "contact" | "design_cd" | "design_contact"
               | "pump", description = "..."
    [inputs]   files (paths relative to the recipe's folder, inside the folder above it unless
               ``allow_outside = true``) and earlier results (recipe names)
    [fit]      free parameters, bounds, fit options        (cd, contact)
    [options]  method options (seed, Monte Carlo trials, profiles, ...)
    [design]   points, criterion, conditions, flow_max, flow_min [L/min]  (design_cd)
               valve, revolutions, free, target                 (design_contact)
    [predictions]  conditions, samples, seed               (pump)

The keys each kind takes are in :data:`KINDS`; an unknown key, a missing file, an unknown free
parameter or condition, or an earlier result that no recipe provides is a :class:`ParameterError`
naming the recipe and the key, raised before anything runs.
"""

from __future__ import annotations

import difflib
import hashlib
import json
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from importlib import resources
from pathlib import Path
from typing import Any

from checkvalve import __version__, tomlfile
from checkvalve.choices import LOSSES, PHASES, VALVES
from checkvalve.errors import ParameterError
from checkvalve.io.output import file_sha256

__all__ = [
    "KINDS",
    "Recipe",
    "load_recipe",
    "load_recipes",
    "dependency_order",
    "code_hash",
    "content_hash",
    "contact_bounds",
]

# what a key holds; "file"/"files" are paths, "result"/"results" are recipe names
_FILE, _FILES, _RESULT, _RESULTS = "file", "files", "result", "results"
#: a recipe's name (its file stem): it names the recipe's result folder
_NAME = re.compile(r"[A-Za-z0-9_-]+")
#: every kind may read files from outside the project when the recipe says so
_OUTSIDE = {"inputs.allow_outside": ("bool", False, ())}

#: per kind: section.key -> (what it is, required, the kinds an earlier result must have)
KINDS: dict[str, dict[str, tuple[str, bool, tuple[str, ...]]]] = {
    "import": {
        "inputs.data": (_FILE, True, ()),
        "inputs.map": (_FILE, True, ()),
    },
    "refractive": {
        "inputs.data": (_FILE, True, ()),
        "options.trials": ("int", False, ()),
        "options.seed": ("int", False, ()),
    },
    "lts": {
        "inputs.data": (_FILE, True, ()),
        "inputs.indices_from": (_RESULT, False, ("refractive",)),
        "options.trials": ("int", False, ()),
        "options.seed": ("int", False, ()),
    },
    "cd": {
        "inputs.data": (_FILE, True, ()),
        "inputs.params": (_FILES, False, ()),
        "inputs.columns": ("str", False, ()),
        "inputs.sheet": ("str", False, ()),
        "fit.free": ("list", False, ()),
        "fit.loss": ("str", False, ()),
        "fit.starts": ("int", False, ()),
        "fit.absolute_sigma": ("bool", False, ()),
        "fit.drop_invalid": ("bool", False, ()),
        "fit.drop_duplicates": ("bool", False, ()),
    },
    "contact": {
        "inputs.traces": (_FILES, False, ()),
        "inputs.traces_from": (_RESULTS, False, ("import",)),
        "inputs.lts_from": (_RESULT, False, ("lts",)),
        "inputs.params": (_FILES, False, ()),
        "fit.valve": ("str", True, ()),
        "fit.free": ("list", False, ()),
        "fit.bounds": ("table", False, ()),
        "options.profiles": ("bool", False, ()),
        "options.phases": ("str", False, ()),
        "options.phase_average": ("bool", False, ()),
        "options.max_iter": ("int", False, ()),
        "options.mask_invalid": ("bool", False, ()),
        "options.keep_outliers": ("bool", False, ()),
    },
    "design_cd": {
        "inputs.data": (_FILE, True, ()),
        "inputs.fit_from": (_RESULT, False, ("cd",)),
        "inputs.params": (_FILES, False, ()),
        "design.points": ("int", False, ()),
        "design.criterion": ("str", False, ()),
        "design.conditions": ("list", False, ()),
        "design.flow_max": ("float", False, ()),
        "design.flow_min": ("float", False, ()),
    },
    "design_contact": {
        "inputs.fit_from": (_RESULT, False, ("contact",)),
        "inputs.candidates": (_FILE, False, ()),
        "inputs.params": (_FILES, False, ()),
        "design.valve": ("str", True, ()),
        "design.revolutions": ("int", False, ()),
        "design.free": ("list", False, ()),
        "design.target": ("str", False, ()),
    },
    "pump": {
        "inputs.calibrations": (_RESULTS, True, ("cd", "contact")),
        "inputs.params": (_FILES, False, ()),
        "predictions.conditions": ("list", True, ()),
        "predictions.samples": ("int", False, ()),
        "predictions.seed": ("int", False, ()),
    },
}
_CHECKS = {
    "int": lambda v: isinstance(v, int) and not isinstance(v, bool),
    "float": lambda v: isinstance(v, (int, float)) and not isinstance(v, bool),
    "str": lambda v: isinstance(v, str),
    "bool": lambda v: isinstance(v, bool),
    "list": lambda v: isinstance(v, list),
    "table": lambda v: isinstance(v, dict),
    _FILE: lambda v: isinstance(v, str),
    _FILES: lambda v: isinstance(v, list) and all(isinstance(x, str) for x in v),
    _RESULT: lambda v: isinstance(v, str),
    _RESULTS: lambda v: isinstance(v, list) and all(isinstance(x, str) for x in v),
}
_EXPECTED = {
    "int": "an integer",
    "float": "a number",
    "str": "a string",
    "bool": "true or false",
    "list": "a list",
    "table": "a table",
    _FILE: "a file path (string)",
    _FILES: "a list of file paths",
    _RESULT: "a recipe name (string)",
    _RESULTS: "a list of recipe names",
}


@dataclass(frozen=True)
class Recipe:
    """One parsed, checked recipe. ``needs`` maps a key to the recipe names it takes results from."""

    name: str
    path: Path
    kind: str
    doc: dict[str, Any] = field(repr=False)
    files: dict[str, tuple[Path, ...]] = field(repr=False)
    needs: dict[str, tuple[str, ...]]

    def get(self, key: str, default: Any = None) -> Any:
        """The value of a ``section.key`` entry of the recipe.

        Parameters
        ----------
        key : str
            The entry, such as ``"fit.loss"``.
        default : object, optional
            What to return when the recipe does not give it.

        Returns
        -------
        object
            The TOML value, or ``default``.
        """
        section, _, name = key.partition(".")
        return self.doc.get(section, {}).get(name, default)

    def file(self, key: str) -> Path:
        """The (first) resolved file path of a file entry.

        Parameters
        ----------
        key : str
            A file entry, such as ``"inputs.data"``.

        Returns
        -------
        Path
            The absolute path, checked to exist when the recipe was loaded.

        Raises
        ------
        KeyError
            If the recipe names no file under ``key``.
        """
        return self.files[key][0]

    def error(self, key: str, message: str) -> ParameterError:
        """An error about one entry of this recipe, naming the file and the key (returned, not raised).

        Parameters
        ----------
        key : str
            The entry the error is about.
        message : str
            What is wrong with it.

        Returns
        -------
        ParameterError
            The exception, for the caller to raise.
        """
        return ParameterError(f"{self.path}: {key}: {message}")

    def upstream(self) -> tuple[str, ...]:
        """The names of the recipes whose results this one reads, each once, in the order of the keys."""
        return tuple(dict.fromkeys(n for names in self.needs.values() for n in names))

    @cached_property
    def input_files(self) -> dict[str, list[dict[str, str]]]:
        """The input files by key with their SHA-256 (read once; the hash and the provenance use them)."""
        return {k: [{"path": str(p), "sha256": file_sha256(p)} for p in ps] for k, ps in sorted(self.files.items())}


def _flat(doc: Mapping[str, Any]) -> dict[str, Any]:
    out = {}
    for section, node in doc.items():
        if section == "recipe":
            continue
        if not isinstance(node, dict):
            out[section] = node
            continue
        for key, value in node.items():
            out[f"{section}.{key}"] = value
    return out


def load_recipe(path: str | Path) -> Recipe:
    """Read and check one recipe: key names and types, that every named file exists.

    Parameters
    ----------
    path : str or Path
        The recipe's TOML file; its stem is the recipe's name, and its folder the base of relative paths.

    Returns
    -------
    Recipe
        The parsed recipe, file paths resolved.

    Raises
    ------
    ParameterError
        If the file is not valid TOML, the kind is missing or unknown, a key is unknown, of the wrong type
        or missing, a named file does not exist, or a value is not valid for the model (free parameters,
        valve, phases, bounds, conditions, loss, sample counts).
    """
    path = Path(path)
    if not _NAME.fullmatch(path.stem):
        raise ParameterError(
            f"{path}: a recipe's file name (without .toml) names its result folder: letters, digits, '_' and "
            f"'-' only, not {path.stem!r}"
        )
    doc = tomlfile.read_toml(path, ParameterError, "recipe")
    head = doc.get("recipe")
    if not isinstance(head, dict) or "kind" not in head:
        raise ParameterError(f"{path}: recipe.kind: missing (one of {', '.join(KINDS)})")
    kind = head["kind"]
    if kind not in KINDS:
        raise ParameterError(f"{path}: recipe.kind: unknown kind {kind!r} (one of {', '.join(KINDS)})")
    spec = KINDS[kind] | _OUTSIDE
    flat = _flat(doc)
    for key, value in flat.items():
        if key not in spec:
            close = difflib.get_close_matches(key, list(spec), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else f"; valid keys: {', '.join(spec)}"
            raise ParameterError(f"{path}: {key}: not a key of a {kind!r} recipe{hint}")
        what = spec[key][0]
        if not _CHECKS[what](value):
            raise ParameterError(f"{path}: {key}: expected {_EXPECTED[what]}, not {value!r}")
    for key, (_, required, _) in spec.items():
        if required and key not in flat:
            raise ParameterError(f"{path}: {key}: missing (required for a {kind!r} recipe)")
    files, needs = {}, {}
    home = path.parent.resolve().parent  # the project: the recipes folder and what lies beside it
    outside = flat.get("inputs.allow_outside", False)
    for key, value in flat.items():
        what = spec[key][0]
        if what in (_FILE, _FILES):
            paths = []
            for item in [value] if what == _FILE else value:
                p = (path.parent / item).resolve()
                if not outside and not p.is_relative_to(home):
                    raise ParameterError(
                        f"{path}: {key}: {item!r} lies outside {home} (the recipes folder's parent); "
                        "set inputs.allow_outside = true to read it (the path is then recorded)"
                    )
                if not p.is_file():
                    raise ParameterError(f"{path}: {key}: no such file {item!r} (looked for {p})")
                paths.append(p)
            if not paths and spec[key][1]:
                raise ParameterError(f"{path}: {key}: the list is empty")
            files[key] = tuple(paths)
        elif what in (_RESULT, _RESULTS):
            needs[key] = (value,) if what == _RESULT else tuple(value)
    recipe = Recipe(name=path.stem, path=path, kind=kind, doc=doc, files=files, needs=needs)
    _check_values(recipe)
    return recipe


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


def _check_values(recipe: Recipe) -> None:
    """The checks that need the model: free parameters, valves, phases, conditions, losses."""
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


def load_recipes(folder: str | Path) -> dict[str, Recipe]:
    """Every ``*.toml`` recipe of ``folder``, checked, with every named earlier result present.

    Parameters
    ----------
    folder : str or Path
        The recipe folder.

    Returns
    -------
    dict of str to Recipe
        The recipes by name, in file-name order.

    Raises
    ------
    ParameterError
        If the folder does not exist or holds no recipe, a recipe is not valid (see :func:`load_recipe`),
        or a recipe reads the result of a recipe that is not in the folder or is of the wrong kind.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise ParameterError(f"{folder}: no such recipe folder")
    recipes = {p.stem: load_recipe(p) for p in sorted(folder.glob("*.toml"))}
    if not recipes:
        raise ParameterError(f"{folder}: no recipes (*.toml)")
    for r in recipes.values():
        for key, names in r.needs.items():
            allowed = KINDS[r.kind][key][2]
            for n in names:
                if n not in recipes:
                    raise r.error(key, f"no recipe {n!r} in {folder} (recipes: {', '.join(recipes)})")
                if recipes[n].kind not in allowed:
                    raise r.error(key, f"{n!r} is a {recipes[n].kind!r} recipe; expected {' or '.join(allowed)}")
    return recipes


def dependency_order(recipes: Mapping[str, Recipe], targets: list[str] | None = None) -> list[str]:
    """The recipes (all, or ``targets`` with what they need) in an order where each follows its inputs.

    There is no cycle to fear: a kind takes results only of kinds before it in
    refractive -> lts -> contact -> pump (and cd -> pump), which :func:`load_recipes` checks.

    Parameters
    ----------
    recipes : Mapping of str to Recipe
        The recipes by name, as :func:`load_recipes` gives them.
    targets : list of str or None, optional
        The recipes wanted; ``None`` or empty for all of them.

    Returns
    -------
    list of str
        Recipe names, each after every recipe it reads results from.

    Raises
    ------
    KeyError
        If a target is not a recipe name.
    """
    order: list[str] = []

    def visit(name: str):
        if name in order:
            return
        for n in recipes[name].upstream():
            visit(n)
        order.append(name)

    for name in targets or sorted(recipes):
        visit(name)
    return order


_CODE_HASH: str | None = None


def code_hash() -> str:
    """A hash of the installed checkvalve code and packaged data, with its version."""
    global _CODE_HASH
    if _CODE_HASH is None:
        root = Path(str(resources.files("checkvalve")))
        h = hashlib.sha256(__version__.encode())
        for p in sorted(root.rglob("*")):
            if p.is_file() and p.suffix in (".py", ".toml"):
                h.update(str(p.relative_to(root)).encode())
                h.update(p.read_bytes())
        _CODE_HASH = h.hexdigest()
    return _CODE_HASH


def content_hash(recipe: Recipe, upstream: Mapping[str, str], extra: Mapping[str, Any] | None = None) -> str:
    """The hash a result is cached under: the recipe's content, its input files' bytes, the hashes of
    the results it reads, the code version, and ``extra`` (e.g. options given on the command line).

    Parameters
    ----------
    recipe : Recipe
        The recipe.
    upstream : Mapping of str to str
        The content hashes of the results it reads, by recipe name.
    extra : Mapping of str to object, optional
        Further settings the result depends on (JSON-serialisable, or turned into text).

    Returns
    -------
    str
        The SHA-256 hex digest.
    """
    payload = {
        "kind": recipe.kind,
        "doc": recipe.doc,
        "files": {k: [f["sha256"] for f in fs] for k, fs in recipe.input_files.items()},
        "upstream": dict(sorted(upstream.items())),
        "code": code_hash(),
        "extra": dict(extra or {}),
    }
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=str).encode()).hexdigest()
