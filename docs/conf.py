"""Sphinx configuration of revolt's documentation (``make docs`` builds it into docs/_build).

The pages are Markdown (MyST). The reference is generated while the site is built: the
commands and options from the Click group (sphinx-click), the config keys from the
settings classes (``_ext/config_reference.py``) and the Python API from the docstrings
(autodoc).
"""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))

from revolt import __version__  # noqa: E402

project = "revolt"
author = "revolt's authors"
release = __version__
version = __version__

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.viewcode",
    "sphinx_click",
    "config_reference",
]

source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
# Study outputs (tables a study writes, linked from the results) are files, not pages.
exclude_patterns = ["_build"]

# A link to a folder of a study's files (``results/``) has no page to point at: it stays text.
nitpick_ignore_regex = [("myst", r".+/")]

myst_enable_extensions = ["colon_fence", "deflist"]
myst_heading_anchors = 3

autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_default_options = {"members": True, "show-inheritance": False}

html_theme = "furo"
html_title = f"revolt {__version__}"
html_show_sourcelink = False


def _absolute_values(app: object, what: str, name: str, obj: object, options: object,
                     lines: list[str]) -> None:  # fmt: skip
    """revolt's docstrings write ``|x|`` for an absolute value, never a substitution."""
    for i, line in enumerate(lines):
        parts = line.split("``")
        lines[i] = "``".join(p if k % 2 else p.replace("|", r"\|") for k, p in enumerate(parts))


def _titled(app: object, docname: str, source: list[str]) -> None:
    """A study's output tables have no title of their own: their path is their title."""
    study = docname.startswith(("results/", "studies/"))
    if study and not source[0].lstrip().startswith("#"):
        title = " / ".join(docname.split("/")[1:])
        source[0] = f"# {title}\n\n{source[0]}"


def setup(app: object) -> None:
    app.connect("autodoc-process-docstring", _absolute_values)  # type: ignore[attr-defined]
    app.connect("source-read", _titled)  # type: ignore[attr-defined]
