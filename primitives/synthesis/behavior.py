"""Behavior units and behavior primitives (paper sections 5 and 5.1).

Behavior units: spatio-temporal Isomap is applied again to the sequence of embedded segments
(the paper's second to fifth embeddings). Segments of actions performed in sequence pull
together; the last embedding is clustered, and groups whose segments keep alternating in the
performance (the phases of one behavior) are joined. Behavior primitives: a behavior unit's actions, in order,
with the transition counts between them (from the segment order). Instances link each action to
the next through pre- and post-conditions: the next action's parameters are chosen so that it
starts where the current one ends, and the remaining offset is blended out over a few frames.
A group is a *coherent* behavior only if a transition repeats within one execution (a cycle
of actions, or an action repeated); a single pass through distinct poses, like the semaphore
letters of the paper, is not.
"""

from __future__ import annotations

import itertools
import math
import warnings
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from primitives.evaluation.metrics import adjusted_rand_index
from primitives.isomap import STIsomap
from primitives.isomap.graph import DisconnectedGraphWarning
from primitives.synthesis.action import ActionPrimitive
from primitives.units.clustering import sweep_and_prune_clusters

__all__ = [
    "JOIN_SHARE",
    "BehaviorPrimitive",
    "behavior_embeddings",
    "behavior_units_of",
    "derive_behaviors",
    "link",
    "merge_adjacent",
]


def behavior_embeddings(
    embedding: np.ndarray,
    sequence: np.ndarray,
    n_iterations: int = 4,
    n_neighbors: int = 5,
    c_ctn: float = 10.0,
    c_atn: float = 10.0,
    n_components: int = 5,
) -> list[np.ndarray]:
    """The further embeddings of the segments: one per iteration (the paper's 2nd to 5th)."""
    if n_iterations < 1:
        raise ValueError(f"n_iterations must be >= 1, got {n_iterations}")
    out = []
    z = embedding
    for _ in range(n_iterations):
        iso = STIsomap(
            n_components=min(n_components, len(z) - 2),
            n_neighbors=min(n_neighbors, len(z) - 1),
            nontrivial_window=1,
            c_ctn=c_ctn,
            c_atn=c_atn,
        )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DisconnectedGraphWarning)
            z = iso.fit_transform(z, sequence=sequence)
        z = z / max(float(np.sqrt(np.maximum(iso.eigenvalues_, 0).sum())), 1e-12)
        out.append(z)
    return out


@dataclass
class BehaviorPrimitive:
    """A behavior: its actions in order and how they follow each other.

    Attributes
    ----------
    id : int
    actions : list of int
        Action unit ids, in performance order.
    transitions : ndarray of shape (n_actions, n_actions)
        Counts of action i followed by action j within the behavior.
    runs : int
        Separate executions found.
    size : int
        Segments.
    coherent : bool
        Whether it recurs (the paper's test for a behavior).
    """

    id: int
    actions: list[int]
    transitions: np.ndarray
    runs: int
    size: int
    coherent: bool

    def walk(self, n_actions: int, mode: Literal["traverse", "random"] = "traverse", seed: int = 0) -> list[int]:
        """A sequence of ``n_actions`` action unit ids through the behavior.

        ``traverse``: start at the first action and take the most frequent successor each time.
        ``random``: a random walk with the transition frequencies.
        """
        rng = np.random.default_rng(seed)
        k = len(self.actions)
        current = 0
        order = [self.actions[0]]
        for _ in range(n_actions - 1):
            row = self.transitions[current].copy()
            if row.sum() == 0:
                row = np.zeros(k)
                row[(current + 1) % k] = 1.0
            if mode == "random":
                current = int(rng.choice(k, p=row / row.sum()))
            else:
                current = int(np.argmax(row))
            order.append(self.actions[current])
        return order


def derive_behaviors(
    units: np.ndarray,
    sequence: np.ndarray,
    behavior_units: np.ndarray,
) -> list[BehaviorPrimitive]:
    """Behavior primitives from behavior units over the segment sequence.

    Parameters
    ----------
    units : ndarray of shape (n,)
        Action unit per segment (segments in performance order).
    sequence : ndarray of shape (n,)
        Sequence id per segment.
    behavior_units : ndarray of shape (n,)
        Behavior unit per segment.
    """
    out = []
    for b in range(int(behavior_units.max()) + 1):
        members = np.flatnonzero(behavior_units == b)
        if members.size == 0:
            continue
        # Runs: maximal stretches of consecutive segments of one sequence in this behavior.
        breaks = np.flatnonzero((np.diff(members) != 1) | (np.diff(sequence[members]) != 0)) + 1
        runs = np.split(members, breaks)
        counts = np.bincount(units[members], minlength=int(units.max()) + 1)
        actions = [int(a) for a in np.flatnonzero(counts >= max(1, 0.05 * members.size))]
        index = {a: i for i, a in enumerate(actions)}
        transitions = np.zeros((len(actions), len(actions)))
        repeated = False
        for run in runs:
            within = np.zeros_like(transitions)
            for s, t in itertools.pairwise(run):
                a, c = int(units[s]), int(units[t])
                if a in index and c in index:
                    within[index[a], index[c]] += 1
            # A pattern recurs within the execution: a change of action happens again, or
            # the execution is one action performed over and over (a wave). A repeated
            # "change" from a unit to itself among other actions is not one: it is two
            # different motions (two semaphore letters) that share a unit.
            changes = within.copy()
            np.fill_diagonal(changes, 0.0)
            one_action = len(run) >= 3 and len({int(units[i]) for i in run}) == 1
            repeated = repeated or bool(changes.max(initial=0) >= 2) or one_action
            transitions += within
        actions = _chain_order(actions, transitions, [int(units[r[0]]) for r in runs])
        order = [index[a] for a in actions]
        transitions = transitions[np.ix_(order, order)]
        # The paper's test: a behavior repeats a pattern within one execution (the semaphore
        # letters, spelled once, do not).
        coherent = repeated
        out.append(BehaviorPrimitive(b, actions, transitions, len(runs), int(members.size), coherent))
    return out


def _chain_order(actions: list[int], transitions: np.ndarray, run_starts: list[int]) -> list[int]:
    """Actions in performance order: from the most common run start, follow the most frequent successor."""
    index = {a: i for i, a in enumerate(actions)}
    starts = [a for a in run_starts if a in index]
    current = max(set(starts), key=starts.count) if starts else actions[0]
    order = [current]
    moves = transitions.copy()
    np.fill_diagonal(moves, 0.0)
    while len(order) < len(actions):
        row = moves[index[current]].copy()
        row[[index[a] for a in order]] = -1.0
        if row.max() <= 0:
            rest = [a for a in actions if a not in order]
            current = max(rest, key=lambda a: transitions[:, index[a]].sum())
        else:
            current = actions[int(np.argmax(row))]
        order.append(current)
    return order


#: The share of a group's crossings into another at which the two are joined (the default of
#: ``TrainerConfig.behavior_join_share``; see :func:`merge_adjacent`).
JOIN_SHARE = 0.5


def merge_adjacent(
    groups: np.ndarray, sequence: np.ndarray, share: float = JOIN_SHARE, min_switches: int = 4
) -> np.ndarray:
    """Join groups whose segments keep following one another in the performance.

    The phases of one behavior alternate; different behaviors meet only at their boundaries.
    Two groups are joined when the number of times a segment of one directly follows (or
    precedes) a segment of the other reaches ``share`` times the smaller group's size, or
    when it is at least ``min_switches`` and ``share`` times the smaller group's crossings of
    all its borders: half or more of where one group stops, the other takes over, again and
    again (a behavior whose repetitions were split into interleaved groups). Then a group that
    hardly runs on its own is a fragment of the behavior around it and joins the group it
    borders most. Joining repeats, most alternating pair first, until nothing qualifies.

    ``share = 0.5`` (``TrainerConfig.behavior_join_share``) was chosen on synthetic
    performances of seeds apart from those ``bench/behaviors.py`` reports: a behavior split
    three ways borders each of the other two parts on about half of its crossings, which 0.7
    never joined.
    """
    labels = np.unique(groups, return_inverse=True)[1].ravel()
    same = sequence[1:] == sequence[:-1]
    while True:
        k = int(labels.max()) + 1
        a, b = labels[:-1][same], labels[1:][same]
        adjacency = np.zeros((k, k))
        np.add.at(adjacency, (a, b), 1.0)
        inside = np.diag(adjacency).copy()
        np.fill_diagonal(adjacency, 0.0)
        adjacency += adjacency.T
        sizes = np.bincount(labels, minlength=k)
        borders = adjacency.sum(axis=1)
        by_size = adjacency / np.minimum(sizes[:, None], sizes[None, :])
        by_border = np.where(
            adjacency >= min_switches, adjacency / np.maximum(np.minimum.outer(borders, borders), 1), 0
        )
        ratio = np.maximum(by_size, by_border)
        i, j = (int(x) for x in np.unravel_index(int(np.argmax(ratio)), ratio.shape))
        if ratio[i, j] < share:
            # A group that hardly runs on its own (fewer steps inside it than a quarter of its
            # entries and exits) is a fragment of the behavior around it: it joins the group
            # it borders most.
            fragment = np.flatnonzero(inside < borders / 4)
            if fragment.size == 0:
                return labels
            i = int(fragment[np.argmin(inside[fragment] / borders[fragment])])
            j = int(np.argmax(adjacency[i]))
        labels = np.where(labels == j, i, labels)
        labels = np.unique(labels, return_inverse=True)[1].ravel()


def link(
    primitives: dict[int, ActionPrimitive],
    actions: list[int],
    max_step: float,
    start: np.ndarray | None = None,
    method: Literal["rbf", "shepard"] = "rbf",
) -> np.ndarray:
    """One continuous trajectory through ``actions``, each starting where the last ended.

    The next action's parameters come from :meth:`ActionPrimitive.params_for_start` (its
    pre-condition matched to the current post-condition); the offset that remains is blended
    out over enough frames that no frame-to-frame step grows by more than ``max_step / 2``.

    Returns
    -------
    ndarray of shape (n_frames, n_channels)
    """
    if not actions:
        raise ValueError("actions is empty")
    if max_step <= 0:
        raise ValueError(f"max_step must be positive, got {max_step}")
    pieces: list[np.ndarray] = []
    pose = start
    for a in actions:
        primitive = primitives[a]
        params = primitive.params_for_start(pose) if pose is not None else None
        frames = primitive.synthesize(params, method=method).frames.copy()
        if pose is not None:
            offset = pose - frames[0]
            m = max(1, math.ceil(2.0 * float(np.abs(offset).max()) / max_step))
            ramp = 1.0 - np.arange(1, min(m, len(frames)) + 1) / m
            frames[: len(ramp)] += ramp[:, None] * offset[None, :]
            if len(ramp) < m:  # a short action: keep easing the rest of the way
                frames[len(ramp) :] += (ramp[-1] if len(ramp) else 1.0) * offset[None, :]
            frames = frames[1:] if len(frames) > 1 else frames
        pieces.append(frames)
        pose = pieces[-1][-1]
    return np.vstack(pieces)


def behavior_units_of(
    embedding: np.ndarray,
    sequence: np.ndarray,
    n_iterations: int = 4,
    truth: np.ndarray | None = None,
    share: float = JOIN_SHARE,
) -> tuple[np.ndarray, np.ndarray, list[dict[str, Any]]]:
    """Iterate, cluster each embedding, and report how the groups evolve (``share``: :func:`merge_adjacent`'s).

    Returns
    -------
    units : ndarray (n,)
        Behavior unit per segment, from the last embedding.
    last : ndarray (n, d)
        The last embedding.
    history : list of dict
        Per iteration: ``iteration``, ``n_groups`` (and ``ari`` against ``truth`` if given).
    """
    history = []
    embeddings = behavior_embeddings(embedding, sequence, n_iterations)
    labels = np.zeros(len(embedding), dtype=np.int64)
    for i, z in enumerate(embeddings, start=2):
        # Fewer candidate radii than for actions: the same partitions here, at half the cost.
        labels = merge_adjacent(sweep_and_prune_clusters(z, n_candidates=24).labels, sequence, share)
        entry: dict[str, Any] = {"embedding": i, "n_groups": int(labels.max()) + 1}
        if truth is not None:
            entry["ari"] = adjusted_rand_index(truth, labels)
        history.append(entry)
    return labels, embeddings[-1], history
