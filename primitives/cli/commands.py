"""The offline sub-commands: ``train``, ``inspect``, ``plot``, ``convert``, ``evaluate``.

The trainer, the evaluation, the plotting and the ROS 2 writers are imported inside the command
that uses them: ``primitives --help`` imports every command's module, and importing the trainer
alone takes 1.6 s here (``python -c "import primitives.training.trainer"``), against 1.4 s for
the whole ``primitives --help`` as it is.
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import replace
from pathlib import Path
from typing import Any

from primitives.cli.description import describe
from primitives.cli.options import add_model_options, model_from_args
from primitives.cli.progress import ProgressBar
from primitives.data.motion import Motion
from primitives.errors import PrimitivesError
from primitives.segment.spans import TrainingRange
from primitives.training.config import TrainerConfig
from primitives.vocab.manifest import RecognizerSettings
from primitives.vocab.vocabulary import Vocabulary

__all__ = ["COMMAND_DEFAULTS", "evaluate_command", "inspect_command", "plot_command", "train_command"]


#: What the commands that train take where an option is left out, in place of the library's
#: :class:`RecognizerSettings` default (the majority filter, with which any vocabulary can be
#: served): the decoder chosen on the training data's groups
#: (:mod:`primitives.evaluation.decoder_choice`).
COMMAND_DEFAULTS = {"decoder": "auto"}


def add_trainer_options(parser: argparse.ArgumentParser) -> None:
    """The trainer's and the recognizer's settings as options."""
    add_model_options(parser, TrainerConfig, "method settings (defaults are the documented choices)")
    add_model_options(
        parser, RecognizerSettings, "recognizer settings (stored in the vocabulary)", skip={"decoder_reason"},
        defaults=COMMAND_DEFAULTS,
    )  # fmt: skip


def trainer_config(args: argparse.Namespace) -> TrainerConfig:
    """The :class:`TrainerConfig` of the given options (unset ones keep their defaults)."""
    return model_from_args(args, TrainerConfig, "method")


def recognizer_settings(args: argparse.Namespace) -> RecognizerSettings:
    """The :class:`RecognizerSettings` of the given options."""
    return model_from_args(args, RecognizerSettings, "recognizer")


def _load_training(data: list[str], group_by: str | None = None) -> tuple[list[Motion], list[TrainingRange] | None]:
    from primitives.data.loading import load_labeled, load_motions

    csvs = [d for d in data if d.lower().endswith(".csv") and _is_labels_csv(Path(d))]
    if csvs:
        if len(csvs) != len(data):
            raise PrimitivesError("give either labels CSV files or motion files/folders, not both")
        motions: list[Motion] = []
        ranges: list[TrainingRange] = []
        for csv_path in csvs:
            part = load_labeled(csv_path, group_by)
            offset = len(motions)
            motions.extend(part.motions)
            ranges.extend(replace(r, motion=r.motion + offset) for r in part.ranges)
        return motions, ranges
    if group_by is not None:
        raise PrimitivesError("--group-by needs labels CSV files (it names one of their columns)")
    return load_motions(list(data)), None


def _is_labels_csv(path: Path) -> bool:
    try:
        with path.open("rb") as handle:
            header = handle.readline().decode("latin-1").lower()
    except OSError:
        raise PrimitivesError(f"{path}: cannot be read") from None
    columns = [c.strip() for c in header.split(",")]
    return "file" in columns and "label" in columns


def train_command(parser: argparse.ArgumentParser) -> Any:
    """Derive action units from motion capture and write a vocabulary file.

    DATA are labels CSV files (file,label[,start,end]), motion files (.amc, .bvh, .csv, .mcap),
    rosbag2 folders, or folders of them. Without DATA the built-in synthetic performance is used.
    """
    parser.add_argument("data", nargs="*", metavar="DATA", help="labels CSVs, motion files or folders")
    parser.add_argument(
        "--out", "-o", default="vocabulary.vocab", help="vocabulary file to write (default: %(default)s)"
    )
    parser.add_argument("--quiet", "-q", action="store_true", help="no progress bar or summary")
    parser.add_argument(
        "--group-by",
        metavar="COLUMN",
        help="the labels CSV column naming each row's group (default: 'group', else the file)",
    )
    add_trainer_options(parser)

    def run(args: argparse.Namespace) -> int:
        import time

        from primitives.training.trainer import train

        config = trainer_config(args)
        bar = ProgressBar(enabled=None if not args.quiet else False)
        t0 = time.perf_counter()
        if args.data:
            motions, ranges = _load_training(args.data, args.group_by)
        else:
            from primitives.data.synthetic import default_training_set

            motions, ranges = default_training_set()
        vocab = train(motions, ranges, config, bar, recognizer_settings(args))
        bar.close()
        path = vocab.save(args.out)
        if not args.quiet:
            print(
                f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB): {vocab.n_units} action units from "
                f"{vocab.manifest.n_points} segments of {len(motions)} motions in {time.perf_counter() - t0:.1f} s"
            )
            reason = vocab.manifest.segmentation_reason
            print(f"segments: {vocab.manifest.segmentation}" + (f", chosen by auto ({reason})" if reason else ""))
            print(_clustering_summary(vocab))
            features, decoder = vocab.manifest.features_reason, vocab.recognizer.decoder_reason
            # A reason begins with what was chosen: "ward (auto: ...)".
            print(f"features: {features or vocab.manifest.training.features}")
            source = vocab.manifest.novelty_source
            by = f", decided on {source.training.features}" if source is not None else ""
            print(f"novelty: {vocab.manifest.novelty_reason or vocab.manifest.training.novelty}{by}")
            print(f"decoder: {decoder or vocab.recognizer.decoder}")
        return 0

    return run


def _clustering_summary(vocab: Vocabulary) -> str:
    """One line: how the action units were derived and, for ``auto``, why that way."""
    entry = vocab.manifest.clustering
    chosen = entry.selection
    method = entry.method + (f", split by label into {entry.k_split}" if entry.k_split is not None else "")
    if chosen is None:
        return f"units: {method}"
    if chosen.fallback is not None:
        return f"units: {method} (auto could not choose: {chosen.fallback})"
    scores = ", ".join(f"{name} {score:.3f}" for name, score in chosen.scores.items())
    return f"units: {method}, chosen by auto over {chosen.folds} held-out folds ({chosen.criterion}: {scores})"


def inspect_command(parser: argparse.ArgumentParser) -> Any:
    """Summarize a vocabulary file: substructures, embeddings, action units (and primitives, behaviors)."""
    parser.add_argument("file", help="vocabulary file")
    parser.add_argument("--json", action="store_true", help="print one JSON object")

    def run(args: argparse.Namespace) -> int:
        vocab = Vocabulary.load(args.file)
        info = describe(vocab)
        if args.json:
            print(json.dumps(info, indent=2))
            return 0
        print(f"{args.file}: vocabulary format {info['format_version']}, created {info['created']}")
        print(
            f"  {info['points']} training points ({info['segmentation']}, window {info['window_frames']} frames "
            f"at {info['fps']:g} fps) from {len(info['motions'])} motions, {info['channels']} channels"
        )
        posed = f", posed on the {info['skeleton']} skeleton" if info["skeleton"] else ""
        print(
            f"  features: {info['features']}, novelty {info['novelty']} decided on {info['novelty_features']}"
            f" (threshold {info['unknown_calibration']}){posed}"
        )
        for s in info["substructures"]:
            print(f"  substructure {s['name']:<10} {len(s['bones'])} bones, PCA {s['pca']}, graph {s['graph']}")
        print(f"  clustering: {info['clustering']}")
        print(f"  {len(info['units'])} action units:")
        for u in info["units"]:
            purity = "" if u["purity"] is None else f" purity {u['purity']:.2f}"
            print(f"    {u['id']:>3} {u['name']:<32} {u['size']:>5} segments{purity}")
        primitives = {p["unit"]: p for p in info["primitives"]}
        if primitives:
            print(
                f"  {len(primitives)} action primitives (instances, parameters, duration range s, pre/post radius deg):"
            )
            for p in primitives.values():
                print(
                    f"    {p['unit']:>3} {p['name']:<32} {p['instances']:>3} inst {p['params']} params "
                    f"{p['duration_s'][0]:.2f}-{p['duration_s'][1]:.2f} s  "
                    f"pre {p['pre_radius_deg']:.0f} post {p['post_radius_deg']:.0f}"
                )
        behaviors = info["behaviors"]
        if behaviors:
            coherent = [b for b in behaviors if b["coherent"]]
            print(
                f"  {len(coherent)} behaviors ({len(behaviors) - len(coherent)} further groups are single executions):"
            )
            for b in behaviors:
                tag = "" if b["coherent"] else "  (not a behavior: no repetition)"
                print(f"    {b['id']:>3} {b['name']}  [{b['runs']} runs, {b['size']} segments]{tag}")
        return 0

    return run


def plot_command(parser: argparse.ArgumentParser) -> Any:
    """Draw a vocabulary's embeddings coloured by action unit, and its data-pair weight matrix."""
    parser.add_argument("file", help="vocabulary file")
    parser.add_argument("--out", "-o", default="vocabulary.png", help="PNG to write (default: %(default)s)")

    def run(args: argparse.Namespace) -> int:
        from primitives.evaluation.plotting import plot_vocabulary

        path = plot_vocabulary(Vocabulary.load(args.file), args.out)
        print(f"wrote {path}")
        return 0

    return run


def convert_command(parser: argparse.ArgumentParser) -> Any:
    """Write a motion (AMC, BVH, CSV, MCAP, rosbag2 folder) as another format.

    OUT ending in ``.csv`` gets a joint-angle CSV, ``.mcap`` an MCAP file of
    ``sensor_msgs/msg/JointState`` (names ``<bone>_<dof>``, radians, stamps at the frame rate)
    that ``ros2 bag play`` replays, and any other name a rosbag2 folder (MCAP storage).
    """
    parser.add_argument("input", metavar="IN", help="motion file or rosbag2 folder")
    parser.add_argument("output", metavar="OUT", help="file.csv, file.mcap, or a new rosbag2 folder")
    parser.add_argument("--topic", help="JointState topic to read from IN and to write (default /joint_states)")
    parser.add_argument(
        "--start-time", type=float, default=0.0, help="stamp of the first frame in seconds (ROS output)"
    )

    def run(args: argparse.Namespace) -> int:
        from primitives.data.io import read_motion, write_csv_motion
        from primitives.data.io.ros2 import DEFAULT_TOPIC, write_mcap, write_rosbag2

        motion = read_motion(args.input, args.topic)
        out = Path(args.output)
        if out.resolve() == Path(args.input).resolve():
            raise PrimitivesError(f"{out}: OUT is IN")
        topic = args.topic or DEFAULT_TOPIC
        suffix = out.suffix.lower()
        if suffix == ".csv":
            write_csv_motion(motion, out)
        elif suffix == ".mcap":
            write_mcap(motion, out, topic, args.start_time)
        elif suffix:
            raise PrimitivesError(f"{out}: write .csv, .mcap, or a rosbag2 folder (a name without suffix)")
        else:
            write_rosbag2(motion, out, topic, args.start_time)
        print(f"wrote {out}: {motion.n_frames} frames, {len(motion.channels)} channels at {motion.fps:g} fps")
        return 0

    return run


def evaluate_command(parser: argparse.ArgumentParser) -> Any:
    """Score the method on labelled data (the evaluation contract; --json for one object).

    --train A.csv --test B.csv: train on A, score on B. --vocab FILE --test B.csv: score a saved
    vocabulary. --cv A.csv: leave one group out over A (groups from its 'group' column, or
    --group-by COLUMN; else every file is a group), printing the folds and their mean.
    """
    parser.add_argument("--train", help="labels CSV of the training data")
    parser.add_argument("--test", help="labels CSV of the test data")
    parser.add_argument("--vocab", help="score this vocabulary file on --test instead of training one")
    parser.add_argument("--cv", metavar="CSV", help="leave-one-group-out cross-validation over this labels CSV")
    parser.add_argument("--group-by", metavar="COLUMN", help="the labels CSV column that names the groups")
    parser.add_argument(
        "--stream", action="store_true", help="feed test files frame by frame through the online recognizer"
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    add_trainer_options(parser)

    def run(args: argparse.Namespace) -> int:
        from primitives.data.loading import load_labeled
        from primitives.evaluation.contract import cross_validate, evaluate, evaluate_vocabulary
        from primitives.evaluation.report import CrossValidation, Evaluation, VocabularyScores

        bar = ProgressBar(enabled=False if args.json else None)
        result: CrossValidation | VocabularyScores | Evaluation
        if args.cv is not None:
            if args.train or args.test or args.vocab:
                raise PrimitivesError("--cv takes one labels CSV: give it without --train, --test or --vocab")
            result = cross_validate(
                args.cv, args.stream, trainer_config(args), bar, recognizer_settings(args), args.group_by
            )
        elif args.vocab is not None:
            if args.train or not args.test:
                raise PrimitivesError("--vocab FILE is scored on --test CSV (and takes no --train)")
            result = evaluate_vocabulary(Vocabulary.load(args.vocab), args.test, args.stream)
        else:
            if not args.train or not args.test:
                raise PrimitivesError("give --train A.csv --test B.csv, --vocab FILE --test B.csv, or --cv A.csv")
            train_data = load_labeled(args.train, args.group_by)
            result = evaluate(train_data, args.test, args.stream, trainer_config(args), bar, recognizer_settings(args))
        bar.close()
        clean = _finite(result)
        if args.json:
            print(json.dumps(clean))
        else:
            _print_result(clean)
        return 0

    return run


def _finite(value: Any) -> Any:
    """NaN and infinities as ``None`` (JSON has neither), in nested objects too."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite(v) for v in value]
    return value


def _print_result(result: dict[str, Any], indent: str = "") -> None:
    for key, value in result.items():
        if isinstance(value, dict):
            print(f"{indent}{key}:")
            _print_result(value, indent + "  ")
        elif isinstance(value, list) and value and isinstance(value[0], dict):
            for fold in value:
                print(f"{indent}{key} {fold.get('group', '')}:")
                _print_result(fold, indent + "  ")
        else:
            text = f"{value:.4f}" if isinstance(value, float) else f"{value}"
            print(f"{indent}{key:>24}: {text}")
