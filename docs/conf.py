"""Sphinx configuration of the documentation site (Sphinx, MyST-Parser, Furo).

Build it from the repository's root with ``sphinx-build -W -b html docs docs/_build/html``.
"""

from __future__ import annotations

import os
import re
import shutil
import sys
from pathlib import Path
from typing import Any

# The API reference imports every module, private ones too; one of them (the process pool's
# preloader, ballbeam_gym.lab._preload) compiles the Numba kernels at import, which the pages do
# not need. Numba reads this when it is first imported.
os.environ.setdefault("NUMBA_DISABLE_JIT", "1")

import ballbeam_gym

DOCS = Path(__file__).resolve().parent
sys.path.insert(0, str(DOCS / "_ext"))

project = "ballbeam-tsfadsc"
author = "ballbeam-tsfadsc developers"
copyright = "ballbeam-tsfadsc developers"
release = ballbeam_gym.__version__
version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "docstrings",
]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
exclude_patterns = ["_build", "report/*", "figures/*"]
#: Pages the index lists that other branches add (the model's API, performance, limits): until a
#: page exists, its line is taken out of the index's table of contents.
OPTIONAL_PAGES = ("model-api", "performance", "limits")
templates_path = ["_templates"]

html_theme = "furo"
html_title = "ballbeam-tsfadsc"

# Anchors for the headings of levels 1-4, as GitHub makes them: `page.md#a-heading` works on both.
myst_heading_anchors = 4

autosummary_generate = True
# Genuinely optional libraries that modules import at their top (Stable-Baselines3, for
# ballbeam_gym.sb3 and ballbeam_gym.agents.envs, and the benchmark command's progress bar):
# mocked, so that the site builds with the `docs` extra alone (which brings PyYAML, for
# ballbeam_gym.agents.train). Everything else optional is imported inside the functions that
# need it.
autodoc_mock_imports = ["stable_baselines3", "tqdm"]
autodoc_member_order = "bysource"
autodoc_typehints = "description"
default_role = "literal"
smartquotes = False


def _fresh_api_pages(app: Any) -> None:
    """Remove the API reference's generated pages before autosummary makes them anew.

    A stale page (of a module since removed) would otherwise stay and warn.
    """
    shutil.rmtree(DOCS / "_autosummary", ignore_errors=True)


def _optional_pages(app: Any, docname: str, source: list[str]) -> None:
    """The index without the lines of :data:`OPTIONAL_PAGES` that do not exist (yet)."""
    if docname == "index":
        for page in OPTIONAL_PAGES:
            if not (DOCS / f"{page}.md").is_file():
                source[0] = re.sub(rf"(?m)^{re.escape(page)}\n", "", source[0])


def setup(app: Any) -> None:
    """Hook the two functions above into the build."""
    app.connect("builder-inited", _fresh_api_pages, priority=100)
    app.connect("source-read", _optional_pages)
