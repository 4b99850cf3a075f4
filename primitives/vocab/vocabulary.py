"""A trained vocabulary in memory: its manifest and its typed parts.

:class:`Vocabulary` is what :func:`primitives.training.trainer.train` returns, what the
vocabulary file stores (:meth:`Vocabulary.save`, :meth:`Vocabulary.load`, through the one
mapping of :mod:`primitives.vocab.arrays`) and what the online recognizer uses. What recognition
derives from it (reference norms, encoder plans, fitted interpolants) is its
:attr:`Vocabulary.runtime`, built once on first use.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from functools import cached_property
from pathlib import Path

import numpy as np

from primitives.errors import VocabularyError
from primitives.isomap.projection import StackedProjector
from primitives.recognize.kernels import features_of
from primitives.recognize.novelty import unit_labels
from primitives.represent.descriptors import DescriptorSpec, window_descriptors
from primitives.synthesis.action import ActionPrimitive
from primitives.synthesis.behavior import BehaviorPrimitive
from primitives.vocab.arrays import NOVELTY_PREFIX, Parts, flatten, unflatten
from primitives.vocab.file import load_arrays, save_arrays
from primitives.vocab.manifest import Manifest, RecognizerSettings
from primitives.vocab.parts import (
    BehaviorModel,
    StreamReference,
    SubstructureModel,
    TrainingPoints,
    share_geodesics,
)
from primitives.vocab.runtime import Runtime

__all__ = ["UNKNOWN", "SubstructureModel", "Vocabulary", "base_label"]

#: The label reported for motion far from every action unit.
UNKNOWN = "unknown"


def base_label(unit_name: str) -> str:
    """The label a unit name stands for: units sharing a majority label are "Jog", "Jog#2", ..."""
    return unit_name.split("#", 1)[0]


@dataclass(eq=False)
class Vocabulary:
    """A derived motion vocabulary.

    Build it with :meth:`assemble` (the trainer and the file loader do), which lets the
    substructures share one stacked projector.

    Attributes
    ----------
    manifest : Manifest
        Settings and summaries (the file's JSON part).
    substructures : list of SubstructureModel
    points : TrainingPoints
    primitives : dict of int to ActionPrimitive
        The parameterized action primitive of every unit that has one, by unit id.
    behavior : BehaviorModel or None
        The behavior stage's result (``None`` when it did not run).
    stream : StreamReference or None
        Reference windows for streaming (a vocabulary of whole segments has them).
    stacked : StackedProjector or None
        The substructures' projectors in one (they hold views of its geodesics).
    """

    manifest: Manifest
    substructures: list[SubstructureModel]
    points: TrainingPoints
    primitives: dict[int, ActionPrimitive] = field(default_factory=dict)
    behavior: BehaviorModel | None = None
    stream: StreamReference | None = None
    stacked: StackedProjector | None = None
    novelty_source: Vocabulary | None = None

    @classmethod
    def assemble(cls, manifest: Manifest, parts: Parts, novelty_source: Vocabulary | None = None) -> Vocabulary:
        """A vocabulary of a manifest and its parts, the substructures' geodesics held once.

        ``novelty_source``: the second reference whose novelty decides ``unknown``
        (``novelty_features``); its manifest must be ``manifest.novelty_source``.
        """
        if (novelty_source is None) != (manifest.novelty_source is None) or (
            novelty_source is not None and novelty_source.manifest != manifest.novelty_source
        ):
            raise ValueError("the novelty source and the manifest's novelty_source must agree")
        if len(parts.substructures) != len(manifest.substructures):
            raise ValueError(
                f"{len(parts.substructures)} substructure models for {len(manifest.substructures)} manifest entries"
            )
        if parts.stream is not None and manifest.stream_unknown_distance is None:
            raise ValueError("a stream reference needs the manifest's stream_unknown_distance")
        substructures, stacked = share_geodesics(parts.substructures)
        return cls(
            manifest,
            substructures,
            parts.points,
            parts.primitives,
            parts.behavior,
            parts.stream,
            stacked,
            novelty_source,
        )

    def with_novelty_source(self, source: Vocabulary) -> Vocabulary:
        """This vocabulary with ``source``'s novelty deciding ``unknown`` (a new object).

        Raises
        ------
        ValueError
            ``source`` has other channels, frame rate or window than this vocabulary, or a source
            of its own.
        """
        manifest = self.manifest.model_copy(update={"novelty_source": source.manifest})
        return replace(self, manifest=Manifest.model_validate(manifest.model_dump()), novelty_source=source)

    @cached_property
    def runtime(self) -> Runtime:
        """What recognition derives from this vocabulary, built once."""
        return Runtime(
            self.substructures,
            self.stacked,
            self.descriptor,
            self.points.units,
            self.manifest.unknown_distance,
            self.stream,
            self.manifest.stream_unknown_distance,
            self.primitives,
            self._relative(),
        )

    def _relative(self) -> tuple[float | None, float | None, np.ndarray] | None:
        """The relative novelty's thresholds and the units' labels, when the vocabulary has them."""
        m = self.manifest
        if m.relative_unknown is None and m.stream_relative_unknown is None:
            return None
        label_of = unit_labels([base_label(name) for name in self.unit_names])
        return m.relative_unknown, m.stream_relative_unknown, label_of

    def with_recognizer(self, settings: RecognizerSettings) -> Vocabulary:
        """The same vocabulary with other recognizer settings (a new object with its own runtime)."""
        return replace(self, manifest=self.manifest.model_copy(update={"recognizer": settings}))

    def decoder_only_differs(self, other: Vocabulary) -> bool:
        """Whether ``other`` is this vocabulary under other decoder settings only (as
        :meth:`with_recognizer` gives it): the same parts, the same manifest but for the fields
        of :data:`~primitives.vocab.manifest.DECODER_FIELDS`. Such vocabularies make the same
        window decisions (:meth:`OnlineRecognizer.follow
        <primitives.recognize.recognizer.OnlineRecognizer.follow>`)."""
        if any(getattr(self, f.name) is not getattr(other, f.name) for f in fields(self) if f.name != "manifest"):
            return False
        settings = other.recognizer.model_copy(update=self.recognizer.decoding())
        return other.manifest.model_copy(update={"recognizer": settings}) == self.manifest

    @property
    def recognizer(self) -> RecognizerSettings:
        """How the recognizer decides with this vocabulary."""
        return self.manifest.recognizer

    @property
    def descriptor(self) -> DescriptorSpec:
        """How segments become vectors."""
        m = self.manifest
        return DescriptorSpec(m.descriptor_samples, m.descriptor_spread, m.descriptor_velocity)

    @property
    def behaviors(self) -> list[BehaviorPrimitive]:
        """Behavior primitives (all groups; ``coherent`` tells the real behaviors)."""
        return list(self.behavior.primitives) if self.behavior is not None else []

    @property
    def max_step(self) -> float:
        """Largest frame-to-frame joint change seen in training, degrees."""
        return self.manifest.max_step_degrees

    @property
    def units(self) -> np.ndarray:
        """Action unit of each training point."""
        return self.points.units

    @property
    def unit_names(self) -> list[str]:
        """Name of each unit, by id."""
        return [u.name for u in self.manifest.units]

    @property
    def n_units(self) -> int:
        """Number of action units."""
        return len(self.manifest.units)

    @property
    def channels(self) -> tuple[str, ...]:
        """The channel layout frames must have."""
        return tuple(self.manifest.channels)

    def project(self, reduced: list[np.ndarray]) -> np.ndarray:
        """Out-of-sample projection at body level (see :meth:`Runtime.project`)."""
        return self.runtime.project(reduced)

    def body_embedding(self) -> np.ndarray:
        """Training points at body level: each substructure's embedding over its scale, concatenated."""
        return np.hstack([s.embedding / s.scale for s in self.substructures])

    def frame_features(self, values: np.ndarray) -> list[np.ndarray]:
        """Per-substructure features of joint-angle frames (n_frames, n_channels)."""
        return [features_of(s.layout, values) for s in self.substructures]

    def window_points(self, features: list[np.ndarray], ends: np.ndarray, length: int) -> list[np.ndarray]:
        """Reduced descriptors, per substructure, of the windows ending at ``ends``."""
        spec = self.descriptor
        return [
            s.reduce(window_descriptors(f, ends, length, spec))
            for s, f in zip(self.substructures, features, strict=True)
        ]

    # -- file -----------------------------------------------------------------------------
    def parts(self) -> Parts:
        """The typed array parts."""
        return Parts(self.substructures, self.points, self.primitives, self.behavior, self.stream)

    def save(self, path: str | Path) -> Path:
        """Write the vocabulary file (a novelty source's arrays under ``novelty/``)."""
        arrays = flatten(self.parts())
        if self.novelty_source is not None:
            arrays |= {NOVELTY_PREFIX + name: a for name, a in flatten(self.novelty_source.parts()).items()}
        return save_arrays(path, self.manifest, arrays)

    @classmethod
    def load(cls, path: str | Path) -> Vocabulary:
        """Read and verify a vocabulary file (see :mod:`primitives.vocab.file`)."""
        manifest, arrays = load_arrays(path)
        try:
            source = None
            if manifest.novelty_source is not None:
                own = {name[len(NOVELTY_PREFIX) :]: a for name, a in arrays.items() if name.startswith(NOVELTY_PREFIX)}
                source = cls.assemble(manifest.novelty_source, unflatten(manifest.novelty_source, own))
            return cls.assemble(manifest, unflatten(manifest, arrays), source)
        except (KeyError, ValueError) as error:
            raise VocabularyError(path, f"inconsistent vocabulary file ({error})") from None
