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
from checkvalve.errors import ParameterError
from checkvalve.io.output import file_sha256
from checkvalve.workflow.recipe_values import check_values, contact_bounds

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
        "options.seating_sigma_um": ("float", False, ()),
        "options.assume_seating": ("bool", False, ()),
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
    check_values(recipe)
    return recipe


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
