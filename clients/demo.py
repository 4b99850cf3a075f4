"""``primitives demo``: the closed loop, performer -> service -> Adonis, on loopback.

With no arguments: a vocabulary trained on the embedded synthetic performances (cached), the
service, the robot and a streamer of a performance the vocabulary has not seen, each with its
own Zenoh session on 127.0.0.1. Recognized actions and behaviors are printed as they occur;
afterwards an image strip of the performer next to the robot (offscreen MuJoCo) and a summary:
the recognized sequence against the truth, and the robot's tracking error. ``--data`` runs it
on real motion capture (CMU exercises: trained on three trials, the fourth streamed).

The service, the robot, the trainer and MuJoCo are imported where they are used: ``primitives
--help`` loads every command's module, and importing ``service.node`` alone takes 2.0 s here,
the trainer 1.6 s (``python -c "import service.node"``, against 1.4 s for the whole
``primitives --help`` as it is).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import socket
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from primitives.cli.commands import COMMAND_DEFAULTS
from primitives.cli.options import add_model_options, given_options, model_from_args
from primitives.vocab.manifest import RecognizerSettings

__all__ = ["default_vocab_path", "demo_command", "run_demo"]

#: The unseen performance the demo streams (about 45 s at the recorded rate).
DEMO_PROGRAM = (("wave_right_high", 2), ("punch_left", 3), ("circle_right", 2), ("dance", 2), ("punch_right", 3))


def _free_endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def _cache_dir() -> Path:
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "motion-primitives"


def _method_hash() -> str:
    """A hash of the trainer's source: a cached vocabulary is reused only by the code that made it."""
    import hashlib

    import primitives

    digest = hashlib.sha256()
    for source in sorted(Path(primitives.__file__).parent.rglob("*.py")):
        digest.update(source.read_bytes())
    return digest.hexdigest()[:12]


def default_vocab_path() -> Path:
    """Where the default vocabulary is cached: per file format and trainer source."""
    from primitives.vocab.manifest import FORMAT_VERSION

    return _cache_dir() / f"default-v{FORMAT_VERSION}-{_method_hash()}.vocab"


def _default_vocab(log: Any) -> Any:
    from primitives.data.synthetic import default_training_set
    from primitives.errors import VocabularyError
    from primitives.training.trainer import train
    from primitives.vocab.vocabulary import Vocabulary

    path = default_vocab_path()
    if path.exists():
        try:
            log(f"vocabulary: {path} (cached)")
            return Vocabulary.load(path)
        except VocabularyError as error:
            log(f"cached vocabulary unusable ({error}); training again")
    t0 = time.perf_counter()
    motions, ranges = default_training_set()
    vocab = train(motions, ranges)
    path.parent.mkdir(parents=True, exist_ok=True)
    vocab.save(path)
    log(f"vocabulary: trained on the synthetic performer in {time.perf_counter() - t0:.1f} s -> {path}")
    return vocab


def split_trials(data: Path) -> tuple[Path, Path, str]:
    """Labels CSVs of the CMU exercises: every trial but the last (train), and the last (test)."""
    import tempfile

    # Absolute: the rows are written into CSVs elsewhere, where a relative path would not hold.
    data = data.resolve()
    folder = data / "cmu_mocap6_exercises" if (data / "cmu_mocap6_exercises").exists() else data
    csv = folder / "segments.csv"
    if not csv.exists():
        raise SystemExit(f"--data: no segments.csv in {folder} (expected the CMU exercises of shared/mocap)")
    rows = csv.read_text(encoding="latin-1").splitlines()
    trials = sorted({r.split(",")[0] for r in rows[1:]})
    held = trials[-1]
    tmp = Path(tempfile.mkdtemp(prefix="demo-"))
    (tmp / "train.csv").write_text(
        "\n".join([rows[0]] + [f"{folder}/{r}" for r in rows[1:] if not r.startswith(held)]) + "\n"
    )
    (tmp / "test.csv").write_text(
        "\n".join([rows[0]] + [f"{folder}/{r}" for r in rows[1:] if r.startswith(held)]) + "\n"
    )
    return tmp / "train.csv", tmp / "test.csv", held


def _real_data(data: Path, log: Any, recognizer: Any = None) -> tuple[Any, Any, np.ndarray]:
    """Train on all CMU trials but the last (with ``recognizer``'s settings); stream the last."""
    from primitives.data.loading import load_labeled
    from primitives.training.trainer import train

    train_csv, test_csv, held = split_trials(data)
    t0 = time.perf_counter()
    data_train = load_labeled(train_csv)
    vocab = train(data_train.motions, data_train.ranges, recognizer=recognizer)
    seconds = time.perf_counter() - t0
    log(f"vocabulary: trained on {len(data_train.motions)} CMU trials in {seconds:.1f} s; streaming {held}")
    test = load_labeled(test_csv)
    motion = test.motions[0]
    truth = np.full(motion.n_frames, "", dtype=object)
    for r in test.ranges:
        truth[r.start : r.stop] = r.label
    return vocab, motion, truth


class _Recorder:
    """What the demo's watcher sees: events and robot states as they arrive, each event logged."""

    def __init__(self, log: Any) -> None:
        self.log = log
        self.events: list[Any] = []
        self.states: list[tuple[float, list[float], float]] = []
        self.started = time.perf_counter()
        self._lock = threading.Lock()

    def on_event(self, sample: Any) -> None:
        from service.codec import parse

        message: Any = parse(sample.payload.to_bytes())
        with self._lock:
            self.events.append(message)
        now = time.perf_counter() - self.started
        if message.kind == "action" and message.phase == "start":
            self.log(f"{now:7.2f}s  action   {message.label:<28} confidence {message.confidence:.2f}")
        elif message.kind == "behavior" and message.phase in ("start", "end"):
            self.log(f"{now:7.2f}s  behavior {message.phase:<5} {message.label}")

    def on_state(self, sample: Any) -> None:
        from service.codec import parse

        message: Any = parse(sample.payload.to_bytes())
        with self._lock:
            self.states.append((time.perf_counter() - self.started, message.positions, message.tracking_error_deg))


def _logger(quiet: bool) -> Any:
    printer = threading.Lock()

    def log(text: str) -> None:
        # Events arrive on Zenoh's threads: one line at a time owns stdout.
        if not quiet:
            with printer:
                print(text, flush=True)

    return log


def _performance(data: Path | None, log: Any, recognizer: Any = None) -> tuple[Any, Any, np.ndarray]:
    """The vocabulary, the motion to stream and its true labels per frame.

    With ``recognizer`` of decoder ``auto`` the decoder is chosen on the vocabulary's training
    data (:func:`~primitives.evaluation.decoder_choice.resolve_decoder`); other settings are
    the caller's to apply.
    """
    auto = recognizer is not None and recognizer.decoder == "auto"
    if data is not None:
        return _real_data(data, log, recognizer if auto else None)
    from primitives.data.synthetic import default_training_set, perform

    performance = perform(program=DEMO_PROGRAM, seed=101)
    vocab = _default_vocab(log)
    if auto:
        from primitives.evaluation.decoder_choice import resolve_decoder

        motions, ranges = default_training_set()
        vocab = vocab.with_recognizer(resolve_decoder(motions, ranges, vocab, recognizer))
    return vocab, performance.motion, performance.frame_labels()


def _closed_loop(
    vocab: Any, motion: Any, speed: float, recorder: _Recorder, endpoint: str, dashboard: str | None = None
) -> tuple[dict[str, float], float]:
    """Service, robot, watcher and streamer on ``endpoint`` (and the dashboard on ``dashboard``,
    ``HOST:PORT``, when given); the robot's counters and when the stream began."""
    from clients.stream import stream_motion
    from models.robot import run_robot
    from service import keys
    from service.node import ServiceNode
    from service.settings import ServiceSettings
    from service.zconfig import open_session, zenoh_config

    node = ServiceNode(vocab, ServiceSettings(listen=[endpoint], instance="demo"), "demo").start()
    stop_robot = threading.Event()
    robot_result: dict[str, float] = {}
    try:
        with (
            open_session(zenoh_config("peer", connect=[endpoint])) as watcher,
            open_session(zenoh_config("peer", connect=[endpoint])) as robot_session,
            open_session(zenoh_config("peer", connect=[endpoint])) as streamer,
            _dashboard(watcher, dashboard, recorder),
        ):
            subs = [
                watcher.declare_subscriber(keys.actions(), recorder.on_event),
                watcher.declare_subscriber(keys.behaviors(), recorder.on_event),
                watcher.declare_subscriber(keys.robot_state(), recorder.on_state),
            ]
            robot = threading.Thread(
                target=lambda: robot_result.update(run_robot(robot_session, stop=stop_robot)), name="robot", daemon=True
            )
            robot.start()
            time.sleep(0.5)
            seconds = motion.duration / max(speed, 1e-9)
            recorder.log(
                f"streaming {motion.n_frames} frames ({seconds:.0f} s) of a performance the vocabulary has not seen"
            )
            t_stream = time.perf_counter() - recorder.started
            sent = stream_motion(streamer, "performer", motion.values, list(motion.channels), motion.fps, speed=speed)
            node.wait_idle(30, received=sent["sent"])
            time.sleep(1.0)
            stop_robot.set()
            robot.join(timeout=10)
            for s in subs:
                s.undeclare()
    finally:
        node.stop()
    return robot_result, t_stream


def _dashboard(session: Any, http: str | None, recorder: _Recorder) -> Any:
    """The dashboard on the demo's network (a context manager), or nothing without ``http``."""
    if http is None:
        return contextlib.nullcontext()
    from clients.dashboard import DashboardServer, parse_http

    host, port = parse_http(http)
    server = DashboardServer(session, host, port).start()
    recorder.log(f"dashboard: {server.url}")
    return server  # started: the with statement's start finds it so


def run_demo(
    data: Path | None = None,
    speed: float = 1.0,
    out: Path = Path("demo.png"),
    viewer: bool = False,
    quiet: bool = False,
    summary_json: bool = False,
    recognizer: RecognizerSettings | None = None,
    dashboard: str | None = None,
) -> dict[str, Any]:
    """Run the closed loop once; returns the summary (printed unless ``quiet`` or ``summary_json``).

    ``recognizer``: run-time settings to serve the vocabulary with (its decoder, say) instead
    of those stored in it. ``dashboard``: ``HOST:PORT`` to serve the live view on while it runs.
    """
    # Offscreen rendering: MuJoCo picks its GL backend when first imported (by the robot).
    os.environ.setdefault("MUJOCO_GL", "egl")
    log = _logger(quiet)
    vocab, motion, truth = _performance(data, log, recognizer)
    if recognizer is not None and recognizer.decoder != "auto":
        vocab = vocab.with_recognizer(recognizer)
    reason = vocab.recognizer.decoder_reason
    log(f"recognizer: the {vocab.recognizer.decoder} decoder" + (f" ({reason})" if reason else ""))
    recorder = _Recorder(log)
    robot_result, t_stream = _closed_loop(vocab, motion, speed, recorder, _free_endpoint(), dashboard)
    elapsed = time.perf_counter() - recorder.started
    frame_times = t_stream + np.arange(motion.n_frames) / (motion.fps * max(speed, 1e-9))
    events, states = recorder.events, recorder.states
    summary = _summary(vocab, motion, truth, events, states, robot_result, elapsed, frame_times)
    try:
        _image_strip(motion, states, out, speed)
        summary["image"] = str(out)
    except Exception as error:
        summary["image"] = f"not written ({type(error).__name__}: {error}); set MUJOCO_GL=egl or osmesa"
    if viewer and os.environ.get("DISPLAY"):
        _replay_in_viewer(states)
    if not summary_json:
        log(_format_summary(summary))
    return summary


def _summary(
    vocab: Any,
    motion: Any,
    truth: np.ndarray,
    events: list[Any],
    states: list[Any],
    robot: dict[str, float],
    elapsed: float,
    frame_times: np.ndarray,
) -> dict[str, Any]:
    from primitives.recognize.timeline import Timeline

    def frame_labels(onsets: bool) -> np.ndarray:
        """Each frame's label from the action events: from the frame a start was reported at, or
        from the decoder's onset with the decoder's revisions."""
        timeline = Timeline()
        for e in events:
            if e.kind != "action" or e.phase == "end" or (e.phase == "revise" and not onsets):
                continue
            start = e.start_seq if onsets and e.start_seq is not None else e.seq
            if e.phase == "revise":
                timeline.restate(start, e.label)
            else:
                timeline.start(start, e.label)
        return timeline.labels(motion.n_frames)

    predicted = frame_labels(onsets=False)
    labelled = truth != ""
    placed = frame_labels(onsets=True)
    by_onset = float(np.mean(placed[labelled] == truth[labelled]))
    window = vocab.manifest.window_frames
    exact = float(np.mean(predicted[labelled] == truth[labelled]))
    # A causal recognizer lags: right when it names an action performed within the last window.
    recent = [predicted[t] in set(truth[max(0, t - window) : t + 1]) for t in np.flatnonzero(labelled)]

    def runs(labels: np.ndarray) -> list[str]:
        out: list[str] = []
        for label in labels:
            if label and (not out or out[-1] != label):
                out.append(label)
        return out

    behaviors = [e.label for e in events if e.kind == "behavior" and e.phase == "start"]
    errors = [s[2] for s in states]
    summary: dict[str, Any] = {
        "frames": motion.n_frames,
        "seconds": round(elapsed, 1),
        "accuracy": round(exact, 3),
        "frames_right": round(exact, 3),
        "accuracy_within_window": round(float(np.mean(recent)), 3),
        "frames_right_by_onset": round(by_onset, 3),
        "decoder": vocab.recognizer.decoder,
        "truth_sequence": runs(truth),
        "recognized_sequence": runs(predicted),
        "recognized_sequence_by_onset": runs(placed),
        "behaviors_started": len(behaviors),
        "commands": int(robot.get("commands", 0)),
        "tracking_error_deg_mean": round(float(np.mean(errors)), 3) if errors else None,
        "tracking_rms_deg": round(robot.get("tracking_rms_deg", 0.0), 3),
        "peak_speed_ratio": round(robot.get("peak_speed_ratio", 0.0), 3),
        "realtime_factor": round(robot.get("realtime_factor", 0.0), 2),
    }
    summary.update(_imitation(motion, truth, predicted, states, frame_times))
    return summary


def _imitation(
    motion: Any, truth: np.ndarray, predicted: np.ndarray, states: list[Any], frame_times: np.ndarray
) -> dict[str, Any]:
    """The robot against the performer (:mod:`models.fidelity`), split by whether recognition was right."""
    from models.adonis import JOINTS
    from models.fidelity import imitation_report
    from models.mapping import ChannelMap

    if len(states) < 3:
        return {"imitation_rms_deg": None, "imitation_lag_s": None}
    times = np.array([s[0] for s in states])
    executed = np.array([s[1] for s in states], dtype=np.float64)
    order = np.flatnonzero(np.diff(times, prepend=-np.inf) > 0)
    reference = ChannelMap(list(motion.channels))(motion.values)
    channels = [j.channel for j in JOINTS]
    report = imitation_report(reference, frame_times, executed[order], times[order], predicted, truth, channels)
    return report.figures()


def _format_summary(s: dict[str, Any]) -> str:
    lines = [
        "",
        "summary",
        f"  {s['frames']} frames in {s['seconds']} s; frames labelled right: {s['accuracy']:.1%} "
        f"({s['accuracy_within_window']:.1%} allowing the recognizer's one-window lag)",
        f"  truth:      {' > '.join(s['truth_sequence'][:24])}",
        f"  recognized: {' > '.join(s['recognized_sequence'][:24])}",
        f"  {s['behaviors_started']} behaviors started; {s['commands']} imitation commands followed; "
        f"tracking error {s['tracking_error_deg_mean']} deg (mean RMS over joints)",
        f"  imitation against the performer: {s['imitation_rms_deg']} deg RMS at a lag of {s['imitation_lag_s']} s; "
        f"right unit {s.get('imitation_rms_deg_recognized_right')} deg, "
        f"wrong unit {s.get('imitation_rms_deg_recognized_wrong')} deg; "
        f"all joints within 10 deg on {s.get('imitation_within_10deg', 0) or 0:.1%} of frames",
        f"  fastest joint at {s['peak_speed_ratio']:.2f} x its limit (the training motion's largest speed)",
        f"  image: {s.get('image')}",
    ]
    return "\n".join(lines)


def _image_strip(motion: Any, states: list[Any], out: Path, speed: float, n: int = 6) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from models.mapping import ChannelMap
    from models.sim import AdonisSim

    if not states:
        raise RuntimeError("no robot state was received")
    to_adonis = ChannelMap(list(motion.channels))
    sim = AdonisSim()
    t_states = np.array([s[0] for s in states])
    t0 = t_states[0]
    duration = motion.duration / max(speed, 1e-9)
    fig, axes = plt.subplots(2, n, figsize=(2.4 * n, 4.8))
    for k, when in enumerate(np.linspace(0.1, 0.95, n) * duration):
        frame = min(motion.n_frames - 1, int(when * max(speed, 1e-9) * motion.fps))
        sim.set_positions(to_adonis(motion.values[frame])[0])
        axes[0, k].imshow(sim.render())
        i = int(np.argmin(np.abs(t_states - (t0 + when))))
        sim.set_positions(np.asarray(states[i][1]))
        axes[1, k].imshow(sim.render())
        axes[0, k].set_title(f"{when:.0f} s", fontsize=8)
        for ax in axes[:, k]:
            ax.axis("off")
    axes[0, 0].text(-20, 120, "performer", rotation=90, fontsize=9, va="center")
    axes[1, 0].text(-20, 120, "Adonis", rotation=90, fontsize=9, va="center")
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    sim.close()


def _replay_in_viewer(states: list[Any]) -> None:
    import mujoco.viewer

    from models.sim import AdonisSim

    sim = AdonisSim()
    with mujoco.viewer.launch_passive(sim.model, sim.data) as view:
        for _, positions, _ in states:
            sim.set_positions(np.asarray(positions))
            view.sync()
            time.sleep(0.02)


def demo_command(parser: argparse.ArgumentParser) -> Any:
    """Closed-loop imitation demo: performer -> recognition service -> Adonis, all on loopback."""
    parser.add_argument("--data", type=Path, help="real motion capture folder (e.g. ../shared/mocap)")
    parser.add_argument("--speed", type=float, default=1.0, help="playback speed of the performance")
    parser.add_argument("--out", type=Path, default=Path("demo.png"), help="image strip to write (default %(default)s)")
    parser.add_argument("--viewer", action="store_true", help="replay in the MuJoCo viewer (needs a display)")
    parser.add_argument("--json", action="store_true", help="print the summary as one JSON object, last")
    parser.add_argument(
        "--dashboard",
        nargs="?",
        const="127.0.0.1:8050",
        metavar="HOST:PORT",
        help="serve the live browser view while the demo runs (the flag alone: 127.0.0.1:8050) and print its URL",
    )
    add_model_options(
        parser, RecognizerSettings, "recognizer settings (default: the vocabulary's; the decoder chosen on its "
        "training data)", skip={"decoder_reason"}, defaults=COMMAND_DEFAULTS,
    )  # fmt: skip

    def run(args: argparse.Namespace) -> int:
        import json

        given = given_options(args, RecognizerSettings)
        settings = model_from_args(args, RecognizerSettings, "recognizer") if given else None
        summary = run_demo(
            args.data, args.speed, args.out, args.viewer, summary_json=args.json, recognizer=settings,
            dashboard=args.dashboard,
        )  # fmt: skip
        if args.json:
            print(json.dumps(summary), flush=True)
        return 0

    return run
