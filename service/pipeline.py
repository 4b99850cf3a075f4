"""One performer's processing, without any networking: frames in, events and commands out.

ordering (:mod:`service.ordering`) -> Kalman filter (:mod:`service.filtering`) -> the online
recognizer of ``primitives`` -> action events on change -> behavior matching -> imitation
(:meth:`PerformerPipeline.take_command`, built after the action events are published so that
the synthesis does not delay them; the node publishes it before the behavior events).
Recognition uses the measured angles (so the service decides exactly as
``primitives evaluate --stream``); the filter's predictions stand in for dropped frames, and its
smoothed angles are used instead when ``recognize_on="filtered"``.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from pydantic import BaseModel

from primitives.recognize.recognizer import Decision, OnlineRecognizer, extend_together
from primitives.recognize.timeline import Timeline, revised_segments
from primitives.vocab.vocabulary import UNKNOWN, Vocabulary, base_label
from service.filtering import JointKalman
from service.imitation import command_for, mirror_command
from service.matching import BehaviorMatcher, Match
from service.ordering import Reorderer
from service.schemas import ActionEvent, BehaviorEvent, ErrorReport, ImitationCommand
from service.settings import PipelineSettings

__all__ = ["PerformerPipeline", "settle_together"]


@dataclass
class PerformerPipeline:
    """Frames of one performer to events.

    Parameters
    ----------
    vocab : Vocabulary
    performer : str
    settings : PipelineSettings
    """

    vocab: Vocabulary
    performer: str
    settings: PipelineSettings = field(default_factory=PipelineSettings)

    def __post_init__(self) -> None:
        self.recognizer = OnlineRecognizer(self.vocab)
        self.kalman = JointKalman(len(self.vocab.channels), 1.0 / self.vocab.manifest.fps)
        self.order = Reorderer(self.settings.reorder)
        self.matcher = BehaviorMatcher(self.vocab.behaviors)
        self.counts = {
            "frames": 0, "bridged": 0, "resets": 0, "actions": 0, "behaviors": 0, "commands": 0, "commands_unheard": 0,
            "revisions": 0,
        }  # fmt: skip
        self._current: Decision | None = None
        # The parameters of the current action, as its start event gave them.
        self._current_params: list[float] = []
        self._started_at = 0.0
        self._started_seq = 0
        # The actions as published, by sequence number: what a revision is compared with.
        self._timeline = Timeline()
        self._revised_at = 0  # the recognizer's decisions when the decoder's revisions were last taken
        # With a revising decoder behaviors follow the final segments: the newest one matched, and
        # the unit each published segment start carries (its start or revise event's).
        self._matched_seq = -1
        self._units_at: dict[int, int] = {}
        self._behavior_start = 0.0
        self.last_t = 0.0
        self._pending_command: tuple[Decision, float] | None = None
        self._commanded_at = -np.inf
        # The newest frames as observed, for the phase of an imitation command.
        self._recent: deque[np.ndarray] = deque(maxlen=self.vocab.manifest.window_frames)
        # Frames taken since the last decision, not yet filtered nor given to the recognizer:
        # between decisions a frame is only held (:meth:`_catch_up`).
        self._held: list[np.ndarray] = []
        # The time and sequence number of the newest frame, when it waits for its decision.
        self._due: tuple[float, int] | None = None

    @property
    def current_label(self) -> str:
        """The label of the action in progress, ``""`` before the first decision."""
        return self._current.label if self._current is not None else ""

    def push(
        self, seq: int, t: float, values: np.ndarray, defer: bool = False
    ) -> tuple[list[BaseModel], list[ErrorReport]]:
        """Offer a validated frame: its sequence number, time (s) and values in the vocabulary's channel order.

        ``defer``: when the newest frame released is due for a decision, stop before making
        it (:attr:`due`), so that :func:`settle_together` makes the decisions due in many
        pipelines at once; its events come from there. A decision left due is made first by
        the next push, :meth:`settle` or :meth:`flush`.
        """
        out = self.settle()
        verdict, released = self.order.push(seq, t, values)
        errors: list[ErrorReport] = []
        if verdict != "ok":
            errors.append(
                ErrorReport(performer=self.performer, reason=verdict, detail=f"frame {seq} {verdict}", count=1)  # type: ignore[arg-type]
            )
        last = len(released) - 1
        for n, item in enumerate(released):
            if item.missing:
                errors.append(
                    ErrorReport(
                        performer=self.performer,
                        reason="gap",
                        detail=f"{item.missing} frame(s) missing before {item.seq}",
                        count=item.missing,
                    )
                )
                out.extend(self._bridge(item.missing, item.t))
            out.extend(self._process(item.seq, item.t, item.values, defer and n == last))
        return out, errors

    @property
    def frames_to_decision(self) -> int:
        """Frames still to come before the next decision: the push of that many makes it (>= 1)."""
        return max(self.recognizer.frames_to_decision - len(self._held), 1)

    @property
    def due(self) -> bool:
        """Whether the newest frame waits for its decision (a push with ``defer``)."""
        return self._due is not None

    def settle(self) -> list[BaseModel]:
        """Make the decision left due, on its own; its events (none when nothing was due)."""
        if self._due is None:
            return []
        t, seq = self._due
        self._due = None
        return self._decide(self._catch_up(), t, seq)

    def flush(self) -> list[BaseModel]:
        """End of stream: release waiting frames and close the open action and behavior."""
        out = self.settle()
        for item in self.order.flush():
            out.extend(self._process(item.seq, item.t, item.values))
        self._catch_up()
        seq = self.order.next_seq or 0
        if self.recognizer.revises:  # every published segment is final now
            out.extend(self._match_final(self.last_t, seq, seq + 1, ended=True))
        if self._current is not None:
            out.append(self._action_event("end", self._current, self.last_t, seq))
            self._current = None
        for match in self.matcher.push(-1):
            out.append(self._behavior_event(match, self.last_t))
        return out

    def _bridge(self, missing: int, t: float) -> list[BaseModel]:
        if missing > self.settings.max_bridge or not self.kalman.initialized:
            self.kalman.reset()
            self.recognizer.reset()
            self._recent.clear()
            self._held.clear()
            self.counts["resets"] += 1
            return []
        self._catch_up()
        out: list[BaseModel] = []
        for _ in range(missing):
            angles, _ = self.kalman.predict()
            self._recent.append(angles)
            self.counts["bridged"] += 1
            out.extend(self._decide(self.recognizer.push(angles), t, self.order.next_seq or 0))
        return out

    def _process(self, seq: int, t: float, values: np.ndarray, defer: bool = False) -> list[BaseModel]:
        self.counts["frames"] += 1
        self.last_t = t
        self._held.append(values)
        if len(self._held) < self.recognizer.frames_to_decision:
            # Between decisions: the current one goes on (only a resynchronization may be due).
            current = self.recognizer.current
            assert current is not None
            return self._decide(current, t, seq)
        if defer:
            self._due = (t, seq)
            return []
        return self._decide(self._catch_up(), t, seq)

    def _observed(self) -> np.ndarray | None:
        """The held frames through the filter, as the recognizer sees them (None when none are held)."""
        if not self._held:
            return None
        block = np.array(self._held, dtype=np.float64)
        self._held.clear()
        filtered, _velocity = self.kalman.update_many(block)
        observed = filtered if self.settings.recognize_on == "filtered" else block
        self._recent.extend(observed)
        return observed

    def _catch_up(self) -> Decision:
        """The held frames through the filter and into the recognizer; the decision after them.

        The filter and the recognizer take the frames as one block: the same states and
        decisions as frame by frame, at a fraction of the calls.
        """
        observed = self._observed()
        if observed is None:
            current = self.recognizer.current
            assert current is not None
            return current
        return self.recognizer.extend(observed, checked=True)  # validated on intake, filtered here

    def _decide(self, decision: Decision, t: float, seq: int) -> list[BaseModel]:
        out = self._change(decision, t, seq)
        if self.recognizer.revises and self.recognizer.decisions != self._revised_at:
            self._revised_at = self.recognizer.decisions
            out.extend(self._revise(t, seq))
        return out

    def _change(self, decision: Decision, t: float, seq: int) -> list[BaseModel]:
        """The events of ``decision`` at frame ``seq``: none while the action goes on."""
        if self._current is not None and decision.label == self._current.label:
            # The action goes on: a fresh command now and then keeps the robot in phase with it.
            resync = self.settings.resync_seconds
            if self._imitates(decision) and resync > 0 and t - self._commanded_at >= resync:
                self._pending_command = (decision, t)
                self._commanded_at = t
            return []
        out: list[BaseModel] = []
        # The decoder reports a change up to its lag late; the action began at its onset.
        ago = self.recognizer.onset_frames_ago
        onset = t - ago / self.vocab.manifest.fps
        onset_seq = max(seq - ago, 0)
        if self._current is not None:
            onset, onset_seq = max(onset, self._started_at), max(onset_seq, self._started_seq)
            out.append(self._action_event("end", self._current, t, seq, end=onset))
        self._current = decision
        self._started_at, self._started_seq = onset, onset_seq
        out.append(self._action_event("start", decision, t, seq))
        self.counts["actions"] += 1
        unit = decision.unit if decision.label != UNKNOWN else -1
        if self.recognizer.revises:
            # The published actions, for the decoder's revisions; behaviors once they are final.
            self._units_at[self._timeline.start(onset_seq, decision.label)] = unit
        else:
            for match in self.matcher.push(unit):
                out.append(self._behavior_event(match, t))
        if self._imitates(decision):
            self._pending_command = (decision, t)
            self._commanded_at = t
        return out

    def _revise(self, t: float, seq: int) -> list[BaseModel]:
        """Revise events where the decoder's best path now places the newest actions differently."""
        revised = self.recognizer.revised()
        if not revised or self._current is None:
            return []
        fps = self.vocab.manifest.fps
        changed = self._timeline.revise(revised_segments(revised, seq), seq)
        out: list[BaseModel] = []
        for segment in changed:
            current = segment.label == base_label(self._current.label)
            event = ActionEvent(
                performer=self.performer, phase="revise", label=segment.label,
                unit=self._current.unit if current else self._unit_of(segment.label),
                confidence=float(np.clip(self._current.confidence, 0.0, 1.0)) if current else 1.0,
                start=t - (seq - segment.start) / fps, seq=seq, start_seq=segment.start,
                params=self._current_params if current else [],
            )  # fmt: skip
            out.append(event)
            self._units_at[segment.start] = event.unit
        if changed:
            self.counts["revisions"] += len(changed)
            # The action in progress now starts where the revision places it.
            self._started_seq = self._timeline.current_start
            self._started_at = t - (seq - self._started_seq) / fps
        # The frames before the oldest decision the decoder may still revise are final.
        out.extend(self._match_final(t, seq, seq - revised[0][0]))
        self._timeline.forget_before(seq - revised[0][0] - 1)
        return out

    def _match_final(self, t: float, seq: int, final: int, ended: bool = False) -> list[BaseModel]:
        """Behavior events of the published segments not matched yet that are final, oldest first.

        A segment is final once the next one starts before frame ``final``: no revision moves
        or withdraws a start before that frame, and only the newest segment can still be
        replaced, by a change whose onset reaches back to its start. ``ended``: the stream
        ended, and every segment is final.
        """
        out: list[BaseModel] = []
        fps = self.vocab.manifest.fps
        segments = self._timeline.starting(self._matched_seq, final)
        final_ones = segments if ended else segments[:-1]
        for segment in final_ones:
            unit = self._units_at.get(segment.start)
            if unit is None:  # no event gave this start a unit: its label's first
                unit = self._unit_of(base_label(segment.label))
            for match in self.matcher.push(unit):
                out.append(self._behavior_event(match, t, began=t - (seq - segment.start) / fps))
            self._matched_seq = segment.start
        if final_ones:
            self._units_at = {start: unit for start, unit in self._units_at.items() if start >= self._matched_seq}
        return out

    def _unit_of(self, label: str) -> int:
        """One of ``label``'s units (the first), -1 for unknown."""
        return next((i for i, name in enumerate(self.vocab.unit_names) if base_label(name) == label), -1)

    def _imitates(self, decision: Decision) -> bool:
        """Whether ``decision`` gets imitation commands: a unit's, or unknown motion when it is mirrored."""
        if not self.settings.commands:
            return False
        return decision.unit >= 0 or (decision.label == UNKNOWN and self.settings.unknown_motion == "mirror")

    def drop_command(self) -> None:
        """Forget the command that is due without building it (nobody would receive it).

        Counted as ``commands_unheard``. The resynchronization keeps its pace, so the next
        command comes within ``resync_seconds`` once it is wanted again.
        """
        if self._pending_command is not None:
            self._pending_command = None
            self.counts["commands_unheard"] += 1

    def take_command(self) -> ImitationCommand | None:
        """The imitation command of the newest action, if one is due (built after its event is out)."""
        if self._pending_command is None:
            return None
        if self._due is not None:
            raise RuntimeError("a decision is due: settle it (settle or settle_together) before taking the command")
        decision, t = self._pending_command
        self._pending_command = None
        self._catch_up()  # the posture and the recent frames up to this frame
        if decision.label == UNKNOWN:
            if not self.kalman.initialized:
                return None
            # The filter's state: the performer's posture and velocity now.
            horizon = max(self.settings.resync_seconds, 2 * self.settings.control_dt)
            command: ImitationCommand | None = mirror_command(
                self.vocab, self.kalman.x[0], self.kalman.x[1], self.settings.robot, self.performer, t,
                self.settings.control_dt, horizon,
            )  # fmt: skip
            self.counts["commands"] += 1
            return command
        recent = np.array(self._recent) if self.settings.phase_aligned and self._recent else None
        command = command_for(
            self.vocab, decision, self.settings.robot, self.performer, t, self.settings.control_dt, recent,
            self.settings.anchor_seconds,
        )  # fmt: skip
        if command is not None:
            self.counts["commands"] += 1
        return command

    def start_event(self, decision: Decision, t: float, seq: int) -> ActionEvent:
        """The start event ``decision`` gives at frame ``seq`` (``t`` s), with its parameters,
        as a change to it would publish it; it becomes the parameters of the current action."""
        return self._action_event("start", decision, t, seq)

    def _action_event(
        self, phase: str, decision: Decision, t: float, seq: int, end: float | None = None
    ) -> ActionEvent:
        if phase == "start":
            primitive = self.vocab.primitives.get(decision.unit)
            params = primitive.params_of(decision.embedding).tolist() if primitive is not None else []
            self._current_params = [round(p, 5) for p in params]
        # An end event is the current action's (its start's decision): the same parameters.
        return ActionEvent(
            performer=self.performer,
            phase=phase,  # type: ignore[arg-type]
            label=decision.label,
            unit=decision.unit,
            confidence=float(np.clip(decision.confidence, 0.0, 1.0)),
            start=self._started_at,
            end=(t if end is None else end) if phase == "end" else None,
            seq=seq,
            start_seq=self._started_seq,
            params=self._current_params,
        )

    def _behavior_event(self, match: Match, t: float, began: float | None = None) -> BehaviorEvent:
        """The event of ``match`` at time ``t``; a behavior that starts began at ``began``
        (default ``t``: where its action's start event was reported)."""
        if match.phase == "start":
            self._behavior_start = t if began is None else began
            self.counts["behaviors"] += 1
        names = self.vocab.unit_names
        return BehaviorEvent(
            performer=self.performer,
            phase=match.phase,  # type: ignore[arg-type]
            behavior=match.behavior.id,
            label=" > ".join(names[a] for a in match.behavior.actions)[:512],
            progress=float(np.clip(match.progress, 0, 1)),
            actions_done=match.actions_done,
            confidence=float(np.clip(match.confidence, 0, 1)),
            start=self._behavior_start,
            end=t if match.phase == "end" else None,
        )


def settle_together(pipelines: Sequence[PerformerPipeline]) -> list[list[BaseModel]]:
    """The decisions due in ``pipelines`` (pushed with ``defer``) made together, and their events.

    One feature evaluation, one stack of descriptor products and one distance computation for
    all of them (:func:`~primitives.recognize.recognizer.extend_together`): a round of many
    performers' frames costs little more than one. Each pipeline must appear once.

    Returns
    -------
    list of list of BaseModel
        Each pipeline's events, in the order of ``pipelines`` (empty where nothing was due).
    """
    out: list[list[BaseModel]] = [[] for _ in pipelines]
    due = [i for i, p in enumerate(pipelines) if p._due is not None]
    blocks = [pipelines[i]._observed() for i in due]
    ready = [(i, b) for i, b in zip(due, blocks, strict=True) if b is not None]
    recognizers = [pipelines[i].recognizer for i, _ in ready]
    decisions = extend_together(recognizers, [b for _, b in ready], checked=True) if ready else []
    made = dict(zip([i for i, _ in ready], decisions, strict=True))
    for i in due:
        p = pipelines[i]
        assert p._due is not None
        t, seq = p._due
        p._due = None
        decision = made.get(i)
        out[i] = p._decide(decision if decision is not None else p._catch_up(), t, seq)
    return out
