"""Spatio-temporal Isomap: neighbourhoods, graph, geodesics, MDS and out-of-sample projection."""

from primitives.isomap.estimator import STIsomap, finite_velocity
from primitives.isomap.graph import DisconnectedGraphWarning, phase_space, temporal_graph
from primitives.isomap.mds import classical_mds, landmark_mds
from primitives.isomap.neighbors import knn, nontrivial_knn
from primitives.isomap.projection import Projector, make_projector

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
