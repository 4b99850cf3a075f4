"""The live recognizer's arithmetic per decision, compiled: frame features, window descriptor, nearest points.

At 120 Hz a performer's decision comes after a pause, with the caches refilled by other work,
and its cost then grows with the number of distinct calls more than with the arithmetic (the
README's "latency floor"). These kernels do one decision's arithmetic in three calls:

- :func:`store_features`: the rotation features of new frames (:class:`FeatureLayout`'s
  27 products of ``(1, cos, sin)`` per bone times its coefficient matrix), written into the
  window's ring buffer (each row twice, ``length`` rows apart); :func:`store_pose_features`
  the same for joint positions (forward kinematics on the canonical skeleton);
- :func:`describe`: the window's reduced descriptor ``vec(R @ X) @ T + std(X) @ S - b``
  (:class:`~primitives.represent.window_plan.EncoderPlan`);
- :func:`nearest`: its ``k`` nearest reference points by the same expansion of the squared
  distance as :func:`~primitives.isomap.neighbors.pairwise_sq_distances`; with the nearest
  point of every unit too (what the evidence and segments decoders weigh), in the same pass.

The evidence and segments decoders' Viterbi step over the labels is one compiled call too
(:func:`viterbi_step`): a dozen numpy calls on arrays of eight states cost more than the
arithmetic.

When an event or a command reads the window's embedding, its out-of-sample projection of one
point is compiled too (:meth:`~primitives.isomap.projection.StackedProjector.project`).

They equal the numpy paths to rounding (tested); the batch path of training keeps numpy.
Compiled on first use (:func:`~primitives.compiled.compile_kernel`), keeping the interpreter
lock: they take microseconds, and giving the lock back would let another thread in for up to
the switch interval.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from primitives.compiled import compile_kernel
from primitives.represent.features import FeatureLayout
from primitives.represent.pose import PoseLayout

__all__ = [
    "describe",
    "features_of",
    "nearest",
    "nearest_with_units",
    "pose_features",
    "relative_score",
    "store_features",
    "store_pose_features",
    "viterbi_step",
]

_kernels: dict[str, Any] = {}


def _kernel(name: str) -> Any:
    kernel = _kernels.get(name)
    if kernel is None:
        kernel = _kernels[name] = compile_kernel(globals()[f"_{name}"], release_gil=False)
    return kernel


def _checked_ring(layout: FeatureLayout | PoseLayout, frames: np.ndarray, buffer: np.ndarray, first: int) -> np.ndarray:
    """``frames`` as a C-ordered float64 array, once they, ``buffer`` and ``first`` fit ``layout``."""
    frames = np.ascontiguousarray(frames, dtype=np.float64)
    if frames.ndim != 2 or frames.shape[1] != len(layout.channels):
        raise ValueError(f"frames has shape {frames.shape}, the layout expects (n_frames, {len(layout.channels)})")
    if buffer.ndim != 2 or buffer.shape[0] % 2 or buffer.shape[1] != layout.size or buffer.dtype != np.float64:
        raise ValueError(f"buffer must be a float64 (2 L, {layout.size}) array, got {buffer.dtype} {buffer.shape}")
    if first < 0:
        raise ValueError(f"first must be >= 0, got {first}")
    return frames


def store_features(layout: FeatureLayout, frames: np.ndarray, buffer: np.ndarray, first: int) -> None:
    """The features of ``frames`` (n, n_channels) into the ring ``buffer`` (2 L, n_features).

    Frame ``i`` is the stream's frame ``first + i``; it goes to rows ``(first + i) % L`` and
    ``L`` below. Only the newest ``L`` frames are kept, so pass at most ``L``.
    """
    cols, used, monomials, gather, scale = layout.kernel_arrays()
    frames = _checked_ring(layout, frames, buffer, first)
    _kernel("store")(frames, cols, used, monomials, gather, scale, buffer, first)


def store_pose_features(layout: PoseLayout, frames: np.ndarray, buffer: np.ndarray, first: int) -> None:
    """:meth:`PoseLayout.store` compiled: the pose features of ``frames`` into the ring ``buffer``.

    The forward kinematics of :func:`~primitives.kinematics.forward.posed` and the body frame of
    :func:`~primitives.kinematics.forward.body_frame` for each frame, in one call (tested equal).
    """
    frames = _checked_ring(layout, frames, buffer, first)
    length = buffer.shape[0] // 2
    start = first + max(0, len(frames) - length)
    _kernel("pose_store")(frames[-length:], *layout.kernel_arrays(), buffer, start)


def pose_features(layout: PoseLayout, values: np.ndarray) -> np.ndarray:
    """:meth:`PoseLayout.transform` compiled, for whole motions: (n_frames, size).

    The ring kernel of :func:`store_pose_features` with a ring as long as the motion, so that
    every frame lands in its own row once (equal to the numpy path to rounding, tested).
    """
    values = np.atleast_2d(np.asarray(values, dtype=np.float64))
    n = values.shape[0]
    if n == 0:
        return np.zeros((0, layout.size))
    buffer = np.empty((2 * n, layout.size))
    store_pose_features(layout, values, buffer, 0)
    return buffer[:n].copy()


def features_of(layout: FeatureLayout | PoseLayout, values: np.ndarray) -> np.ndarray:
    """A substructure's per-frame features of joint-angle frames (n_frames, n_channels): the
    positions through :func:`pose_features` (their numpy forward kinematics cost 50-100 times
    more), the rotations through :meth:`FeatureLayout.transform` (numpy, already fast)."""
    return pose_features(layout, values) if isinstance(layout, PoseLayout) else layout.transform(values)


def describe(
    window: np.ndarray, resampling: np.ndarray, traj: np.ndarray, spread: np.ndarray, bias: np.ndarray
) -> np.ndarray:
    """The reduced descriptor (n_dims,) of ``window`` (n_frames, n_features): the plan's products."""
    if window.ndim != 2 or resampling.ndim != 2 or bias.ndim != 1:
        raise ValueError(
            f"window and resampling must be 2-d and bias 1-d, got {window.shape}, {resampling.shape}, {bias.shape}"
        )
    n_frames, n_features = window.shape
    n_samples, n_dims = resampling.shape[0], bias.shape[0]
    if (
        n_frames < 1
        or resampling.shape != (n_samples, n_frames)
        or traj.shape != (n_samples * n_features, n_dims)
        or spread.shape != (n_features, n_dims)
    ):
        raise ValueError(
            f"window {window.shape}, resampling {resampling.shape}, traj {traj.shape}, spread {spread.shape} "
            f"and bias {bias.shape} do not fit: need (n, f), (s, n), (s f, d), (f, d) and (d,) with n >= 1"
        )
    out = np.empty(n_dims)
    _kernel("describe")(window, resampling, traj, spread, bias, out)
    return out


def nearest(point: np.ndarray, columns: np.ndarray, sq: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """The ``k`` reference points nearest ``point`` (d,), nearest first.

    ``columns``: the reference points as the columns of a C-ordered (d, m) array
    (:attr:`~primitives.vocab.runtime.Reference.columns`); ``sq``: their squared norms.
    Returns their indices and squared distances (clipped at zero, as the expansion can round
    below it); of equal distances the lower index first.
    """
    _check_nearest(point, columns, sq, k)
    k = min(k, columns.shape[1])
    index, d2 = np.empty(k, np.int64), np.empty(k)
    _kernel("nearest")(point, columns, sq, index, d2, _NO_UNITS, _NO_DISTANCES)
    return index, d2


#: What :func:`nearest` passes the kernel for the units it does not ask about.
_NO_UNITS = np.empty(0, np.int64)
_NO_DISTANCES = np.empty(0)


def _check_nearest(point: np.ndarray, columns: np.ndarray, sq: np.ndarray, k: int) -> None:
    if k < 1:
        raise ValueError(f"k must be >= 1, got {k}")
    if columns.ndim != 2 or point.shape != (columns.shape[0],) or sq.shape != (columns.shape[1],) or not sq.size:
        raise ValueError(
            f"point {point.shape}, columns {columns.shape} and sq {sq.shape} do not fit: "
            "need (d,), (d, m) and (m,) with m >= 1"
        )


def nearest_with_units(
    point: np.ndarray, columns: np.ndarray, sq: np.ndarray, units: np.ndarray, n_units: int, k: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`nearest`, and the squared distance to each unit's nearest point (``units``: each
    reference point's unit, in ``0 .. n_units - 1``; ``inf`` for a unit without points), in one pass."""
    if units.shape != sq.shape or units.dtype != np.int64:
        raise ValueError(f"units must be int64 of shape {sq.shape}, got {units.dtype} {units.shape}")
    if n_units < 1 or (units.size and (units.min() < 0 or units.max() >= n_units)):
        raise ValueError(f"units must lie in 0 .. {n_units - 1}")
    _check_nearest(point, columns, sq, k)
    k = min(k, columns.shape[1])
    index, d2, by_unit = np.empty(k, np.int64), np.empty(k), np.full(n_units, np.inf)
    _kernel("nearest")(point, columns, sq, index, d2, units, by_unit)
    return index, d2, by_unit


def relative_score(by_unit: np.ndarray, label_of: np.ndarray) -> float:
    """One window's relative novelty, compiled:
    ``relative_novelty(label_distances(by_unit[None], label_of))[0]``
    (:mod:`primitives.recognize.novelty`; tested equal). ``by_unit`` (n_units,) float64, each
    unit's distance; ``label_of`` (n_units,) int64 label indices from 0, as ``unit_labels`` gives."""
    if by_unit.shape != label_of.shape or label_of.dtype != np.int64 or by_unit.dtype != np.float64:
        shapes = f"{by_unit.dtype} {by_unit.shape} and {label_of.dtype} {label_of.shape}"
        raise ValueError(f"by_unit (float64) and label_of (int64) must be (n_units,), got {shapes}")
    if label_of.size == 0 or label_of.min() < 0:
        return 0.0
    return float(_kernel("relative_score")(by_unit, label_of, int(label_of.max()) + 1))


def _relative_score(by_unit: np.ndarray, label_of: np.ndarray, n_labels: int) -> float:
    nearest = np.full(n_labels, np.inf)
    for u in range(by_unit.shape[0]):
        if by_unit[u] < nearest[label_of[u]]:
            nearest[label_of[u]] = by_unit[u]
    counted, total, least = 0, 0.0, np.inf
    for label in range(n_labels):
        if np.isfinite(nearest[label]):
            counted += 1
            total += nearest[label]
            least = min(least, nearest[label])
    if counted < 2 or total <= 0.0:
        return 0.0
    return least * counted / total


def viterbi_step(
    distances: np.ndarray,
    label_of: np.ndarray,
    cap: float,
    switch_cost: float,
    first: bool,
    t: int,
    scores: np.ndarray,
    entered: np.ndarray,
    back: np.ndarray,
) -> None:
    """One decision of the online Viterbi over ``n`` states (the labels, then ``unknown``), in place.

    The decision's evidence for a label is ``-min(d, cap)**2`` of its nearest unit
    (``distances`` (n_units,), over ``unknown_distance``; ``label_of`` (n_units,) int64, each
    unit's label), for ``unknown`` -1 (:func:`~primitives.recognize.decoding.state_scores`).
    ``first``: ``scores`` become the evidence and every state is entered at ``t``. Else each
    state stays or is entered from the best one at ``switch_cost``: ``back`` (n,) gets each
    state's predecessor, ``entered`` (n,) ``t`` where it was entered now, and ``scores`` (n,)
    the new scores; both normalized so that the best is 0. The caller checks the shapes.
    """
    _kernel("viterbi_step")(distances, label_of, cap, switch_cost, first, t, scores, entered, back)


def _viterbi_step(
    distances: np.ndarray,
    label_of: np.ndarray,
    cap: float,
    switch_cost: float,
    first: bool,
    t: int,
    scores: np.ndarray,
    entered: np.ndarray,
    back: np.ndarray,
) -> None:
    n = scores.shape[0]
    evidence = np.full(n, -np.inf)
    for u in range(distances.shape[0]):
        d = min(distances[u], cap)
        if -(d * d) > evidence[label_of[u]]:
            evidence[label_of[u]] = -(d * d)
    evidence[n - 1] = -1.0
    if first:
        for s in range(n):
            scores[s] = evidence[s]
            entered[s] = t
            back[s] = s
    else:
        best = 0
        for s in range(1, n):
            if scores[s] > scores[best]:
                best = s
        entering = scores[best] - switch_cost
        for s in range(n):
            if scores[s] >= entering:
                back[s] = s
                scores[s] = evidence[s] + scores[s]
            else:
                back[s] = best
                entered[s] = t
                scores[s] = evidence[s] + entering
    top = scores[0]
    for s in range(1, n):
        top = max(top, scores[s])
    for s in range(n):
        scores[s] -= top


def _store(
    frames: np.ndarray,
    cols: np.ndarray,
    used: np.ndarray,
    monomials: np.ndarray,
    gather: np.ndarray,
    scale: np.ndarray,
    buffer: np.ndarray,
    first: int,
) -> None:
    length = buffer.shape[0] // 2
    n_bones = cols.shape[0]
    basis = np.empty((3, 3))
    products = np.empty(27)
    flat = np.empty(9 * n_bones)
    for f in range(frames.shape[0]):
        for b in range(n_bones):
            for s in range(3):
                angle = np.deg2rad(frames[f, cols[b, s]]) if used[b, s] else 0.0
                basis[s, 0] = 1.0
                basis[s, 1] = np.cos(angle)
                basis[s, 2] = np.sin(angle)
            q = 0
            for p0 in range(3):
                for p1 in range(3):
                    for p2 in range(3):
                        products[q] = basis[0, p0] * basis[1, p1] * basis[2, p2]
                        q += 1
            for e in range(9):
                acc = 0.0
                for q in range(27):
                    acc += monomials[b, e, q] * products[q]
                flat[9 * b + e] = acc
        row = (first + f) % length
        for g in range(gather.shape[0]):
            value = flat[gather[g]] * scale[g]
            buffer[row, g] = value
            buffer[row + length, g] = value


def _describe(
    window: np.ndarray, resampling: np.ndarray, traj: np.ndarray, spread: np.ndarray, bias: np.ndarray, out: np.ndarray
) -> None:
    # The loops run along rows, the innermost over contiguous entries, so that they vectorize.
    n_frames, n_features = window.shape
    n_samples, n_dims = resampling.shape[0], bias.shape[0]
    samples = np.zeros((n_samples, n_features))
    mean = np.zeros(n_features)
    for t in range(n_frames):
        for f in range(n_features):
            mean[f] += window[t, f]
        for s in range(n_samples):
            weight = resampling[s, t]
            for f in range(n_features):
                samples[s, f] += weight * window[t, f]
    var = np.zeros(n_features)
    for f in range(n_features):
        mean[f] /= n_frames
    for t in range(n_frames):
        for f in range(n_features):
            x = window[t, f] - mean[f]
            var[f] += x * x
    for d in range(n_dims):
        out[d] = -bias[d]
    for s in range(n_samples):
        for f in range(n_features):
            sample = samples[s, f]
            row = s * n_features + f
            for d in range(n_dims):
                out[d] += sample * traj[row, d]
    for f in range(n_features):
        std = np.sqrt(var[f] / n_frames)
        for d in range(n_dims):
            out[d] += std * spread[f, d]


def _nearest(
    point: np.ndarray,
    columns: np.ndarray,
    sq: np.ndarray,
    index: np.ndarray,
    d2: np.ndarray,
    units: np.ndarray,
    by_unit: np.ndarray,
) -> None:
    # ``columns``: the reference points as columns (d, m), so the products run along rows;
    # ``units`` empty: no unit's nearest is asked for.
    k = index.shape[0]
    n_dims, m = columns.shape
    own = 0.0
    for d in range(n_dims):
        own += point[d] * point[d]
    dots = np.zeros(m)
    for d in range(n_dims):
        weight = point[d]
        for i in range(m):
            dots[i] += weight * columns[d, i]
    for j in range(k):
        d2[j] = np.inf
        index[j] = -1
    per_unit = units.shape[0] > 0
    for i in range(m):
        value = max(own - 2.0 * dots[i] + sq[i], 0.0)
        if per_unit and value < by_unit[units[i]]:
            by_unit[units[i]] = value
        if value < d2[k - 1]:
            j = k - 1
            while j > 0 and d2[j - 1] > value:
                d2[j] = d2[j - 1]
                index[j] = index[j - 1]
                j -= 1
            d2[j] = value
            index[j] = i


def _pose_store(
    frames: np.ndarray,
    cols: np.ndarray,
    axes: np.ndarray,
    joint: np.ndarray,
    parent: np.ndarray,
    length: np.ndarray,
    direction: np.ndarray,
    rcols: np.ndarray,
    raxes: np.ndarray,
    pcols: np.ndarray,
    unit: np.ndarray,
    spec: np.ndarray,
    buffer: np.ndarray,
    first: int,
) -> None:
    ring = buffer.shape[0] // 2
    n_bones = cols.shape[0]
    world = np.empty((n_bones, 3, 3))
    ends = np.empty((n_bones, 3))
    body = np.empty((n_bones, 3))
    motion, local, root = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))
    position = np.empty(3)
    for f in range(frames.shape[0]):
        frame = frames[f]
        for b in range(-1, n_bones):
            # Acclaim's R_last ... R_first of the bone's angles (b = -1: the root's), each
            # rotation about axis a applied from the left: it mixes rows (a + 1) % 3 and (a + 2) % 3.
            motion[:, :] = 0.0
            motion[0, 0] = motion[1, 1] = motion[2, 2] = 1.0
            for k in range(3):
                col, axis = (rcols[k], raxes[k]) if b < 0 else (cols[b, k], axes[b, k])
                if col < 0:
                    break
                angle = np.deg2rad(frame[col])
                c, s = np.cos(angle), np.sin(angle)
                i, j = (axis + 1) % 3, (axis + 2) % 3
                for m in range(3):
                    mi, mj = motion[i, m], motion[j, m]
                    motion[i, m] = c * mi - s * mj
                    motion[j, m] = s * mi + c * mj
            if b < 0:
                root[:, :] = motion
                for k in range(3):
                    position[k] = frame[pcols[k]] if pcols[k] >= 0 else 0.0
                continue
            # local = C M C^T; world = the parent's world @ local; the end = the start + length * world @ direction.
            p = parent[b]
            for r in range(3):
                for q in range(3):
                    acc = 0.0
                    for m in range(3):
                        for n in range(3):
                            acc += joint[b, r, m] * motion[m, n] * joint[b, q, n]
                    local[r, q] = acc
            for r in range(3):
                along = 0.0
                for q in range(3):
                    acc = 0.0
                    for m in range(3):
                        acc += (root[r, m] if p < 0 else world[p, r, m]) * local[m, q]
                    world[b, r, q] = acc
                    along += acc * direction[b, q]
                ends[b, r] = (position[r] if p < 0 else ends[p, r]) + length[b] * along
        # The heading undone: the rotation about the vertical (y) by minus the root's heading.
        angle = -np.arctan2(root[0, 2], root[2, 2])
        c, s = np.cos(angle), np.sin(angle)
        for b in range(n_bones):
            x, y, z = ends[b, 0] - position[0], ends[b, 1] - position[1], ends[b, 2] - position[2]
            body[b, 0], body[b, 1], body[b, 2] = (c * x + s * z) / unit[0], y / unit[0], (-s * x + c * z) / unit[0]
        row = (first + f) % ring
        for t in range(spec.shape[0]):
            kind, bone, base = spec[t, 0], spec[t, 1], spec[t, 2]
            for k in range(3):
                if kind == 0:
                    value = np.sqrt(2.0) * root[1, k]
                else:
                    value = body[bone, k] - (body[base, k] if base >= 0 else 0.0)
                buffer[row, 3 * t + k] = value
                buffer[row + ring, 3 * t + k] = value
