"""The live recognizer's per-frame state: features of the newest frames and their window's descriptor.

A frame is only stored; its features are evaluated when a window is read, for all frames
pushed since at once, so the frames between decisions cost next to nothing. One decision costs
that feature evaluation and the three small matrix products of the vocabulary's
:class:`~primitives.represent.window_plan.EncoderPlan`. Windows
shorter than ``length`` (the first frames of a stream) use
:func:`~primitives.represent.descriptors.window_descriptors` itself. The result equals the batch
path (``Vocabulary.window_points``) to rounding.
"""

from __future__ import annotations

import numpy as np

from primitives.vocab.vocabulary import Vocabulary

__all__ = ["WindowEncoder"]


class WindowEncoder:
    """Reduced descriptors, per substructure, of the window of ``length`` frames ending at the newest.

    Parameters
    ----------
    vocab : Vocabulary
    length : int, optional
        Window length in frames; default the vocabulary's ``window_frames``.
    """

    def __init__(self, vocab: Vocabulary, length: int | None = None) -> None:
        self.vocab = vocab
        self.length = int(length if length is not None else vocab.manifest.window_frames)
        plan = vocab.runtime.encoder_plan(self.length)  # refuses a length below 1
        self.layout = plan.layout
        self._feature_slices, self._point_slices = plan.feature_slices, plan.point_slices
        self._resampling, self._traj, self._spread, self._bias = plan.resampling, plan.traj, plan.spread, plan.bias
        # Each frame is written twice, L rows apart, so the last L frames are always one slice.
        self._buffer = np.zeros((2 * self.length, plan.spread.shape[0]))
        self._count = 0
        # Frames pushed whose features are not in the buffer yet (at most ``length``).
        self._pending: list[np.ndarray] = []

    @property
    def frames(self) -> int:
        """Frames pushed since the last reset."""
        return self._count

    def reset(self) -> None:
        """Forget the stream so far."""
        self._count = 0
        self._pending.clear()

    def push(self, frame: np.ndarray) -> None:
        """Add one frame (n_channels,) of joint angles (already validated)."""
        self._pending.append(np.array(frame, dtype=np.float64))
        self._count += 1
        if len(self._pending) >= self.length:
            self._evaluate()

    def _evaluate(self) -> None:
        """Features of the pending frames, all at once, into the buffer."""
        if not self._pending:
            return
        rows = self.layout.transform(np.stack(self._pending))
        at = (self._count - len(rows) + np.arange(len(rows))) % self.length
        self._buffer[at] = rows
        self._buffer[at + self.length] = rows
        self._pending.clear()

    def window(self) -> np.ndarray:
        """Features of the current window (min(frames, length), n_features), oldest first."""
        if self._count == 0:
            raise ValueError("no frame pushed yet")
        self._evaluate()
        if self._count < self.length:
            return self._buffer[: self._count]
        start = self._count % self.length
        return self._buffer[start : start + self.length]

    def points(self) -> list[np.ndarray]:
        """The current window's reduced descriptor, one (1, p_s) array per substructure."""
        x = self.window()
        if x.shape[0] < self.length:
            feats = [x[:, fs] for fs in self._feature_slices]
            return self.vocab.window_points(feats, np.array([x.shape[0] - 1]), self.length)
        reduced = (self._resampling @ x).reshape(-1) @ self._traj + x.std(axis=0) @ self._spread - self._bias
        return [reduced[None, ps] for ps in self._point_slices]
