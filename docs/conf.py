"""Sphinx configuration of the pidsynth documentation.

Build (no network needed)::

    pip install -e '.[docs]'
    sphinx-build -W -b html docs docs/_build/html
"""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))  # spec_reference, cli_reference
sys.path.insert(0, str(HERE.parent))  # the checkout's pidsynth, also without an install

import pidsynth  # noqa: E402

project = "pidsynth"
author = "the pidsynth authors"
copyright = "the pidsynth authors"
release = pidsynth.__version__
version = ".".join(release.split(".")[:2])

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "numpydoc",
    "sphinx_click",
    "spec_reference",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "Thumbs.db", ".DS_Store"]
templates_path: list[str] = []

# ------------------------------------------------------------------------------ MyST
myst_enable_extensions = ["colon_fence", "deflist", "dollarmath"]
myst_heading_anchors = 3

# ------------------------------------------------------------------------------ autodoc / autosummary
autosummary_generate = False  # the API page documents each object itself; no stub files in the tree
autodoc_default_options = {"member-order": "bysource"}
autodoc_preserve_defaults = True  # defaults as written in the source, e.g. ControllerSpec()
autodoc_typehints = "none"  # numpydoc sections carry the types; pydantic signatures are unreadable
autodoc_class_signature = "mixed"

# ------------------------------------------------------------------------------ numpydoc
numpydoc_show_class_members = False  # pydantic models would list BaseModel's machinery
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
numpydoc_attributes_as_param_list = True
# Docstring checks run on every documented object; a failure is a warning (an error with -W).
# Every check below passes on the public API. Not enabled because the API does not pass them yet:
# ES01 (extended summary), EX01 (examples), SA01
# (see also), PR01 and PR04 (every parameter documented, with a type), RT01 and RT03 (returns
# section), GL02 (closing quotes), SS02, SS03, SS05, SS06 (summary wording).
numpydoc_validation_checks = {
    "GL08",  # the object has no docstring
    "GL01",
    "GL03",
    "GL05",
    "GL06",
    "GL07",
    "GL09",
    "GL10",  # layout: quotes, blank lines, tabs, known sections in order
    "SS01",
    "SS04",  # a summary exists and is not indented
    "PR02",
    "PR03",  # no unknown parameters, in the signature's order
    "PR05",
    "PR06",
    "PR07",
    "PR08",
    "PR09",
    "PR10",  # parameter types and descriptions well formed
    "RT02",
    "RT04",
    "RT05",  # returns section well formed
    "YD01",  # generators document what they yield
    "SA02",
    "SA03",
    "SA04",  # see-also entries well formed
}

# ------------------------------------------------------------------------------ HTML
html_theme = "furo"
html_title = f"pidsynth {release}"
html_static_path = ["_static"]
html_css_files = ["spec.css"]

# No intersphinx: the build needs no network.
