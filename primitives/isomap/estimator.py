"""The spatio-temporal Isomap estimator (Jenkins & Matarić, IROS 2002 / ICML 2004)."""

from __future__ import annotations

import time
from contextlib import nullcontext
from dataclasses import dataclass

import numpy as np
from threadpoolctl import threadpool_limits

from primitives.isomap.graph import (
    JOIN_CANDIDATES,
    connect_components,
    geodesics,
    phase_space,
    positions,
    temporal_graph,
)
from primitives.isomap.mds import classical_mds, landmark_mds
from primitives.isomap.neighbors import TREE_FROM, nontrivial_knn_and_nearest
from primitives.isomap.parallel import resolve_jobs
from primitives.isomap.projection import Projector, make_projector

__all__ = ["FitSeconds", "STIsomap", "finite_velocity"]


@dataclass(frozen=True)
class FitSeconds:
    """Where a fit's time went, in seconds (:attr:`STIsomap.fit_seconds_`)."""

    neighbours: float
    graph: float
    joining: float
    geodesics: float
    mds: float
    projector: float


def finite_velocity(x: np.ndarray, sequence: np.ndarray | None) -> np.ndarray:
    """Per-point velocity by finite differences within each sequence (backward at the end).

    Parameters
    ----------
    x : ndarray of shape (n, n_features)
    sequence : ndarray of shape (n,), optional
        Contiguous sequence ids; ``None`` treats all points as one sequence.
    """
    n = x.shape[0]
    seq = np.zeros(n, dtype=np.int64) if sequence is None else np.asarray(sequence)
    v = np.zeros_like(x)
    if n < 2:
        return v
    same_next = np.zeros(n, dtype=bool)
    same_next[:-1] = seq[1:] == seq[:-1]
    forward = np.flatnonzero(same_next)
    v[forward] = x[forward + 1] - x[forward]
    # The last point of each sequence repeats the velocity before it.
    last = np.flatnonzero(~same_next)
    has_prev = last[(last > 0) & (seq[np.maximum(last - 1, 0)] == seq[last])]
    v[has_prev] = v[has_prev - 1]
    return v


class STIsomap:
    """Spatio-temporal Isomap.

    Plain Isomap when ``c_ctn = c_atn = 1``, ``nontrivial_window = 0`` and no phase-space
    weighting; both spatio-temporal weightings of the paper otherwise.

    Parameters
    ----------
    n_components : int, default=5
        Embedding dimension (the paper uses 5 per kinematic substructure).
    n_neighbors : int, default=7
        Spatial neighbours per point.
    nontrivial_window : int, default=0
        Points of the same sequence within this many positions are trivial neighbours and are
        excluded (0: plain k-nearest neighbours).
    c_ctn : float, default=1.0
        Divisor of edges between common temporal neighbours.
    c_atn : float, default=1.0
        Divisor of edges between adjacent temporal neighbours (consecutive points). ATN edges
        are always part of the graph when ``sequence`` is given to :meth:`fit`.
    phase_velocity_weight : float or None, default=None
        ``W22`` of phase-space weighting ``d^2 = z^T W z`` (``W11 = I``); ``None`` disables it.
    phase_cross_weight : float, default=0.0
        ``W12 = W21`` of phase-space weighting.
    n_landmarks : int or None, default=None
        Fit with landmark MDS on this many landmarks (``None``: exact MDS on all points).
    n_projection_landmarks : int, default=1000
        Landmarks kept for out-of-sample projection (all points when fewer).
    random_state : int, default=0
        Seed for landmark choice and the eigensolver start.
    n_jobs : int or None, default=None
        Threads that share the neighbour search, the geodesics (Dijkstra from every point,
        or from the landmarks, when there are at least 65,536 of them) and the MDS;
        ``None``: one, ``-1``: every core. The embedding is the same for any value.

    Attributes
    ----------
    embedding_ : ndarray of shape (n_samples, n_components)
    eigenvalues_ : ndarray of shape (n_components,)
    projector_ : Projector
    graph_counts_ : dict
        Edge counts by kind, and ``components`` (before joining).
    n_features_in_ : int
    fit_seconds_ : FitSeconds
        The fit's time by stage.

    References
    ----------
    O. C. Jenkins, M. J. Matarić, "Deriving Action and Behavior Primitives from Human Motion
    Data", IROS 2002. "A spatio-temporal extension to Isomap nonlinear dimension reduction",
    ICML 2004.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.linspace(0, 4 * np.pi, 200)
    >>> x = np.c_[np.cos(t), np.sin(t)]
    >>> STIsomap(n_components=2, n_neighbors=5).fit_transform(x).shape
    (200, 2)
    """

    def __init__(
        self,
        *,
        n_components: int = 5,
        n_neighbors: int = 7,
        nontrivial_window: int = 0,
        c_ctn: float = 1.0,
        c_atn: float = 1.0,
        phase_velocity_weight: float | None = None,
        phase_cross_weight: float = 0.0,
        n_landmarks: int | None = None,
        n_projection_landmarks: int = 1000,
        random_state: int = 0,
        n_jobs: int | None = None,
    ) -> None:
        self.n_components = n_components
        self.n_neighbors = n_neighbors
        self.nontrivial_window = nontrivial_window
        self.c_ctn = c_ctn
        self.c_atn = c_atn
        self.phase_velocity_weight = phase_velocity_weight
        self.phase_cross_weight = phase_cross_weight
        self.n_landmarks = n_landmarks
        self.n_projection_landmarks = n_projection_landmarks
        self.random_state = random_state
        self.n_jobs = n_jobs

    def _check_params(self, n: int) -> None:
        if not (isinstance(self.n_components, int) and 1 <= self.n_components < n):
            raise ValueError(f"n_components must be an int in [1, {n - 1}], got {self.n_components}")
        if not (isinstance(self.n_neighbors, int) and self.n_neighbors >= 1):
            raise ValueError(f"n_neighbors must be a positive int, got {self.n_neighbors}")
        if self.nontrivial_window < 0:
            raise ValueError(f"nontrivial_window must be >= 0, got {self.nontrivial_window}")
        if self.c_ctn <= 0 or self.c_atn <= 0:
            raise ValueError(f"c_ctn and c_atn must be positive, got {self.c_ctn}, {self.c_atn}")
        if self.n_landmarks is not None and not self.n_components < self.n_landmarks:
            raise ValueError(f"n_landmarks must exceed n_components={self.n_components}, got {self.n_landmarks}")
        resolve_jobs(self.n_jobs)

    def _space(self, x: np.ndarray, velocity: np.ndarray | None, sequence: np.ndarray | None) -> np.ndarray:
        if self.phase_velocity_weight is None:
            return x
        v = finite_velocity(x, sequence) if velocity is None else velocity
        return phase_space(x, v, self.phase_velocity_weight, self.phase_cross_weight)

    def fit(
        self,
        x: np.ndarray,
        sequence: np.ndarray | None = None,
        velocity: np.ndarray | None = None,
    ) -> STIsomap:
        """Fit the embedding.

        Parameters
        ----------
        x : ndarray of shape (n_samples, n_features)
            Points; those of one sequence contiguous and in temporal order.
        sequence : ndarray of shape (n_samples,), optional
            Sequence id per point. Gives the temporal structure (ATN, CTN, trivial neighbours);
            ``None``: the points are unordered (plain Isomap).
        velocity : ndarray of shape (n_samples, n_features), optional
            For phase-space weighting; finite differences along each sequence by default.

        Returns
        -------
        self
        """
        clock = [time.perf_counter()]

        def lap() -> float:
            clock.append(time.perf_counter())
            return clock[-1] - clock[-2]

        x, seq = _checked(x, sequence, velocity)
        n = x.shape[0]
        self._check_params(n)
        jobs = resolve_jobs(self.n_jobs)
        space = self._space(x, velocity, seq)
        position = None
        if seq is not None:
            position = positions(seq)
        # The neighbour search's threads each run one BLAS thread.
        with threadpool_limits(1, user_api="blas") if jobs > 1 else nullcontext():
            # With many points the search also keeps the candidates that joining components needs.
            nearest = JOIN_CANDIDATES - 1 if n >= TREE_FROM else 0
            idx, dist, near_idx, near_dist = nontrivial_knn_and_nearest(
                space, self.n_neighbors, seq, position, self.nontrivial_window, jobs, nearest
            )
        t_neighbours = lap()
        graph, counts = temporal_graph(space, idx, dist, seq, self.c_ctn, self.c_atn)
        t_graph = lap()
        graph, n_comp = connect_components(graph, space, jobs, (near_idx, near_dist) if nearest else None)
        del near_idx, near_dist
        t_joining = lap()
        rng = np.random.default_rng(self.random_state)
        if self.n_landmarks is not None and self.n_landmarks < n:
            landmarks = np.sort(rng.choice(n, self.n_landmarks, replace=False))
            g_land = geodesics(graph, landmarks, jobs)
            t_geodesics = lap()
            embedding, values = landmark_mds(g_land, landmarks, self.n_components)
            g_proj, proj_landmarks = g_land.T, landmarks
        else:
            g_full = geodesics(graph, jobs=jobs)
            t_geodesics = lap()
            if self.n_projection_landmarks < n:
                proj_landmarks = np.sort(rng.choice(n, self.n_projection_landmarks, replace=False))
            else:
                proj_landmarks = np.arange(n)
            # The projection's columns first: the MDS then centres the geodesics in place.
            g_proj = g_full[:, proj_landmarks]
            # The eigensolver's products may use as many BLAS threads as there are jobs.
            with threadpool_limits(jobs, user_api="blas") if jobs > 1 else nullcontext():
                embedding, values = classical_mds(g_full, self.n_components, overwrite=True, jobs=jobs)
            del g_full
        t_mds = lap()
        self.embedding_ = embedding
        self.eigenvalues_ = values
        self.graph_ = graph
        self.graph_counts_ = {**counts, "components": n_comp}
        self.n_features_in_ = x.shape[1]
        self.projector_ = make_projector(space, embedding, g_proj, proj_landmarks, self.n_neighbors)
        self.fit_seconds_ = FitSeconds(t_neighbours, t_graph, t_joining, t_geodesics, t_mds, lap())
        return self

    def fit_transform(
        self,
        x: np.ndarray,
        sequence: np.ndarray | None = None,
        velocity: np.ndarray | None = None,
    ) -> np.ndarray:
        """Fit and return the training embedding, shape (n_samples, n_components)."""
        return self.fit(x, sequence, velocity).embedding_

    def transform(self, x: np.ndarray, velocity: np.ndarray | None = None) -> np.ndarray:
        """Project new points (out-of-sample), shape (n, n_components).

        Parameters
        ----------
        x : ndarray of shape (n, n_features)
        velocity : ndarray of shape (n, n_features), optional
            Needed with phase-space weighting.
        """
        if not hasattr(self, "projector_"):
            raise RuntimeError("this STIsomap is not fitted yet; call fit first")
        x = np.atleast_2d(np.asarray(x, dtype=np.float64))
        if x.shape[1] != self.n_features_in_:
            raise ValueError(
                f"x has {x.shape[1]} features, but STIsomap is expecting {self.n_features_in_} features as input"
            )
        if self.phase_velocity_weight is not None:
            if velocity is None:
                raise ValueError("velocity is required: this STIsomap uses phase-space weighting")
            x = phase_space(x, np.atleast_2d(velocity), self.phase_velocity_weight, self.phase_cross_weight)
        return self.projector_.project(x)[0]

    @property
    def projector(self) -> Projector:
        """The fitted out-of-sample projector."""
        if not hasattr(self, "projector_"):
            raise RuntimeError("this STIsomap is not fitted yet; call fit first")
        return self.projector_


def _checked(
    x: np.ndarray, sequence: np.ndarray | None, velocity: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray | None]:
    """``x`` as float, and ``sequence`` as an array, after checking their shapes and values."""
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 2:
        raise ValueError(f"x must be 2-D (n_samples, n_features), got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError("x contains NaN or infinity")
    n = x.shape[0]
    seq = None
    if sequence is not None:
        seq = np.asarray(sequence)
        if seq.shape != (n,):
            raise ValueError(f"sequence has shape {seq.shape}, expected ({n},)")
        changes = np.flatnonzero(seq[1:] != seq[:-1]) + 1
        starts = np.concatenate([[0], changes])
        if len(np.unique(seq[starts])) != len(starts):
            raise ValueError("the points of each sequence must be contiguous")
    if velocity is not None and np.shape(velocity) != x.shape:
        raise ValueError(f"velocity has shape {np.shape(velocity)}, expected {x.shape}")
    return x, seq
