"""Figures of a vocabulary, like the paper's: embeddings coloured by unit, the data-pair weights."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from primitives.vocab.vocabulary import Vocabulary

__all__ = ["plot_vocabulary"]

# Largest matrix drawn point by point; bigger ones are shown as block averages.
_MATRIX_LIMIT = 600


def _weights(vocab: Vocabulary) -> np.ndarray:
    """Data-pair weight matrix of the body: sum over substructures of 1 / edge length, in point order."""
    n = vocab.manifest.n_points
    size = min(n, _MATRIX_LIMIT)
    block = np.minimum((np.arange(n) * size) // n, size - 1)
    out = np.zeros((size, size))
    for s in vocab.substructures:
        g = s.graph.tocoo()
        strength = 1.0 / np.maximum(g.data, 1e-12)
        np.add.at(out, (block[g.row], block[g.col]), strength / np.median(strength))
    return out


def plot_vocabulary(vocab: Vocabulary, path: str | Path) -> Path:
    """Write a PNG: one embedding panel per substructure and the body level, plus the weight matrix.

    Parameters
    ----------
    vocab : Vocabulary
    path : str or Path
        PNG file to write.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    panels = len(vocab.substructures) + 2
    cols = min(panels, 4)
    rows = int(np.ceil(panels / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 4.0 * rows), squeeze=False)
    cmap = plt.get_cmap("tab20", max(vocab.n_units, 1))
    colours = cmap(vocab.units % 20)
    views = [(s.name, s.embedding / s.scale) for s in vocab.substructures]
    views.append(("body (dims 1-2 of the concatenation)", vocab.body_embedding()))
    for ax, (name, emb) in zip(axes.ravel(), views, strict=False):
        ax.scatter(emb[:, 0], emb[:, 1] if emb.shape[1] > 1 else np.zeros(len(emb)), c=colours, s=6, linewidths=0)
        # Performance order, as in the paper's figures.
        ax.plot(emb[:, 0], emb[:, 1] if emb.shape[1] > 1 else np.zeros(len(emb)), color="0.8", lw=0.3, zorder=0)
        ax.set_title(name, fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
    ax = axes.ravel()[len(views)]
    ax.imshow(np.log1p(_weights(vocab)), cmap="Greys", interpolation="nearest")
    ax.set_title("data-pair weights (dark: strong)", fontsize=9)
    ax.set_xticks([])
    ax.set_yticks([])
    for extra in axes.ravel()[len(views) + 1 :]:
        extra.axis("off")
    handles = [
        plt.Line2D([], [], marker="o", ls="", color=cmap(u.id % 20), label=f"{u.id}: {u.name} ({u.size})")
        for u in vocab.manifest.units[:20]
    ]
    fig.legend(handles=handles, loc="lower center", ncol=min(5, len(handles)), fontsize=7, frameon=False)
    fig.suptitle(f"{vocab.n_units} action units from {vocab.manifest.n_points} segments", fontsize=11)
    fig.tight_layout(rect=(0, 0.08, 1, 0.96))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
