"""lineloc host tools: the C core through its shared library, simulator, links, logs, plots."""

__version__ = "0.1.0"
