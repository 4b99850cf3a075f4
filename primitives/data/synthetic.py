"""A synthetic performer for an Adonis-like upper body (20 DOF, 7 per arm), with ground truth.

The embedded default, so that a vocabulary can be trained on any machine. It performs the kinds
of motion of the paper's data set (section 6.1): arm waving of several kinds, left and right
punches in four phases (assume posture, reach back, punch, return), hand circles, a dance, and
semaphore letters spelling "animate" once. Every behavior starts from the rest pose; between
behaviors the performer relaxes back to it (frames outside every segment). Every instance
varies in amplitude, speed and noise.

Joint conventions (degrees), shared with the Adonis model in ``models/``:
``waist``/``neck`` rx forward bend, ry twist (left positive), rz side bend; ``*shoulder`` rx
flexion (arm forward and up), ry inward rotation, rz abduction (arm out to the side);
``*elbow`` rx flexion (0 straight); ``*wrist`` rx flexion, ry pronation, rz deviation.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from primitives.data.motion import Motion
from primitives.segment.spans import TrainingRange

__all__ = ["ADONIS_CHANNELS", "Performance", "PerformedAction", "default_training_set", "perform"]

#: The 20 channels of the synthetic performer and of the Adonis robot.
ADONIS_CHANNELS: tuple[str, ...] = (
    "waist rx", "waist ry", "waist rz",
    "neck rx", "neck ry", "neck rz",
    "lshoulder rx", "lshoulder ry", "lshoulder rz", "lelbow rx", "lwrist rx", "lwrist ry", "lwrist rz",
    "rshoulder rx", "rshoulder ry", "rshoulder rz", "relbow rx", "rwrist rx", "rwrist ry", "rwrist rz",
)  # fmt: skip
_INDEX = {c: i for i, c in enumerate(ADONIS_CHANNELS)}

#: Frame rate of the synthetic performance, frames per second.
FPS = 60.0

REST = {"lshoulder rz": 12.0, "rshoulder rz": 12.0, "lelbow rx": 15.0, "relbow rx": 15.0}
GUARD = {  # hands in front of the chest
    "lshoulder rx": 45.0, "lshoulder rz": 20.0, "lelbow rx": 110.0,
    "rshoulder rx": 45.0, "rshoulder rz": 20.0, "relbow rx": 110.0,
}  # fmt: skip


def _pose(**angles: float) -> np.ndarray:
    p = np.zeros(len(ADONIS_CHANNELS))
    for name, value in angles.items():
        p[_INDEX[name.replace("_", " ")]] = value
    return p


def _named(d: dict[str, float]) -> np.ndarray:
    p = np.zeros(len(ADONIS_CHANNELS))
    for name, value in d.items():
        p[_INDEX[name]] = value
    return p


_REST, _GUARD = _named(REST), _named(GUARD)


def _smooth(u: np.ndarray) -> np.ndarray:
    return 0.5 - 0.5 * np.cos(np.pi * np.clip(u, 0, 1))


def _blend(a: np.ndarray, b: np.ndarray, u: np.ndarray) -> np.ndarray:
    return a[None, :] + _smooth(u)[:, None] * (b - a)[None, :]


Action = Callable[[np.ndarray, float, np.ndarray], np.ndarray]
"""An action: (phase u in [0, 1] per frame, amplitude, start pose) -> frames (n, 20)."""


def _wave(side: str, high: bool) -> Action:
    s = side

    def act(u: np.ndarray, amp: float, start: np.ndarray) -> np.ndarray:
        raised = _REST.copy()
        raised[_INDEX[f"{s}shoulder rz"]] = 150.0 if high else 80.0
        raised[_INDEX[f"{s}shoulder rx"]] = 10.0 if high else 40.0
        raised[_INDEX[f"{s}elbow rx"]] = 40.0
        out = _blend(start, raised, u / 0.25)
        swing = np.sin(2 * np.pi * 2 * np.clip((u - 0.25) / 0.75, 0, 1)) * amp
        out[:, _INDEX[f"{s}elbow rx"]] += 35.0 * swing * (u > 0.25)
        out[:, _INDEX[f"{s}wrist rz"]] += 20.0 * swing * (u > 0.25)
        return out

    return act


def _wave_both(u: np.ndarray, amp: float, start: np.ndarray) -> np.ndarray:
    up = _REST.copy()
    for s in "lr":
        up[_INDEX[f"{s}shoulder rz"]] = 160.0
        up[_INDEX[f"{s}elbow rx"]] = 20.0
    out = _blend(start, up, u / 0.25)
    swing = np.sin(2 * np.pi * 2 * np.clip((u - 0.25) / 0.75, 0, 1)) * amp * (u > 0.25)
    out[:, _INDEX["lshoulder rz"]] -= 25 * swing
    out[:, _INDEX["rshoulder rz"]] -= 25 * swing
    out[:, _INDEX["waist rz"]] += 10 * swing
    return out


def _to(target: np.ndarray) -> Action:
    def act(u: np.ndarray, amp: float, start: np.ndarray) -> np.ndarray:
        return _blend(start, start + amp * (target - start), u)

    return act


def _stance(side: str) -> np.ndarray:
    """The fighting posture of a punch with ``side``: hands in front of the chest, that side leading."""
    s = side
    twist = 1.0 if side == "r" else -1.0
    guard = _GUARD.copy()
    guard[_INDEX[f"{s}shoulder rx"]] = 65.0  # the lead fist further forward
    guard[_INDEX[f"{s}elbow rx"]] = 85.0
    guard[_INDEX["waist ry"]] = -12.0 * twist  # the lead shoulder turned forward
    return guard


def _punch_phases(side: str) -> list[tuple[str, Action]]:
    s, o = side, "r" if side == "l" else "l"
    twist = 1.0 if side == "r" else -1.0  # the torso turns into the punch
    guard = _stance(side)
    back = guard.copy()
    back[_INDEX[f"{s}shoulder rx"]] = -20.0
    back[_INDEX[f"{s}elbow rx"]] = 130.0
    back[_INDEX["waist ry"]] = -15.0 * twist
    hit = guard.copy()
    hit[_INDEX[f"{s}shoulder rx"]] = 90.0
    hit[_INDEX[f"{s}shoulder rz"]] = 5.0
    hit[_INDEX[f"{s}elbow rx"]] = 5.0
    hit[_INDEX[f"{s}wrist ry"]] = 80.0
    hit[_INDEX["waist ry"]] = 20.0 * twist
    hit[_INDEX[f"{o}elbow rx"]] = 120.0
    name = "left" if side == "l" else "right"
    return [
        (f"assume_posture_{name}", _to(guard)),
        (f"reach_back_{name}", _to(back)),
        (f"punch_{name}", _to(hit)),
        (f"return_{name}", _to(guard)),
    ]


def _circle(side: str) -> Action:
    s = side

    def act(u: np.ndarray, amp: float, start: np.ndarray) -> np.ndarray:
        centre = _REST.copy()
        centre[_INDEX[f"{s}shoulder rx"]] = 70.0
        centre[_INDEX[f"{s}shoulder rz"]] = 40.0
        centre[_INDEX[f"{s}elbow rx"]] = 10.0
        out = _blend(start, centre, u / 0.2)
        angle = 2 * np.pi * 2 * np.clip((u - 0.2) / 0.8, 0, 1)
        on = (u > 0.2).astype(float)
        out[:, _INDEX[f"{s}shoulder rx"]] += 30 * amp * np.sin(angle) * on
        out[:, _INDEX[f"{s}shoulder rz"]] += 30 * amp * (1 - np.cos(angle)) * on
        return out

    return act


def _dance_step(k: int) -> Action:
    # Four moves of a simple dance: arms out, arms crossed, hands to the head, hips sway.
    poses = [
        _REST + _pose(lshoulder_rx=90, rshoulder_rx=90, lelbow_rx=-15, relbow_rx=-15),
        _REST + _pose(lshoulder_rx=80, rshoulder_rx=80, lshoulder_ry=50, rshoulder_ry=50, lelbow_rx=60, relbow_rx=60),
        _REST + _pose(lshoulder_rz=110, rshoulder_rz=110, lelbow_rx=120, relbow_rx=120, neck_rx=-10),
        _REST + _pose(waist_rz=15, waist_ry=10, lshoulder_rz=30, rshoulder_rz=30, lelbow_rx=80, relbow_rx=80),
    ]
    target = poses[k]

    def act(u: np.ndarray, amp: float, start: np.ndarray) -> np.ndarray:
        out = _blend(start, start + amp * (target - start), u / 0.6)
        out[:, _INDEX["waist rz"]] += 6 * np.sin(2 * np.pi * u) * amp
        return out

    return act


# Semaphore: each letter is two arm directions (degrees of abduction, positive up), held.
_SEMAPHORE = {
    "a": (-45, -90 + 0),
    "n": (-135, -45),
    "i": (-45, 135 - 90),
    "m": (-45, -135),
    "t": (45, 90),
    "e": (-90, 45),
}


def _semaphore(letter: str) -> Action:
    left, right = _SEMAPHORE[letter]
    target = _REST.copy()
    target[_INDEX["lshoulder rz"]] = 90 + left
    target[_INDEX["rshoulder rz"]] = 90 + right
    target[_INDEX["lelbow rx"]] = 0.0
    target[_INDEX["relbow rx"]] = 0.0

    def act(u: np.ndarray, amp: float, start: np.ndarray) -> np.ndarray:
        return _blend(start, target, u / 0.5)

    return act


def _relax(u: np.ndarray, amp: float, start: np.ndarray) -> np.ndarray:
    return _blend(start, _REST, u)


#: Seconds the performer takes to relax to the rest pose between behaviors.
RELAX_SECONDS = 0.8


@dataclass(frozen=True)
class _Behavior:
    name: str
    cycle: list[tuple[str, Action, float]]  # (label, action, seconds), repeated
    intro: tuple[tuple[str, Action, float], ...] = ()  # performed once, before the cycles


def _behaviors() -> dict[str, _Behavior]:
    punch_l = [(n, a, d) for (n, a), d in zip(_punch_phases("l"), (0.7, 0.5, 0.35, 0.6), strict=True)]
    punch_r = [(n, a, d) for (n, a), d in zip(_punch_phases("r"), (0.7, 0.5, 0.35, 0.6), strict=True)]
    return {
        "wave_right_high": _Behavior("wave_right_high", [("wave_right_high", _wave("r", True), 2.0)]),
        "wave_left_low": _Behavior("wave_left_low", [("wave_left_low", _wave("l", False), 2.0)]),
        "wave_both": _Behavior("wave_both", [("wave_both", _wave_both, 2.0)]),
        "punch_left": _Behavior("punch_left", punch_l[1:], (punch_l[0],)),
        "punch_right": _Behavior("punch_right", punch_r[1:], (punch_r[0],)),
        "circle_right": _Behavior("circle_right", [("circle_right", _circle("r"), 2.2)]),
        "dance": _Behavior("dance", [(f"dance_{k + 1}", _dance_step(k), 0.8) for k in range(4)]),
        "semaphore": _Behavior(
            "semaphore", [(f"semaphore_{c}_{i}", _semaphore(c), 0.9) for i, c in enumerate("animate")]
        ),
    }


#: The default performance: behaviors in order with their repetitions.
PROGRAM: tuple[tuple[str, int], ...] = (
    ("wave_right_high", 4), ("punch_left", 5), ("circle_right", 4), ("wave_both", 4),
    ("punch_right", 5), ("dance", 4), ("semaphore", 1), ("wave_left_low", 4),
    ("punch_left", 4), ("wave_right_high", 2), ("punch_right", 4), ("dance", 2),
)  # fmt: skip


class PerformedAction(NamedTuple):
    """One labelled action of a synthetic performance: frames ``start:stop`` (0-based, half open)."""

    start: int
    stop: int
    action: str
    behavior: str
    instance: int


@dataclass(frozen=True)
class Performance:
    """A synthetic performance with its ground truth.

    Attributes
    ----------
    motion : Motion
    actions : list of PerformedAction
        The actions, in order. The frames between behaviors, where the performer relaxes to
        the rest pose, belong to no segment, so each behavior instance is a separate
        contiguous stretch of training segments (like a take of a capture session).
    """

    motion: Motion
    actions: list[PerformedAction]

    def frame_labels(self) -> np.ndarray:
        """Action label per frame; ``""`` while the performer relaxes between behaviors."""
        out = np.full(self.motion.n_frames, "", dtype=object)
        for a in self.actions:
            out[a.start : a.stop] = a.action
        return out

    def ranges(self, motion: int = 0) -> list[TrainingRange]:
        """The segments as labelled training ranges."""
        return [TrainingRange(motion, a.start, a.stop, a.action) for a in self.actions]


def perform(
    program: tuple[tuple[str, int], ...] = PROGRAM,
    seed: int = 0,
    amplitude: float = 0.15,
    speed: float = 0.15,
    noise_degrees: float = 0.7,
    fps: float = FPS,
    name: str | None = None,
) -> Performance:
    """Generate a performance.

    Parameters
    ----------
    program : tuple of (behavior, repetitions)
    seed : int
    amplitude, speed : float
        Relative spread of each instance's amplitude and duration (uniform, +-).
    noise_degrees : float
        Standard deviation of per-frame joint noise (smoothed).
    fps : float
    """
    rng = np.random.default_rng(seed)
    behaviors = _behaviors()
    pose = _REST.copy()
    frames: list[np.ndarray] = []
    actions: list[PerformedAction] = []
    count = 0
    for instance, (behavior_name, repetitions) in enumerate(program):
        if behavior_name not in behaviors:
            raise ValueError(f"program: unknown behavior {behavior_name!r} (known: {sorted(behaviors)})")
        behavior = behaviors[behavior_name]
        steps: list[tuple[str | None, Action, float]] = [*behavior.intro, *(behavior.cycle * repetitions)]
        for label, action, seconds in [*steps, (None, _relax, RELAX_SECONDS)]:
            n = max(4, round(seconds * fps * (1 + rng.uniform(-speed, speed))))
            u = np.linspace(0.0, 1.0, n)
            amp = 1.0 + rng.uniform(-amplitude, amplitude)
            out = action(u, amp, pose)
            frames.append(out)
            if label is not None:  # relaxing between behaviors is no action of the vocabulary
                actions.append(PerformedAction(count, count + n, label, behavior_name, instance))
            count += n
            pose = out[-1]
    values = np.vstack(frames)
    kernel = np.exp(-0.5 * (np.arange(-6, 7) / 2.5) ** 2)
    kernel /= kernel.sum()
    noise = rng.normal(scale=noise_degrees, size=values.shape)
    # Smoothed noise, rescaled so its per-frame standard deviation is noise_degrees.
    noise = np.apply_along_axis(lambda c: np.convolve(c, kernel, mode="same"), 0, noise) / np.sqrt(np.sum(kernel**2))
    motion = Motion(values + noise, ADONIS_CHANNELS, fps, name=name or f"synthetic-performance-{seed}")
    return Performance(motion, actions)


def default_training_set(
    seed: int = 0, n_performances: int = 2, fps: float = FPS
) -> tuple[list[Motion], list[TrainingRange]]:
    """The embedded default training data: synthetic performances and their action segments.

    Two performances by default, so that every action has instances from more than one
    performance (as real training data has from several trials or actors); ``fps`` is their
    frame rate.
    """
    motions, ranges = [], []
    for k in range(n_performances):
        performance = perform(seed=seed + k, fps=fps)
        motions.append(performance.motion)
        ranges.extend(performance.ranges(motion=k))
    return motions, ranges
