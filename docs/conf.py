"""Sphinx configuration of the checkvalve documentation.

Build (from the repository root, with ``pip install -e '.[docs]'``)::

    sphinx-build -W --keep-going -b html docs docs/_build/html
    sphinx-build -W -b doctest docs docs/_build/doctest

No network is used: intersphinx is off, and the pages write equations as plain text citing the paper's
equation numbers, so no MathJax is loaded. The reference pages are written at build time, one per module
of the package as it is then (``write_reference_stubs``), into ``reference/generated/`` (git-ignored).
"""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import sys
from pathlib import Path

from docutils import nodes
from docutils.parsers.rst import Directive
from sphinx.directives.code import LiteralInclude

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))  # the source tree, also without an editable install

import checkvalve  # noqa: E402

project = "checkvalve"
author = "the checkvalve developers"
copyright = "the checkvalve developers, MIT licence"
version = release = checkvalve.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.autosectionlabel",
    "sphinx.ext.doctest",
    "sphinx.ext.viewcode",
    "numpydoc",
    "myst_parser",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "Thumbs.db", ".DS_Store"]

# -- autodoc / autosummary: the reference is generated from the docstrings in src/ at build time --------
# The stubs are written by write_reference_stubs below (one page per module, from the package tree at
# build time); autosummary only draws the summary tables in them.
autosummary_generate = False
autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_member_order = "bysource"
autodoc_typehints = "none"  # numpydoc's Parameters sections carry the types; signatures stay readable

# section titles are link targets as ``document:Title`` (the included READMEs have no labels of their own)
autosectionlabel_prefix_document = True
autosectionlabel_maxdepth = 3

# -- numpydoc -------------------------------------------------------------------------------------------
numpydoc_show_class_members = False  # autodoc's :members: lists them once, not twice
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
numpydoc_validation_checks: set[str] = set()

# -- doctest --------------------------------------------------------------------------------------------
doctest_global_setup = f"""
import os
from pathlib import Path
os.environ.setdefault("OMP_NUM_THREADS", "1")
ROOT = Path({str(ROOT)!r})  # the repository, for the shipped data and recipes
"""
doctest_test_doctest_blocks = ""  # only the explicit ``.. doctest::`` blocks of the pages are run

# -- MyST (datasets/README.md and calibration/README.md are included, not copied) -------------------------
myst_enable_extensions = ["colon_fence"]
myst_heading_anchors = 3
# datasets/README.md goes from "#" to "###" (GitHub renders that fine); the include keeps the file as it is
suppress_warnings = ["myst.header"]

# -- HTML -----------------------------------------------------------------------------------------------
try:
    import furo  # noqa: F401

    html_theme = "furo"
except ImportError:  # the built-in theme
    html_theme = "alabaster"
html_title = f"checkvalve {release}"
html_static_path: list[str] = []
html_show_sourcelink = False

# no network: no intersphinx, no remote images
intersphinx_mapping: dict = {}


REFERENCE = Path(__file__).resolve().parent / "reference" / "generated"
SKIP_MODULES = {"__main__"}  # ``python -m checkvalve.cli`` would run the command line on import


def _exported(module) -> list[str]:
    """``module.__all__`` as the full names of the objects where they are defined (for the links)."""
    names = []
    for name in getattr(module, "__all__", []):
        obj = getattr(module, name, None)
        if name.startswith("_") or not callable(obj) or not getattr(obj, "__module__", "").startswith("checkvalve"):
            continue
        names.append(f"{obj.__module__}.{getattr(obj, '__qualname__', name)}")
    return names


def _stub(module, submodules: list[str]) -> str:
    name = module.__name__
    top = name == "checkvalve"
    title = "checkvalve: the Python API" if top else f"``{name}``"
    lines = [title, "=" * len(title), "", f".. automodule:: {name}"]
    if not submodules:
        lines += ["   :members:", "   :show-inheritance:", ""]
        return "\n".join(lines)
    lines += ["   :no-members:", ""]
    exported = _exported(module)
    if top and exported:
        lines += ["Exported from the package top, documented in full:", ""]
        for full in getattr(module, "__all__", []):
            obj = getattr(module, full, None)
            if full.startswith("_") or obj is None:
                continue
            kind = "autoclass" if isinstance(obj, type) else "autofunction" if callable(obj) else None
            if kind:
                lines += [f".. {kind}:: {name}.{full}", ""]
    elif exported:
        lines += [".. rubric:: Exported here", "", ".. autosummary::", ""]
        # relative to the package (automodule made it the current module)
        lines += [f"   {full.removeprefix(name + '.')}" for full in exported] + [""]
    lines += [".. rubric:: Modules", "", ".. toctree::", "   :maxdepth: 1", ""]
    lines += [f"   {sub}" for sub in submodules] + [""]
    return "\n".join(lines)


def write_reference_stubs(app) -> None:
    """One page per module of the package as it is at build time (stale pages are removed)."""
    REFERENCE.mkdir(parents=True, exist_ok=True)
    written = set()

    def visit(modname: str) -> None:
        module = importlib.import_module(modname)
        subs = []
        if hasattr(module, "__path__"):
            for info in sorted(pkgutil.iter_modules(module.__path__), key=lambda m: m.name):
                if info.name in SKIP_MODULES or info.name.startswith("_"):
                    continue
                subs.append(f"{modname}.{info.name}")
        path = REFERENCE / f"{modname}.rst"
        text = _stub(module, subs)
        if not path.exists() or path.read_text(encoding="utf-8") != text:
            path.write_text(text, encoding="utf-8")
        written.add(path.name)
        for sub in subs:
            visit(sub)

    visit("checkvalve")
    for stale in REFERENCE.glob("*.rst"):
        if stale.name not in written:
            stale.unlink()


class CliHelp(Directive):
    """``.. cli-help:: SUBCOMMAND [SUB]``: the ``calibrate SUBCOMMAND [SUB] --help`` text, from the parser itself."""

    required_arguments = 0
    optional_arguments = 1
    final_argument_whitespace = True

    def run(self):
        from checkvalve.cli.parser import build_parser

        parser = build_parser()
        for name in self.arguments[0].split() if self.arguments else ():
            subs = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
            if name not in subs.choices:
                raise self.error(f"{parser.prog} has no subcommand {name!r}")
            parser = subs.choices[name]
        text = parser.format_help()
        return [nodes.literal_block(text, text, language="text")]


class OptionalLiteralInclude(LiteralInclude):
    """``literalinclude`` of a file that may not exist yet: without it, a sentence saying so."""

    def run(self):
        _, path = self.env.relfn2path(self.arguments[0])
        if Path(path).exists():
            return super().run()
        shown = self.arguments[0].lstrip("./")
        para = nodes.paragraph()
        para += nodes.Text("The script ")
        para += nodes.literal(shown, shown)
        para += nodes.Text(" is not in this checkout; the functions are described in the reference.")
        return [para]


def setup(app):
    app.add_directive("cli-help", CliHelp)
    app.add_directive("optional-literalinclude", OptionalLiteralInclude)
    app.connect("builder-inited", write_reference_stubs)
    os.environ.setdefault("COLUMNS", "100")  # argparse wraps its help at the terminal width
