"""MDS shared package: message models, bus layer, geodesy, configuration and the ``mds`` CLI."""

__all__ = ["__version__"]

__version__ = "0.1.0"
