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

from dataclasses import dataclass

import numpy as np

from primitives.isomap.neighbors import pairwise_sq_distances

__all__ = ["Projector", "make_projector"]


@dataclass(frozen=True)
class Projector:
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
    """

    train: np.ndarray
    train_sq: np.ndarray
    geodesic: np.ndarray
    pinv: np.ndarray
    mu: np.ndarray
    centre: np.ndarray
    n_neighbors: int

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
