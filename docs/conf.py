"""Sphinx configuration: wbc's API reference from its docstrings, and the pages of docs/.

Built by tests/test_docs.py (warnings are errors) and by `make docs` into out/docs.
"""

project = "wbc"
author = "the wbc authors"
copyright = "2026, the wbc authors"

extensions = ["sphinx.ext.autodoc", "sphinx.ext.napoleon", "myst_parser"]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "figures"]   # figures/: stored command outputs, held against the pages by tests/test_figures.py

autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_default_options = {"members": True, "show-inheritance": False}
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_ivar = True
myst_heading_anchors = 3

html_theme = "alabaster"
html_static_path: list[str] = []
html_theme_options = {"description": "vision-guided whole-body control of legged robots", "fixed_sidebar": True,
                      "page_width": "1160px", "body_max_width": "none"}


# Docstrings write |x| for an absolute value and ||x|| for a norm, as one writes math in plain
# text; reStructuredText would read |x| as a substitution. Outside literal blocks (the indented
# lines after a line ending in "::") every "|" is escaped before the docstring is parsed.
def _escape_bars(app, what, name, obj, options, lines):
    literal_indent = None   # the indentation of the paragraph that opened a literal block
    for i, line in enumerate(lines):
        indent = len(line) - len(line.lstrip())
        if literal_indent is not None:
            if not line.strip() or indent > literal_indent:
                continue
            literal_indent = None
        lines[i] = line.replace("|", "\\|")
        if line.rstrip().endswith("::"):
            literal_indent = indent


def setup(app):
    app.connect("autodoc-process-docstring", _escape_bars, priority=600)   # after napoleon (500)
