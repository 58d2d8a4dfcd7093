"""The documentation: the site builds warning-free, every relative link resolves, every runnable block runs.

The marker of a runnable block and the rules are on docs/contributing.md.
"""

import ast
import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
BIN = Path(sys.executable).parent
PAGES = sorted([ROOT / "README.md", *DOCS.rglob("*.md")])
PAGES = [p for p in PAGES if "_build" not in p.parts]

pytestmark = pytest.mark.skipif(
    sys.version_info < (3, 11), reason="the docs extra (Sphinx 9, MyST-Parser 5) needs Python 3.11"
)

_MARKER = re.compile(r"^<!--\s*run(?::\s*write\s+(?P<path>\S+))?\s*-->\s*$")
_SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*:")
#: How long one runnable block may take (s): a comparison of two policies on a busy machine.
BLOCK_TIMEOUT_S = 300


def _tokens(page: Path):
    from markdown_it import MarkdownIt

    return MarkdownIt("commonmark").enable("table").parse(page.read_text())


def _inline(tokens):
    for token in tokens:
        yield token
        yield from _inline(token.children or [])


def _anchors(page: Path) -> set[str]:
    """The heading anchors of a Markdown page, as MyST (and GitHub) make them."""
    from myst_parser.slugs import github_slugify, unique_slug

    tokens = _tokens(page)
    slugs: list[str] = []
    for i, token in enumerate(tokens):
        if token.type == "heading_open":
            title = "".join(
                child.content
                for child in tokens[i + 1].children or []
                if child.type in ("text", "code_inline")
            )
            slugs.append(unique_slug(github_slugify(title), slugs))
    return set(slugs)


def _links(page: Path) -> list[str]:
    """Every link and image target of a page (not those inside code)."""
    found = []
    for token in _inline(_tokens(page)):
        if token.type == "link_open":
            found.append(token.attrs["href"])
        elif token.type == "image":
            found.append(token.attrs["src"])
    return found


def _blocks(page: Path) -> list[tuple[str | None, str, str, int]]:
    """The page's marked blocks, in order: (path to write or None, language, code, line)."""
    tokens = _tokens(page)
    blocks = []
    for i, token in enumerate(tokens):
        marker = _MARKER.match(token.content.strip()) if token.type == "html_block" else None
        if marker is None:
            continue
        fence = tokens[i + 1] if i + 1 < len(tokens) else None
        line = token.map[0] + 1
        assert fence is not None and fence.type == "fence", (
            f"{page.relative_to(ROOT)}:{line}: a run marker must precede a fenced code block"
        )
        language = fence.info.split()[0] if fence.info.strip() else ""
        blocks.append((marker.group("path"), language, fence.content, fence.map[0] + 1))
    return blocks


def test_the_site_builds_without_warnings(tmp_path):
    sphinx = BIN / "sphinx-build"
    command = [str(sphinx)] if sphinx.exists() else [sys.executable, "-m", "sphinx"]
    out = tmp_path / "html"
    result = subprocess.run(
        [*command, "-W", "--keep-going", "-q", "-b", "html", "-d", str(tmp_path / "doctrees"),
         str(DOCS), str(out)],
        cwd=ROOT, capture_output=True, text=True, timeout=900,
    )  # fmt: skip
    assert result.returncode == 0, result.stdout + result.stderr
    for page in ("index", "env", "model", "controllers", "agents", "benchmark", "leaderboard",
                 "report", "architecture", "reference"):  # fmt: skip
        assert (out / f"{page}.html").is_file(), page
    # The API reference is generated from the docstrings: the env's manual and a lab module.
    env_api = (out / "_autosummary" / "ballbeam_gym.env.html").read_text()
    assert "BallBeamEnv" in env_api and "Observation Space" in env_api
    assert "resolve_policy" in (out / "_autosummary" / "ballbeam_gym.lab.resolve.html").read_text()


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves(page):
    bad = []
    for target in _links(page):
        if _SCHEME.match(target) or target.startswith("//"):
            continue
        path, _, anchor = target.partition("#")
        file = (page.parent / path).resolve() if path else page
        if not file.exists():
            bad.append(f"{target}: no file {file}")
        elif anchor and file.suffix == ".md" and anchor not in _anchors(file):
            bad.append(f"{target}: no heading #{anchor} in {file.relative_to(ROOT)}")
    assert not bad, bad


def _optional_pages() -> tuple[str, ...]:
    """docs/conf.py's ``OPTIONAL_PAGES``: listed in the index, dropped from it until they exist."""
    tree = ast.parse((DOCS / "conf.py").read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and [t.id for t in node.targets] == ["OPTIONAL_PAGES"]:
            return ast.literal_eval(node.value)
    raise AssertionError("docs/conf.py defines no OPTIONAL_PAGES")


def test_every_page_is_in_the_table_of_contents_and_every_entry_exists():
    text = (DOCS / "index.md").read_text()
    toctree = re.search(r"```\{toctree\}\n(.*?)```", text, re.S)
    assert toctree is not None
    entries = [e.strip() for e in toctree.group(1).splitlines()]
    entries = [e for e in entries if e and not e.startswith(":")]
    missing = [e for e in entries if not (DOCS / f"{e}.md").is_file()]
    assert set(missing) <= set(_optional_pages()) and len(entries) >= 10, (missing, entries)
    pages = {p.stem for p in DOCS.glob("*.md")} - {"index"}
    assert pages <= set(entries), f"pages missing from the index's toctree: {pages - set(entries)}"


def test_runnable_blocks_are_found():
    """The marker is parsed (a regression here would silently run nothing)."""
    counts = {p.relative_to(ROOT).as_posix(): len(_blocks(p)) for p in PAGES}
    assert counts["README.md"] >= 3
    assert sum(counts.values()) >= 15, counts
    assert any(path for p in PAGES for path, *_ in _blocks(p)), "no `run: write` block"


RUNNABLE = [p for p in PAGES if _blocks(p)] if sys.version_info >= (3, 11) else []


@pytest.mark.parametrize("page", RUNNABLE, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_runnable_block_runs(page, tmp_path):
    """The page's marked blocks in order, each in its own process, in one folder per page.

    Numba's compiler is off in the blocks (``NUMBA_DISABLE_JIT``): the kernels then run as Python,
    with the same results, instead of being compiled again in every process.
    """
    env = {
        **os.environ,
        "PATH": f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}",
        "NUMBA_DISABLE_JIT": "1",
        "MPLBACKEND": "Agg",
        "SDL_VIDEODRIVER": "dummy",
        "SDL_AUDIODRIVER": "dummy",
    }
    env.pop("PYTHONPATH", None)
    for i, (write, language, code, line) in enumerate(_blocks(page)):
        where = f"{page.relative_to(ROOT)}:{line}"
        if write is not None:
            target = tmp_path / write
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_text(code)
            continue
        if language == "python":
            script = tmp_path / f"block{i}.py"
            command = [sys.executable, str(script)]
        elif language in ("bash", "sh", "shell"):
            script = tmp_path / f"block{i}.sh"
            command = ["bash", "-euo", "pipefail", str(script)]
        else:
            pytest.fail(f"{where}: a runnable block must be python or bash, got {language!r}")
        script.write_text(code)
        result = subprocess.run(
            command, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=BLOCK_TIMEOUT_S
        )
        assert result.returncode == 0, f"{where}:\n{code}\n{result.stdout}\n{result.stderr}"


def _architecture_test():
    spec = importlib.util.spec_from_file_location("_arch", ROOT / "tests" / "test_architecture.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_architecture_page_says_what_its_test_enforces():
    arch = _architecture_test()
    rows = {}
    for line in (DOCS / "architecture.md").read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 3 and cells[0].startswith("**"):
            rows[cells[0].strip("*")] = cells
    assert set(rows) == set(arch.ALLOWED), rows
    for layer, (_, _, may) in rows.items():
        assert {m.strip() for m in may.split(",")} == arch.ALLOWED[layer], layer
    named = {layer: set(re.findall(r"`([\w.]+)`", rows[layer][1])) for layer in ("physics", "rig")}
    assert named == {"physics": arch.PHYSICS, "rig": arch.RIG}


def _docstrings_extension():
    spec = importlib.util.spec_from_file_location("_docstrings", DOCS / "_ext" / "docstrings.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_docstring_dialect_becomes_rest():
    convert = _docstrings_extension().convert
    lines = [
        "Summary with |x4| and ``|kept|``.",
        "",
        "    ballbeam-compare --policy lqr   # a command",
        "",
        "## Arguments",
        "",
        "| Name | Meaning |",
        "|------|---------|",
        "| ``a|b`` | the \\|x\\| of it |",
        "",
        "```toml",
        'mine = "pkg:Cls"  # |not| escaped',
        "```",
    ]
    out = convert(lines)
    assert out[0] == "Summary with \\|x4\\| and ``|kept|``."
    assert "::" in out and "    ballbeam-compare --policy lqr   # a command" in out
    assert ".. rubric:: Arguments" in out
    assert (
        ".. list-table::" in out and "   * - ``a|b``" in out and "     - the \\|x\\| of it" in out
    )
    assert ".. code-block:: toml" in out and '   mine = "pkg:Cls"  # |not| escaped' in out
