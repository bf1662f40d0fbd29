"""Markdown building blocks shared by the page writers: escaping, code spans, tables, docstrings."""

from __future__ import annotations

import inspect
import re

_CODE_SPAN = re.compile(r"(`+)(.+?)\1", re.S)
_RST_LITERAL = re.compile(r"``(.+?)``", re.S)
_ROLE = re.compile(r":(?:class|func|meth|attr|mod|obj|data):`~?([^`]+)`")


def rst_to_md(text: str) -> str:
    """RST inline markup of the docstrings (``x``, :class:`x`) as Markdown code spans."""
    return _RST_LITERAL.sub(lambda m: f"`{m.group(1)}`", _ROLE.sub(lambda m: f"`{m.group(1)}`", text))


def _escape_plain(text: str) -> str:
    for a, b in (("&", "&amp;"), ("<", "&lt;"), (">", "&gt;"), ("|", "\\|"), ("*", "\\*")):
        text = text.replace(a, b)
    return text


def inline(text: str) -> str:
    """Prose for a table cell or a paragraph, on one line: code spans kept, everything else escaped. A
    code span holding a ``|`` becomes escaped plain text (Python-Markdown and GitHub disagree on pipes
    inside code spans in tables)."""
    text = " ".join(rst_to_md(text).split())
    out, pos = [], 0
    for m in _CODE_SPAN.finditer(text):
        out.append(_escape_plain(text[pos : m.start()]))
        out.append(_escape_plain(m.group(2)) if "|" in m.group(2) else m.group(0))
        pos = m.end()
    out.append(_escape_plain(text[pos:]))
    return "".join(out)


def code(text: str) -> str:
    """``text`` as one code span (escaped plain text if it holds a ``|``: see ``inline``)."""
    text = str(text)
    if "|" in text:
        return _escape_plain(text)
    fence = "``" if "`" in text else "`"
    pad = " " if text.startswith("`") or text.endswith("`") else ""
    return f"{fence}{pad}{text}{pad}{fence}"


def table(headers: list[str], rows: list[list[str]]) -> str:
    """A pipe table; cells are Markdown already (use ``inline`` / ``code``)."""
    lines = ["| " + " | ".join(headers) + " |", "|" + "|".join("---" for _ in headers) + "|"]
    lines += ["| " + " | ".join(cell if cell else " " for cell in row) + " |" for row in rows]
    return "\n".join(lines)


def own_doc(obj) -> str:
    """The docstring ``obj`` itself has (not one inherited from a base class), cleaned; '' if none."""
    doc = obj.__dict__.get("__doc__") if isinstance(obj, type) else getattr(obj, "__doc__", None)
    return inspect.cleandoc(doc) if isinstance(doc, str) else ""


def summary(obj) -> str:
    """The first paragraph of ``obj``'s own docstring, on one line ('' if it has none)."""
    doc = own_doc(obj)
    return " ".join(doc.split("\n\n", 1)[0].split()) if doc else ""


def qualname(obj) -> str:
    """``module.Qualname`` of a class or function."""
    return f"{obj.__module__}.{obj.__qualname__}"
