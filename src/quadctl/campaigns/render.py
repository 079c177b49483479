"""The HTML pieces every campaign page shares: stylesheet, templates, table cells, images.

The campaign report (:mod:`quadctl.campaigns.report`) and its robustness section
(:mod:`quadctl.campaigns.montecarlo_report`, also a page of its own for ``quadctl
montecarlo``) are rendered from ``templates/`` by :func:`environment` (autoescaped, every
value is text) with tables built by :func:`table` and figures embedded by :func:`image`.
"""

from __future__ import annotations

import base64
import math
from pathlib import Path
from typing import Any

import jinja2

from quadctl.core.status import FAILED

CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:2em auto;
  max-width:1150px;color:#222;line-height:1.4}
h1{font-size:1.6em} h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:2em}
table{border-collapse:collapse;margin:.6em 0;font-size:.85em;display:block;max-width:100%;
  overflow-x:auto}
th,td{border:1px solid #ccc;padding:.25em .5em;text-align:right}
th{background:#f3f3f3} td:first-child,th:first-child{text-align:left}
table.text td,table.text th{text-align:left;overflow-wrap:break-word}
table.criteria td:first-child{white-space:nowrap}
img{max-width:100%;border:1px solid #eee;margin:.4em 0}
.ok{color:#1a7f37} .bad{color:#b42318} .note{color:#555;font-size:.9em}
.agrees{color:#1a7f37;font-weight:600} .differs{color:#b42318;font-weight:600}
.summary{font-size:1.05em} ul.failed{font-size:.85em}
table.verdict{display:table;width:100%;font-size:.8em}
table.verdict td:nth-child(3){font-weight:600}
"""
"""Stylesheet of the campaign pages."""

_BAD = FAILED | {"no", "differs"}


def fmt(v: Any) -> str:
    """Return a table cell's text: ``—`` for None, yes/no, 4 significant digits, n/a for NaN."""
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return "n/a" if math.isnan(v) else f"{v:.4g}"
    return str(v)


def cell_class(value: Any, text: str) -> str:
    """CSS class of a table cell.

    ``ok`` / ``bad`` for statuses and yes/no, ``agrees`` / ``differs`` for verdicts, ``bad`` for a
    verdict that a failed run cannot agree.
    """
    if text == "agrees":
        return "agrees"
    if text == "differs":
        return "differs"
    if text == "ok" or value is True:
        return "ok"
    if text in _BAD or value is False or text.startswith(("error", "run failed", "not comparable")):
        return "bad"
    return ""


def table(header: list[str], rows: list[list[Any]], cls: str = "") -> dict[str, Any]:
    """Return a table for the templates' ``table`` macro: header, rows of {text, cls}, class."""
    return {
        "header": header,
        "cls": cls,
        "rows": [[{"text": fmt(c), "cls": cell_class(c, fmt(c))} for c in r] for r in rows],
    }


def image(p: Path) -> dict[str, str]:
    """Return a PNG file as an embedded image for the templates (base64 data, alt, title)."""
    return {"data": base64.b64encode(p.read_bytes()).decode(), "alt": p.stem, "title": p.name}


def environment() -> jinja2.Environment:
    """Return the template environment of ``templates/`` (autoescaped, strict)."""
    return jinja2.Environment(
        loader=jinja2.PackageLoader("quadctl.campaigns", "templates"),
        autoescape=True,
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
    )


def render(template: str, **context: Any) -> str:
    """Return ``templates/<template>`` rendered with :data:`CSS` and ``context``."""
    return environment().get_template(template).render(css=CSS, **context)
