"""HTML building blocks of the report page: escaping, numbers, tables, embedded figures, statuses."""

from __future__ import annotations

import base64
import html
from pathlib import Path

__all__ = ["esc", "num", "table", "img", "figures", "status", "pm"]


def esc(x) -> str:
    return html.escape(str(x))


def num(x, digits: int = 4) -> str:
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, (int, float)):
        return f"{x:.{digits}g}"
    return esc(x)


def table(head: list[str], rows: list[list], left: int = 1) -> str:
    th = "".join(f'<th class="{"l" if i < left else ""}">{esc(h)}</th>' for i, h in enumerate(head))
    body = "".join(
        "<tr>" + "".join(f'<td class="{"l" if i < left else ""}">{c}</td>' for i, c in enumerate(r)) + "</tr>"
        for r in rows
    )
    return f"<table><tr>{th}</tr>{body}</table>"


def img(root: Path, rel: str, alt: str) -> str:
    path = root / rel
    if not path.is_file():
        return f'<p class="failed">figure {esc(rel)} is missing</p>'
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return f'<img alt="{esc(alt)}" src="data:image/png;base64,{data}">'


def figures(results: dict, root: Path, stage: str) -> str:
    return "".join(img(root, f, f"{stage}: {Path(f).stem}") for f in results["figures"].get(stage, []))


def status(stage: dict) -> str:
    s = stage["status"]
    return f'<span class="{s}">{s}</span>' + (f" — {esc(stage['message'])}" if stage.get("message") else "")


def pm(value, u, digits=5) -> str:
    return f"{num(value, digits)} ± {num(u, 2)}"
