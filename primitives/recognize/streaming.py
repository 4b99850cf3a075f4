"""The live recognizer's per-frame state: features of the newest frames and their window's descriptor.

A frame is only stored; its features are evaluated when a window is read, for all frames
pushed since at once, so the frames between decisions cost next to nothing. One decision costs
that feature evaluation and the three small matrix products of the vocabulary's
:class:`~primitives.represent.window_plan.EncoderPlan`, each one compiled call
(:mod:`primitives.recognize.kernels`). Windows shorter than ``length`` (the first frames of a
stream) take the same products with the resampling matrix of their own length. The result
equals the batch path (``Vocabulary.window_points``) to rounding.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from primitives.recognize.kernels import describe, store_features, store_pose_features
from primitives.represent.pose import PoseLayout
from primitives.represent.window_plan import resample_matrix
from primitives.vocab.vocabulary import Vocabulary

__all__ = ["WindowEncoder", "points_together"]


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
        self._point_slices = plan.point_slices
        self._resampling, self._traj, self._spread, self._bias = plan.resampling, plan.traj, plan.spread, plan.bias
        # Each frame is written twice, L rows apart, so the last L frames are always one slice.
        self._buffer = np.zeros((2 * self.length, plan.spread.shape[0]))
        self._count = 0
        # Blocks of frames pushed whose features are not in the buffer yet, and their rows.
        self._pending: list[np.ndarray] = []
        self._pending_rows = 0

    @property
    def frames(self) -> int:
        """Frames pushed since the last reset."""
        return self._count

    def reset(self) -> None:
        """Forget the stream so far."""
        self._count = 0
        self._pending.clear()
        self._pending_rows = 0

    def push(self, frame: np.ndarray) -> None:
        """Add one frame (n_channels,) of joint angles (already validated)."""
        self.extend(np.array(frame, dtype=np.float64)[None, :])

    def extend(self, frames: np.ndarray, evaluate: bool = True) -> None:
        """Add frames (n_frames, n_channels) of joint angles (already validated), oldest first.

        The array is kept, not copied, until the features are evaluated: do not modify it.
        ``evaluate=False``: never evaluate here, even when a whole window waits (for
        :func:`points_together`, which evaluates several encoders' frames at once).
        """
        self._pending.append(frames)
        self._pending_rows += frames.shape[0]
        self._count += frames.shape[0]
        if evaluate and self._pending_rows >= self.length:
            self._evaluate()

    def _take_pending(self) -> np.ndarray | None:
        """The frames whose features are not in the buffer yet (the newest ``length`` of them
        only: the others would be overwritten), removed from the pending list."""
        if not self._pending:
            return None
        frames = self._pending[0] if len(self._pending) == 1 else np.concatenate(self._pending)
        self._pending.clear()
        self._pending_rows = 0
        return frames[-self.length :]

    def _evaluate(self) -> None:
        """Features of the pending frames, all at once, into the buffer (one compiled call)."""
        frames = self._take_pending()
        if frames is not None:
            if isinstance(self.layout, PoseLayout):
                store_pose_features(self.layout, frames, self._buffer, self._count - len(frames))
            else:
                store_features(self.layout, frames, self._buffer, self._count - len(frames))

    def window(self) -> np.ndarray:
        """Features of the current window (min(frames, length), n_features), oldest first."""
        if self._count == 0:
            raise ValueError("no frame pushed yet")
        self._evaluate()
        if self._count < self.length:
            return self._buffer[: self._count]
        start = self._count % self.length
        return self._buffer[start : start + self.length]

    def _resampling_of(self, frames: int) -> np.ndarray:
        """The resampling matrix of a window of ``frames`` frames (short ones: the first of a stream)."""
        return self._resampling if frames == self.length else resample_matrix(frames, self._resampling.shape[0])

    def point(self) -> np.ndarray:
        """The current window's reduced descriptor, all substructures side by side (n_dims,)."""
        x = self.window()
        return describe(x, self._resampling_of(x.shape[0]), self._traj, self._spread, self._bias)

    def split(self, point: np.ndarray) -> list[np.ndarray]:
        """A descriptor of :meth:`point` as one (1, p_s) array per substructure."""
        return [point[None, ps] for ps in self._point_slices]

    def points(self) -> list[np.ndarray]:
        """The current window's reduced descriptor, one (1, p_s) array per substructure."""
        return self.split(self.point())


def points_together(encoders: Sequence[WindowEncoder]) -> list[np.ndarray]:
    """The current windows' reduced descriptors of several encoders of one vocabulary and window
    length, one (n_encoders, p_s) array per substructure (row ``i``: ``encoders[i].points()``).

    The frames waiting in each take the compiled feature evaluation, and the windows of one
    length go through the plan's products as one stack, so that many performers' decisions
    cost little more than one. Equal to each encoder's :meth:`WindowEncoder.points` to rounding.
    """
    if not encoders:
        raise ValueError("encoders is empty: pass at least one")
    first = encoders[0]
    for e in encoders:
        if e.vocab is not first.vocab or e.length != first.length:
            raise ValueError("encoders must share one vocabulary and one window length")
        if e.frames == 0:
            raise ValueError("no frame pushed yet")
    for e in encoders:
        e._evaluate()
    body = np.empty((len(encoders), first._bias.shape[0]))
    # The windows by their length: full ones, and the short ones of streams that just began.
    by_length: dict[int, list[int]] = {}
    for i, e in enumerate(encoders):
        by_length.setdefault(min(e.frames, e.length), []).append(i)
    for n_frames, members in by_length.items():
        x = np.stack([encoders[i].window() for i in members])  # (n_members, n_frames, n_features)
        stacked = (first._resampling_of(n_frames) @ x).reshape(len(members), -1) @ first._traj
        body[members] = stacked + x.std(axis=1) @ first._spread - first._bias
    return [body[:, ps] for ps in first._point_slices]
