"""Acclaim ASF (skeleton) and AMC (motion) readers.

AMC files from the CMU database and HDM05 have CRLF line endings, Latin-1 header comments,
frames numbered from 1 and one line per bone: ``<bone> <value> ...`` in the order of that bone's
``dof`` list in the skeleton. An ASF file supplies the dof lists; without one, the standard
CMU/Vicon skeleton's dof lists are used (both data sets in ``shared/mocap`` follow it).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from primitives.data.motion import Motion
from primitives.errors import MotionFormatError

__all__ = ["CMU_DOFS", "Skeleton", "read_amc", "read_asf"]

#: Frame rate of CMU and HDM05 AMC files, frames per second.
AMC_FPS = 120.0

#: Degrees of freedom of the CMU/Vicon skeleton, in AMC column order (SkeletonJoints.key).
CMU_DOFS: dict[str, tuple[str, ...]] = {
    "root": ("tx", "ty", "tz", "rx", "ry", "rz"),
    "lowerback": ("rx", "ry", "rz"),
    "upperback": ("rx", "ry", "rz"),
    "thorax": ("rx", "ry", "rz"),
    "lowerneck": ("rx", "ry", "rz"),
    "upperneck": ("rx", "ry", "rz"),
    "head": ("rx", "ry", "rz"),
    "rclavicle": ("ry", "rz"),
    "rhumerus": ("rx", "ry", "rz"),
    "rradius": ("rx",),
    "rwrist": ("ry",),
    "rhand": ("rx", "rz"),
    "rfingers": ("rx",),
    "rthumb": ("rx", "rz"),
    "lclavicle": ("ry", "rz"),
    "lhumerus": ("rx", "ry", "rz"),
    "lradius": ("rx",),
    "lwrist": ("ry",),
    "lhand": ("rx", "rz"),
    "lfingers": ("rx",),
    "lthumb": ("rx", "rz"),
    "rfemur": ("rx", "ry", "rz"),
    "rtibia": ("rx",),
    "rfoot": ("rx", "rz"),
    "rtoes": ("rx",),
    "lfemur": ("rx", "ry", "rz"),
    "ltibia": ("rx",),
    "lfoot": ("rx", "rz"),
    "ltoes": ("rx",),
}


@dataclass(frozen=True)
class Skeleton:
    """The parts of an ASF skeleton the project uses: each bone's degrees of freedom.

    Parameters
    ----------
    dofs : dict of str to tuple of str
        Bone name to its dof names (``"tx"``... ``"rz"``), in AMC column order.
    limits : dict of str to list of (float, float)
        Bone name to the joint limits given for its dofs, in degrees.
    name : str
        The skeleton's name.
    """

    dofs: dict[str, tuple[str, ...]]
    limits: dict[str, list[tuple[float, float]]]
    name: str = ""


def _read_lines(path: Path) -> list[str]:
    try:
        raw = path.read_bytes()
    except OSError as error:
        raise MotionFormatError(path, f"cannot be read ({error.strerror})") from None
    # Latin-1 never fails to decode; both data sets carry Latin-1 bytes in comments.
    return raw.decode("latin-1").splitlines()


def _limit(path: Path, line: str, first: bool, number: int) -> tuple[float, float]:
    """One ``(low high)`` pair of a bone's ``limits`` (``first``: the line that starts with ``limits``)."""
    text = line[len("limits") :] if first else line
    try:
        low, high = (float(v) for v in text.replace("(", " ").replace(")", " ").split())
    except ValueError:
        raise MotionFormatError(path, f"cannot read limits {line!r}", number) from None
    return low, high


def _check_dofs(path: Path, dofs: dict[str, tuple[str, ...]]) -> None:
    """A skeleton needs its root's order, and only the six known dof names."""
    if "root" not in dofs:
        raise MotionFormatError(path, "no ':root' section with an 'order' line")
    for bone_name, dof_names in dofs.items():
        unknown = [d for d in dof_names if d not in ("tx", "ty", "tz", "rx", "ry", "rz")]
        if unknown:
            raise MotionFormatError(path, f"bone {bone_name!r} has unknown dof(s) {unknown}")


def read_asf(path: str | Path) -> Skeleton:
    """Read an Acclaim ASF skeleton file.

    Parameters
    ----------
    path : str or Path
        The ``.asf`` file.

    Returns
    -------
    Skeleton
    """
    path = Path(path)
    lines = _read_lines(path)
    dofs: dict[str, tuple[str, ...]] = {}
    limits: dict[str, list[tuple[float, float]]] = {}
    name = ""
    section = ""
    bone: str | None = None
    in_limits = False
    for number, raw in enumerate(lines, start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        if line.startswith(":"):
            keyword, _, rest = line[1:].partition(" ")
            section = keyword.lower()
            if section == "name":
                name = rest.strip()
            in_limits = False
            continue
        words = line.split()
        if section == "root" and words[0].lower() == "order":
            dofs["root"] = tuple(w.lower() for w in words[1:])
        elif section == "bonedata":
            key = words[0].lower()
            if key == "begin":
                bone, in_limits = None, False
            elif key == "end":
                bone, in_limits = None, False
            elif key == "name":
                bone = words[1]
            elif key == "dof":
                if bone is None:
                    raise MotionFormatError(path, "'dof' before the bone's 'name'", number)
                dofs[bone] = tuple(w.lower() for w in words[1:])
                limits[bone] = []
            elif key == "limits" or in_limits:
                if bone is None:
                    raise MotionFormatError(path, "'limits' before the bone's 'name'", number)
                in_limits = True
                limits.setdefault(bone, []).append(_limit(path, line, key == "limits", number))
            else:
                in_limits = False
    _check_dofs(path, dofs)
    return Skeleton(dofs=dofs, limits=limits, name=name)


def _bone_values(path: Path, words: list[str], dofs: dict[str, tuple[str, ...]], number: int) -> list[float]:
    """The values of one ``<bone> v1 v2 ...`` line of an AMC frame, checked against the skeleton."""
    bone = words[0]
    line = " ".join(words)
    if bone not in dofs:
        raise MotionFormatError(path, f"bone {bone!r} is not in the skeleton", number)
    if len(words) - 1 != len(dofs[bone]):
        raise MotionFormatError(
            path,
            f"bone {bone!r} has {len(words) - 1} values, the skeleton gives it "
            f"{len(dofs[bone])} ({' '.join(dofs[bone])})",
            number,
        )
    try:
        values = [float(w) for w in words[1:]]
    except ValueError:
        raise MotionFormatError(path, f"not a number in {line[:60]!r}", number) from None
    if not all(np.isfinite(values)):
        raise MotionFormatError(path, f"non-finite value in {line[:60]!r}", number)
    return values


def _read_regular_amc(lines: list[str], dofs: dict[str, tuple[str, ...]]) -> tuple[np.ndarray, tuple[str, ...]] | None:
    """An AMC file's frames at once, when it is regular: every frame numbered in turn and listing
    the first frame's bones in its order, each with its skeleton's number of values, all finite.

    ``None`` for anything else (comment lines among the frames included); the line by line
    reader then finds and reports it. 2.5-4x faster on the CMU trials.
    """
    start = 0
    while start < len(lines) and (not lines[start].strip() or lines[start].lstrip()[:1] in ("#", ":")):
        start += 1
    body = lines[start:]
    if not body or body[0].strip() != "1" or any(line.lstrip()[:1] in ("#", ":") for line in body):
        return None
    width = next((k for k, line in enumerate(body[1:], start=1) if line.strip().isdigit()), len(body))
    bones = [line.split(maxsplit=1)[0] for line in body[1:width] if line.strip()]
    if not bones or any(bone not in dofs for bone in bones):
        return None
    # One frame is its number, then each bone's name and values: a fixed run of words.
    per_frame = 1 + sum(1 + len(dofs[bone]) for bone in bones)
    words = np.array(" ".join(body).split(), dtype=object)
    if len(words) % per_frame:
        return None
    table = words.reshape(-1, per_frame)
    n_frames = len(table)
    if list(table[:, 0]) != [str(k) for k in range(1, n_frames + 1)]:
        return None
    columns: list[int] = []
    at = 1
    for bone in bones:
        if not (table[:, at] == bone).all():
            return None
        columns += range(at + 1, at + 1 + len(dofs[bone]))
        at += 1 + len(dofs[bone])
    try:
        values = np.array(list(map(float, table[:, columns].ravel()))).reshape(n_frames, len(columns))
    except ValueError:
        return None
    if not np.isfinite(values).all():
        return None
    return values, tuple(f"{bone} {dof}" for bone in bones for dof in dofs[bone])


def read_amc(path: str | Path, skeleton: Skeleton | None = None, fps: float = AMC_FPS) -> Motion:
    """Read an Acclaim AMC motion file.

    Parameters
    ----------
    path : str or Path
        The ``.amc`` file.
    skeleton : Skeleton, optional
        Its ASF skeleton; by default the CMU/Vicon dof lists (:data:`CMU_DOFS`).
    fps : float, default=120.0
        Frame rate (AMC files do not record it).

    Returns
    -------
    Motion
        Channels ``"<bone> <dof>"`` in the order the first frame lists its bones.
    """
    path = Path(path)
    dofs = skeleton.dofs if skeleton is not None else CMU_DOFS
    lines = _read_lines(path)
    regular = _read_regular_amc(lines, dofs)
    if regular is not None:
        values, channels = regular
        return Motion(values, channels, fps, name=str(path), euler="acclaim")
    # Line by line, so that whatever is wrong is reported with its line.
    frames: list[list[float]] = []
    layout: list[tuple[str, int]] | None = None  # (bone, n values) per line of a frame
    current: list[float] = []
    seen: list[str] = []
    frame_line = 0
    expected_frame = 1

    def close_frame(at_line: int) -> None:
        nonlocal layout
        if layout is None:
            layout = [(b, len(dofs[b])) for b in seen]
        elif [b for b, _ in layout] != seen:
            missing = [b for b, _ in layout if b not in seen]
            what = f"missing bone(s) {missing}" if missing else f"bones in another order: {seen}"
            raise MotionFormatError(path, f"frame {len(frames) + 1} is incomplete: {what}", at_line)
        frames.append(current.copy())

    for number, raw in enumerate(lines, start=1):
        line = raw.strip()
        if not line or line.startswith("#") or line.startswith(":"):
            continue
        words = line.split()
        if len(words) == 1 and words[0].isdigit():
            if frame_line:
                close_frame(frame_line)
            if int(words[0]) != expected_frame:
                raise MotionFormatError(path, f"frame number {words[0]} where {expected_frame} was expected", number)
            expected_frame += 1
            current, seen, frame_line = [], [], number
            continue
        if not frame_line:
            raise MotionFormatError(path, f"data before the first frame number: {line[:40]!r}", number)
        current.extend(_bone_values(path, words, dofs, number))
        seen.append(words[0])
    if frame_line:
        close_frame(len(lines))
    if not frames or layout is None:
        raise MotionFormatError(path, "no frames")
    channels = tuple(f"{bone} {dof}" for bone, _ in layout for dof in dofs[bone])
    return Motion(np.array(frames), channels, fps, name=str(path), euler="acclaim")
