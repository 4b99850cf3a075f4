"""Recognizing actions with a vocabulary: whole segments, whole motions, or frames one at a time.

``primitives.recognize`` is this package and also the call that recognizes a whole motion,
:func:`primitives.recognize.whole.recognize`:

>>> from primitives import recognize                       # doctest: +SKIP
>>> result = recognize(vocabulary, motion)                 # doctest: +SKIP
>>> result.labels[:3], result.runs()[0]                # doctest: +SKIP
"""

from __future__ import annotations

import sys
import types
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np

    from primitives.data.motion import Motion
    from primitives.recognize.whole import Recognition
    from primitives.vocab.vocabulary import Vocabulary


class _CallablePackage(types.ModuleType):
    """The package, callable as :func:`~primitives.recognize.whole.recognize`."""

    def __call__(self, vocabulary: Vocabulary, motion: Motion | np.ndarray) -> Recognition:
        # Imported on the call: importing this package (any of its modules) stays cheap.
        from primitives.recognize.whole import recognize

        return recognize(vocabulary, motion)


sys.modules[__name__].__class__ = _CallablePackage
