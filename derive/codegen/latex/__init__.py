"""The LaTeX target: the write-up's printer, width estimate, layout, tables and view model."""

from derive.codegen.latex.document import LATEX_SYNTAX, latex_context
from derive.codegen.latex.measure import page_width

__all__ = ["LATEX_SYNTAX", "latex_context", "page_width"]
