"""Out-of-sample projection of new points into a fitted (ST-)Isomap embedding.

For a new point ``x``: its distances to its ``k`` nearest training points ``n``; its geodesic to
every landmark ``l`` is ``g_l = min_n (d(x, n) + G[n, l])``; then the landmark triangulation
``y = ybar - 1/2 P (g^2 - mu)``, where ``P`` is the pseudo-inverse of the centred landmark
coordinates and ``mu`` the column means of the landmarks' squared geodesics. With every training
point a landmark this is the Nyström formula of scikit-learn's ``Isomap.transform`` (kernel
``-1/2 g^2`` centred with the training statistics, projected on the eigenvectors scaled by
``1/sqrt(eigenvalue)``).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from primitives.compiled import compile_kernel
from primitives.isomap.neighbors import TREE_FROM, pairwise_sq_distances

__all__ = ["Projector", "StackedProjector", "make_projector"]


@dataclass(frozen=True)
class _Arrays:
    """The arrays of a projection (one block, or several stacked along a first axis)."""

    train: np.ndarray
    train_sq: np.ndarray
    geodesic: np.ndarray
    pinv: np.ndarray
    mu: np.ndarray
    centre: np.ndarray
    n_neighbors: int


@dataclass(frozen=True)
class Projector(_Arrays):
    """Everything needed to project new points; arrays only, so it saves as ``.npz``.

    Attributes
    ----------
    train : ndarray of shape (n, n_features)
        Training points (in the space the neighbourhoods were built in).
    train_sq : ndarray of shape (n,)
        Their squared norms.
    geodesic : ndarray of shape (n, n_landmarks), float32
        Geodesics from every training point to every landmark.
    pinv : ndarray of shape (n_components, n_landmarks)
        Pseudo-inverse of the centred landmark embedding.
    mu : ndarray of shape (n_landmarks,)
        Column means of the landmarks' squared geodesics among themselves.
    centre : ndarray of shape (n_components,)
        Mean landmark embedding.
    n_neighbors : int

    From :data:`~primitives.isomap.neighbors.TREE_FROM` training points on, a new point's
    neighbours come from a k-d tree over them (built when first needed; the same neighbours up
    to exact ties), not from its distances to all of them.
    """

    @cached_property
    def _tree(self) -> cKDTree | None:
        return cKDTree(self.train) if self.train.shape[0] >= TREE_FROM else None

    @property
    def n_components(self) -> int:
        """Embedding dimension."""
        return int(self.pinv.shape[0])

    def project(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Project new points.

        Parameters
        ----------
        x : ndarray of shape (m, n_features)

        Returns
        -------
        embedding : ndarray of shape (m, n_components)
        nearest : ndarray of shape (m,)
            Euclidean distance of each point to its nearest training point.
        """
        if x.ndim != 2 or x.shape[1] != self.train.shape[1]:
            raise ValueError(f"x has shape {x.shape}, but the projector expects (m, {self.train.shape[1]})")
        k = min(self.n_neighbors, self.train.shape[0])
        if self._tree is not None:
            nn_d, nn = self._tree.query(x, k=k)
            nn_d, nn = nn_d.reshape(x.shape[0], k), nn.reshape(x.shape[0], k)
        else:
            d2 = pairwise_sq_distances(x, self.train, self.train_sq)
            nn = np.argpartition(d2, k - 1, axis=1)[:, :k]
            nn_d = np.sqrt(np.take_along_axis(d2, nn, axis=1))
        out = np.empty((x.shape[0], self.n_components))
        for r in range(x.shape[0]):
            g = (self.geodesic[nn[r]] + nn_d[r][:, None].astype(self.geodesic.dtype)).min(axis=0)
            g64 = g.astype(np.float64)
            out[r] = self.centre - 0.5 * (self.pinv @ (g64 * g64 - self.mu))
        return out, nn_d.min(axis=1)


def make_projector(
    train: np.ndarray,
    embedding: np.ndarray,
    geodesic_to_landmarks: np.ndarray,
    landmarks: np.ndarray,
    n_neighbors: int,
) -> Projector:
    """Build a :class:`Projector` from a fitted embedding.

    Parameters
    ----------
    train : ndarray of shape (n, n_features)
    embedding : ndarray of shape (n, n_components)
    geodesic_to_landmarks : ndarray of shape (n, n_landmarks)
        ``G[:, landmarks]``.
    landmarks : ndarray of shape (n_landmarks,) of int
    n_neighbors : int
    """
    y = embedding[landmarks]
    centre = y.mean(axis=0)
    among = geodesic_to_landmarks[landmarks]
    mu = np.square(among).mean(axis=0)
    pinv = np.linalg.pinv(y - centre)
    return Projector(
        train=np.ascontiguousarray(train, dtype=np.float64),
        train_sq=np.einsum("ij,ij->i", train, train),
        geodesic=np.ascontiguousarray(geodesic_to_landmarks, dtype=np.float32),
        pinv=pinv,
        mu=mu,
        centre=centre,
        n_neighbors=int(n_neighbors),
    )


@dataclass(frozen=True)
class StackedProjector(_Arrays):
    """Projectors of several feature blocks over the same training points, applied together.

    The substructures of a vocabulary share their training points (the segments) and their
    numbers of landmarks and components; with their arrays stacked, a projection into every
    embedding is a fixed number of array operations, whatever the number of blocks (the live
    recognizer's path). Block distances come from one product: the input is spread over a
    block mask, so row ``b`` of ``x * mask`` meets only block ``b`` of the training points.

    Attributes
    ----------
    mask : ndarray of shape (n_blocks, n_features)
        1 where a column belongs to the block.
    train : ndarray of shape (n, n_features)
        Training points of all blocks side by side.
    train_sq : ndarray of shape (n_blocks, n)
    geodesic : ndarray of shape (n_blocks, n, n_landmarks), float32
    pinv : ndarray of shape (n_blocks, n_components, n_landmarks)
    mu : ndarray of shape (n_blocks, n_landmarks)
    centre : ndarray of shape (n_blocks, n_components)
    n_neighbors : int
    """

    mask: np.ndarray

    #: Rows projected at once (bounds the gathered geodesics to a few MB per block).
    chunk = 256

    @classmethod
    def stack(cls, projectors: list[Projector]) -> StackedProjector | None:
        """Stack ``projectors``, or None when their shapes differ (then project one by one)."""
        first = projectors[0]
        same = all(
            p.geodesic.shape == first.geodesic.shape
            and p.pinv.shape == first.pinv.shape
            and p.n_neighbors == first.n_neighbors
            for p in projectors
        )
        if not same:
            return None
        widths = np.cumsum([0] + [p.train.shape[1] for p in projectors])
        mask = np.zeros((len(projectors), int(widths[-1])))
        for b, (lo, hi) in enumerate(itertools.pairwise(widths)):
            mask[b, lo:hi] = 1.0
        return cls(
            mask=mask,
            train=np.hstack([p.train for p in projectors]),
            train_sq=np.stack([p.train_sq for p in projectors]),
            geodesic=np.stack([p.geodesic for p in projectors]),
            pinv=np.stack([p.pinv for p in projectors]),
            mu=np.stack([p.mu for p in projectors]),
            centre=np.stack([p.centre for p in projectors]),
            n_neighbors=first.n_neighbors,
        )

    @cached_property
    def bounds(self) -> np.ndarray:
        """The first column of each block in ``train``, then the end of the last (n_blocks + 1,)."""
        return np.append(np.argmax(self.mask > 0, axis=1), self.mask.shape[1]).astype(np.int64)

    def project(self, x: np.ndarray) -> np.ndarray:
        """Embeddings of new points, shape (m, n_blocks, n_components), from x of shape (m, n_features).

        One point (a live window read by an event or a command) takes one compiled call, equal
        to the array path to rounding (its geodesics in float32 as there).
        """
        if x.ndim != 2 or x.shape[1] != self.train.shape[1]:
            raise ValueError(f"x has shape {x.shape}, but the projectors expect (m, {self.train.shape[1]})")
        n_blocks, n = self.train_sq.shape
        k = min(self.n_neighbors, n)
        out = np.empty((x.shape[0], n_blocks, self.pinv.shape[1]))
        if x.shape[0] == 1:
            global _one_point
            if _one_point is None:
                _one_point = compile_kernel(_project_one, release_gil=False)
            point = np.ascontiguousarray(x[0], dtype=np.float64)
            arrays = (self.train, self.bounds, self.train_sq, self.geodesic, self.pinv, self.mu, self.centre)
            _one_point(point, *arrays, k, out[0])
            return out
        blocks = np.arange(n_blocks)[None, :, None]
        for lo in range(0, x.shape[0], self.chunk):
            xc = x[lo : lo + self.chunk]
            # |x_b - t_b|^2 = |x_b|^2 + (|t_b|^2 - 2 x_b . t_b): the neighbours need only the bracket.
            d2 = (xc[:, None, :] * self.mask) @ self.train.T
            d2 *= -2.0
            d2 += self.train_sq
            nn = np.argpartition(d2, k - 1, axis=2)[..., :k] if k < n else np.broadcast_to(np.arange(n), d2.shape)
            near = np.take_along_axis(d2, nn, axis=2) + ((xc * xc) @ self.mask.T)[..., None]
            nn_d = np.sqrt(np.maximum(near, 0.0)).astype(self.geodesic.dtype)
            g = (self.geodesic[blocks, nn] + nn_d[..., None]).min(axis=2).astype(np.float64)
            y = np.matmul(self.pinv, (g * g - self.mu).transpose(1, 2, 0)).transpose(2, 0, 1)
            out[lo : lo + self.chunk] = self.centre - 0.5 * y
        return out


_one_point: Any = None


def _project_one(
    point: np.ndarray,
    train: np.ndarray,
    bounds: np.ndarray,
    train_sq: np.ndarray,
    geodesic: np.ndarray,
    pinv: np.ndarray,
    mu: np.ndarray,
    centre: np.ndarray,
    k: int,
    out: np.ndarray,
) -> None:
    n_blocks, n = train_sq.shape
    n_components, n_landmarks = pinv.shape[1], pinv.shape[2]
    index = np.empty(k, np.int64)
    bracket = np.empty(k)
    g = np.empty(n_landmarks)
    for b in range(n_blocks):
        lo, hi = bounds[b], bounds[b + 1]
        own = 0.0
        for f in range(lo, hi):
            own += point[f] * point[f]
        for j in range(k):
            bracket[j] = np.inf
            index[j] = -1
        # |x_b - t_b|^2 = |x_b|^2 + (|t_b|^2 - 2 x_b . t_b): the neighbours need only the bracket.
        for i in range(n):
            dot = 0.0
            for f in range(lo, hi):
                dot += point[f] * train[i, f]
            value = train_sq[b, i] - 2.0 * dot
            if value < bracket[k - 1]:
                j = k - 1
                while j > 0 and bracket[j - 1] > value:
                    bracket[j] = bracket[j - 1]
                    index[j] = index[j - 1]
                    j -= 1
                bracket[j] = value
                index[j] = i
        for mark in range(n_landmarks):
            g[mark] = np.inf
        for j in range(k):
            d = np.float32(np.sqrt(max(bracket[j] + own, 0.0)))
            for mark in range(n_landmarks):
                through = np.float64(geodesic[b, index[j], mark] + d)
                if through < g[mark]:
                    g[mark] = through
        for c in range(n_components):
            y = 0.0
            for mark in range(n_landmarks):
                y += pinv[b, c, mark] * (g[mark] * g[mark] - mu[b, mark])
            out[b, c] = centre[b, c] - 0.5 * y
