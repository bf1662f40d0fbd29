"""``report.html``: the report's Markdown as one self-contained page (inline CSS, figures as
base64 ``data:`` URIs; no script, no network), readable from the file system.

It converts the subset of Markdown the report writes: ``#`` headings, paragraphs, ``- `` lists,
``> `` notes, pipe tables, images ``![alt](path)`` on their own line, and inline `code`,
**bold** and *italics*. A table sits in a ``div.table-scroll`` that scrolls sideways where the
table is wider than the window; its numeric cells (``td.num``: ``37.5 [18.5, 61.4]``,
``0.500 (exact)``, ``3 / 8``, ``n/a``) and short ones (``td.short``: a policy's or condition's name)
do not wrap, and longer text (``td.long``) keeps a readable width, so a narrow window keeps every
value on one line.
"""

from __future__ import annotations

import base64
import html
import re

CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; margin: 2em auto; max-width: 80em;
       padding: 0 1em; color: #1b1b1b; line-height: 1.4; }
h1, h2, h3 { border-bottom: 1px solid #ddd; padding-bottom: .2em; }
.table-scroll { overflow-x: auto; max-width: 100%; margin: 1em 0; }
table { border-collapse: collapse; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: .25em .6em; text-align: left; vertical-align: top; }
td.num { white-space: nowrap; font-variant-numeric: tabular-nums; }
td.short { white-space: nowrap; } td.long { min-width: 16em; }
th { background: #f3f3f3; }
tr:nth-child(even) td { background: #fafafa; }
code { background: #f3f3f3; padding: 0 .2em; }
blockquote { border-left: 4px solid #e0a800; margin: 1em 0; padding: .3em 1em; background: #fff8e1; }
figure { margin: 1em 0; } img { max-width: 100%; }
"""


def _inline(text: str) -> str:
    out = html.escape(text, quote=False)
    out = re.sub(r"`([^`]+)`", r"<code>\1</code>", out)
    out = re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", out)
    return re.sub(r"(?<![\w*])\*([^*\s][^*]*)\*(?![\w*])", r"<em>\1</em>", out)


# A value the report's tables write: a number (with %, sign, an interval in brackets or a note in
# parentheses), a count "k / n", or "-" / "n/a" for none.
_NUMERIC = re.compile(
    r"(?:[-+]?(?:\d[\d.,]*(?:e[-+]?\d+)?|n/a|-)(?: ?%)?(?: \[[^\]]*\])?(?: \([^)]*\))?"
    r"|\d+ / \d+)"
)


SHORT = 24  # a cell of text up to this long (a policy or condition name) stays on one line


def _td(cell: str) -> str:
    cls = "num" if _NUMERIC.fullmatch(cell) else "short" if len(cell) <= SHORT else "long"
    return f'<td class="{cls}">{_inline(cell)}</td>'


def _cells(line: str) -> list[str]:
    body = line.strip()[1:-1]
    return [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", body)]


def _image(line: str, images: dict[str, bytes]) -> str:
    alt, src = re.fullmatch(r"!\[([^\]]*)\]\(([^)]+)\)", line.strip()).groups()
    if src not in images:
        raise KeyError(f"the report's HTML has no image {src!r}")
    data = base64.b64encode(images[src]).decode("ascii")
    return (
        f'<figure><img alt="{html.escape(alt)}" src="data:image/png;base64,{data}">'
        f"<figcaption>{_inline(alt)}</figcaption></figure>"
    )


def markdown_to_html(md: str, images: dict[str, bytes], title: str) -> str:
    """The page for ``md``; ``images`` maps every image path the Markdown names to its PNG bytes."""
    return html_page(title, markdown_blocks(md, images))


def markdown_blocks(md: str, images: dict[str, bytes]) -> list[str]:
    """The HTML blocks (headings, paragraphs, lists, notes, tables, figures) of Markdown ``md``: a
    block never spans a blank line or a heading, so a report's sections convert one by one."""
    lines = md.split("\n")
    out: list[str] = []
    i = 0
    while i < len(lines):
        line = lines[i]
        if not line.strip():
            i += 1
        elif m := re.match(r"(#{1,4}) (.*)", line):
            n = len(m.group(1))
            out.append(f"<h{n}>{_inline(m.group(2))}</h{n}>")
            i += 1
        elif re.fullmatch(r"\s*!\[[^\]]*\]\([^)]+\)\s*", line):
            out.append(_image(line, images))
            i += 1
        elif line.startswith("|"):
            block = []
            while i < len(lines) and lines[i].startswith("|"):
                block.append(lines[i])
                i += 1
            head, rows = _cells(block[0]), [_cells(r) for r in block[2:]]
            out.append(
                '<div class="table-scroll"><table><thead><tr>'
                + "".join(f"<th>{_inline(c)}</th>" for c in head)
                + "</tr></thead><tbody>"
                + "".join("<tr>" + "".join(_td(c) for c in r) + "</tr>" for r in rows)
                + "</tbody></table></div>"
            )
        elif line.startswith("- "):
            items = []
            while i < len(lines) and lines[i].startswith("- "):
                items.append(lines[i][2:])
                i += 1
            out.append("<ul>" + "".join(f"<li>{_inline(t)}</li>" for t in items) + "</ul>")
        elif line.startswith(">"):
            quote = []
            while i < len(lines) and lines[i].startswith(">"):
                quote.append(lines[i].lstrip(">").strip())
                i += 1
            out.append("<blockquote>" + "<br>".join(_inline(q) for q in quote if q) + "</blockquote>")
        else:
            para = [line]
            i += 1
            while i < len(lines) and lines[i].strip() and not re.match(r"(#{1,4} |\||- |>|!\[)", lines[i]):
                para.append(lines[i])
                i += 1
            out.append(f"<p>{_inline(' '.join(para))}</p>")
    return out


def html_page(title: str, blocks: list[str]) -> str:
    """One self-contained page of HTML ``blocks``."""
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>{html.escape(title)}</title><style>{CSS}</style></head><body>\n"
        + "\n".join(blocks)
        + "\n</body></html>\n"
    )
