"""HTML building blocks of the report page: escaping, numbers, tables, embedded figures, statuses."""

from __future__ import annotations

import base64
import html
from pathlib import Path

__all__ = ["esc", "num", "table", "img", "figures", "status", "pm"]


def esc(x) -> str:
    """HTML-escape the text of any value.

    Parameters
    ----------
    x : object
        The value; it is converted with :func:`str` first.

    Returns
    -------
    str
        The text with ``&``, ``<``, ``>`` and quotes escaped.
    """
    return html.escape(str(x))


def num(x, digits: int = 4) -> str:
    """Format a value for a table cell.

    Parameters
    ----------
    x : float, int, bool, object or None
        The value: ``None`` shows as ``-``, a bool as ``yes`` / ``no``, a number in ``g`` format, anything
        else escaped as text.
    digits : int, optional
        Significant digits of a number.

    Returns
    -------
    str
        The HTML-safe text.
    """
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, (int, float)):
        return f"{x:.{digits}g}"
    return esc(x)


def table(head: list[str], rows: list[list], left: int = 1) -> str:
    """An HTML table with one header row.

    Parameters
    ----------
    head : list of str
        The column headings (escaped here).
    rows : list of list
        The cells of each row, already HTML (not escaped here).
    left : int, optional
        How many leading columns are left-aligned; the others are right-aligned.

    Returns
    -------
    str
        The ``<table>`` element.
    """
    th = "".join(f'<th class="{"l" if i < left else ""}">{esc(h)}</th>' for i, h in enumerate(head))
    body = "".join(
        "<tr>" + "".join(f'<td class="{"l" if i < left else ""}">{c}</td>' for i, c in enumerate(r)) + "</tr>"
        for r in rows
    )
    return f"<table><tr>{th}</tr>{body}</table>"


def img(root: Path, rel: str, alt: str) -> str:
    """A PNG file embedded as a data URI, or a note that it is missing.

    Parameters
    ----------
    root : Path
        The folder ``rel`` is relative to.
    rel : str
        The PNG file's path under ``root``.
    alt : str
        The image's alternative text.

    Returns
    -------
    str
        An ``<img>`` element, or a ``<p class="failed">`` paragraph when the file does not exist.
    """
    path = root / rel
    if not path.is_file():
        return f'<p class="failed">figure {esc(rel)} is missing</p>'
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return f'<img alt="{esc(alt)}" src="data:image/png;base64,{data}">'


def figures(results: dict, root: Path, stage: str) -> str:
    """Every figure of one stage, embedded in order.

    Parameters
    ----------
    results : dict
        The content of ``results.json``; its ``"figures"`` entry lists the PNG files of each stage.
    root : Path
        The folder the figure paths are relative to.
    stage : str
        The stage (recipe) name.

    Returns
    -------
    str
        The ``<img>`` elements (see :func:`img`), empty when the stage has no figures.
    """
    return "".join(img(root, f, f"{stage}: {Path(f).stem}") for f in results["figures"].get(stage, []))


def status(stage: dict) -> str:
    """A stage's status, coloured by its CSS class, followed by its message if any.

    Parameters
    ----------
    stage : dict
        A stage record with a ``"status"`` (``ok``, ``failed``, ``skipped``) and an optional ``"message"``.

    Returns
    -------
    str
        The HTML fragment.
    """
    s = stage["status"]
    return f'<span class="{s}">{s}</span>' + (f" — {esc(stage['message'])}" if stage.get("message") else "")


def pm(value, u, digits=5) -> str:
    """A value with its uncertainty, as ``value ± u``.

    Parameters
    ----------
    value, u : float or None
        The value and its standard uncertainty, in the same unit (``u`` is shown with 2 significant digits).
    digits : int, optional
        Significant digits of the value.

    Returns
    -------
    str
        The formatted text.
    """
    return f"{num(value, digits)} ± {num(u, 2)}"
