"""The ``emtraj`` command line, one module per command; :func:`main` is the entry point."""

from .main import main

__all__ = ["main"]
