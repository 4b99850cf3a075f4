"""The project beside its peers on the same real data, in one run: three tables.

1. HDM05 cut clips (train actors bd/bk/dg, test mm/tr): segment accuracy, macro-F1, ARI/NMI of
   the derived units (peers without units: k-means told the true k on their representation),
   fit time, prediction time per segment; then the project (default settings) and every peer
   again on joint positions (``--features positions``, one canonical skeleton; rows marked
   ``[positions]``, ``features`` in the JSON), so that like is compared with like.
2. CMU exercises, leave one trial out, streamed: every method decides on the same causal
   0.5 s window every 12 frames and holds its label in between; per-frame accuracy on known
   classes (the project's row is ``primitives evaluate --stream``, with its 0.3 s smoothing),
   the recognized sequence as a segmentation (edit score, F1@50, runs per true segment),
   decision time (all methods timed in batch over the windows); then the project with
   ``--features positions`` and every peer on its features (``[positions]``).
   2b. Leave one trial and one class out: the AUROC of each method's own novelty measure
   (nearest distance, or negative log-likelihood per frame) for the unseen class's frames;
   the project's recall and false unknown rate at its threshold.
3. Speed and scale against scikit-learn's Isomap (bench/isomap_speed.py).

Settings: the project uses its defaults (``--clustering auto``: sweep-and-prune or Ward
agglomeration, chosen by leave-one-group-out on the training data); two more project rows
derive the units by each candidate alone, everything else the same. PCA primitives: 16-frame time
normalization, PCA to 99% variance (at most 40). scikit-learn Isomap: K = 7, 10 components. DTW: dtaidistance
multivariate DTW on 30 fps frames, Sakoe-Chiba band 25%. HMM: hmmlearn GaussianHMM, 4 states,
diagonal covariance, 12 PCA dims, 60 fps frames. Raw 1-NN: the project's own descriptors
without the embedding. No setting is tuned on test data.

    python bench/compare.py [--full] [--tables 1 2 2b 3] [--json]
"""

from __future__ import annotations

import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bench import harness
from bench.common import cmu_class_folds, cmu_folds, figure, frame_labels, hdm05_dir, need, single_thread

single_thread()

import numpy as np  # noqa: E402

from bench.peers import DTW1NN, PCANN, HMMPerClass, IsomapNN, Peer, RawNN, time_normalized  # noqa: E402
from primitives.data.loading import LabeledData, load_labeled  # noqa: E402
from primitives.evaluation.contract import evaluate_vocabulary, unit_agreement  # noqa: E402
from primitives.evaluation.metrics import adjusted_rand_index, auroc, macro_f1, normalized_mutual_information  # noqa: E402
from primitives.evaluation.report import VocabularyScores  # noqa: E402
from primitives.evaluation.segmental import labelled_spans, segmentation_scores  # noqa: E402
from primitives.evaluation.selection import CANDIDATES, candidate_name, candidates, resolve_clustering  # noqa: E402
from primitives.recognize.recognizer import assign, classify_segment  # noqa: E402
from primitives.represent.descriptors import segment_descriptor  # noqa: E402
from primitives.training.config import TrainerConfig  # noqa: E402
from primitives.training.trainer import train, train_candidates  # noqa: E402
from primitives.units.clustering import kmeans  # noqa: E402
from primitives.vocab.manifest import RecognizerSettings  # noqa: E402
from primitives.vocab.vocabulary import Vocabulary, base_label  # noqa: E402


def body_features(vocab: Vocabulary, values: np.ndarray) -> np.ndarray:
    return np.hstack(vocab.frame_features(values))


def descriptor(vocab: Vocabulary, values: np.ndarray) -> np.ndarray:
    spec = vocab.descriptor
    return np.hstack(
        [
            s.reduce(segment_descriptor(f, spec)[None, :])
            for s, f in zip(vocab.substructures, vocab.frame_features(values), strict=True)
        ]
    )


def row(name: str, acc: float, f1: float, ari: float | None, nmi: float | None, fit: float, predict_ms: float) -> str:
    fmt = lambda v: "   -  " if v is None else f"{v:6.3f}"  # noqa: E731
    return f"| {name:<44} | {acc:6.3f} | {f1:6.3f} | {fmt(ari)} | {fmt(nmi)} | {fit:7.2f} | {predict_ms:9.2f} |"


def table_hdm05() -> list[dict[str, object]]:
    need(hdm05_dir())
    train_data, test_data = load_labeled(hdm05_dir() / "train.csv"), load_labeled(hdm05_dir() / "test.csv")

    def segs(data):
        out = []
        for r in data.ranges:
            m = data.motions[r.motion]
            out.append((m.values[(r.start or 0) : (r.stop or m.n_frames)], r.label))
        return out

    tr, te = segs(train_data), segs(test_data)
    y_tr, y_te = np.array([label for _, label in tr]), np.array([label for _, label in te])
    print("Table 1. HDM05 cut clips: train actors bd/bk/dg (57 clips), test mm/tr (38), 11 classes")
    print(f"| {'method':<44} | acc    | mF1    | ARI    | NMI    | fit s   | ms/segment |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    out: list[dict[str, object]] = []
    for config in PROJECTS.values():
        vocab, entry = _hdm05_project(train_data, te, y_te, config)
        out.append(entry)  # the peers use the last one's features, which every project row shares
    out += _hdm05_peers(vocab, tr, te, y_tr, y_te, "rotations")
    # The same on joint positions (one canonical skeleton for every actor): the project with
    # its defaults otherwise, and every peer on those features, so like is compared with like.
    posed, entry = _hdm05_project(train_data, te, y_te, TrainerConfig(features="positions"))
    out.append(entry)
    out += _hdm05_peers(posed, tr, te, y_tr, y_te, "positions")
    print()
    return out


def _hdm05_project(
    train_data: LabeledData, te: list[tuple[np.ndarray, str]], y_te: np.ndarray, config: TrainerConfig
) -> tuple[Vocabulary, dict[str, object]]:
    """A project row of Table 1: ``config`` trained on ``train_data``, each test clip classified."""
    t0 = time.perf_counter()
    trained = train(train_data.motions, train_data.ranges, config)
    fit = time.perf_counter() - t0
    t0 = time.perf_counter()
    pred = np.array([base_label(classify_segment(trained, v).label) for v, _ in te])
    ms = 1000 * (time.perf_counter() - t0) / len(te)
    ua = unit_agreement(trained)
    method = candidate_name(trained.manifest.training)
    how = f"auto: {method}" if config.clustering == "auto" else method
    features = trained.manifest.training.features
    name = f"project (ST-Isomap, {how}, {trained.n_units} units)" + (" [positions]" if features == "positions" else "")
    print(row(name, float(np.mean(pred == y_te)), macro_f1(y_te, pred), ua["ari"], ua["nmi"], fit, ms))
    entry: dict[str, object] = {"method": name, "features": features, "accuracy": float(np.mean(pred == y_te))}
    entry |= {"macro_f1": macro_f1(y_te, pred), "ari": ua["ari"], "nmi": ua["nmi"], "fit_s": fit, "ms_per_segment": ms}
    return trained, entry


def _hdm05_peers(
    vocab: Vocabulary,
    tr: list[tuple[np.ndarray, str]],
    te: list[tuple[np.ndarray, str]],
    y_tr: np.ndarray,
    y_te: np.ndarray,
    features: str,
) -> list[dict[str, object]]:
    """Table 1's peer rows on ``vocab``'s per-frame features (``features`` names them)."""
    k = len(set(y_tr.tolist()))
    feats_tr = [body_features(vocab, v) for v, _ in tr]
    feats_te = [body_features(vocab, v) for v, _ in te]
    vec_tr, vec_te = time_normalized(feats_tr), time_normalized(feats_te)
    desc_tr = np.array([descriptor(vocab, v)[0] for v, _ in tr])
    desc_te = np.array([descriptor(vocab, v)[0] for v, _ in te])
    peers: list[tuple[Peer, Any, Any, Any]] = [
        (PCANN(), vec_tr, vec_te, lambda m: m.transform(vec_tr)),
        (IsomapNN(), vec_tr, vec_te, lambda m: m.iso.embedding_),
        (DTW1NN(), feats_tr, feats_te, None),
        (HMMPerClass(), feats_tr, feats_te, None),
        (RawNN(), desc_tr, desc_te, lambda m: desc_tr),
    ]
    out: list[dict[str, object]] = []
    for model, x_tr, x_te, space in peers:
        t0 = time.perf_counter()
        model.fit(x_tr, y_tr)
        fit = time.perf_counter() - t0
        t0 = time.perf_counter()
        pred = model.predict(x_te)
        ms = 1000 * (time.perf_counter() - t0) / len(te)
        ari = nmi = None
        if space is not None:
            units = kmeans(space(model), k)
            ari, nmi = adjusted_rand_index(y_tr, units), normalized_mutual_information(y_tr, units)
        name = model.name + (
            " (project descriptors)" if isinstance(model, RawNN) and not isinstance(model, PCANN | IsomapNN) else ""
        )
        name += " [positions]" if features == "positions" else ""
        print(row(name, float(np.mean(pred == y_te)), macro_f1(y_te, pred), ari, nmi, fit, ms))
        out.append(
            {"method": name, "features": features, "accuracy": float(np.mean(pred == y_te))}
            | {"macro_f1": macro_f1(y_te, pred), "ari": ari, "nmi": nmi, "fit_s": fit, "ms_per_segment": ms}
        )
    return out


PROJECT = "project (ST-Isomap, auto units)"
#: Table 2's project row with ``--features positions`` (its defaults otherwise).
PROJECT_POSITIONS = "project (ST-Isomap, auto units) [positions]"
#: Table 2b's row of the default vocabulary with ``--decoder segments``: its novelty over time.
PROJECT_SEGMENTS = "project (ST-Isomap, auto units), segments decoder"
#: The project's rows: the defaults (``--clustering auto``), then each candidate it chooses among.
PROJECTS = {
    PROJECT: TrainerConfig(),
    **{f"project (ST-Isomap, {m} units)": TrainerConfig.model_validate({"clustering": m}) for m in CANDIDATES},
}


@dataclass
class StreamResult:
    """One method on one test trial: per-frame labels and novelty, decision time."""

    predicted: np.ndarray
    novelty: np.ndarray
    ms_per_decision: float


def stream_fold(
    tr_csv: Path, te_csv: Path, positions: bool = False, decoder: bool = False
) -> tuple[dict[str, VocabularyScores], dict[str, StreamResult], np.ndarray, set[str]]:
    """The project and every peer on one split, streamed: each project row's evaluate --stream
    figures, every method's results, the test trial's true frame labels and the training labels.
    The peers work on the default vocabulary's features; with ``positions``, the project with
    ``--features positions`` and every peer on its features too (names ending ``[positions]``);
    with ``decoder``, the default vocabulary also with the segments decoder
    (:data:`PROJECT_SEGMENTS`, evaluate --stream figures only)."""
    data = load_labeled(tr_csv)
    # One embedding, its units found both ways (the configurations differ only there). The
    # default's units are those of the candidate its inner folds choose: the same vocabulary as
    # training with auto (tests/primitives/test_selection.py), trained once.
    # With label_split auto the candidates include each derivation split by label: the default's
    # row is the one chosen, the other rows each derivation as named (unsplit).
    choice = resolve_clustering(data.motions, data.ranges, TrainerConfig())
    behaviors = TrainerConfig().behavior_iterations
    named = {
        name: each.model_copy(update={"behavior_iterations": behaviors})
        for name, each in candidates(TrainerConfig()).items()
    }
    trained = train_candidates(data.motions, data.ranges, TrainerConfig(), named)
    vocabs = {PROJECT: trained[choice.name]} | {
        name: trained[config.clustering] for name, config in PROJECTS.items() if name != PROJECT
    }
    vocab = vocabs[PROJECT]
    posed = train(data.motions, data.ranges, TrainerConfig(features="positions")) if positions else None
    if posed is not None:
        vocabs[PROJECT_POSITIONS] = posed
    # What evaluate --stream scores, for each project row.
    evaluations = {name: evaluate_vocabulary(v, te_csv, stream=True) for name, v in vocabs.items()}
    evaluations[PROJECT] |= {"clustering": choice.method, "clustering_scores": choice.scores}
    if decoder:
        segments = vocabs[PROJECT].with_recognizer(RecognizerSettings(decoder="segments"))
        evaluations[PROJECT_SEGMENTS] = evaluate_vocabulary(segments, te_csv, stream=True)
    test = load_labeled(te_csv)
    truth = frame_labels(test)
    out, y_tr = _stream_peers(vocab, data, test, "")
    if posed is not None:
        out |= _stream_peers(posed, data, test, " [positions]")[0]
    ends = np.arange(0, test.motions[0].n_frames, 12)
    for name, v in vocabs.items():
        reduced_te = v.window_points(v.frame_features(test.motions[0].values), ends, v.manifest.window_frames)
        t0 = time.perf_counter()
        assign(v, reduced_te, stream=True)  # the project's decisions, timed in batch like the peers'
        out[name] = StreamResult(np.array([]), np.array([]), 1000 * (time.perf_counter() - t0) / len(ends))
    return evaluations, out, truth, set(y_tr.tolist())


def _stream_peers(
    vocab: Vocabulary, data: LabeledData, test: LabeledData, suffix: str
) -> tuple[dict[str, StreamResult], np.ndarray]:
    """Every peer on ``vocab``'s features, streamed over the test trial; and the training labels."""
    length, every = vocab.manifest.window_frames, 12
    names = vocab.manifest.labels
    windows_tr, labels_tr = [], []
    for (m, start, stop), label in zip(vocab.points.segments, vocab.points.labels, strict=True):
        if label >= 0:
            windows_tr.append(body_features(vocab, data.motions[m].values[start:stop]))
            labels_tr.append(names[label])
    y_tr = np.array(labels_tr)
    motion = test.motions[0]
    feats = body_features(vocab, motion.values)
    ends = np.arange(0, motion.n_frames, every)
    windows_te = [feats[max(0, e - length + 1) : e + 1] for e in ends]
    desc_tr = vocab.runtime.training.points[vocab.points.labels >= 0]
    desc_te = np.hstack(vocab.window_points(vocab.frame_features(motion.values), ends, length))
    peers: list[tuple[Peer, Any, Any]] = [
        (PCANN(), time_normalized(windows_tr, 8), time_normalized(windows_te, 8)),
        (IsomapNN(), time_normalized(windows_tr, 8), time_normalized(windows_te, 8)),
        (DTW1NN(), windows_tr, windows_te),
        (HMMPerClass(), windows_tr, windows_te),
        (RawNN(), desc_tr, desc_te),
    ]
    out = {}
    for model, x_tr, x_te in peers:
        model.fit(x_tr, y_tr)
        t0 = time.perf_counter()
        decided, novelty = model.scored(x_te)
        per = 1000 * (time.perf_counter() - t0) / len(ends)
        name = (model.name if type(model) is not RawNN else "raw 1-NN (project descriptors)") + suffix
        out[name] = StreamResult(
            np.repeat(decided, every)[: motion.n_frames].astype(object),
            np.repeat(novelty, every)[: motion.n_frames],
            per,
        )
    return out, y_tr


def table_cmu() -> list[dict[str, object]]:
    print("Table 2. CMU exercises, leave one trial out, streamed (causal 0.5 s windows, a decision every 12 frames)")
    print(
        "| method | 13_29 | 13_30 | 13_31 | 14_14 | mean | edit_score | f1_at_50 | runs / true segments | ms/decision |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    results: dict[str, list[float]] = {}
    segmentation: dict[str, list[Mapping[str, Any]]] = {}
    timing: dict[str, list[float]] = {}
    for trial, tr_csv, te_csv in cmu_folds():
        evaluations, methods, truth, known_labels = stream_fold(tr_csv, te_csv, positions=True)
        for name, r in evaluations.items():
            results.setdefault(name, []).append(figure(r, "accuracy_known"))
            segmentation.setdefault(name, []).append(r)
            timing.setdefault(name, []).append(methods[name].ms_per_decision)
        known = np.isin(truth, list(known_labels))
        spans = labelled_spans(truth != "")
        for name, result in methods.items():
            if name in PROJECTS or name == PROJECT_POSITIONS:
                continue
            pred = result.predicted
            results.setdefault(name, []).append(float(np.mean(pred[known] == truth[known])))
            segmentation.setdefault(name, []).append(
                segmentation_scores([(truth[a:b], pred[a:b]) for a, b in spans], known_labels)
            )
            timing.setdefault(name, []).append(result.ms_per_decision)
        print(f"  fold {trial} done", file=sys.stderr, flush=True)
    rows = []
    for name, accs in results.items():
        seg = segmentation[name]
        row = {
            "method": name,
            "accuracy_known": accs,
            "mean": float(np.mean(accs)),
            "edit_score": float(np.mean([x["edit_score"] for x in seg])),
            "f1_at_50": float(np.mean([x["f1_at_50"] for x in seg])),
            "n_runs": float(np.mean([x["n_runs"] for x in seg])),
            "n_true_segments": float(np.mean([x["n_true_segments"] for x in seg])),
            "ms_per_decision": float(np.median(timing[name])),
        }
        if name == PROJECT:
            row["clustering"] = [x["clustering"] for x in seg]
        rows.append(row)
        cells = " | ".join(f"{a:.3f}" for a in accs)
        print(
            f"| {name} | {cells} | {row['mean']:.3f} | {row['edit_score']:.3f} | {row['f1_at_50']:.3f} | "
            f"{row['n_runs']:.1f} / {row['n_true_segments']:.1f} | {row['ms_per_decision']:.3f} |"
        )
    print()
    return rows


def table_cmu_unknown(classes: list[str]) -> list[dict[str, object]]:
    """Leave one trial and one class out: how well each method's own novelty flags the class."""
    print("Table 2b. CMU exercises, leave one trial and one class out (ArmCircle, Jog, Squat), streamed")
    print("| method | unknown_auroc (mean, min-max over runs) | unknown_recall | false_unknown_rate |")
    print("| --- | --- | --- | --- |")
    aurocs: dict[str, list[float]] = {}
    recall: dict[str, list[float]] = {}
    false_unknown: dict[str, list[float]] = {}
    for held, trial, tr, te in cmu_class_folds(classes):
        evaluations, methods, truth, _ = stream_fold(tr, te, decoder=True)
        for name, r in evaluations.items():
            # The segments decoder's row: the AUROC of its own novelty, not of the distance
            # (which is the default row's).
            key = "unknown_auroc_decoder" if name == PROJECT_SEGMENTS else "unknown_auroc"
            aurocs.setdefault(name, []).append(figure(r, key))
            recall.setdefault(name, []).append(figure(r, "unknown_recall"))
            false_unknown.setdefault(name, []).append(figure(r, "false_unknown_rate"))
        labelled = truth != ""
        unseen = truth[labelled] == held
        for name, result in methods.items():
            value = auroc(result.novelty[labelled], unseen) if name not in PROJECTS else None
            if value is not None:
                aurocs.setdefault(name, []).append(value)
        print(f"  {held} out, test {trial} done", file=sys.stderr, flush=True)
    rows = []
    for name, values in aurocs.items():
        row: dict[str, object] = {"method": name, "unknown_auroc": values, "mean_unknown_auroc": float(np.mean(values))}
        extra = "- | -"
        if name in PROJECTS or name == PROJECT_SEGMENTS:
            rate, fu = float(np.mean(recall[name])), float(np.mean(false_unknown[name]))
            row |= {"unknown_recall": rate, "false_unknown_rate": fu}
            extra = f"{rate:.3f} | {fu:.3f}"
        rows.append(row)
        print(f"| {name} | {np.mean(values):.3f} ({min(values):.3f}-{max(values):.3f}) | {extra} |")
    print(
        "Only the project decides `unknown`; the peers' AUROC is from their own distance or likelihood, "
        "the segments decoder's from its novelty over time (the best unknown path's lead)."
    )
    print()
    return rows


def main() -> None:
    parser = harness.parser(__doc__, mocap=True)
    parser.add_argument("--full", action="store_true", help="table 3 with exact MDS and scikit-learn at N = 20,000")
    parser.add_argument(
        "--tables",
        nargs="+",
        choices=["1", "2", "2b", "3"],
        default=["1", "2", "2b", "3"],
        help="the tables to make (default all; the JSON keys of the others are empty)",
    )
    args = harness.parse(parser)
    t0 = time.perf_counter()
    print(f"bench/compare.py, {time.strftime('%Y-%m-%d')}, one BLAS thread\n")
    tables = set(args.tables)
    hdm05 = table_hdm05() if "1" in tables else []
    cmu = table_cmu() if "2" in tables else []
    cmu_unknown = table_cmu_unknown(["ArmCircle", "Jog", "Squat"]) if "2b" in tables else []
    speed: object = {}
    if "3" in tables:
        print("Table 3. Speed and scale (fit, peak traced memory, out-of-sample projection of one point)")
        from bench.isomap_speed import run

        limit = 20000 if args.full else 5000
        speed = run([1000, 5000, 20000], sklearn_max=limit, exact_max=limit)
    print(f"\ntotal {time.perf_counter() - t0:.0f} s")
    harness.finish(
        args,
        {
            "hdm05": hdm05,
            "cmu": cmu,
            "cmu_unknown": cmu_unknown,
            "speed": speed,
            "seconds": time.perf_counter() - t0,
        },
    )


if __name__ == "__main__":
    main()
