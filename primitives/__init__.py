"""Action and behavior primitives from human motion capture (Jenkins & Matarić, IROS 2002).

The public API: read motion, train a vocabulary, save and load it, recognize with it.

>>> from primitives import OnlineRecognizer, Vocabulary, read_motion, train  # doctest: +SKIP
>>> motion = read_motion("13_29.amc")                                          # doctest: +SKIP
>>> vocab = train([motion])                                                    # doctest: +SKIP
>>> vocab.save("exercises.vocab")                                              # doctest: +SKIP
>>> recognizer = OnlineRecognizer(Vocabulary.load("exercises.vocab"))          # doctest: +SKIP
>>> decision = recognizer.push(motion.values[0])                               # doctest: +SKIP

The packages follow the data flow: ``data`` (read) -> ``represent`` (features, substructures,
descriptors) -> ``segment`` -> ``isomap`` (embed) -> ``units`` (cluster) -> ``synthesis``
(action and behavior primitives) -> ``training`` (the stages in order) -> ``vocab`` (the
trained artifact and its file) -> ``recognize`` -> ``evaluation``; ``cli`` is the command line.
"""

from primitives.data.io import read_motion
from primitives.data.loading import LabeledData, load_labeled, load_motions
from primitives.data.motion import Motion
from primitives.errors import MotionFormatError, PrimitivesError, VocabularyError
from primitives.evaluation.contract import evaluate, evaluate_vocabulary
from primitives.recognize.recognizer import Decision, OnlineRecognizer, classify_segment
from primitives.segment.spans import Segment, TrainingRange
from primitives.synthesis.action import ActionPrimitive
from primitives.synthesis.behavior import BehaviorPrimitive, link
from primitives.training.trainer import TrainerConfig, train
from primitives.vocab.vocabulary import UNKNOWN, Vocabulary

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
    "Segment",
    "TrainerConfig",
    "TrainingRange",
    "Vocabulary",
    "VocabularyError",
    "classify_segment",
    "evaluate",
    "evaluate_vocabulary",
    "link",
    "load_labeled",
    "load_motions",
    "read_motion",
    "train",
]
