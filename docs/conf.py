"""Sphinx configuration: Markdown pages (MyST) plus the API from the docstrings."""

import os
import sys

sys.path.insert(0, os.path.abspath(".."))

project = "hqp"
author = "hqp contributors"
release = "0.1.0"
extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
]
myst_enable_extensions = ["dollarmath", "amsmath"]
myst_heading_anchors = 3
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
exclude_patterns = [
    "_build",
    "examples/**/README.md",
    "bench/worlds/*.md",
    "bench/physics.md",
]  # the worlds tables (docs/irsim.md) and the physics one (docs/physics.md) are included where quoted
html_theme = "furo"
html_title = "hqp — task-priority control of robots"
autodoc_member_order = "bysource"
autodoc_typehints = "description"
napoleon_google_docstring = True
nitpicky = False
