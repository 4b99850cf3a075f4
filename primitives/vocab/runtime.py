"""What recognition derives from a vocabulary, built once per vocabulary object.

:class:`Runtime` holds the reference points with their squared norms, the per-substructure
scales, the stacked projector and one encoder plan per window length. A vocabulary makes it on
first use (``Vocabulary.runtime``); every performer of a service shares it. :meth:`Runtime.warm`
fits every primitive's interpolant ahead of the first command.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from primitives.isomap.projection import StackedProjector
from primitives.represent.descriptors import DescriptorSpec
from primitives.represent.window_plan import EncoderPlan
from primitives.synthesis.action import ActionPrimitive
from primitives.vocab.parts import StreamReference, SubstructureModel

__all__ = ["Reference", "Runtime"]


@dataclass(frozen=True)
class Reference:
    """Points a new window is compared with, and the distance beyond which it is unknown.

    Attributes
    ----------
    points : ndarray of shape (m, n_reduced)
    sq : ndarray of shape (m,)
        Squared norms of ``points``.
    units : ndarray of shape (m,) of int
    unknown_distance : float
    relative_unknown : float or None
        With ``novelty: relative``: the threshold of the relative novelty, which then decides
        ``unknown`` (:mod:`primitives.recognize.novelty`) instead of ``unknown_distance``.
    label_of : ndarray of shape (n_units,) of int, or None
        Each unit's label index, for the relative novelty.
    """

    points: np.ndarray
    sq: np.ndarray
    units: np.ndarray
    unknown_distance: float
    relative_unknown: float | None = None
    label_of: np.ndarray | None = field(default=None, repr=False, compare=False)
    _order: np.ndarray = field(init=False, repr=False, compare=False)
    _starts: np.ndarray = field(init=False, repr=False, compare=False)
    _present: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        # The points grouped by unit, for the nearest point of every unit at once.
        order = np.argsort(self.units, kind="stable")
        grouped = self.units[order]
        starts = np.flatnonzero(np.r_[True, grouped[1:] != grouped[:-1]]) if grouped.size else np.zeros(0, np.int64)
        object.__setattr__(self, "_order", order)
        object.__setattr__(self, "_starts", starts)
        object.__setattr__(self, "_present", grouped[starts])

    @cached_property
    def columns(self) -> np.ndarray:
        """``points`` transposed, C-ordered (n_reduced, m): for the live path's compiled nearest
        points, made on first use."""
        return np.ascontiguousarray(self.points.T)

    @classmethod
    def of(
        cls,
        points: np.ndarray,
        units: np.ndarray,
        unknown_distance: float,
        relative_unknown: float | None = None,
        label_of: np.ndarray | None = None,
    ) -> Reference:
        """A reference with its squared norms computed."""
        if relative_unknown is not None and label_of is None:
            raise ValueError("a relative_unknown threshold needs the units' label_of")
        sq = np.einsum("ij,ij->i", points, points)
        return cls(points, sq, units, unknown_distance, relative_unknown, label_of)

    def nearest_by_unit(self, d2: np.ndarray, n_units: int) -> np.ndarray:
        """Per row of ``d2`` (m, n_points), the smallest squared distance to each unit's points.

        Returns
        -------
        ndarray of shape (m, n_units)
            ``inf`` for a unit without reference points.
        """
        if d2.ndim != 2 or d2.shape[1] != self.units.size:
            raise ValueError(f"d2 must be (m, {self.units.size}), got {d2.shape}")
        out = np.full((d2.shape[0], n_units), np.inf)
        if self._starts.size:
            out[:, self._present] = np.minimum.reduceat(d2[:, self._order], self._starts, axis=1)
        return out


class Runtime:
    """Derived, read-only state of one vocabulary for recognition and synthesis.

    Parameters
    ----------
    substructures : sequence of SubstructureModel
    stacked : StackedProjector or None
        All substructures' projectors in one, when they are alike.
    spec : DescriptorSpec
    units : ndarray of shape (n_points,)
        Unit of each training point.
    unknown_distance : float
        The training points' unknown threshold.
    stream : StreamReference or None
        The stream reference windows, with ``stream_unknown_distance``.
    stream_unknown_distance : float or None
    primitives : mapping of int to ActionPrimitive
    relative : tuple of (float or None, float or None, ndarray), optional
        With ``novelty: relative``: the training points' and the stream windows' thresholds of
        the relative novelty, and each unit's label index.
    """

    def __init__(
        self,
        substructures: Sequence[SubstructureModel],
        stacked: StackedProjector | None,
        spec: DescriptorSpec,
        units: np.ndarray,
        unknown_distance: float,
        stream: StreamReference | None,
        stream_unknown_distance: float | None,
        primitives: Mapping[int, ActionPrimitive],
        relative: tuple[float | None, float | None, np.ndarray] | None = None,
    ) -> None:
        self._substructures = list(substructures)
        rel, stream_rel, label_of = relative if relative is not None else (None, None, None)
        self.stacked = stacked
        self.spec = spec
        self.scales = np.array([s.scale for s in substructures])
        train = np.hstack([s.projector.train for s in substructures])
        self.training = Reference.of(train, units, unknown_distance, rel, label_of)
        if stream is not None:
            if stream_unknown_distance is None:
                raise ValueError("a stream reference needs its stream_unknown_distance")
            self.stream: Reference | None = Reference.of(
                stream.points, stream.units, stream_unknown_distance, stream_rel, label_of
            )
        else:
            self.stream = None
        self._primitives = primitives
        self._plans: dict[int, EncoderPlan] = {}

    def reference(self, stream: bool = False) -> Reference:
        """The stream reference windows when asked for and present, else the training points."""
        return self.stream if stream and self.stream is not None else self.training

    def encoder_plan(self, length: int) -> EncoderPlan:
        """The shared encoder plan for windows of ``length`` frames (built on first use)."""
        plan = self._plans.get(length)
        if plan is None:
            plan = self._plans[length] = EncoderPlan.build(
                [s.layout for s in self._substructures],
                [(s.pca_mean, s.pca_components) for s in self._substructures],
                self.spec,
                length,
            )
        return plan

    def project(self, reduced: list[np.ndarray]) -> np.ndarray:
        """Out-of-sample projection at body level, (m, n_substructures * n_components).

        ``reduced`` holds one (m, p_s) array of reduced descriptors per substructure; each
        substructure's projection is divided by its scale.
        """
        if self.stacked is None:
            return np.hstack(
                [s.projector.project(r)[0] / s.scale for s, r in zip(self._substructures, reduced, strict=True)]
            )
        y = self.stacked.project(np.hstack(reduced)) / self.scales[None, :, None]
        return y.reshape(y.shape[0], -1)

    def warm(self) -> None:
        """Fit every primitive's interpolant now (a unit's first command otherwise pays for it),
        and project one point, so that the compiled projection an event reads is loaded."""
        for primitive in self._primitives.values():
            primitive.interpolate()
        # The mean descriptor: zero in every substructure's reduced coordinates.
        self.project([np.zeros((1, s.pca_components.shape[1])) for s in self._substructures])
