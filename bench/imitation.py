"""Imitation against the performer: Adonis' executed motion beside the performer's, closed loop, offline.

The service's per-performer pipeline (recognition, imitation commands) and the robot's command
follower and physics run in lock step on one clock, frame by frame, without the network: the
same components as ``primitives demo``, deterministic and faster than real time. For every
streamed performance it reports the imitation RMS against the performer at the best constant lag
(:mod:`models.fidelity`), how much of the error falls on frames where the recognizer named the
wrong action, the robot's tracking error against its own targets, and the executed joint speeds
against the training motion's largest (``peak_speed_ratio``, 1.0 = the training peak) and their
accelerations against Adonis' limits. Four imitation settings run side by side on each
performance: ``from start`` (a command on each change of action, played from the action's
beginning), ``phase aligned`` (commands start at the performer's phase and are renewed every
0.1 s while an action goes on), ``anchored`` (phase aligned, and each command's start moved
onto the observed posture, the difference fading over 2 s); these three hold still on unknown
motion. ``mirrored`` (the default) is anchored, and copies unknown motion from the performer's
filtered posture. Then every coherent behavior of the vocabulary, linked
(:func:`primitives.synthesis.behavior.link`) and sent as one command: the linked trajectory's
peak speed and the executed one's, against the training motion's.

    python bench/imitation.py [--cmu] [--json]

Synthetic: the default vocabulary and the demo's unseen performance. ``--cmu``: each CMU trial
streamed by a vocabulary trained on the other three (leave one trial out).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from bench import harness
from bench.common import cmu_folds, frame_labels, single_thread

single_thread()

from models.adonis import JOINTS  # noqa: E402
from models.fidelity import imitation_report, joint_speeds  # noqa: E402
from models.mapping import ChannelMap  # noqa: E402
from models.robot import CommandFollower  # noqa: E402
from models.sim import AdonisSim  # noqa: E402
from primitives.data.motion import Motion  # noqa: E402
from primitives.vocab.vocabulary import Vocabulary, base_label  # noqa: E402
from service.pipeline import PerformerPipeline  # noqa: E402
from service.schemas import ActionEvent  # noqa: E402
from service.settings import PipelineSettings  # noqa: E402

SETTINGS = {
    "from start": PipelineSettings(phase_aligned=False, resync_seconds=0.0, anchor_seconds=0.0, unknown_motion="hold"),
    "phase aligned": PipelineSettings(anchor_seconds=0.0, unknown_motion="hold"),
    "anchored": PipelineSettings(unknown_motion="hold"),
    "mirrored": PipelineSettings(unknown_motion="mirror"),
}
ACCELERATION = np.array([j.acceleration for j in JOINTS])


def closed_loop(vocab: Vocabulary, motion: Motion, truth: np.ndarray, settings: PipelineSettings) -> dict[str, Any]:
    """Stream ``motion`` through a pipeline whose commands drive Adonis; the imitation figures."""
    pipeline = PerformerPipeline(vocab, "performer", settings)
    sim = AdonisSim()
    follower = CommandFollower(sim)
    to_adonis = ChannelMap(list(motion.channels))
    executed = np.zeros((motion.n_frames, len(JOINTS)))
    recognized = np.full(motion.n_frames, "", dtype=object)
    label = ""
    tracking: list[float] = []
    for i, row in enumerate(motion.values):
        t = i / motion.fps
        while sim.time < t - 1e-9:
            target = follower.step()
            tracking.append(float(np.sqrt(np.mean((sim.positions - target) ** 2))))
        executed[i] = sim.positions
        events, _ = pipeline.push(i, t, row)
        for event in events:
            if isinstance(event, ActionEvent) and event.phase == "start":
                label = base_label(event.label)
        recognized[i] = label
        command = pipeline.take_command()
        if command is not None:
            follower.accept(command.channels, command.array(), command.dt, command.label, command.max_speed)
    sim.close()
    times = np.arange(motion.n_frames) / motion.fps
    reference = to_adonis(motion.values)
    report = imitation_report(reference, times, executed, times, recognized, truth, [j.channel for j in JOINTS])
    _, performer_acc = joint_speeds(reference, 1.0 / motion.fps)
    labelled = truth != ""
    return {
        "frames_right": round(float(np.mean(recognized[labelled] == truth[labelled])), 3),
        **report.figures(),
        "tracking_rms_deg": round(float(np.sqrt(np.mean(np.square(tracking)))), 3),
        "peak_speed_ratio": round(float(follower.peak_speed_ratio.max()), 3),
        "peak_acceleration_ratio": round(float(follower.peak_acceleration_ratio.max()), 3),
        "performer_peak_acceleration_ratio": round(float((performer_acc / ACCELERATION).max()), 3),
        "commands": pipeline.counts["commands"],
    }


def linked_behaviors(vocab: Vocabulary) -> dict[str, Any]:
    """Each coherent behavior linked and executed as one command: peak speeds against the training's."""
    from primitives.synthesis.behavior import link

    limit = np.asarray(vocab.manifest.max_speed_degrees, dtype=np.float64)
    channels = list(vocab.channels)
    to_adonis = ChannelMap(channels)
    joint_limit = np.minimum(np.array([j.speed for j in JOINTS]), to_adonis.speeds(limit))
    synthesized, executed, accelerations = [], [], []
    for behavior in vocab.behaviors:
        if not behavior.coherent:
            continue
        trajectory = link(vocab.primitives, list(behavior.actions), vocab.max_step)
        if len(trajectory) < 3:
            continue
        speed, _ = joint_speeds(to_adonis(trajectory), 1.0 / vocab.manifest.fps)
        synthesized.append(float((speed / np.maximum(joint_limit, 1e-9)).max()))
        sim = AdonisSim()
        follower = CommandFollower(sim)
        sim.set_positions(np.clip(to_adonis(trajectory[:1])[0], follower.low, follower.high))
        follower.place(sim.positions)
        follower.accept(channels, trajectory, 1.0 / vocab.manifest.fps, f"behavior {behavior.id}", limit.tolist())
        while sim.time < len(trajectory) / vocab.manifest.fps + 0.5:
            follower.step()
        sim.close()
        executed.append(float(follower.peak_speed_ratio.max()))
        accelerations.append(float(follower.peak_acceleration_ratio.max()))
    return {
        "behaviors_linked": len(executed),
        "linked_synthesis_peak_speed_ratio": round(max(synthesized), 3) if synthesized else None,
        "linked_executed_peak_speed_ratio": round(max(executed), 3) if executed else None,
        "linked_executed_peak_acceleration_ratio": round(max(accelerations), 3) if accelerations else None,
    }


def synthetic() -> tuple[Vocabulary, Motion, np.ndarray]:
    """The demo's vocabulary and unseen performance."""
    from clients.demo import DEMO_PROGRAM, _default_vocab
    from primitives.data.synthetic import perform

    vocab = _default_vocab(lambda _text: None)
    performance = perform(program=DEMO_PROGRAM, seed=101)
    return vocab, performance.motion, performance.frame_labels()


def cmu_runs() -> list[tuple[str, Vocabulary, Motion, np.ndarray]]:
    """Each CMU trial with the vocabulary of the other three."""
    from primitives.data.loading import load_labeled
    from primitives.training.trainer import train

    out = []
    for trial, train_csv, test_csv in cmu_folds():
        data = load_labeled(train_csv)
        vocab = train(data.motions, data.ranges)
        test = load_labeled(test_csv)
        out.append((trial, vocab, test.motions[0], frame_labels(test)))
    return out


def main() -> None:
    parser = harness.parser(__doc__, mocap=True)
    parser.add_argument("--cmu", action="store_true", help="also each CMU trial, leave one trial out")
    args = harness.parse(parser)
    runs: list[tuple[str, Vocabulary, Motion, np.ndarray]] = [("synthetic", *synthetic())]
    if args.cmu:
        runs += cmu_runs()
    rows, linked = [], []
    for name, vocab, motion, truth in runs:
        for setting, settings in SETTINGS.items():
            t0 = time.perf_counter()
            row = {"performance": name, "imitation": setting, **closed_loop(vocab, motion, truth, settings)}
            seconds = time.perf_counter() - t0
            row["seconds"] = round(seconds, 1)
            # The whole closed loop (recognition, commands, 1 kHz physics) against the performance's length.
            row["realtime_factor"] = round(motion.duration / seconds, 1)
            rows.append(row)
            print(
                f"{name:>10} {setting:>13}: frames right {row['frames_right']:.3f}, imitation "
                f"{row['imitation_rms_deg']:.2f} deg at lag {row['imitation_lag_s']:.2f} s "
                f"(right unit {row['imitation_rms_deg_recognized_right']}, "
                f"wrong {row['imitation_rms_deg_recognized_wrong']}; "
                f"{row['imitation_error_share_recognition']:.0%} of it on wrong units), within 10 deg "
                f"{row['imitation_within_10deg']:.1%}, tracking {row['tracking_rms_deg']:.2f} deg, "
                f"peak speed {row['peak_speed_ratio']:.2f} x training, peak acceleration "
                f"{row['peak_acceleration_ratio']:.2f} x Adonis' limit, {row['realtime_factor']}x real time",
                flush=True,
            )
        behaviors = {"performance": name, **linked_behaviors(vocab)}
        linked.append(behaviors)
        print(
            f"{name:>10} linked behaviors: {behaviors['behaviors_linked']}; peak speed over the training's: "
            f"synthesized {behaviors['linked_synthesis_peak_speed_ratio']}, "
            f"executed {behaviors['linked_executed_peak_speed_ratio']}; peak acceleration over Adonis' limit "
            f"{behaviors['linked_executed_peak_acceleration_ratio']}",
            flush=True,
        )
    harness.finish(args, {"rows": rows, "behaviors": linked})


if __name__ == "__main__":
    main()
