"""derive's version: one place, read by the package's face, the headers and the manifest."""

__version__ = "0.1.0"
