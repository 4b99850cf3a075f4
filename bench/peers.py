"""Peer methods for the side-by-side comparison (benchmark-only dependencies).

Every peer works on the project's own per-frame features (per-bone rotation matrices, or joint
positions on the canonical skeleton where a vocabulary of ``--features positions`` gives them),
so the comparison is of the methods, not of the representation. Segment peers get a whole
segment; stream peers get the same causal window the project's recognizer sees.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from primitives.isomap.neighbors import pairwise_sq_distances
from primitives.represent.pca import fit_pca
from primitives.segment.resampling import resample

__all__ = ["DTW1NN", "PCANN", "HMMPerClass", "IsomapNN", "Peer", "RawNN", "time_normalized"]


class Peer(Protocol):
    """What the comparison asks of a peer method: a name, ``fit``, ``predict`` and ``scored``.

    ``scored`` gives the labels and each input's novelty by the method's own measure (the
    nearest training distance, or the negative log-likelihood per frame): the higher, the less
    like anything in training. Its AUROC against unseen classes is threshold-free.
    """

    name: str

    def fit(self, x: Any, y: np.ndarray) -> Any: ...

    def predict(self, x: Any) -> np.ndarray: ...

    def scored(self, x: Any) -> tuple[np.ndarray, np.ndarray]: ...


def time_normalized(frames: list[np.ndarray], n: int = 16) -> np.ndarray:
    """Segments (each (T, F)) resampled to n frames and flattened: the classic segment vector."""
    return np.array([resample(f, n).ravel() for f in frames])


class RawNN:
    """1-nearest neighbour on given vectors."""

    name = "raw 1-NN"

    def fit(self, x: np.ndarray, y: np.ndarray) -> RawNN:
        self.x, self.y, self.sq = x, np.asarray(y), np.einsum("ij,ij->i", x, x)
        return self

    def predict(self, x: np.ndarray) -> np.ndarray:
        return self.scored(x)[0]

    def scored(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        d = pairwise_sq_distances(x, self.x, self.sq)
        nearest = np.argmin(d, axis=1)
        return self.y[nearest], np.sqrt(d[np.arange(len(x)), nearest])


class PCANN(RawNN):
    """PCA primitives (Fod, Matarić & Jenkins 2002): PCA of time-normalized segments, then 1-NN."""

    name = "PCA primitives + 1-NN"

    def __init__(self, components: int = 40) -> None:
        self.components = components

    def fit(self, x: np.ndarray, y: np.ndarray) -> PCANN:
        self.mean, self.axes = fit_pca(x, self.components, 0.99)
        return super().fit(self.transform(x), y)  # type: ignore[return-value]

    def transform(self, x: np.ndarray) -> np.ndarray:
        return (x - self.mean) @ self.axes

    def scored(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return super().scored(self.transform(x))


class IsomapNN(RawNN):
    """scikit-learn Isomap (its transform for new points), then 1-NN in the embedding."""

    name = "scikit-learn Isomap + 1-NN"

    def __init__(self, n_neighbors: int = 7, n_components: int = 10) -> None:
        self.n_neighbors, self.n_components = n_neighbors, n_components

    def fit(self, x: np.ndarray, y: np.ndarray) -> IsomapNN:
        from sklearn.manifold import Isomap

        self.iso = Isomap(n_neighbors=min(self.n_neighbors, len(x) - 1), n_components=self.n_components)
        return super().fit(self.iso.fit_transform(x), y)  # type: ignore[return-value]

    def scored(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return super().scored(self.iso.transform(x))


class DTW1NN:
    """1-NN under multivariate dynamic time warping (dtaidistance, C implementation)."""

    name = "DTW 1-NN"

    def __init__(self, step: int = 4, window: float = 0.25) -> None:
        self.step, self.window = step, window

    def fit(self, frames: list[np.ndarray], y: np.ndarray) -> DTW1NN:
        self.train = [np.ascontiguousarray(f[:: self.step], dtype=np.double) for f in frames]
        self.y = np.asarray(y)
        return self

    def predict(self, frames: list[np.ndarray]) -> np.ndarray:
        return self.scored(frames)[0]

    def scored(self, frames: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        from dtaidistance import dtw_ndim

        out, novelty = [], []
        for f in frames:
            q = np.ascontiguousarray(f[:: self.step], dtype=np.double)
            d = [
                dtw_ndim.distance_fast(q, t, window=max(2, int(self.window * max(len(q), len(t)))), use_pruning=True)
                for t in self.train
            ]
            out.append(self.y[int(np.argmin(d))])
            novelty.append(min(d))
        return np.array(out), np.array(novelty)


class HMMPerClass:
    """One Gaussian HMM per class on PCA-reduced frames; classify by log-likelihood (hmmlearn)."""

    name = "HMM per class"

    def __init__(self, states: int = 4, dims: int = 12, step: int = 2) -> None:
        self.states, self.dims, self.step = states, dims, step

    def fit(self, frames: list[np.ndarray], y: np.ndarray) -> HMMPerClass:
        from hmmlearn.hmm import GaussianHMM

        stacked = np.vstack(frames)
        self.mean, self.axes = fit_pca(stacked, self.dims, 1.0)
        self.labels = sorted(set(np.asarray(y).tolist()))
        self.models = {}
        for label in self.labels:
            seqs = [self._reduce(f) for f, c in zip(frames, y, strict=True) if c == label]
            model = GaussianHMM(self.states, covariance_type="diag", n_iter=20, random_state=0, min_covar=1e-3)
            model.fit(np.vstack(seqs), [len(s) for s in seqs])
            self.models[label] = model
        return self

    def _reduce(self, f: np.ndarray) -> np.ndarray:
        return (f[:: self.step] - self.mean) @ self.axes

    def predict(self, frames: list[np.ndarray]) -> np.ndarray:
        return self.scored(frames)[0]

    def scored(self, frames: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        out, novelty = [], []
        for f in frames:
            r = self._reduce(f)
            scores = {label: m.score(r) for label, m in self.models.items()}
            best = max(scores, key=lambda k: scores[k])
            out.append(best)
            novelty.append(-scores[best] / len(r))
        return np.array(out), np.array(novelty)
