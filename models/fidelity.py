"""How closely Adonis did what the performer did: imitation error, lag, and joint speeds.

The performer's joint angles, mapped into Adonis' joints (:class:`models.mapping.ChannelMap`:
the robot's channels, wrapped and clamped to its ranges, since a posture beyond a joint's range
is not one it can take), are compared with the robot's executed joint angles at the same
instants after removing the best constant lag: an imitation that recognizes an action once it
has seen a window of it necessarily trails the performer, and the lag says by how much.
Executed joint speeds are measured the same way against the performer's, so a transition the
robot makes faster than anything in the training motion shows.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = [
    "ActionFidelity",
    "ImitationFidelity",
    "ImitationReport",
    "imitation_fidelity",
    "imitation_report",
    "joint_speeds",
    "lagged_differences",
]


@dataclass(frozen=True)
class ActionFidelity:
    """Imitation error over the frames one action label covers.

    Attributes
    ----------
    label : str
    frames : int
    rms_deg : float
        RMS over those frames and every joint, at the overall best lag.
    """

    label: str
    frames: int
    rms_deg: float


@dataclass(frozen=True)
class ImitationFidelity:
    """The robot's executed motion against the performer's.

    Attributes
    ----------
    rms_deg : float
        RMS over frames and joints of performer minus robot, at the best lag.
    lag_s : float
        The constant delay of the robot behind the performer that minimizes ``rms_deg``.
    within_share : float
        Share of compared frames where every joint is within ``within_deg`` of the performer.
    within_deg : float
    per_joint_rms_deg : tuple of float
        One per channel of ``channels``.
    channels : tuple of str
    per_action : tuple of ActionFidelity
        By the label of the frames (e.g. the recognized action), when labels were given.
    frames : int
        Performer frames compared (those with robot motion ``lag_s`` later).
    """

    rms_deg: float
    lag_s: float
    within_share: float
    within_deg: float
    per_joint_rms_deg: tuple[float, ...]
    channels: tuple[str, ...]
    per_action: tuple[ActionFidelity, ...]
    frames: int


def _check(name: str, values: np.ndarray, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    values = np.asarray(values, dtype=np.float64)
    times = np.asarray(times, dtype=np.float64)
    if values.ndim != 2 or times.shape != (values.shape[0],):
        raise ValueError(f"{name} must be (n, n_joints) with times (n,), got {values.shape} and {times.shape}")
    if values.shape[0] < 2:
        raise ValueError(f"{name} needs at least 2 samples, got {values.shape[0]}")
    if not (np.isfinite(values).all() and np.isfinite(times).all()):
        raise ValueError(f"{name} and its times must be finite")
    if np.any(np.diff(times) <= 0):
        raise ValueError(f"{name} times must increase strictly")
    return values, times


def lagged_differences(
    reference: np.ndarray, ref_times: np.ndarray, executed: np.ndarray, exec_times: np.ndarray, lag: float
) -> tuple[np.ndarray, np.ndarray]:
    """Reference minus executed, the executed motion read ``lag`` seconds later.

    Parameters
    ----------
    reference : ndarray of shape (n, J)
        Performer joint angles (degrees), in the robot's joints.
    ref_times : ndarray of shape (n,)
        Seconds, on the same clock as ``exec_times``.
    executed : ndarray of shape (m, J)
    exec_times : ndarray of shape (m,)
    lag : float
        Seconds.

    Returns
    -------
    differences : ndarray of shape (k, J)
        At the reference frames whose lagged instant lies within the executed motion.
    index : ndarray of shape (k,)
        Those frames' indices into ``reference``.
    """
    at = ref_times + lag
    index = np.flatnonzero((at >= exec_times[0]) & (at <= exec_times[-1]))
    if index.size == 0:
        return np.zeros((0, reference.shape[1])), index
    # Linear interpolation of every joint at once (np.interp is per column).
    pos = np.searchsorted(exec_times, at[index], side="right").clip(1, len(exec_times) - 1)
    t0, t1 = exec_times[pos - 1], exec_times[pos]
    w = ((at[index] - t0) / (t1 - t0))[:, None]
    robot = executed[pos - 1] * (1 - w) + executed[pos] * w
    return reference[index] - robot, index


def imitation_fidelity(
    reference: np.ndarray,
    ref_times: np.ndarray,
    executed: np.ndarray,
    exec_times: np.ndarray,
    channels: Sequence[str] = (),
    labels: Sequence[str] | None = None,
    max_lag: float = 2.0,
    lag_step: float = 0.01,
    within_deg: float = 10.0,
) -> ImitationFidelity:
    """Imitation error of ``executed`` against ``reference`` at the best lag in ``[0, max_lag]``.

    Parameters
    ----------
    reference, ref_times : ndarray of shape (n, J) and (n,)
        The performer in the robot's joints (degrees) and the instants (seconds) of its frames.
    executed, exec_times : ndarray of shape (m, J) and (m,)
        The robot's joint angles and their instants, on the same clock.
    channels : sequence of str, optional
        Names of the J joints, for the per-joint figures.
    labels : sequence of str, optional
        One label per reference frame (e.g. the recognized action); empty labels are not grouped.
    max_lag, lag_step : float
        The lags tried, seconds. A lag needs half the reference frames compared to count.
    within_deg : float

    Returns
    -------
    ImitationFidelity
    """
    reference, ref_times = _check("reference", reference, ref_times)
    executed, exec_times = _check("executed", executed, exec_times)
    if executed.shape[1] != reference.shape[1]:
        raise ValueError(f"executed has {executed.shape[1]} joints, reference {reference.shape[1]}")
    if channels and len(channels) != reference.shape[1]:
        raise ValueError(f"channels names {len(channels)} joints, the motions have {reference.shape[1]}")
    if labels is not None and len(labels) != reference.shape[0]:
        raise ValueError(f"labels has {len(labels)} entries, reference {reference.shape[0]} frames")
    if not (max_lag >= 0 and lag_step > 0):
        raise ValueError(f"max_lag must be >= 0 and lag_step > 0, got {max_lag} and {lag_step}")
    best: tuple[float, float] | None = None
    for lag in np.arange(0.0, max_lag + lag_step / 2, lag_step):
        diff, index = lagged_differences(reference, ref_times, executed, exec_times, float(lag))
        if index.size * 2 < reference.shape[0]:
            continue
        rms = float(np.sqrt(np.mean(diff**2)))
        if best is None or rms < best[0] - 1e-12:
            best = (rms, float(lag))
    if best is None:
        raise ValueError("the executed motion overlaps less than half the reference at every lag tried")
    rms, lag = best
    diff, index = lagged_differences(reference, ref_times, executed, exec_times, lag)
    per_action: list[ActionFidelity] = []
    if labels is not None:
        frame_labels = np.asarray(labels, dtype=object)[index]
        for label in sorted({str(x) for x in frame_labels if x}):
            rows = diff[frame_labels == label]
            per_action.append(ActionFidelity(label, int(rows.shape[0]), float(np.sqrt(np.mean(rows**2)))))
    return ImitationFidelity(
        rms_deg=rms,
        lag_s=round(lag, 6),
        within_share=float(np.mean(np.all(np.abs(diff) <= within_deg, axis=1))),
        within_deg=within_deg,
        per_joint_rms_deg=tuple(float(x) for x in np.sqrt(np.mean(diff**2, axis=0))),
        channels=tuple(channels),
        per_action=tuple(per_action),
        frames=int(index.size),
    )


def joint_speeds(values: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Largest absolute velocity and acceleration of each joint of a sampled motion.

    Parameters
    ----------
    values : ndarray of shape (n, J)
        Degrees, sampled every ``dt`` seconds (n >= 3).
    dt : float

    Returns
    -------
    velocity : ndarray of shape (J,)
        Degrees per second (central differences).
    acceleration : ndarray of shape (J,)
        Degrees per second squared.
    """
    values = np.asarray(values, dtype=np.float64)
    if values.ndim != 2 or values.shape[0] < 3:
        raise ValueError(f"values must be (n >= 3, n_joints), got shape {values.shape}")
    if not dt > 0:
        raise ValueError(f"dt must be positive, got {dt}")
    velocity = np.gradient(values, dt, axis=0)
    acceleration = np.gradient(velocity, dt, axis=0)
    return np.abs(velocity).max(axis=0), np.abs(acceleration).max(axis=0)


@dataclass(frozen=True)
class ImitationReport:
    """Imitation against the performer, split by whether the recognizer named the right action.

    Attributes
    ----------
    fidelity : ImitationFidelity
    rms_right_deg, rms_wrong_deg : float or None
        Over the compared frames whose recognized label equals the true one, and the others
        (``None`` when there are none).
    wrong_share : float
        Share of the squared error on the wrong-label frames: how much of ``fidelity.rms_deg`` is
        recognition's; the rest is synthesis (right action, other shape or phase) and tracking.
    """

    fidelity: ImitationFidelity
    rms_right_deg: float | None
    rms_wrong_deg: float | None
    wrong_share: float

    def figures(self) -> dict[str, object]:
        """The JSON keys of ``primitives demo --json`` and ``bench/imitation.py``, rounded."""
        f = self.fidelity
        worst = np.argsort(f.per_joint_rms_deg)[::-1][:3]
        return {
            "imitation_rms_deg": round(f.rms_deg, 3),
            "imitation_lag_s": round(f.lag_s, 3),
            f"imitation_within_{f.within_deg:g}deg": round(f.within_share, 3),
            "imitation_rms_deg_recognized_right": _round(self.rms_right_deg),
            "imitation_rms_deg_recognized_wrong": _round(self.rms_wrong_deg),
            "imitation_error_share_recognition": round(self.wrong_share, 3),
            "imitation_worst_joints": {f.channels[i]: round(f.per_joint_rms_deg[i], 2) for i in worst if f.channels},
            "imitation_per_action": {a.label: round(a.rms_deg, 2) for a in f.per_action},
        }


def _round(x: float | None) -> float | None:
    return None if x is None else round(x, 3)


def imitation_report(
    reference: np.ndarray,
    ref_times: np.ndarray,
    executed: np.ndarray,
    exec_times: np.ndarray,
    recognized: Sequence[str] | np.ndarray,
    truth: Sequence[str] | np.ndarray,
    channels: Sequence[str] = (),
    max_lag: float = 2.0,
) -> ImitationReport:
    """:func:`imitation_fidelity` grouped by the recognized labels, and split into right and wrong frames.

    Parameters
    ----------
    reference, ref_times, executed, exec_times, channels, max_lag
        As for :func:`imitation_fidelity`.
    recognized, truth : sequence of str or ndarray of str
        Per reference frame: the action the recognizer named (base names, ``""`` before the first)
        and the true one (``""`` where unlabelled; those frames count as wrong).
    """
    recognized_arr = np.asarray(recognized, dtype=object)
    truth_arr = np.asarray(truth, dtype=object)
    if recognized_arr.shape != truth_arr.shape:
        raise ValueError(f"recognized has {recognized_arr.shape[0]} labels, truth {truth_arr.shape[0]}")
    fit = imitation_fidelity(reference, ref_times, executed, exec_times, channels, list(recognized), max_lag)
    diff, index = lagged_differences(
        np.asarray(reference, dtype=np.float64), np.asarray(ref_times, dtype=np.float64),
        np.asarray(executed, dtype=np.float64), np.asarray(exec_times, dtype=np.float64), fit.lag_s,
    )  # fmt: skip
    right = (recognized_arr[index] == truth_arr[index]) & (truth_arr[index] != "")
    squared = (diff**2).sum(axis=1)

    def rms(mask: np.ndarray) -> float | None:
        return float(np.sqrt(np.mean(diff[mask] ** 2))) if mask.any() else None

    total = float(squared.sum())
    return ImitationReport(fit, rms(right), rms(~right), float(squared[~right].sum() / total) if total > 0 else 0.0)
