"""Sphinx configuration of probskin's documentation site (MyST Markdown pages, numpydoc API).

Build: ``python -m sphinx -W --keep-going -b html docs docs/_build/html`` (the test suite's
tests/test_docs.py does this, warnings as errors).
"""

from probskin import __version__

project = "probskin"
author = "probskin developers"
copyright = "probskin developers"  # noqa: A001 - Sphinx's name
version = release = __version__

extensions = [
    "myst_parser",  # the pages are Markdown
    "sphinx.ext.autodoc",  # the API reference, from the docstrings
    "numpydoc",  # which are numpydoc
]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build"]
myst_heading_anchors = 3  # links to sections: [text](compare.md#reading-elpd-differences)
myst_enable_extensions = ["dollarmath"]

autodoc_mock_imports = []  # probskin and its dependencies are installed where the docs build
autodoc_default_options = {"members": True, "undoc-members": False}
numpydoc_show_class_members = False  # autodoc lists members; numpydoc would list them twice
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

html_theme = "alabaster"
html_title = f"probskin {__version__}"
html_static_path = []
