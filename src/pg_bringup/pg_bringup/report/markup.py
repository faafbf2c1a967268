"""HTML fragments of the report: escaping, number formatting, tables, sections, embedded figures."""

from __future__ import annotations

import base64
import html
import math
from collections.abc import Callable, Iterable, Sequence
from typing import Any

from pg_bringup.report.load import MissingPartError, RecordView

escape = html.escape


def fmt(x: Any, digits: int = 4) -> str:
    """A number for a table: ``digits`` significant digits, scientific only when very large or small."""
    if x is None:
        return "—"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, int):
        return str(x)
    if isinstance(x, float):
        if not math.isfinite(x):
            return str(x)
        if x != 0 and (abs(x) >= 1e5 or abs(x) < 1e-3):
            return f"{x:.{digits - 1}e}"
        return f"{x:.{digits}g}"
    if isinstance(x, (list, tuple)):
        return "[" + ", ".join(fmt(v, digits) for v in x) + "]"
    return str(x)


def vec(v: Sequence[float], scale: float = 1.0, decimals: int = 2) -> str:
    """``(x, y, z)`` with fixed decimals; ``+ 0.0`` turns a rounded −0 into 0."""
    return "(" + ", ".join(f"{round(float(x) * scale, decimals) + 0.0:.{decimals}f}" for x in v) + ")"


def table(headers: Sequence[str], rows: Iterable[Sequence[str]], numeric: Sequence[int] = ()) -> str:
    """An HTML table; cells are HTML already (escape text before); columns in ``numeric`` align right.
    A cell may be a (html, css class) pair."""
    head = "".join(
        f'<th class="n">{escape(h)}</th>' if i in numeric else f"<th>{escape(h)}</th>" for i, h in enumerate(headers)
    )
    body = []
    for row in rows:
        cells = []
        for i, cell in enumerate(row):
            text, cls = cell if isinstance(cell, tuple) else (cell, "n" if i in numeric else "")
            cells.append(f'<td class="{cls}">{text}</td>' if cls else f"<td>{text}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    return f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"


def missing(text: str) -> str:
    """The notice that stands in for a part the record lacks."""
    return f'<div class="missing">Not available: {escape(text)}</div>'


def section(title: str, body: str, ident: str) -> str:
    """A titled section of the page; ``ident`` is its fragment id."""
    return f'<section id="{ident}"><h2>{escape(title)}</h2>{body}</section>'


def figure(view: RecordView, render: Callable[[RecordView], bytes], alt: str, caption: str) -> str:
    """An embedded PNG from ``render``, or the reason it cannot be drawn."""
    try:
        png = render(view)
    except MissingPartError as exc:
        return missing(str(exc))
    except Exception as exc:  # a damaged part must not cost the rest of the report; the page names it
        return missing(f"{alt} could not be drawn ({type(exc).__name__}: {exc})")
    data = base64.b64encode(png).decode("ascii")
    image = f'<img alt="{escape(alt)}" src="data:image/png;base64,{data}">'
    return f"<figure>{image}<figcaption>{escape(caption)}</figcaption></figure>"


def size_text(n: float) -> str:
    """A byte count for people: B, KiB, MiB or GiB."""
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return str(n)
