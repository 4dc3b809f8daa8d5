"""Every public function and public method of ``checkvalve`` has a numpydoc docstring.

The test walks every module of the installed package, takes the names in the module's ``__all__`` (or,
for a module without one, its names without a leading underscore) that are *defined in that module*
(re-exports are checked where they are defined), and validates:

* each public function;
* each public method of each public class: functions, static and class methods defined in the class
  body itself (inherited ones are checked in their own class), whose names do not start with ``_``
  (so ``__init__`` and the dataclass-generated dunders are out; properties are attributes, not
  methods, and are out too).

with :func:`numpydoc.validate.validate`, keeping only the error codes that make a docstring numpydoc:

========  ==============================================================
GL08      no docstring at all
SS01      no one-line summary
SS03      the summary does not end with a period
PR01      a parameter of the signature is not in ``Parameters``
PR02      ``Parameters`` names a parameter the signature does not have
RT01      the function returns a value but has no ``Returns`` section
========  ==============================================================

The one exemption is a rule, not a list of names: a routine whose only parameter is ``self``/``cls``
(or none) and whose docstring is a single summary line -- ``to_dict``, ``summary``, ``as_array``... --
says all there is to say in that line, so it is not asked for a ``Returns`` section (RT01). It still
needs the docstring and the summary.

Each module is one test case, so the output shows which modules pass; a failing one prints and lists
every offender as ``module.name: CODE (message), ...``.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
from pathlib import Path

import pytest
from numpydoc.validate import validate

import checkvalve

#: the numpydoc error codes this test enforces (see the module docstring)
CHECKED_CODES = ("GL08", "SS01", "SS03", "PR01", "PR02", "RT01")


def _module_names() -> list[str]:
    """Every module of the package, found on disk without importing it.

    (:func:`pkgutil.walk_packages` imports each subpackage to look inside it, so one broken import would
    stop the collection of every module; here a broken module fails its own test case only.)
    """
    names = [checkvalve.__name__]

    def walk(paths, prefix):
        for info in pkgutil.iter_modules(paths, prefix):
            if info.name.rsplit(".", 1)[-1] == "__main__":  # running it is its only behaviour
                continue
            names.append(info.name)
            if info.ispkg:
                walk([str(Path(path) / info.name.rsplit(".", 1)[-1]) for path in paths], info.name + ".")

    walk(list(checkvalve.__path__), checkvalve.__name__ + ".")
    return sorted(names)


def _is_routine(obj) -> bool:
    return inspect.isroutine(inspect.unwrap(obj))


def _public_routines(module) -> list[tuple[str, object]]:
    """The (qualified name, object) of the module's own public functions and public classes' methods."""
    found: list[tuple[str, object]] = []
    # a module without ``__all__`` is not let off: its own names without a leading underscore count as public
    public = getattr(module, "__all__", None)
    if public is None:
        public = [name for name in vars(module) if not name.startswith("_")]
    for name in public:
        obj = getattr(module, name, None)
        if obj is None or getattr(obj, "__module__", None) != module.__name__:
            continue  # re-exported: checked in the module that defines it
        if inspect.isclass(obj):
            for attr, raw in vars(obj).items():
                if attr.startswith("_") or isinstance(raw, property):
                    continue
                if isinstance(raw, staticmethod | classmethod):
                    raw = raw.__func__
                if not _is_routine(raw):
                    continue
                found.append((f"{name}.{attr}", getattr(obj, attr)))
        elif _is_routine(obj):
            found.append((name, obj))
    return found


def _only_self(obj) -> bool:
    try:
        params = list(inspect.signature(inspect.unwrap(obj)).parameters)
    except (TypeError, ValueError):
        return False
    if inspect.ismethod(obj):  # bound (a classmethod got through the class): cls is already gone
        return not params
    return params in ([], ["self"], ["cls"])


def _one_line(obj) -> bool:
    doc = inspect.getdoc(obj) or ""
    return bool(doc) and "\n" not in doc.strip()


def _offences(qualified: str, obj) -> list[str]:
    try:
        report = validate(qualified)
    except Exception as exc:  # noqa: BLE001 - an object numpydoc cannot read is an offender, not a crash
        return [f"not validated ({type(exc).__name__}: {exc})"]
    errors = [(code, message) for code, message in report["errors"] if code in CHECKED_CODES]
    if _only_self(obj) and _one_line(obj):
        errors = [(code, message) for code, message in errors if code != "RT01"]
    return [f"{code} ({message})" for code, message in errors]


MODULES = _module_names()


@pytest.mark.parametrize("module_name", MODULES)
def test_public_routines_have_numpydoc_docstrings(module_name):
    module = importlib.import_module(module_name)
    offenders = []
    for name, obj in _public_routines(module):
        codes = _offences(f"{module_name}.{name}", obj)
        if codes:
            offenders.append(f"{module_name}.{name}: {', '.join(codes)}")
    for line in offenders:
        print(line)
    assert not offenders, f"{len(offenders)} docstring(s) in {module_name} are not numpydoc:\n" + "\n".join(offenders)


def test_the_walk_finds_the_package():
    """The walk reaches the subpackages and finds routines to check (guards against a vacuous pass)."""
    assert {"checkvalve.physics.valve", "checkvalve.uncertainty.propagate", "checkvalve.units"} <= set(MODULES)
    total = sum(len(_public_routines(importlib.import_module(name))) for name in MODULES)
    assert total > 50
