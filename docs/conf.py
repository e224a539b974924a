"""Sphinx configuration of revolt's documentation (``make docs`` builds it into docs/_build).

The site's source is the repository (``sphinx-build -c docs . docs/_build/html``), of
which it reads the pages under docs/, the studies under studies/ and CHANGELOG.md: a page
links a study's files as they lie in the repository, and the link works on the site and
in the repository alike. The pages are Markdown (MyST). The reference is generated while
the site is built: the commands and options from the Click group (sphinx-click), the
config keys from the settings classes (``_ext/config_reference.py``) and the Python API
from the docstrings (autodoc).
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
root_doc = "docs/index"
include_patterns = ["docs/**", "studies/**", "CHANGELOG.md"]
exclude_patterns = ["docs/_build", ".*", "**/.*"]
# The site opens at its home page (the root document lives under docs/).
templates_path = ["_templates"]
html_additional_pages = {"index": "home.html"}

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
    study = docname.startswith(STUDY_FOLDERS)
    if study and not source[0].lstrip().startswith("#"):
        title = " / ".join(docname.split("/")[1:])
        source[0] = f"# {title}\n\n{source[0]}"


#: Where studies keep their files: each Markdown file there is a page of the site.
STUDY_FOLDERS = ("docs/results/", "studies/")


def _study_pages(app: object, docname: str, source: list[str]) -> None:
    """The study outputs page lists the pages of whichever study folders exist."""
    if docname == "docs/study-outputs":
        srcdir = HERE.parent
        found = [f"/{f}**" for f in STUDY_FOLDERS if (srcdir / f).is_dir()]
        source[0] += "\n```{toctree}\n:glob:\n:maxdepth: 1\n\n" + "\n".join(found) + "\n```\n"


def setup(app: object) -> None:
    app.connect("autodoc-process-docstring", _absolute_values)  # type: ignore[attr-defined]
    app.connect("source-read", _titled)  # type: ignore[attr-defined]
    app.connect("source-read", _study_pages)  # type: ignore[attr-defined]
