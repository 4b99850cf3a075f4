"""From a frame's payload to its performer's pipeline: parsing, channel layouts, rejection accounting.

:class:`Ingest` is the service without its transport. It parses and validates each payload,
maps the frame's channels onto the vocabulary's (by a layout id, or by channel names sent once),
creates a performer's pipeline on its first good frame, and counts every rejection by reason,
in total and per performer. ROS 2 JointState payloads (CDR) take the same path after their own
decoding and joint-name mapping (:class:`~service.ros2.JointMap`). The node only moves bytes:
it hands payloads in and publishes what comes out.
"""

from __future__ import annotations

import re
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pydantic import BaseModel

from primitives.data.io.ros2 import JointStateError, decode_joint_state
from primitives.vocab.vocabulary import Vocabulary
from service.codec import CodecError, parse, validate
from service.owners import Owners
from service.pipeline import PerformerPipeline, settle_together
from service.ros2 import Attachment, JointMap
from service.schemas import PERFORMER_ID, ActionEvent, ErrorReport, Frame, Reason, layout_id
from service.settings import PipelineSettings

__all__ = ["Accepted", "Ingest", "LayoutMap"]

_PERFORMER_ID = re.compile(PERFORMER_ID)
#: Verdicts of a performer's frame ordering that refuse the frame (:class:`service.ordering.Reorderer`).
_REFUSED_BY_ORDER = ("duplicate", "late")


class LayoutMap:
    """Channel layouts seen so far, each as the column order that gives the vocabulary's channels.

    A layout is held by the performers whose frames use it (:class:`~service.owners.Owners`):
    it is freed when the last of them is evicted, and one performer holds ``per_performer``
    layouts at most (using another lets go of its least recently used), so that no sender can
    fill the table for good.

    Parameters
    ----------
    channels : sequence of str
        The vocabulary's channels; their own layout id is known from the start and never freed.
    max_layouts : int, optional
        Layouts remembered at most (the vocabulary's own included); a frame with a layout beyond
        them is refused, so that a layout per frame cannot grow the table without limit.
    per_performer : int, optional
        Layouts one performer holds at most.
    """

    def __init__(self, channels: tuple[str, ...], max_layouts: int = 64, per_performer: int = 4) -> None:
        if max_layouts < 1:
            raise ValueError(f"max_layouts must be >= 1, got {max_layouts}")
        self.channels = channels
        self.max_layouts = max_layouts
        self.own = layout_id(channels)
        self._orders: dict[str, np.ndarray] = {self.own: np.arange(len(channels))}
        self.owners: Owners[str] = Owners(per_performer)

    def __len__(self) -> int:
        return len(self._orders)

    def release(self, performer: str) -> None:
        """``performer`` was evicted: the layouts no other performer holds are freed."""
        self._free(self.owners.release(performer))

    def _free(self, layouts: list[str]) -> None:
        for lid in layouts:
            self._orders.pop(lid, None)

    def values(self, frame: Frame) -> np.ndarray | ErrorReport:
        """The frame's values in the vocabulary's channel order, or the report of why not."""
        n = len(self.channels)
        if frame.channels is not None:
            if len(frame.channels) != len(frame.values):
                return _report(frame, "channels", f"{len(frame.channels)} channel names for {len(frame.values)} values")
            lid = layout_id(frame.channels)
            if lid not in self._orders:
                if len(self._orders) >= self.max_layouts:
                    return _report(frame, "layout", f"too many channel layouts (max_layouts {self.max_layouts})")
                index = {c: i for i, c in enumerate(frame.channels)}
                missing = [c for c in self.channels if c not in index]
                if missing:
                    return _report(
                        frame, "channels", f"frame lacks {len(missing)} vocabulary channel(s), e.g. {missing[:3]}"
                    )
                self._orders[lid] = np.array([index[c] for c in self.channels])
            order = self._orders[lid]
        else:
            lid = frame.layout or self.own
            known = self._orders.get(lid)
            if known is None:
                return _report(frame, "layout", f"unknown layout {lid!r}: send the channel names once")
            order = known
            if lid == self.own and len(frame.values) != n:
                return _report(frame, "channels", f"frame has {len(frame.values)} values, the vocabulary {n} channels")
        values = np.asarray(frame.values, dtype=np.float64)
        if lid == self.own:
            if frame.channels is None:
                return values  # in the vocabulary's order already, and of its length (checked above)
        else:
            self._free(self.owners.use(frame.performer, lid))
        if order.max(initial=-1) >= len(values):
            return _report(frame, "channels", f"frame has {len(values)} values for its layout")
        return values[order]


def _report(frame: Frame | None, reason: Reason, detail: str, performer: str | None = None) -> ErrorReport:
    name = performer if performer is not None else (frame.performer if frame is not None else None)
    return ErrorReport(performer=name, reason=reason, detail=detail[:500], count=1)


@dataclass
class Accepted:
    """What one frame gave: the events to publish, in order, and the reports of what was wrong.

    The pipeline's imitation command is taken after the action events are published
    (``pipeline.take_command()``), so that its synthesis does not delay them.
    """

    pipeline: PerformerPipeline | None
    actions: list[ActionEvent] = field(default_factory=list)
    others: list[BaseModel] = field(default_factory=list)
    errors: list[ErrorReport] = field(default_factory=list)

    def add(self, outputs: list[BaseModel]) -> None:
        """More of the frame's events (its decision's, made after the push)."""
        self.actions.extend(m for m in outputs if isinstance(m, ActionEvent))
        self.others.extend(m for m in outputs if not isinstance(m, ActionEvent))


class Ingest:
    """Payloads of performers' frames to their pipelines' events, with every rejection counted.

    Parameters
    ----------
    vocab : Vocabulary
    settings : PipelineSettings
    max_layouts : int, optional
        Channel layouts remembered at most (:class:`LayoutMap`), and JointState name lists.
    layouts_per_performer : int, optional
        Of those, held by one performer at most.
    idle_seconds : float, optional
        With the layout table full, the layouts of performers silent this long are let go at
        once (a tenth of a second apart at most), before those performers are evicted: a sender
        that filled the table frees it within ``idle_seconds`` of going silent, however many
        ids it used (0: only eviction frees them).
    max_tracked : int, optional
        Performers whose rejections are counted one by one at most; beyond them, rejections
        count in the totals only.
    joints : JointMap, optional
        How JointState names map onto the vocabulary (default: ``<bone>_<dof>`` names only).
    ros2_seq : {"auto", "stamp", "attachment"}, optional
        Where a JointState's sequence number comes from (see ``ServiceSettings.ros2_seq``).
    """

    def __init__(
        self,
        vocab: Vocabulary,
        settings: PipelineSettings,
        max_layouts: int = 64,
        max_tracked: int = 10_000,
        joints: JointMap | None = None,
        ros2_seq: str = "auto",
        layouts_per_performer: int = 4,
        idle_seconds: float = 0.0,
    ) -> None:
        self.vocab = vocab
        self.settings = settings
        self.layouts = LayoutMap(vocab.channels, max_layouts, layouts_per_performer)
        self.idle_seconds = idle_seconds
        self._reclaimed = 0.0
        self.joints = (
            joints
            if joints is not None
            else JointMap(vocab.channels, max_layouts=max_layouts, per_performer=layouts_per_performer)
        )
        self.ros2_seq = ros2_seq
        self.max_tracked = max_tracked
        self.pipelines: dict[str, PerformerPipeline] = {}
        self.rejected: Counter[str] = Counter()
        self.rejected_by: dict[str, Counter[str]] = {}
        self.frames = 0
        #: When each performer's last payload came (``time.monotonic``).
        self.last_seen: dict[str, float] = {}
        #: Pipeline counts of the performers evicted so far, summed; and how many were.
        self.retired: Counter[str] = Counter()
        self.evicted = 0
        # The tables change on the worker and are read by status queries on Zenoh's threads.
        self.lock = threading.Lock()

    def count(self, report: ErrorReport) -> ErrorReport:
        """Count a rejection (a gap counts its missing frames) and return its report."""
        n = report.count if report.reason == "gap" else 1
        self.rejected[report.reason] += n
        name = report.performer
        if name is not None and (name in self.rejected_by or len(self.rejected_by) < self.max_tracked):
            self.rejected_by.setdefault(name, Counter())[report.reason] += n
        return report

    def push(
        self, performer: str, payload: bytes, defer: bool = False, decoded: dict[str, Any] | None = None
    ) -> Accepted:
        """Handle one payload that arrived on ``performer``'s frame key.

        ``defer``: a decision the frame is due for is left to :meth:`settle` (the events of
        the accepted frame then come from there); see :meth:`PerformerPipeline.push`.
        ``decoded``: the frame's msgpack map, decoded already (a frame of a frame batch), in
        place of ``payload``.
        """
        with self.lock:
            return self._push(performer, payload, defer, decoded)

    def push_joint_state(
        self, performer: str, payload: bytes, attachment: bytes | None = None, defer: bool = False
    ) -> Accepted:
        """Handle one CDR JointState that arrived for ``performer``, with its Zenoh attachment."""
        with self.lock:
            return self._push_joint_state(performer, payload, attachment, defer)

    def settle(self, accepted: list[Accepted]) -> None:
        """Make the decisions due in the pipelines of ``accepted`` (pushed with ``defer``), all
        at once, and add their events to each. A pipeline may appear once only."""
        with self.lock:
            due = [a for a in accepted if a.pipeline is not None and a.pipeline.due]
            if not due:
                return
            pipelines = [a.pipeline for a in due if a.pipeline is not None]
            for a, outputs in zip(due, settle_together(pipelines), strict=True):
                a.add(outputs)

    def idle(self, now: float, seconds: float) -> list[str]:
        """Performers whose last payload is more than ``seconds`` before ``now`` (``time.monotonic``)."""
        with self.lock:
            return [name for name, seen in self.last_seen.items() if now - seen > seconds]

    def evict(self, performer: str) -> list[BaseModel]:
        """Forget a performer: its open action and behavior are ended (the events returned) and
        its counts folded into :attr:`retired`; its rejections stay in the totals. The channel
        layouts and joint name lists no other performer holds are freed."""
        with self.lock:
            self.layouts.release(performer)
            self.joints.release(performer)
            self.last_seen.pop(performer, None)
            self.rejected_by.pop(performer, None)
            pipeline = self.pipelines.pop(performer, None)
            if pipeline is None:
                return []
            events = pipeline.flush()
            self.retired.update(pipeline.counts)
            self.retired["dropped"] += pipeline.order.missing
            self.evicted += 1
            return events

    def has_pipeline(self, performer: str) -> bool:
        """Whether ``performer`` has a pipeline (sent a good frame and was not evicted since)."""
        with self.lock:
            return performer in self.pipelines

    def _push(self, performer: str, payload: bytes, defer: bool, decoded: dict[str, Any] | None = None) -> Accepted:
        # Every performer that reaches ingest has a lane (bounded); eviction removes the entry.
        self.last_seen[performer] = time.monotonic()
        if not _PERFORMER_ID.match(performer):
            detail = f"performer id {performer[:80]!r} (length {len(performer)}) is not 1-64 of [A-Za-z0-9_.-]"
            return Accepted(None, errors=[self.count(_report(None, "schema", detail))])
        try:
            frame = parse(payload, Frame) if decoded is None else validate(decoded, Frame)
        except CodecError as error:
            return Accepted(None, errors=[self.count(_report(None, error.reason, str(error), performer))])
        assert isinstance(frame, Frame)
        if frame.performer != performer:
            detail = f"frame names performer {frame.performer!r} on key of {performer!r}"
            return Accepted(None, errors=[self.count(_report(None, "schema", detail, performer))])
        values = self.layouts.values(frame)
        if isinstance(values, ErrorReport) and values.reason == "layout" and self._reclaim_layouts():
            values = self.layouts.values(frame)
        if isinstance(values, ErrorReport):
            return Accepted(None, errors=[self.count(values)])
        return self._accept(performer, frame.seq, frame.t, values, defer)

    def _reclaim_layouts(self) -> bool:
        """Let go of the layouts of performers silent for ``idle_seconds``; whether it looked."""
        now = time.monotonic()
        if self.idle_seconds <= 0 or now - self._reclaimed < 0.1:
            return False
        self._reclaimed = now
        for name, seen in self.last_seen.items():
            if now - seen > self.idle_seconds:
                self.layouts.release(name)
        return True

    def _push_joint_state(self, performer: str, payload: bytes, attachment: bytes | None, defer: bool) -> Accepted:
        self.last_seen[performer] = time.monotonic()
        if not _PERFORMER_ID.match(performer):
            detail = f"performer id {performer[:80]!r} (length {len(performer)}) is not 1-64 of [A-Za-z0-9_.-]"
            return Accepted(None, errors=[self.count(_report(None, "schema", detail))])
        try:
            sample = decode_joint_state(payload)
        except JointStateError as error:
            return Accepted(None, errors=[self.count(_report(None, error.reason, str(error), performer))])  # type: ignore[arg-type]
        values = self.joints.values(sample.names, sample.positions, performer)
        if isinstance(values, str):
            return Accepted(None, errors=[self.count(_report(None, "joint_names", values, performer))])
        seq = self._sequence(sample.stamp, attachment)
        if seq is None:
            detail = "no rmw_zenoh attachment to take the sequence number from (ros2_seq attachment)"
            return Accepted(None, errors=[self.count(_report(None, "schema", detail, performer))])
        if not (0 <= seq < 2**53 and 0.0 <= sample.stamp <= 1e10):
            detail = f"stamp {sample.stamp!r} s or sequence number {seq} out of range"
            return Accepted(None, errors=[self.count(_report(None, "schema", detail, performer))])
        return self._accept(performer, seq, sample.stamp, values, defer)

    def _sequence(self, stamp: float, attachment: bytes | None) -> int | None:
        if self.ros2_seq != "stamp":
            found = Attachment.decode(attachment)
            if found is not None:
                return found.sequence
            if self.ros2_seq == "attachment":
                return None
        return round(stamp * self.vocab.manifest.fps)

    def _accept(self, performer: str, seq: int, t: float, values: np.ndarray, defer: bool = False) -> Accepted:
        # Finite but huge angles would overflow the filter: refused with the math's bound.
        largest = float(np.maximum.reduce(np.abs(values), initial=0.0))
        if largest > self.settings.max_abs_angle:
            detail = f"|angle| {largest:.3g} beyond max_abs_angle {self.settings.max_abs_angle:g} degrees"
            return Accepted(None, errors=[self.count(_report(None, "out_of_range", detail, performer))])
        pipeline = self.pipelines.get(performer)
        if pipeline is None:
            pipeline = self.pipelines[performer] = PerformerPipeline(self.vocab, performer, self.settings)
        outputs, errors = pipeline.push(seq, t, values, defer)
        if not any(e.reason in _REFUSED_BY_ORDER for e in errors):
            # Accepted: a duplicate or late frame counts among the rejections only.
            self.frames += 1
        accepted = Accepted(pipeline, errors=[self.count(e) for e in errors])
        if outputs:
            accepted.add(outputs)
        return accepted

    def flush(self) -> dict[str, list[BaseModel]]:
        """Close every performer's open action (at shutdown), by performer."""
        with self.lock:
            return {name: pipeline.flush() for name, pipeline in self.pipelines.items()}

    def totals(self) -> tuple[int, dict[str, int]]:
        """Frames accepted and rejections by reason, read consistently."""
        with self.lock:
            return self.frames, dict(self.rejected)

    def performer_counts(self, names: list[str] | None = None) -> dict[str, dict[str, int | float | str]]:
        """Per performer (all, or those of ``names`` that are known): the pipeline's counts, its
        rejections by reason, and its current label."""
        with self.lock:
            return self._performer_counts(names)

    def performer_names(self) -> list[str]:
        """Every performer with a pipeline or counted rejections."""
        with self.lock:
            return list(dict.fromkeys([*self.pipelines, *self.rejected_by]))

    def _performer_counts(self, names: list[str] | None) -> dict[str, dict[str, int | float | str]]:
        out: dict[str, dict[str, int | float | str]] = {}
        wanted = set(names) if names is not None else None
        for name, p in list(self.pipelines.items()):
            if wanted is not None and name not in wanted:
                continue
            entry: dict[str, int | float | str] = dict(p.counts)
            entry.update({f"rejected_{k}": v for k, v in self.rejected_by.get(name, Counter()).items()})
            entry["dropped"] = p.order.missing
            entry["current"] = p.current_label
            out[name] = entry
        for name, counts in list(self.rejected_by.items()):
            if name not in out and (wanted is None or name in wanted):
                out[name] = {f"rejected_{k}": v for k, v in counts.items()}
        return out
