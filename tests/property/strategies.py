"""Inputs for the property suite: random values and structures, shipped files with one part changed, and the
check that an outcome is clean (success, or one ``calibrate: error:`` line with exit code 2 and no file left).
"""

from __future__ import annotations

import io
import json
import math
import re
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

from hypothesis import event
from hypothesis import strategies as st

from checkvalve.cli import main
from checkvalve.errors import CheckvalveError

from ..conftest import REPO

DATA = REPO / "datasets"

#: words a file's keys and values are drawn from: the formats' own, their near misses, units, junk
WORDS = st.sampled_from(
    ["value", "unit", "tolerance", "std", "distribution", "source", "mm", "m", "kg", "1", "m/V", "", "nan", "x y"]
)
KEYS = st.one_of(WORDS, st.text(st.characters(codec="utf-8", categories=("L", "N", "P")), min_size=1, max_size=6))
NUMBERS = st.one_of(
    st.integers(-(2**70), 2**70),
    st.sampled_from([0, -1, 1e-300, -1e-300, 1e300, 10**400, 2**63]),
    st.floats(allow_nan=True, allow_infinity=True),
)
SCALARS = st.one_of(NUMBERS, st.booleans(), WORDS, st.text(st.characters(codec="utf-8"), max_size=6))
VALUES = st.recursive(
    SCALARS,
    lambda inner: st.one_of(st.lists(inner, max_size=3), st.dictionaries(KEYS, inner, max_size=3)),
    max_leaves=6,
)


def toml_text(doc: dict) -> str:
    """``doc`` as TOML: every leaf (a non-table, an empty table or a ``value`` entry) as a dotted key."""

    def key(k: str) -> str:
        return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k, ensure_ascii=False)

    def value(v) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, float) and not math.isfinite(v):
            return "nan" if math.isnan(v) else "inf" if v > 0 else "-inf"
        if isinstance(v, (int, float)):
            return repr(v)
        if isinstance(v, str):
            return json.dumps(v, ensure_ascii=False)
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return "{ " + ", ".join(f"{key(k)} = {value(x)}" for k, x in v.items()) + " }"

    def lines(prefix: str, node: dict):
        for k, v in node.items():
            name = f"{prefix}{key(k)}"
            if isinstance(v, dict) and v and "value" not in v:
                yield from lines(f"{name}.", v)
            else:
                yield f"{name} = {value(v)}"

    return "\n".join(lines("", doc)) + "\n"


def _paths(node, prefix=()) -> list[tuple]:
    """Every key path of a nested dict (tables and leaves)."""
    out = []
    if isinstance(node, dict):
        for k, v in node.items():
            out.append((*prefix, k))
            out += _paths(v, (*prefix, k))
    return out


@st.composite
def mutated(draw, doc: dict) -> dict:
    """``doc`` (a parsed TOML or JSON document) with one to three keys replaced, removed or added."""
    doc = json.loads(json.dumps(doc))  # a deep copy
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(doc)
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = doc
        for k in path[:-1]:
            parent = parent[k]
        action = draw(st.sampled_from(["replace", "remove", "add", "number"]))
        if action == "replace":
            parent[path[-1]] = draw(VALUES)
        elif action == "remove":
            del parent[path[-1]]
        elif action == "number":
            parent[path[-1]] = draw(NUMBERS)
        else:
            target = parent[path[-1]] if isinstance(parent[path[-1]], dict) else parent
            target[draw(KEYS)] = draw(VALUES)
    return doc


def shipped_toml(name: str) -> dict:
    import tomllib

    return tomllib.loads((DATA / name).read_text())


def run_cli(argv: list) -> tuple[int, list[str]]:
    """``calibrate argv`` in process: the exit code and stderr's lines (an exception escapes: a failure)."""
    err = io.StringIO()
    with redirect_stderr(err), redirect_stdout(io.StringIO()):
        code = main([str(a) for a in argv])
    return code, err.getvalue().splitlines()


def assert_clean(argv: list, out: Path | None = None) -> bool:
    """The outcome of ``calibrate argv`` is a success, or a clean user error: exit code 2, stderr's last line
    the one ``calibrate: error:`` line (warnings about the input may come before it), no traceback, and no
    file in ``out``. Returns whether it succeeded."""
    code, err = run_cli(argv)
    event(f"exit code {code}")  # shown by pytest --hypothesis-show-statistics
    if code == 0:
        return True
    errors = [line for line in err if line.startswith("calibrate: error: ")]
    assert code == 2, (code, err)
    assert errors == [err[-1]] and not any(line.startswith("Traceback") for line in err), err
    if out is not None:
        assert not out.exists() or not [p for p in out.rglob("*") if p.is_file()], sorted(out.rglob("*"))
    return False


def assert_user_error(call) -> bool:
    """``call()`` returns, or raises a user error (exit code 2) of one line; anything else escapes.
    Returns whether it returned."""
    try:
        call()
    except CheckvalveError as exc:
        assert exc.exit_code == 2 and "\n" not in str(exc), exc
        event(type(exc).__name__)
        return False
    event("read")
    return True
