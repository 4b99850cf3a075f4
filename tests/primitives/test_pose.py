"""Pose features (``features="positions"``): the same numbers offline and live, a vocabulary that keeps them."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from primitives.data.io.asf_amc import read_amc
from primitives.data.io.bvh import read_bvh
from primitives.data.loading import load_labeled
from primitives.data.motion import Motion
from primitives.data.synthetic import perform
from primitives.errors import TrainingDataError
from primitives.evaluation.selection import candidate_name, candidates, take
from primitives.kinematics import CANONICAL, body_frame, bone_ends
from primitives.recognize.kernels import features_of, pose_features, store_pose_features
from primitives.recognize.streaming import WindowEncoder
from primitives.represent.pose import PoseLayout, frame_layouts, pose_skeleton
from primitives.represent.substructures import PRESETS
from primitives.training.trainer import TrainerConfig, train
from primitives.vocab.manifest import RecognizerSettings
from primitives.vocab.vocabulary import Vocabulary
from tests.conftest import CMU, channels_of, need, write_bvh

ARMS_AND_LEGS = [s.bones for s in PRESETS["cmu"]]


@pytest.fixture(scope="module")
def trial() -> object:
    return read_amc(need(CMU) / "amc" / "13_30.amc")


@pytest.mark.mocap
def test_pose_features_are_each_substructures_joints_from_its_base(trial) -> None:  # type: ignore[no-untyped-def]
    motion = trial.slice(0, 300)
    layouts = PoseLayout.for_substructures(motion.channels, ARMS_AND_LEGS)
    ends, root, rotation = bone_ends(CANONICAL, motion)
    body = body_frame(ends, root, rotation, CANONICAL.leg_length())
    names = CANONICAL.names
    arm = layouts[1].transform(motion.values)  # left arm: clavicle ... hand from the thorax's end
    want = body[:, [names.index(b) for b in ARMS_AND_LEGS[1]]] - body[:, [names.index("thorax")]]
    np.testing.assert_allclose(arm, want.reshape(len(arm), -1), atol=1e-12)
    torso = layouts[0].transform(motion.values)
    assert torso.shape[1] == 3 + 3 * (len(ARMS_AND_LEGS[0]) - 1)  # the root's tilt, then its bones
    together = PoseLayout.combine(layouts).transform(motion.values)
    np.testing.assert_allclose(together, np.hstack([lay.transform(motion.values) for lay in layouts]), atol=1e-12)


@pytest.mark.mocap
def test_a_positions_vocabulary_streams_exactly_its_offline_features(trial, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    """A CMU trial through the live window encoder (what the service runs) gives the offline
    descriptors to 1e-9, also after the vocabulary went through its file."""
    data = load_labeled(need(CMU) / "segments.csv")
    first = [r for r in data.ranges if r.motion == 0][:4]
    vocab = train(data.motions, first, TrainerConfig(features="positions", clustering="ward"))
    vocab = Vocabulary.load(vocab.save(tmp_path / "positions.vocab"))
    assert vocab.manifest.training.features == "positions"
    values = trial.values[:400]
    feats = vocab.frame_features(values)
    length = vocab.manifest.window_frames
    encoder = WindowEncoder(vocab)
    for t, row in enumerate(values):
        encoder.push(row)
        if t % 12 == 11 or t < 3:
            got = np.hstack(encoder.points())
            want = np.hstack(vocab.window_points(feats, np.array([t]), length))
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)


def test_positions_need_an_asf_skeleton() -> None:
    p = perform(seed=1)  # the synthetic performer: Adonis' joints, no ASF bones
    with pytest.raises(TrainingDataError, match=r"features 'positions': .*has no bone\(s\) \['lelbow'"):
        train([p.motion], p.ranges(), TrainerConfig(features="positions", segmentation="labels"))


def test_the_compiled_pose_features_equal_the_numpy_ones() -> None:
    # Every dof of the canonical skeleton at random angles, a root that moves and turns.
    channels = channels_of(CANONICAL)
    rng = np.random.default_rng(3)
    values = rng.uniform(-90.0, 90.0, size=(150, len(channels)))
    groups = [["root", "lowerback", "upperback"], ["lclavicle", "lhumerus", "lradius"], ["rfemur", "rtibia", "rfoot"]]
    layout = PoseLayout.combine(PoseLayout.for_substructures(channels, groups))
    length = 20
    numpy_ring, compiled_ring = np.zeros((2 * length, layout.size)), np.zeros((2 * length, layout.size))
    first = 0
    for size in (1, 12, 7, 45, 12, 3, 70):  # blocks shorter and longer than the ring
        block = values[first : first + size]
        layout.store(block, numpy_ring, first)
        store_pose_features(layout, block, compiled_ring, first)
        np.testing.assert_allclose(compiled_ring, numpy_ring, rtol=0, atol=1e-12)
        first += size
    with pytest.raises(ValueError, match="frames has shape"):
        store_pose_features(layout, values[:, :5], compiled_ring, 0)
    # Whole motions (training, segments): the same kernel, every frame in its own row.
    np.testing.assert_allclose(pose_features(layout, values), layout.transform(values), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(features_of(layout, values), pose_features(layout, values))
    assert pose_features(layout, values[:0]).shape == (0, layout.size)


def test_features_auto_takes_rotations_and_says_why_where_positions_cannot_describe_the_data(tmp_path: Path) -> None:
    p = perform(seed=1)  # the synthetic performer: no ASF bones to pose
    vocab = train([p.motion], p.ranges(), TrainerConfig(features="auto", segmentation="labels", behavior_iterations=0))
    assert vocab.manifest.training.features == "rotations"
    assert (
        "auto could not choose" in vocab.manifest.features_reason and "has no bone(s)" in vocab.manifest.features_reason
    )
    loaded = Vocabulary.load(vocab.save(tmp_path / "auto.vocab"))
    assert loaded.manifest.features_reason == vocab.manifest.features_reason


@pytest.mark.mocap
def test_features_auto_scores_both_representations_on_held_out_trials() -> None:
    data = load_labeled(need(CMU) / "segments.csv")
    keep = [i for i, r in enumerate(data.rows) if not r.group.endswith("14_14.amc")]
    training = data.subset(keep)  # three trials of one subject: three groups
    config = TrainerConfig(features="auto", units="labels", behavior_iterations=0)
    # With the decoder chosen too, as the commands that train do by default: the features'
    # folds are scored with a decoder that can be served, then the decoder is chosen.
    vocab = train(training.motions, training.ranges, config, recognizer=RecognizerSettings(decoder="auto"))
    reason = vocab.manifest.features_reason
    assert vocab.manifest.training.features in ("rotations", "positions")
    assert reason.startswith(f"{vocab.manifest.training.features} (auto: mean accuracy_known over 3 held-out folds")
    assert "rotations 0." in reason and "positions 0." in reason
    assert vocab.recognizer.decoder != "auto" and "over 3 held-out folds" in vocab.recognizer.decoder_reason


@pytest.mark.mocap
def test_features_auto_chooses_the_units_with_the_features_on_the_same_folds() -> None:
    data = load_labeled(need(CMU) / "segments.csv")
    keep = [i for i, r in enumerate(data.rows) if not r.group.endswith("14_14.amc")]
    training = data.subset(keep)
    vocab = train(training.motions, training.ranges, TrainerConfig(features="auto", behavior_iterations=0))
    chosen = vocab.manifest.training
    selection = vocab.manifest.clustering.selection
    assert selection is not None and list(selection.scores) == list(candidates(TrainerConfig()))
    # The reason names the derivation chosen with the features; the scores are the chosen
    # features' candidates', and the vocabulary is the one those settings train.
    name = candidate_name(chosen)
    assert f"with {name} units" in vocab.manifest.features_reason
    assert take(selection.scores, selection.units) == name
    assert f"{chosen.features} {selection.scores[name]:.3f}" in vocab.manifest.features_reason
    direct = train(training.motions, training.ranges, chosen.model_copy(update={"behavior_iterations": 0}))
    assert np.array_equal(vocab.units, direct.units)


@pytest.fixture(scope="module")
def positions_with_rotations_novelty() -> tuple[Vocabulary, object]:
    """Positions recognize; rotations' novelty decides unknown (trained on two trials' first ranges)."""
    data = load_labeled(need(CMU) / "segments.csv")
    some = [r for r in data.ranges if r.motion in (0, 1)][:8]
    config = TrainerConfig(features="positions", clustering="ward", novelty_features="rotations", behavior_iterations=0)
    return train(data.motions, some, config), data


@pytest.mark.mocap
def test_a_novelty_source_decides_unknown_live_and_in_batch(positions_with_rotations_novelty, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    from primitives.recognize.recognizer import OnlineRecognizer, classify_segment, source_novel
    from primitives.vocab.vocabulary import UNKNOWN

    vocab, data = positions_with_rotations_novelty
    source = vocab.novelty_source
    assert source is not None and source.manifest.training.features == "rotations"
    assert vocab.manifest.novelty_source == source.manifest and source.manifest.novelty_source is None
    loaded = Vocabulary.load(vocab.save(tmp_path / "sourced.vocab"))
    assert loaded.novelty_source is not None and loaded.manifest == vocab.manifest
    values = data.motions[3].values[:3000]  # a trial neither was trained on, with actions they never saw
    live, again, alone, own = (
        OnlineRecognizer(v, smooth_seconds=0.0) for v in (vocab, loaded, source, replace(vocab, novelty_source=None))
    )
    ends, flags, by_own = [], [], []
    for t, row in enumerate(values):
        decided, reloaded, by_source, unsourced = live.push(row), again.push(row), alone.push(row), own.push(row)
        if live.frames_to_decision == live.every:  # this push decided
            assert decided.label == reloaded.label
            assert (decided.label == UNKNOWN) == (by_source.label == UNKNOWN)
            assert decided.distance == pytest.approx(by_source.distance)
            if decided.label != UNKNOWN:
                assert decided.label == unsourced.label or unsourced.label == UNKNOWN
            ends.append(t)
            flags.append(decided.label == UNKNOWN)
            by_own.append(unsourced.label == UNKNOWN)
    # The source's rule, not the vocabulary's own, decided: they differ on this trial.
    assert flags != by_own and any(flags)
    # The batch path asks the source the same, window by window.
    ends_a = np.array(ends[3:])
    batch = source_novel(vocab, values, ends_a)
    assert batch is not None and batch.novel.tolist() == flags[3:]
    # The decisions report the source's distance, the one behind their unknown.
    assert np.all(batch.distance[batch.novel] > 1.0) or source.manifest.relative_unknown is not None
    assert source_novel(replace(vocab, novelty_source=None), values, ends_a) is None
    whole = classify_segment(vocab, values)
    assert whole.label == UNKNOWN or whole.label in {u.name for u in vocab.manifest.units}


@pytest.mark.mocap
def test_decoder_auto_decodes_its_folds_with_their_own_novelty_source(  # type: ignore[no-untyped-def]
    positions_with_rotations_novelty, monkeypatch: pytest.MonkeyPatch
) -> None:
    import primitives.evaluation.decoder_choice as decoder_choice
    import primitives.evaluation.selection as selection
    from primitives.vocab.manifest import RecognizerSettings

    vocab, data = positions_with_rotations_novelty
    some = [r for r in data.ranges if r.motion in (0, 1)][:8]
    sources: list[str | None] = []
    real = selection.score_ranges_each

    def recorded(vocabs, *args, **kwargs):  # type: ignore[no-untyped-def]
        sources.extend(v.novelty_source and v.novelty_source.manifest.training.features for v in vocabs)
        assert all(v.novelty_source is vocabs[0].novelty_source for v in vocabs)
        return real(vocabs, *args, **kwargs)

    monkeypatch.setattr(selection, "score_ranges_each", recorded)
    settings = decoder_choice.resolve_decoder(data.motions, some, vocab, RecognizerSettings(decoder="auto"))
    assert "over 2 held-out folds" in settings.decoder_reason and settings.decoder != "auto"
    # Every candidate of both folds decoded with the fold's own rotations source deciding unknown.
    assert sources == ["rotations"] * (2 * len(decoder_choice.CANDIDATES))


def test_a_novelty_source_refuses_rules_chosen_without_it() -> None:
    from primitives.errors import SettingsError

    p = perform(seed=1)
    with pytest.raises(SettingsError, match="novelty_features 'rotations' needs a named novelty rule"):
        train([p.motion], p.ranges(), TrainerConfig(novelty="auto", novelty_features="rotations"))


def test_a_bvh_motion_is_posed_on_its_own_skeleton_as_the_asf_one_is(tmp_path: Path) -> None:
    """The canonical skeleton's poses written as BVH: an arm's, a leg's and the root's positions
    are the canonical layout's, in the BVH skeleton's unit, and the compiled path agrees."""
    channels = channels_of(CANONICAL)
    rng = np.random.default_rng(5)
    values = rng.uniform(-90.0, 90.0, size=(60, len(channels)))
    motion = read_bvh(write_bvh(tmp_path / "poses.bvh", CANONICAL, channels, values))
    tree = pose_skeleton(motion)
    assert tree is motion.skeleton
    groups = [["lclavicle", "lhumerus", "lradius"], ["rfemur", "rtibia", "rfoot"], ["root", "lowerback"]]
    bvh_groups = [[("Hips" if b == "root" else b) for b in g] for g in groups]
    for group, bvh_group in zip(groups, bvh_groups, strict=True):
        (asf,) = PoseLayout.for_substructures(channels, [group])
        (bvh,) = frame_layouts(motion.channels, [bvh_group], "bvh", "positions", tree)
        assert bvh.size == asf.size
        # Points in each skeleton's leg lengths; the root's up row is a direction.
        units = np.full(asf.size, tree.leg_length() / CANONICAL.leg_length())
        units[: 3 if "root" in group else 0] = 1.0
        np.testing.assert_allclose(bvh.transform(motion.values) * units, asf.transform(values), atol=1e-9)
        np.testing.assert_allclose(pose_features(bvh, motion.values), bvh.transform(motion.values), atol=1e-12)
    with pytest.raises(TrainingDataError, match="poses 'acclaim' angles; this motion is in the 'bvh'"):
        frame_layouts(motion.channels, bvh_groups, "bvh", "positions")  # the canonical skeleton: not BVH's
    moving = (*motion.channels, "lhumerus tx")
    with pytest.raises(TrainingDataError, match=r"joint\(s\) \['lhumerus'\] have translation channels"):
        frame_layouts(moving, bvh_groups, "bvh", "positions", tree)
    without = Motion(motion.values, motion.channels, motion.fps, "no-hierarchy", euler="bvh")
    with pytest.raises(TrainingDataError, match="'no-hierarchy' has BVH angles but no skeleton"):
        pose_skeleton(without)


@pytest.mark.mocap
def test_a_positions_vocabulary_of_bvh_motions_keeps_their_skeleton_live_and_in_its_file(tmp_path: Path) -> None:
    """CMU trials as BVH files (the canonical skeleton's poses): training poses them on their own
    skeleton, the file records it, and the live window encoder gives the offline descriptors."""
    data = load_labeled(need(CMU) / "segments.csv")
    channels = channels_of(CANONICAL)
    motions = [
        read_bvh(write_bvh(tmp_path / f"{i}.bvh", CANONICAL, channels, m.select(channels).values[:1500]))
        for i, m in enumerate(data.motions[:2])
    ]
    ranges = [r for r in data.ranges if r.motion in (0, 1) and r.stop <= 1500][:6]
    config = TrainerConfig(features="positions", clustering="ward", behavior_iterations=0)
    trained = train(motions, ranges, config)
    skeleton = trained.manifest.skeleton
    assert skeleton is not None and skeleton.root == "Hips" and skeleton.tree() == motions[0].skeleton
    vocab = Vocabulary.load(trained.save(tmp_path / "bvh.vocab"))
    assert vocab.manifest.skeleton == skeleton
    values = motions[1].values[:400]
    np.testing.assert_allclose(vocab.frame_features(values)[0], trained.frame_features(values)[0], atol=0)
    feats, length = vocab.frame_features(values), vocab.manifest.window_frames
    encoder = WindowEncoder(vocab)
    for t, row in enumerate(values):
        encoder.push(row)
        if t % 12 == 11:
            want = np.hstack(vocab.window_points(feats, np.array([t]), length))
            np.testing.assert_allclose(np.hstack(encoder.points()), want, rtol=0, atol=1e-9)
    rotations = train(motions, ranges, config.model_copy(update={"features": "rotations"}))
    assert rotations.manifest.skeleton is None  # only positions pose on a skeleton
