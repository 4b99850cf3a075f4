"""Spatio-temporal Isomap: neighbourhoods, graph, geodesics, MDS and out-of-sample projection.

The names below are imported on first use, so that a process that only projects (the
service, through :mod:`primitives.isomap.projection`) does not load the rest of the package.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from primitives.lazy import lazy_names

if TYPE_CHECKING:
    from primitives.isomap.estimator import STIsomap, finite_velocity
    from primitives.isomap.graph import DisconnectedGraphWarning, phase_space, temporal_graph
    from primitives.isomap.mds import classical_mds, landmark_mds
    from primitives.isomap.neighbors import knn, nontrivial_knn
    from primitives.isomap.projection import Projector, make_projector

_PUBLIC = {
    "DisconnectedGraphWarning": "primitives.isomap.graph",
    "Projector": "primitives.isomap.projection",
    "STIsomap": "primitives.isomap.estimator",
    "classical_mds": "primitives.isomap.mds",
    "finite_velocity": "primitives.isomap.estimator",
    "knn": "primitives.isomap.neighbors",
    "landmark_mds": "primitives.isomap.mds",
    "make_projector": "primitives.isomap.projection",
    "nontrivial_knn": "primitives.isomap.neighbors",
    "phase_space": "primitives.isomap.graph",
    "temporal_graph": "primitives.isomap.graph",
}


__getattr__, __dir__ = lazy_names(__name__, globals(), _PUBLIC)


__all__ = [
    "DisconnectedGraphWarning",
    "Projector",
    "STIsomap",
    "classical_mds",
    "finite_velocity",
    "knn",
    "landmark_mds",
    "make_projector",
    "nontrivial_knn",
    "phase_space",
    "temporal_graph",
]
