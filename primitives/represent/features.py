"""Joint angles to features under which Euclidean distance means something.

Euler angles make poor coordinates: the same pose has many angle triples (whole-turn offsets,
HDM05 carries channels of +-3000 degrees; the other Euler branch, ``(a+180, 180-b, c+180)``), and
equal angle steps are unequal rotations near gimbal lock. Each bone's rotation is therefore
turned into its rotation matrix, and the matrix entries that can vary become features: the
squared distance between two poses of a bone is then ``4 (1 - cos theta)`` for the angle
``theta`` of the relative rotation, whatever the Euler representation. Root translation and
heading (rotation about the vertical axis) are dropped, as they say where the performer stands,
not what they do; the root keeps its tilt (the world's up direction in the root frame).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from primitives.data.motion import Motion, split_channel

__all__ = ["BoneFeature", "FeatureLayout", "euler_matrices", "frame_features"]

_AXES = {"rx": 0, "ry": 1, "rz": 2}
#: The vertical axis of ASF/AMC and BVH data (y up).
UP_AXIS = 1


def euler_matrices(degrees: np.ndarray, axes: tuple[int, ...], convention: str) -> np.ndarray:
    """Rotation matrices of Euler angles (:class:`scipy.spatial.transform.Rotation`).

    This is the definition; :meth:`FeatureLayout.transform` computes the same matrices for all
    bones at once by Rodrigues' formula (tested equal), several times faster for the live
    path's single frame than one SciPy call per bone (``python bench/library_paths.py``).

    Parameters
    ----------
    degrees : ndarray of shape (n_frames, n_axes)
        Angles in the order listed.
    axes : tuple of int
        0, 1, 2 for x, y, z, per column.
    convention : {"acclaim", "bvh"}
        ``"acclaim"``: ``R = R_last ... R_first`` (rotations about the fixed axes, extrinsic);
        ``"bvh"``: ``R = R_first ... R_last`` (about the moving axes, intrinsic).

    Returns
    -------
    ndarray of shape (n_frames, 3, 3)
    """
    if convention not in ("acclaim", "bvh"):
        raise ValueError(f"convention must be 'acclaim' or 'bvh', got {convention!r}")
    degrees = np.asarray(degrees, dtype=np.float64)
    if degrees.ndim != 2 or degrees.shape[1] != len(axes) or not axes:
        raise ValueError(f"degrees has shape {degrees.shape}, expected (n_frames, {len(axes)}) for axes {axes}")
    letters = "xyz" if convention == "acclaim" else "XYZ"
    seq = "".join(letters[a] for a in axes)
    return Rotation.from_euler(seq, degrees, degrees=True).as_matrix().reshape(degrees.shape[0], 3, 3)


@dataclass(frozen=True)
class BoneFeature:
    """How one bone's channels become features.

    Attributes
    ----------
    bone : str
    columns : tuple of int
        The bone's rotation channels in the motion.
    axes : tuple of int
        Their axes (0, 1, 2 = x, y, z).
    entries : tuple of int
        Which of the 9 flattened matrix entries vary (the features), or for the root, the
        three components of the up direction.
    """

    bone: str
    columns: tuple[int, ...]
    axes: tuple[int, ...]
    entries: tuple[int, ...]

    @property
    def size(self) -> int:
        """Number of features."""
        return len(self.entries)


def _varying_entries(axes: tuple[int, ...], convention: str) -> tuple[int, ...]:
    # Entries that change under random angles; a deterministic probe.
    angles = np.random.default_rng(7).uniform(-170, 170, size=(8, len(axes)))
    flat = euler_matrices(angles, axes, convention).reshape(8, 9)
    return tuple(int(e) for e in np.flatnonzero(flat.std(axis=0) > 1e-9))


@dataclass(frozen=True)
class FeatureLayout:
    """The features of one set of bones of a channel layout.

    Build with :meth:`from_channels`; apply with :meth:`transform`.
    """

    channels: tuple[str, ...]
    convention: str
    bones: tuple[BoneFeature, ...]
    _cols: np.ndarray = field(init=False, repr=False, compare=False)
    _used: np.ndarray = field(init=False, repr=False, compare=False)
    _monomials: np.ndarray = field(init=False, repr=False, compare=False)
    _gather: np.ndarray = field(init=False, repr=False, compare=False)
    _scale: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        # Every bone padded to three axis slots (a padded slot has angle 0: the identity), so
        # all bones' matrices are built at once: the per-frame path of the live recognizer.
        b = len(self.bones)
        cols = np.zeros((b, 3), dtype=np.int64)
        used = np.zeros((b, 3), dtype=bool)
        axes = np.zeros((b, 3), dtype=np.int64)
        for i, bone in enumerate(self.bones):
            k = len(bone.columns)
            cols[i, :k], used[i, :k], axes[i, :k] = bone.columns, True, bone.axes
        unit = np.eye(3)[axes]  # (b, 3 slots, 3)
        # Cross-product matrices of the slot axes, for Rodrigues' formula.
        cross = np.zeros((b, 3, 3, 3))
        cross[..., 0, 1], cross[..., 0, 2] = -unit[..., 2], unit[..., 1]
        cross[..., 1, 0], cross[..., 1, 2] = unit[..., 2], -unit[..., 0]
        cross[..., 2, 0], cross[..., 2, 1] = -unit[..., 1], unit[..., 0]
        # The features are entries of the flattened matrices: a bone's varying entries, or for
        # the root, world up in the root frame (row UP_AXIS of R, i.e. R^T e_up, invariant to
        # heading), scaled by sqrt(2) so a tilt counts like a bone rotation of the same angle.
        gather: list[int] = []
        scale: list[float] = []
        for i, bone in enumerate(self.bones):
            if bone.bone == "root":
                gather += [9 * i + 3 * UP_AXIS + e for e in range(3)]
                scale += [np.sqrt(2.0)] * 3
            else:
                gather += [9 * i + e for e in bone.entries]
                scale += [1.0] * len(bone.entries)
        # Rodrigues: a slot's rotation is I + sin(a) K + (1 - cos(a)) K^2, linear in the basis
        # (1, cos a, sin a) with coefficient matrices (I + K^2, -K^2, K). A bone's matrix, the
        # product of its three slots, is then linear in the 27 products of one basis function
        # per slot: ``_monomials[b]`` (27, 9) holds the coefficients of the flattened matrix.
        cross2 = cross @ cross
        basis = np.stack([np.eye(3) + cross2, -cross2, cross], axis=2)  # (b, slot, basis, 3, 3)
        if self.convention == "acclaim":  # the first listed applied first: slot 2 @ slot 1 @ slot 0
            full = np.einsum("bkij,bqjl,bplm->bpqkim", basis[:, 2], basis[:, 1], basis[:, 0])
        else:
            full = np.einsum("bpij,bqjl,bklm->bpqkim", basis[:, 0], basis[:, 1], basis[:, 2])
        object.__setattr__(self, "_cols", cols)
        object.__setattr__(self, "_used", used)
        object.__setattr__(self, "_monomials", np.ascontiguousarray(full.reshape(b, 27, 9).transpose(0, 2, 1)))
        object.__setattr__(self, "_gather", np.array(gather, dtype=np.int64))
        object.__setattr__(self, "_scale", np.array(scale))

    @classmethod
    def from_channels(
        cls, channels: tuple[str, ...], bones: tuple[str, ...] | None = None, convention: str = "acclaim"
    ) -> FeatureLayout:
        """Features for ``bones`` (all bones with rotation channels by default).

        The bone named ``root`` contributes its tilt (3 features) only.
        """
        by_bone: dict[str, list[tuple[int, int]]] = {}
        for col, channel in enumerate(channels):
            bone, dof = split_channel(channel)
            if dof in _AXES:
                by_bone.setdefault(bone, []).append((col, _AXES[dof]))
        wanted = tuple(by_bone) if bones is None else bones
        missing = [b for b in wanted if b not in by_bone]
        if missing:
            raise ValueError(f"no rotation channels for bone(s) {missing} in the channel layout")
        features = []
        for bone in wanted:
            cols = tuple(c for c, _ in by_bone[bone])
            axes = tuple(a for _, a in by_bone[bone])
            entries = (0, 1, 2) if bone == "root" else _varying_entries(axes, convention)
            features.append(BoneFeature(bone, cols, axes, entries))
        return cls(tuple(channels), convention, tuple(features))

    @property
    def size(self) -> int:
        """Features per frame."""
        return sum(b.size for b in self.bones)

    def kernel_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """What :meth:`transform` computes with, for the compiled live path
        (:func:`primitives.recognize.kernels.store_features`): each bone's three angle columns
        (n_bones, 3) and which of them it has, its coefficients of the 27 products
        (n_bones, 9, 27), the flattened matrices' entries that are features and their scale."""
        return self._cols, self._used, self._monomials, self._gather, self._scale

    def transform(self, values: np.ndarray) -> np.ndarray:
        """Features of frames.

        Parameters
        ----------
        values : ndarray of shape (n_frames, n_channels)
            Joint angles in degrees, columns as in :attr:`channels`.

        Returns
        -------
        ndarray of shape (n_frames, size)
        """
        values = np.atleast_2d(values)
        if values.shape[1] != len(self.channels):
            raise ValueError(f"values has {values.shape[1]} channels, the feature layout expects {len(self.channels)}")
        n, b = values.shape[0], len(self.bones)
        angles = np.where(self._used, np.deg2rad(values[:, self._cols]), 0.0).transpose(1, 2, 0)  # (b, 3, n)
        basis = np.empty((b, 3, 3, n))  # bone, slot, (1, cos, sin), frame
        basis[:, :, 0] = 1.0
        np.cos(angles, out=basis[:, :, 1])
        np.sin(angles, out=basis[:, :, 2])
        products = basis[:, 0, :, None, None] * basis[:, 1, None, :, None] * basis[:, 2, None, None, :]
        r = self._monomials @ products.reshape(b, 27, n)  # (b, 9, n): each bone's flattened matrices
        return r.transpose(2, 0, 1).reshape(n, 9 * b)[:, self._gather] * self._scale


def frame_features(motion: Motion, bones: tuple[str, ...] | None = None) -> np.ndarray:
    """Per-frame features of ``motion`` (see :class:`FeatureLayout`), shape (n_frames, n_features)."""
    layout = FeatureLayout.from_channels(motion.channels, bones, motion.euler)
    return layout.transform(motion.values)
