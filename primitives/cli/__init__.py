"""The ``primitives`` command line: the top-level command and the offline sub-commands."""

from primitives.cli.main import main

__all__ = ["main"]
