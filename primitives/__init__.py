"""Action and behavior primitives from human motion capture (Jenkins & Matarić, IROS 2002).

The public API: read motion, train a vocabulary, save and load it, recognize with it.

>>> from primitives import Vocabulary, read_motion, recognize, train          # doctest: +SKIP
>>> motion = read_motion("13_29.amc")                                          # doctest: +SKIP
>>> vocab = train([motion])                                                    # doctest: +SKIP
>>> vocab.save("exercises.vocab")                                              # doctest: +SKIP
>>> result = recognize(Vocabulary.load("exercises.vocab"), motion)             # doctest: +SKIP
>>> result.runs()[:2]                                                      # doctest: +SKIP

``recognize`` feeds a whole motion through the online recognizer (``OnlineRecognizer``, frame
by frame, as the service does) and returns every frame's label and the decisions.

The packages follow the data flow: ``data`` (read) -> ``represent`` (features, substructures,
descriptors) -> ``segment`` -> ``isomap`` (embed) -> ``units`` (cluster) -> ``synthesis``
(action and behavior primitives) -> ``training`` (the stages in order) -> ``vocab`` (the
trained artifact and its file) -> ``recognize`` -> ``evaluation``; ``cli`` is the command line.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from primitives import recognize
from primitives.data.io import read_motion
from primitives.lazy import lazy_names

if TYPE_CHECKING:
    from primitives.data.loading import LabeledData, load_labeled, load_motions
    from primitives.data.motion import Motion
    from primitives.errors import MotionFormatError, PrimitivesError, VocabularyError
    from primitives.evaluation.contract import cross_validate, evaluate, evaluate_vocabulary
    from primitives.recognize.decision import Decision
    from primitives.recognize.recognizer import OnlineRecognizer, classify_segment
    from primitives.recognize.whole import Recognition
    from primitives.segment.spans import Segment, TrainingRange
    from primitives.synthesis.action import ActionPrimitive
    from primitives.synthesis.behavior import BehaviorPrimitive, link
    from primitives.training.config import TrainerConfig
    from primitives.training.trainer import train
    from primitives.vocab.manifest import RecognizerSettings
    from primitives.vocab.vocabulary import UNKNOWN, Vocabulary

#: Where each public name lives. They are imported on first use, so that importing one
#: submodule (``primitives.errors`` from a client) does not load the trainer and SciPy.
_PUBLIC = {
    "LabeledData": "primitives.data.loading",
    "load_labeled": "primitives.data.loading",
    "load_motions": "primitives.data.loading",
    "read_motion": "primitives.data.io",
    "Motion": "primitives.data.motion",
    "MotionFormatError": "primitives.errors",
    "PrimitivesError": "primitives.errors",
    "VocabularyError": "primitives.errors",
    "cross_validate": "primitives.evaluation.contract",
    "evaluate": "primitives.evaluation.contract",
    "evaluate_vocabulary": "primitives.evaluation.contract",
    "Decision": "primitives.recognize.decision",
    "OnlineRecognizer": "primitives.recognize.recognizer",
    "classify_segment": "primitives.recognize.recognizer",
    "Recognition": "primitives.recognize.whole",
    "Segment": "primitives.segment.spans",
    "TrainingRange": "primitives.segment.spans",
    "ActionPrimitive": "primitives.synthesis.action",
    "BehaviorPrimitive": "primitives.synthesis.behavior",
    "link": "primitives.synthesis.behavior",
    "TrainerConfig": "primitives.training.config",
    "train": "primitives.training.trainer",
    "RecognizerSettings": "primitives.vocab.manifest",
    "UNKNOWN": "primitives.vocab.vocabulary",
    "Vocabulary": "primitives.vocab.vocabulary",
}


__getattr__, __dir__ = lazy_names(__name__, globals(), _PUBLIC)


__all__ = [
    "UNKNOWN",
    "ActionPrimitive",
    "BehaviorPrimitive",
    "Decision",
    "LabeledData",
    "Motion",
    "MotionFormatError",
    "OnlineRecognizer",
    "PrimitivesError",
    "Recognition",
    "RecognizerSettings",
    "Segment",
    "TrainerConfig",
    "TrainingRange",
    "Vocabulary",
    "VocabularyError",
    "classify_segment",
    "cross_validate",
    "evaluate",
    "evaluate_vocabulary",
    "link",
    "load_labeled",
    "load_motions",
    "read_motion",
    "recognize",
    "train",
]
