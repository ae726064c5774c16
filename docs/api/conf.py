"""Sphinx configuration of the API reference (``make docs``; CI builds it with warnings as errors)."""
from importlib.metadata import version as _version

project = "toolkit"
author = "the toolkit developers"
release = _version("toolkit")
extensions = ["sphinx.ext.autodoc", "sphinx.ext.napoleon"]
napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_use_rtype = False
napoleon_use_ivar = True  # "Attributes" as fields, so dataclass fields are not described twice
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_default_options = {"members": True, "show-inheritance": True}
# Type hints name numpy, pathlib and the model's own classes; do not turn each into a cross-reference warning.
nitpicky = False
suppress_warnings = ["ref.python"]
exclude_patterns = ["_build"]
html_theme = "alabaster"
html_title = f"toolkit {release} API reference"
