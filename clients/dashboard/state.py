"""What the dashboard knows: per performer and robot, bounded, from the service's messages.

:class:`DashboardState` takes the decoded messages (action and behavior events, frames, robot
states, error reports, status replies) with the time they arrived, and gives a snapshot for the
page: each performer's current action (label, confidence, how long it has lasted), a timeline
of its last ``history_seconds``, its behavior in progress and its newest pose; each robot's
posture and errors; the service's health. Nothing grows without bound: spans older than the
history are dropped, performers beyond ``max_performers`` go least recently heard first, robots
likewise, and only the newest frame of a performer is kept (decoded when a snapshot asks).
It does no I/O: :mod:`clients.dashboard.server` feeds it and serves it.
"""

from __future__ import annotations

import threading
from collections import Counter, OrderedDict, deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from service.codec import CodecError, parse
from service.schemas import ActionEvent, BehaviorEvent, ErrorReport, Frame, RobotState, Status, layout_id

__all__ = ["DashboardState", "PerformerView", "RobotView", "Span"]

UNKNOWN = "unknown"
#: Spans of a timeline sent at most (the newest): a page of 640 pixels for 60 s shows no more.
_MAX_SPANS = 120
#: The msgpack key ``channels`` (a fixstr of 8): a frame that names its channels holds these bytes.
_NAMES_CHANNELS = b"\xa8channels"


@dataclass
class Span:
    """One action of a performer's timeline, by the dashboard's clock (seconds)."""

    label: str
    start: float
    end: float | None = None
    confidence: float = 0.0


@dataclass
class PerformerView:
    """What the page shows of one performer."""

    performer: str
    spans: deque[Span] = field(default_factory=deque)
    behavior: dict[str, Any] | None = None
    frame: Frame | None = None
    #: The newest frame as it came, not decoded yet (decoded when a snapshot draws it).
    raw: bytes | None = None
    frames: int = 0
    heard: float = 0.0

    @property
    def current(self) -> Span | None:
        """The open span (the action going on), or None."""
        return self.spans[-1] if self.spans and self.spans[-1].end is None else None


@dataclass
class RobotView:
    """What the page shows of one robot."""

    robot: str
    state: RobotState
    heard: float


class DashboardState:
    """The dashboard's bounded view of the service's traffic; every method is thread-safe.

    Parameters
    ----------
    history_seconds : float, default=60
        Timeline length per performer.
    max_performers : int, default=50
        Performers kept at most (the least recently heard go first).
    max_robots : int, default=8
        Robots kept at most.
    """

    def __init__(self, history_seconds: float = 60.0, max_performers: int = 50, max_robots: int = 8) -> None:
        if history_seconds <= 0 or max_performers < 1 or max_robots < 1:
            raise ValueError(
                f"history_seconds must be > 0 and max_performers, max_robots >= 1, got "
                f"{history_seconds}, {max_performers}, {max_robots}"
            )
        self.history_seconds = history_seconds
        self.max_performers = max_performers
        self.max_robots = max_robots
        self._performers: OrderedDict[str, PerformerView] = OrderedDict()
        self._robots: OrderedDict[str, RobotView] = OrderedDict()
        #: Channel lists by layout id, learnt from frames that name their channels and from the status.
        self._layouts: OrderedDict[str, list[str]] = OrderedDict()
        self.status: Status | None = None
        self.status_at: float | None = None
        self.frames_per_s: float | None = None
        self.status_error: str | None = None
        self.errors: Counter[str] = Counter()
        self.malformed: Counter[str] = Counter()
        self.received: Counter[str] = Counter()
        self._lock = threading.Lock()

    # -- input ----------------------------------------------------------------------------
    def _performer(self, name: str, now: float) -> PerformerView:
        view = self._performers.get(name)
        if view is None:
            view = self._performers[name] = PerformerView(name)
            while len(self._performers) > self.max_performers:
                self._performers.popitem(last=False)
        self._performers.move_to_end(name)
        view.heard = now
        return view

    def action(self, event: ActionEvent, now: float) -> None:
        """An action event: a start opens a span (ending the open one), an end closes it; a
        revision of the action in progress to another label opens a span of that label."""
        with self._lock:
            self.received["action"] += 1
            view = self._performer(event.performer, now)
            current = view.current
            revised = event.phase == "revise" and (current is None or current.label.split("#")[0] != event.label)
            if event.phase == "start" or revised:
                if current is not None:
                    current.end = now
                view.spans.append(Span(event.label, now, None, event.confidence))
            elif event.phase == "end" and current is not None and current.label == event.label:
                current.end = now
            self._trim(view, now)

    def behavior(self, event: BehaviorEvent, now: float) -> None:
        """A behavior event: the behavior in progress and how far, until it ends."""
        with self._lock:
            self.received["behavior"] += 1
            view = self._performer(event.performer, now)
            if event.phase == "end":
                view.behavior = None
            else:
                view.behavior = {"label": event.label, "progress": event.progress, "phase": event.phase}

    def frame(self, frame: Frame, now: float) -> None:
        """A performer's frame: only the newest is kept; named channels teach their layout."""
        with self._lock:
            self.received["frame"] += 1
            if frame.channels is not None:
                self._learn(list(frame.channels))
            view = self._performer(frame.performer, now)
            view.frame, view.raw = frame, None
            view.frames += 1

    def raw_frame(self, performer: str, payload: bytes, now: float) -> None:
        """A frame as it came on ``performer``'s key: kept undecoded (only the newest is drawn),
        but decoded at once when it names its channels (a layout to learn)."""
        if _NAMES_CHANNELS in payload:
            try:
                decoded = parse(payload, Frame)
            except CodecError:
                self.bad_message("frame")
                return
            assert isinstance(decoded, Frame)
            self.frame(decoded, now)
            return
        with self._lock:
            self.received["frame"] += 1
            view = self._performer(performer, now)
            view.raw = payload
            view.frames += 1

    def latest_frame(self, performer: str) -> Frame | None:
        """``performer``'s newest frame, decoded (a payload that does not decode counts as malformed)."""
        with self._lock:
            view = self._performers.get(performer)
            if view is None:
                return None
            raw, view.raw = view.raw, None
        if raw is not None:
            try:
                decoded = parse(raw, Frame)
            except CodecError:
                self.bad_message("frame")
                return None
            assert isinstance(decoded, Frame)
            with self._lock:
                view.frame = decoded
        return view.frame

    def robot(self, state: RobotState, now: float) -> None:
        """A robot's state report."""
        with self._lock:
            self.received["robot_state"] += 1
            self._robots[state.robot] = RobotView(state.robot, state, now)
            self._robots.move_to_end(state.robot)
            while len(self._robots) > self.max_robots:
                self._robots.popitem(last=False)

    def error(self, report: ErrorReport) -> None:
        """A rejection the service reported (summed by reason)."""
        with self._lock:
            self.errors[report.reason] += report.count

    def bad_message(self, key_kind: str) -> None:
        """A message on one of the service's keys that did not decode."""
        with self._lock:
            self.malformed[key_kind] += 1

    def service_status(self, status: Status | None, now: float, error: str | None = None) -> None:
        """A status reply, or why there was none (``error``)."""
        with self._lock:
            if status is not None:
                if status.channels:
                    self._learn(list(status.channels))
                before, at = self.status, self.status_at
                if before is not None and at is not None and now > at and status.instance == before.instance:
                    self.frames_per_s = max(0.0, (status.frames - before.frames) / (now - at))
                self.status, self.status_at, self.status_error = status, now, None
            else:
                self.status_error = error

    def _learn(self, channels: list[str]) -> None:
        self._layouts[layout_id(channels)] = channels
        while len(self._layouts) > 64:
            self._layouts.popitem(last=False)

    def _trim(self, view: PerformerView, now: float) -> None:
        horizon = now - self.history_seconds
        while view.spans and view.spans[0].end is not None and view.spans[0].end < horizon:
            view.spans.popleft()

    # -- output ---------------------------------------------------------------------------
    def channels(self, frame: Frame) -> list[str] | None:
        """The channel names of a frame's values, when the frame or a learnt layout names them."""
        with self._lock:
            if frame.channels is not None:
                return list(frame.channels)
            return self._layouts.get(frame.layout) if frame.layout is not None else None

    def performers(self) -> list[PerformerView]:
        """The performers shown, most recently heard first."""
        with self._lock:
            return list(reversed(self._performers.values()))

    def robots(self) -> list[RobotView]:
        """The robots shown, most recently heard first."""
        with self._lock:
            return list(reversed(self._robots.values()))

    def snapshot(self, now: float) -> dict[str, Any]:
        """The page's state as JSON-able data (poses left to the server, which draws them)."""
        with self._lock:
            performers = []
            for view in reversed(self._performers.values()):
                self._trim(view, now)
                current = view.current
                performers.append(
                    {
                        "performer": view.performer,
                        "action": current.label if current is not None else None,
                        "unknown": current is not None and current.label == UNKNOWN,
                        "confidence": round(current.confidence, 3) if current is not None else None,
                        "since_s": round(now - current.start, 2) if current is not None else None,
                        "timeline": self._timeline(view, now),
                        "behavior": view.behavior,
                        "frames": view.frames,
                        "heard_s_ago": round(now - view.heard, 2),
                    }
                )
            robots = [
                {
                    "robot": r.robot,
                    "command": r.state.command_label,
                    "tracking_error_deg": round(r.state.tracking_error_deg, 3),
                    "imitation_rms_deg": r.state.imitation_rms_deg,
                    "heard_s_ago": round(now - r.heard, 2),
                }
                for r in reversed(self._robots.values())
            ]
            return {
                "performers": performers,
                "robots": robots,
                "service": self._service(now),
                "received": dict(self.received),
                "malformed": dict(self.malformed),
                "rejected_reported": dict(self.errors),
            }

    def _timeline(self, view: PerformerView, now: float) -> list[dict[str, Any]]:
        """The newest spans relative to ``now`` (seconds, <= 0), rounded in one array operation.

        Fifty performers' timelines are built ten times a second: rounding 6,000 numbers one by
        one took most of a snapshot (15 of 34 ms here), numpy's one call per performer does not.
        """
        spans = list(view.spans)[-_MAX_SPANS:]
        if not spans:
            return []
        bounds = np.array([(s.start, now if s.end is None else s.end) for s in spans], dtype=np.float64)
        bounds[:, 0] = np.maximum(bounds[:, 0], now - self.history_seconds)
        rows = np.round(bounds - now, 2).tolist()
        return [{"label": s.label, "from_s": a, "to_s": b} for s, (a, b) in zip(spans, rows, strict=True)]

    def _service(self, now: float) -> dict[str, Any]:
        s = self.status
        out: dict[str, Any] = {
            "reachable": s is not None and self.status_error is None,
            "problem": self.status_error,
            "status_age_s": round(now - self.status_at, 2) if self.status_at is not None else None,
        }
        if s is not None:
            out |= {
                "instance": s.instance,
                "vocabulary": s.vocabulary,
                "uptime_s": round(s.uptime_s, 1),
                "frames": s.frames,
                "rejected": dict(s.rejected),
                "n_performers": s.n_performers,
                "frames_per_s": round(self.frames_per_s, 1) if self.frames_per_s is not None else None,
                "latency_ms": s.latency_ms,
            }
        return out
