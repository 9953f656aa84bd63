"""Sphinx configuration of the documentation site (``make docs``)."""

from importlib.metadata import version as _version

project = "ballbot-analysis"
author = "the ballbot-analysis developers"
copyright = "2026, the ballbot-analysis developers"
release = _version("ballbot-analysis")

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build", "img/README*"]
myst_heading_anchors = 3

autodoc_member_order = "bysource"
autodoc_typehints = "none"            # numpydoc documents the parameters
autodoc_default_options = {"members": True, "show-inheritance": True}
autosummary_generate = False
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

html_theme = "alabaster"
html_static_path: list[str] = []
html_title = f"ballbot-analysis {release}"


def _skip_generated(app, what, name, obj, skip, options):
    """scikit-learn's generated metadata-routing setters are not part of this API."""
    if name.startswith("set_") and name.endswith("_request"):
        return True
    return None


def setup(app):
    app.connect("autodoc-skip-member", _skip_generated)
