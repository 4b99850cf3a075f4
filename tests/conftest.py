"""Shared fixtures: the real motion capture beside the checkout, small generated motions."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from primitives.data.synthetic import default_training_set
from primitives.kinematics.forward import ROTATION_AXES, joint_frames
from primitives.kinematics.skeleton import BoneTree
from primitives.represent.features import euler_matrices
from primitives.training.trainer import train
from primitives.vocab.vocabulary import Vocabulary

# MuJoCo picks its GL backend when it is first imported: offscreen, before any test imports it,
# so that a worker's render does not depend on which test imported mujoco first.
os.environ.setdefault("MUJOCO_GL", "egl")

MOCAP = Path(__file__).resolve().parents[1].parent / "shared" / "mocap"
CMU = MOCAP / "cmu_mocap6_exercises"
HDM05 = MOCAP / "hdm05_cut_subset"


def need(path: Path) -> Path:
    """Skip the calling test, saying why, when ``path`` (real data) is absent."""
    if not path.exists():
        pytest.skip(f"real motion capture not found at {path} (see shared/mocap/README.md)")
    return path


@pytest.fixture(scope="session")
def synthetic_vocab() -> Vocabulary:
    """The embedded default vocabulary, trained once per test run."""
    motions, ranges = default_training_set()
    return train(motions, ranges)


@pytest.fixture
def cmu() -> Path:
    return need(CMU)


@pytest.fixture
def hdm05() -> Path:
    return need(HDM05)


def write_amc(path: Path, frames: np.ndarray, bones: list[tuple[str, int]], crlf: bool = True) -> Path:
    """Write a small AMC file: ``frames`` (n, total dofs) over ``bones`` [(name, n_dofs)]."""
    nl = "\r\n" if crlf else "\n"
    lines = ["# generated for a test", ":FULLY-SPECIFIED", ":DEGREES"]
    for i, row in enumerate(frames, start=1):
        lines.append(str(i))
        col = 0
        for name, n in bones:
            lines.append(name + " " + " ".join(f"{v:.6f}" for v in row[col : col + n]))
            col += n
    path.write_bytes((nl.join(lines) + nl).encode("latin-1"))
    return path


@pytest.fixture(scope="session")
def cmu_vocab():  # type: ignore[no-untyped-def]
    """A vocabulary trained with the defaults on every CMU exercise frame (trained once)."""
    from primitives.data.loading import load_labeled
    from primitives.training.trainer import train

    data = load_labeled(need(CMU) / "segments.csv")
    return data, train(data.motions, data.ranges)


def channels_of(tree: BoneTree) -> tuple[str, ...]:
    """Every dof of ``tree`` as channels, the root's first (``"root tx"``, ..., ``"lhumerus rx"``)."""
    return tuple([f"root {d}" for d in tree.root_dofs] + [f"{b.name} {d}" for b in tree.bones for d in b.dofs])


def write_bvh(path: Path, tree: BoneTree, channels: tuple[str, ...], values: np.ndarray, root: str = "Hips") -> Path:
    """Write Acclaim angles ``values`` (n, channels) on the ASF skeleton ``tree`` as the BVH file
    of the same poses, at 120 fps: a joint per bone at the bone's start, turned by the bone's
    ``C M C^T`` as Z X Y angles, offset by its parent bone's vector; an end site per leaf."""
    index = {c: i for i, c in enumerate(channels)}

    def turn(dofs: tuple[str, ...], name: str, axis: np.ndarray) -> np.ndarray:
        present = [d for d in dofs if d.startswith("r") and f"{name} {d}" in index]
        if not present:
            return np.zeros((len(values), 3))
        motion = euler_matrices(
            values[:, [index[f"{name} {d}"] for d in present]], tuple(ROTATION_AXES[d] for d in present), "acclaim"
        )
        return Rotation.from_matrix(axis @ motion @ axis.T).as_euler("ZXY", degrees=True)

    frames = [values[:, [index[f"root {d}"] for d in ("tx", "ty", "tz")]], turn(tree.root_dofs, "root", np.eye(3))]
    lines = [
        "HIERARCHY",
        f"ROOT {root}",
        "{",
        "OFFSET 0 0 0",
        "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation",
    ]
    frames_of = dict(zip(tree.names, joint_frames(tree), strict=True))

    def emit(parent: str) -> None:
        for bone in (b for b in tree.bones if b.parent == parent):
            start = (
                np.zeros(3) if parent == "root" else tree.bone(parent).length * np.asarray(tree.bone(parent).direction)
            )
            lines.extend(
                [
                    f"JOINT {bone.name}",
                    "{",
                    "OFFSET " + " ".join(map(repr, start.tolist())),
                    "CHANNELS 3 Zrotation Xrotation Yrotation",
                ]
            )
            frames.append(turn(bone.dofs, bone.name, frames_of[bone.name]))
            if not any(b.parent == bone.name for b in tree.bones):
                end = bone.length * np.asarray(bone.direction)
                lines.extend(["End Site", "{", "OFFSET " + " ".join(map(repr, end.tolist())), "}"])
            emit(bone.name)
            lines.append("}")

    emit("root")
    lines.extend(["}", "MOTION", f"Frames: {len(values)}", f"Frame Time: {1 / 120.0!r}"])
    lines.extend(" ".join(map(repr, row.tolist())) for row in np.hstack(frames))
    path.write_text("\n".join(lines) + "\n")
    return path
