"""The project's docstring dialect, rendered by autodoc: Markdown tables, fences, headings, ``|x|``.

The docstrings are Google style with reST inline markup, and they borrow four things from
Markdown, as Gymnasium's env docstrings do: pipe tables (``| Num | Observation | ... |``), fenced
code blocks (```` ```toml ````), section headings (``## Description``) and absolute values
written ``|x4|``. In reST a line starting with ``|`` is a line block and ``|x4|`` a substitution
reference, so this extension rewrites the docstring's lines before Napoleon reads them: a pipe
table becomes a ``list-table``, a fence a ``code-block``, a heading a ``rubric``, an indented
block after a paragraph (the commands at the top of a command's module) a literal block, and
every other ``|`` outside literals is escaped. Napoleon then reads the Google-style sections
(``Args:``, ``Returns:``, ...) of every docstring but the one-line ones of data and attributes,
which are prose.
"""

from __future__ import annotations

import re
from typing import Any

from sphinx.ext.napoleon import Config
from sphinx.ext.napoleon.docstring import GoogleDocstring

_RULE = re.compile(r"^\s*\|?\s*:?-{3,}:?\s*(\|\s*:?-{3,}:?\s*)*\|?\s*$")
_FENCE = re.compile(r"^(\s*)```\s*([\w+-]*)\s*$")
_LITERAL = re.compile(r"(``.+?``|`[^`]+`_?|:[\w:]+:`[^`]+`)")
_CELL_END = re.compile(r"``.+?``|`[^`]+`|\\\||\|")
_HEADING = re.compile(r"^(\s*)#{2,6}\s+(\S.*?)\s*$")
_BULLET = re.compile(r"^\s*([-*+]|\d+[.)]|#\.)\s")


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip())


def escape_bars(text: str) -> str:
    """``text`` with every ``|`` outside inline literals and roles escaped for reST."""
    parts = _LITERAL.split(text)
    return "".join(p if i % 2 else re.sub(r"(?<!\\)\|", r"\\|", p) for i, p in enumerate(parts))


def _cells(line: str) -> list[str]:
    """A table row's cells; a ``|`` inside backticks or escaped does not end a cell."""
    body = line.strip()
    body = body[1:] if body.startswith("|") else body
    body = body[:-1] if body.endswith("|") and not body.endswith("\\|") else body
    cells, start = [], 0
    for match in _CELL_END.finditer(body):
        if match.group() == "|":
            cells.append(body[start : match.start()])
            start = match.end()
    cells.append(body[start:])
    return [escape_bars(c.strip()) for c in cells]


def _table(rows: list[str], indent: str) -> list[str]:
    out = [f"{indent}.. list-table::", f"{indent}   :header-rows: 1", ""]
    for row in [rows[0], *rows[2:]]:
        for i, cell in enumerate(_cells(row)):
            lead = "* -" if i == 0 else "  -"
            out.append(f"{indent}   {lead} {cell}".rstrip())
    return [*out, ""]


def _is_table(lines: list[str], i: int) -> bool:
    return (
        lines[i].lstrip().startswith("|")
        and i + 1 < len(lines)
        and "|" in lines[i + 1]
        and bool(_RULE.match(lines[i + 1]))
    )


def convert(lines: list[str]) -> list[str]:
    """The docstring's lines with its Markdown parts rewritten in reST (see the module docstring).

    Args:
        lines: the docstring's lines, as autodoc gives them (dedented).

    Returns:
        The new lines.
    """
    out: list[str] = []
    i = 0
    literal_from: int | None = None  # the indent above which lines belong to a literal block
    paragraph: str | None = None  # the first line of the paragraph the previous block ended
    while i < len(lines):
        line = lines[i]
        if literal_from is not None:
            if not line.strip() or _indent(line) > literal_from:
                out.append(line)
                i += 1
                continue
            literal_from = None
        fence = _FENCE.match(line)
        if fence:
            pad, language = fence.groups()
            end = next((j for j in range(i + 1, len(lines)) if lines[j].strip() == "```"), None)
            if end is not None:
                out += [f"{pad}.. code-block:: {language or 'text'}", ""]
                out += [
                    f"{pad}   {body[len(pad) :]}" if body.strip() else ""
                    for body in lines[i + 1 : end]
                ]
                out.append("")
                i, paragraph = end + 1, None
                continue
        heading = _HEADING.match(line)
        if heading:
            pad, title = heading.groups()
            out += ["", f"{pad}.. rubric:: {escape_bars(title)}", ""]
            i, paragraph = i + 1, None
            continue
        if _is_table(lines, i):
            end = i + 2
            while end < len(lines) and lines[end].lstrip().startswith("|"):
                end += 1
            out += _table(lines[i:end], " " * _indent(line))
            i, paragraph = end, None
            continue
        if not line.strip():
            out.append(line)
            i += 1
            continue
        previous = out[-1] if out else ""
        if (
            paragraph is not None
            and not previous.strip()
            and _indent(line) >= _indent(paragraph) + 4
            and not _BULLET.match(paragraph)
            and not _BULLET.match(line)
            and not paragraph.rstrip().endswith(":")
        ):
            # An indented block after a paragraph: in these docstrings, example commands.
            out[-1:] = ["", f"{' ' * _indent(paragraph)}::", ""]
            literal_from = _indent(paragraph)
            out.append(line)
            i += 1
            continue
        if previous.strip() == "" or paragraph is None:
            paragraph = line
        stripped = line.rstrip()
        if stripped.endswith("::") or re.match(r"^\s*\.\. (code-block|code|sourcecode)::", line):
            literal_from = _indent(line)
            out.append(line)
        elif line.lstrip().startswith((">>>", "...")):
            out.append(line)
        else:
            out.append(escape_bars(line))
        i += 1
    return out


#: Napoleon's settings: Google style only, with the defaults otherwise.
NAPOLEON = Config(napoleon_google_docstring=True, napoleon_numpy_docstring=False)
#: Objects whose docstring is one line of prose: Napoleon would read ``text: more text`` in them
#: as ``type: description`` (their types come from the annotations).
_PROSE = ("data", "attribute", "property")


def _process(app: Any, what: str, name: str, obj: Any, options: Any, lines: list[str]) -> None:
    lines[:] = convert(lines)
    if what not in _PROSE:
        lines[:] = GoogleDocstring(lines, NAPOLEON, app, what, name, obj, options).lines()


def setup(app: Any) -> dict[str, Any]:
    """Rewrite the docstrings, then read their Google-style sections with Napoleon."""
    app.setup_extension("sphinx.ext.autodoc")
    app.connect("autodoc-process-docstring", _process)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
