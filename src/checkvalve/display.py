"""Notebook display of results: one mixin gives every result an HTML table of its key numbers.

A class that mixes in :class:`HtmlDisplay` shows, as the value of a Jupyter cell, a table of its key
numbers with their units, followed by its ``summary()`` text folded away. The class gives the table
either as data, ``_display_keys`` (rows read from its ``to_dict()``, the content of its result file),
or by a ``_display_table()`` method; a class with neither shows its ``summary()`` text.
:func:`figure_method` makes the ``plot(kind=...)`` method of a result from the figure functions of a
report module. The module imports nothing heavy: results import it at module level.

>>> class Speed(HtmlDisplay):
...     def _display_table(self):
...         return DisplayTable("pump", ("quantity", "value", "unit"), (("speed", 1000.0, "rpm"),))
>>> "<td>1000</td>" in Speed()._repr_html_()
True
"""

from __future__ import annotations

import html
import importlib
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

from checkvalve.errors import ParameterError

__all__ = ["DisplayTable", "HtmlDisplay", "format_value", "figure_method", "digits_for"]


def format_value(value) -> str:
    """A table cell as text: floats to 6 significant digits, None as ``-``, booleans as yes / no.

    Parameters
    ----------
    value : float, int, bool, str or None
        The cell.

    Returns
    -------
    str
        The text shown (not yet HTML-escaped).

    Examples
    --------
    >>> format_value(0.786412345), format_value(None), format_value(True), format_value(float("nan"))
    ('0.786412', '-', 'yes', 'nan')
    """
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.6g}" if math.isfinite(value) else str(value)
    return str(value)


def digits_for(value, spread, least: int = 4) -> int:
    """Significant digits that show ``value`` to the second digit of ``spread`` (an uncertainty or an
    interval's width), and at least ``least``: an interval of +-194 about 1.5e6 shown at 4 digits would read
    [1.5e+06, 1.5e+06].

    Parameters
    ----------
    value : float or None
        The number shown.
    spread : float or None
        The uncertainty, or an interval's half width, in the unit of ``value``.
    least : int, optional
        The fewest digits.

    Returns
    -------
    int
        Between ``least`` and 12; ``least`` where either number is missing, zero or not finite.

    Examples
    --------
    >>> digits_for(1.4999e6, 194), digits_for(998.0, 2.3), digits_for(1.0, 0.5), digits_for(5.0, None)
    (6, 4, 4, 4)
    """
    if not all(isinstance(x, (int, float)) and math.isfinite(x) and x != 0 for x in (value, spread)):
        return least
    return int(min(12, max(least, math.floor(math.log10(abs(value))) - math.floor(math.log10(abs(spread))) + 2)))


@dataclass(frozen=True)
class DisplayTable:
    """The key numbers of a result as a table: title, column headings, rows, and notes below it.

    Parameters
    ----------
    title : str
        The caption.
    header : tuple of str
        The column headings (a unit column, or the unit in brackets in the heading).
    rows : sequence of tuple
        One tuple per row, as many cells as ``header``; cells are shown by :func:`format_value`.
    notes : sequence of str, optional
        Lines shown under the table (validity range, fit statistics, warnings).
    """

    title: str
    header: tuple[str, ...]
    rows: Sequence[tuple]
    notes: Sequence[str] = ()

    def to_html(self) -> str:
        """The table as an HTML fragment (every cell escaped)."""
        e = html.escape
        head = "".join(f"<th>{e(h)}</th>" for h in self.header)
        body = "".join("<tr>" + "".join(f"<td>{e(format_value(c))}</td>" for c in row) + "</tr>" for row in self.rows)
        notes = "".join(f"<br>{e(n)}" for n in self.notes)
        return (
            f"<table><caption style='text-align:left'><b>{e(self.title)}</b></caption>"
            f"<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"
            + (f"<p style='font-size:90%'>{notes.removeprefix('<br>')}</p>" if notes else "")
        )


class HtmlDisplay:
    """Mixin: ``_repr_html_`` from the class's ``_display_table()``, else from its ``summary()`` text.

    The default ``_display_table()`` reads the class attribute ``_display_keys``: rows ``(quantity,
    key, unit)`` or ``(quantity, key, unit, stderr key)``, each key a dotted path into ``to_dict()``
    (``"load_pressure_mpa.mean"``); the title is the first line of ``summary()``.
    """

    __slots__ = ()
    _display_keys: tuple[tuple[str, ...], ...] = ()

    def _display_table(self) -> DisplayTable | None:
        if not self._display_keys:
            return None
        d = self.to_dict()
        with_error = any(len(row) > 3 for row in self._display_keys)
        rows = tuple(
            (q, _at(d, key), *((_at(d, rest[0]) if rest else None,) if with_error else ()), unit)
            for q, key, unit, *rest in self._display_keys
        )
        header = ("quantity", "value", "std. error", "unit") if with_error else ("quantity", "value", "unit")
        return DisplayTable(self.summary().splitlines()[0], header, rows)

    def _repr_html_(self) -> str:
        table = self._display_table()
        summary = self.summary() if callable(getattr(self, "summary", None)) else None
        text = "" if summary is None else f"<pre>{html.escape(summary)}</pre>"
        if table is None:
            return f"<div>{text}</div>"
        folded = f"<details><summary>summary</summary>{text}</details>" if text else ""
        return f"<div>{table.to_html()}{folded}</div>"


def _at(d: Mapping, key: str):
    """``d["a"]["b"]`` for the key ``"a.b"`` (``"a.0"``: the first item of the list ``d["a"]``)."""
    for part in key.split("."):
        d = d[int(part)] if isinstance(d, list | tuple) else d[part]
    return d


def figure_method(module: str, figures: Mapping[str, str]) -> Callable:
    """A ``plot(kind=...)`` method returning the figure of a report module's function of the result.

    Parameters
    ----------
    module : str
        The module of the figure functions (imported when ``plot`` is called: matplotlib stays unloaded
        until then), e.g. ``"checkvalve.report.cd"``.
    figures : mapping of str to str
        ``kind`` -> the name of a function ``f(result) -> matplotlib.figure.Figure`` of ``module``; the
        first is the default.

    Returns
    -------
    callable
        The method ``plot(self, kind=<first>)``; an unknown ``kind`` is a one-line
        :class:`~checkvalve.errors.ParameterError` listing the choices.
    """
    kinds = ", ".join(f"``{k!r}`` (:func:`{module}.{f}`)" for k, f in figures.items())

    def plot(self, kind: str = next(iter(figures))):
        if kind not in figures:
            raise ParameterError(f"plot: kind must be one of {', '.join(map(repr, figures))}, not {kind!r}")
        return getattr(importlib.import_module(module), figures[kind])(self)

    plot.__doc__ = f"""A matplotlib figure of this result, as the report draws it.

    Parameters
    ----------
    kind : str, optional
        Which figure: {kinds}.

    Returns
    -------
    matplotlib.figure.Figure
        Not managed by pyplot (nothing to close); a notebook shows it as the cell's value, and
        ``fig.savefig(path)`` writes it.
    """
    return plot
