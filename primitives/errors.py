"""Errors raised by the offline trainer and its readers."""

from __future__ import annotations

from pathlib import Path

__all__ = ["MotionFormatError", "PrimitivesError", "SettingsError", "TrainingDataError", "VocabularyError"]


class PrimitivesError(ValueError):
    """Base class of every input error the project reports to its users."""


class MotionFormatError(PrimitivesError):
    """A motion or labels file cannot be read.

    Parameters
    ----------
    path : str or Path
        The file that is wrong.
    message : str
        What is wrong with it.
    line : int, optional
        1-based line number where the problem was found.
    """

    def __init__(self, path: str | Path, message: str, line: int | None = None) -> None:
        self.path = str(path)
        self.line = line
        where = f"{self.path}, line {line}" if line is not None else self.path
        super().__init__(f"{where}: {message}")


class VocabularyError(PrimitivesError):
    """A vocabulary file is missing, corrupt, tampered with or of an unknown version."""

    def __init__(self, path: str | Path, message: str) -> None:
        self.path = str(path)
        super().__init__(f"{self.path}: {message}")


class TrainingDataError(PrimitivesError):
    """The training data cannot give a vocabulary: nothing to train on, too few segments, motions
    of different frame rates or channels, a label missing where the settings need one, too few
    groups to hold one out."""


class SettingsError(PrimitivesError):
    """A setting given by a flag, the environment or a configuration file is invalid."""
