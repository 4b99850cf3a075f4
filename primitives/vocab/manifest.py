"""The vocabulary's JSON part: every setting and summary, typed and validated on load.

The arrays (embeddings, projectors, primitive instances) are not here; they are the typed parts
of :mod:`primitives.vocab.parts`, stored through the one mapping of :mod:`primitives.vocab.arrays`.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from primitives.kinematics.skeleton import Bone, BoneTree
from primitives.training.config import TrainerConfig

__all__ = [
    "DECODER_FIELDS",
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "TRAINING_VERSION",
    "BehaviorEntry",
    "BehaviorStage",
    "ClusteringEntry",
    "Manifest",
    "MotionEntry",
    "RecognizerSettings",
    "SelectionEntry",
    "SubstructureEntry",
    "UnitEntry",
]

FORMAT_NAME = "motion-primitives-vocabulary"
#: 2: typed manifest (training settings, recognizer settings, behaviors, stream reference as
#: fields of their own). Version 1 files are refused with a request to train again.
FORMAT_VERSION = 2
#: The version of the recorded training settings (``Manifest.training``). Within one version a
#: trainer setting may be added (with a default that reproduces what files without it did) or
#: removed (a file that still names it loads, the name ignored) without a new file format; a
#: setting whose meaning changes needs a new version, and files of a newer version are refused
#: with one clear line (:func:`~primitives.vocab.file.load_arrays`).
TRAINING_VERSION = 1

#: Upper bounds on sizes in a manifest: a file that claims more is refused before any array is
#: allocated from its numbers.
MAX_FRAMES = 1_000_000
MAX_COUNT = 10_000_000
#: The recognition window is held per performer (frames x channels of float64): at most this
#: long, and at most ``MAX_WINDOW_VALUES`` values (16 MB) in all.
MAX_WINDOW = 10_000
MAX_WINDOW_VALUES = 2_000_000


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class SubstructureEntry(_Model):
    """One kinematic substructure and its embedding's summary."""

    name: str
    bones: list[str] = Field(min_length=1)
    pca_components: int = Field(ge=1, le=10_000)
    n_components: int = Field(ge=1, le=1_000)
    n_neighbors: int = Field(ge=1, le=10_000)
    eigenvalues: list[float]
    scale: float = Field(gt=0)
    graph: dict[str, int]


class BoneEntry(_Model):
    """One bone of :class:`SkeletonEntry` (:class:`~primitives.kinematics.skeleton.Bone`)."""

    name: str = Field(min_length=1, max_length=200)
    parent: str = Field(min_length=1, max_length=200)
    direction: tuple[float, float, float]
    length: float = Field(ge=0, allow_inf_nan=False)
    axis: tuple[float, float, float] = (0.0, 0.0, 0.0)
    dofs: list[Literal["rx", "ry", "rz"]] = Field(default_factory=list, max_length=3)


class SkeletonEntry(_Model):
    """The skeleton features ``positions`` pose frames on, where it is not the canonical one
    (a BVH file's, :func:`~primitives.represent.pose.pose_skeleton`)."""

    name: str = Field(max_length=200)
    root: str = Field(min_length=1, max_length=200)
    root_dofs: list[Literal["tx", "ty", "tz", "rx", "ry", "rz"]] = Field(max_length=6)
    euler: Literal["acclaim", "bvh"]
    bones: list[BoneEntry] = Field(min_length=1, max_length=4096)

    @model_validator(mode="after")
    def _is_a_tree(self) -> SkeletonEntry:
        self.tree()  # parents first, unit directions: BoneTree's ValueError names the bone
        return self

    def tree(self) -> BoneTree:
        """The :class:`~primitives.kinematics.skeleton.BoneTree` it records."""
        bones = tuple(Bone(b.name, b.parent, b.direction, b.length, b.axis, tuple(b.dofs)) for b in self.bones)
        return BoneTree(self.name, bones, tuple(self.root_dofs), self.root, self.euler)

    @classmethod
    def of_tree(cls, tree: BoneTree) -> SkeletonEntry:
        """The entry of ``tree``."""
        fields = ("name", "parent", "direction", "length", "axis", "dofs")
        bones = [{f: getattr(b, f) for f in fields} for b in tree.bones]
        return cls.model_validate(
            {"name": tree.name, "root": tree.root, "root_dofs": tree.root_dofs, "euler": tree.euler, "bones": bones}
        )


class UnitEntry(_Model):
    """An action unit: a cluster of training segments."""

    id: int = Field(ge=0)
    name: str
    size: int = Field(ge=1)
    purity: float | None = Field(default=None, ge=0, le=1)
    label_counts: dict[str, int] = Field(default_factory=dict)
    median_frames: float | None = Field(
        default=None, gt=0, description="median frames of the unit's runs of consecutive training points"
    )


class MotionEntry(_Model):
    """A training motion."""

    name: str
    n_frames: int = Field(ge=1)


class SelectionEntry(_Model):
    """How ``clustering: auto`` chose the method: leave one group out over the training data.

    When the data gave nothing to choose on (no labels, one group), ``fallback`` says why and
    the first candidate was used: no folds, no scores, no criterion.
    """

    criterion: Literal["accuracy_known", "accuracy"] | None = Field(
        default=None, description="accuracy_known: streamed frames of known labels; accuracy: whole segments"
    )
    folds: int = Field(ge=0, le=MAX_COUNT, description="groups (or sets of groups) held out in turn and scored")
    scores: dict[str, float] = Field(default_factory=dict, description="each candidate's mean criterion over the folds")
    units: dict[str, float] = Field(
        default_factory=dict, description="each candidate's mean unit count over the folds (ties go to the fewest)"
    )
    fallback: str | None = Field(default=None, description="why no choice was made; the first candidate was used")

    @model_validator(mode="after")
    def _chosen_or_fallen_back(self) -> SelectionEntry:
        chosen = self.folds > 0 and bool(self.scores) and self.criterion is not None
        if chosen == (self.fallback is not None):
            raise ValueError("a selection has folds, scores and a criterion, or a fallback reason, not both")
        unscored = sorted(set(self.units) - set(self.scores))
        if unscored:
            raise ValueError(f"selection units name candidates without a score: {unscored}")
        return self


class ClusteringEntry(_Model):
    """How the action units were found."""

    method: Literal["sweep-prune", "kmeans", "ward", "labels"]
    radius: float | None = Field(default=None, gt=0, description="sweep-and-prune box radius")
    min_core: int | None = Field(default=None, ge=1, description="sweep-and-prune core threshold")
    k: int | None = Field(default=None, ge=1, description="k-means or Ward clusters (before any merge)")
    merges: int | None = Field(default=None, ge=0, description="units merged across groups (group_merge)")
    k_split: int | None = Field(default=None, ge=1, description="units after splitting them by label (label_split)")
    selection: SelectionEntry | None = Field(default=None, description="set when the method was chosen (auto)")


class BehaviorEntry(_Model):
    """A behavior unit's primitive: its actions in order and their transitions."""

    id: int = Field(ge=0)
    name: str
    actions: list[int] = Field(min_length=1)
    action_names: list[str]
    transitions: list[list[int]]
    runs: int = Field(ge=0)
    size: int = Field(ge=1)
    coherent: bool


class BehaviorStage(_Model):
    """One of the further embeddings of the behavior stage: how many groups it gave."""

    embedding: int = Field(ge=2)
    n_groups: int = Field(ge=1)
    ari: float | None = None


class RecognizerSettings(_Model):
    """How the recognizer decides with this vocabulary (run-time settings, not training ones)."""

    def decoding(self) -> dict[str, object]:
        """The fields that say how window decisions are decoded (:data:`DECODER_FIELDS`)."""
        return {name: getattr(self, name) for name in DECODER_FIELDS}

    recognize_neighbors: int = Field(
        default=1, ge=1, le=1000, description="nearest reference points that vote for a unit"
    )
    decoder: Literal["majority", "hysteresis", "duration", "evidence", "segments", "auto"] = Field(
        default="majority",
        description="streams: majority of the last 0.3 s of decisions; hysteresis (min_decisions in a row); "
        "duration (a unit's share of its median training duration in a row); evidence (online Viterbi over "
        "the distances to every unit, switch_cost per change); segments (evidence, and the best path of the "
        "last revision_seconds revises the segments reported); auto (training only): the decoder and setting "
        "that recognize held-out groups of the training data best (mean of accuracy_known and edit_score as the "
        "action events place the frames)",
    )
    decoder_reason: str = Field(
        default="", max_length=1000, description="how decoder 'auto' chose the decoder, or why it could not"
    )
    min_decisions: int = Field(
        default=3, ge=1, le=100, description="hysteresis decoder: decisions in a row to change; duration: to unknown"
    )
    duration_share: float = Field(
        default=0.5,
        gt=0,
        le=1,
        description="duration decoder: a change to a unit needs this share of its median training duration",
    )
    max_decisions: int = Field(
        default=8,
        ge=1,
        le=100,
        description="duration and evidence decoders: the most decisions in a row a change needs (its lag)",
    )
    switch_cost: float = Field(
        default=1.0,
        gt=0,
        le=100,
        description="evidence and segments decoders: the cost of a change of action, in squared distances over "
        "unknown_distance",
    )
    revision_seconds: float = Field(
        default=0.7,
        gt=0,
        le=5,
        description="segments decoder: how far back the best path may still revise the reported segments",
    )


#: The fields of :class:`RecognizerSettings` that change only how window decisions are decoded.
DECODER_FIELDS = (
    "decoder",
    "decoder_reason",
    "min_decisions",
    "duration_share",
    "max_decisions",
    "switch_cost",
    "revision_seconds",
)


class Manifest(_Model):
    """The validated JSON part of a vocabulary file."""

    format: Literal["motion-primitives-vocabulary"] = "motion-primitives-vocabulary"
    format_version: int = Field(ge=FORMAT_VERSION, le=FORMAT_VERSION)
    created: str
    training: TrainerConfig = Field(description="the settings as used, segmentation-dependent defaults resolved")
    training_version: int = Field(default=1, ge=1, le=TRAINING_VERSION, description="of the training settings")
    recognizer: RecognizerSettings = RecognizerSettings()
    fps: float = Field(gt=0, le=100_000)
    channels: list[str] = Field(min_length=1, max_length=4096)
    euler: Literal["acclaim", "bvh"]
    substructures: list[SubstructureEntry] = Field(min_length=1)
    descriptor_samples: int = Field(ge=2, le=1000)
    descriptor_spread: float = Field(ge=0)
    descriptor_velocity: float = Field(default=0.0, ge=0, description="0 in files from before it")
    segmentation: Literal["labels", "windows", "velocity"]
    segmentation_reason: str = Field(default="", max_length=500, description="why segmentation 'auto' took it")
    features_reason: str = Field(
        default="", max_length=1000, description="how features 'auto' chose the features, or why it could not"
    )
    novelty_reason: str = Field(
        default="", max_length=1000, description="how novelty 'auto' chose the unknown rule, or why it could not"
    )
    window_frames: int = Field(ge=1, le=MAX_WINDOW)
    hop_frames: int = Field(ge=1, le=MAX_FRAMES)
    motions: list[MotionEntry]
    labels: list[str]
    units: list[UnitEntry] = Field(min_length=1)
    unknown_distance: float = Field(gt=0)
    stream_unknown_distance: float | None = Field(
        default=None, gt=0, description="the unknown threshold of the stream reference windows, when there are some"
    )
    relative_unknown: float | None = Field(
        default=None, gt=0, description="novelty 'relative': the training points' threshold of the relative novelty"
    )
    stream_relative_unknown: float | None = Field(
        default=None, gt=0, description="novelty 'relative': the stream reference windows' threshold"
    )
    n_points: int = Field(ge=2, le=MAX_COUNT)
    clustering: ClusteringEntry
    max_step_degrees: float = Field(gt=0, description="largest frame-to-frame joint change in training")
    max_speed_degrees: list[float] | None = Field(
        default=None,
        max_length=4096,
        description="largest speed of each channel in training, degrees per second (imitation keeps below it)",
    )
    behaviors: list[BehaviorEntry] = Field(default_factory=list)
    behavior_history: list[BehaviorStage] = Field(default_factory=list)
    skeleton: SkeletonEntry | None = Field(
        default=None,
        description="features 'positions' of BVH motions: the skeleton frames are posed on (none: the canonical one)",
    )
    novelty_source: Manifest | None = Field(
        default=None,
        description="novelty_features: the manifest of the second reference whose novelty decides unknown "
        "(its arrays are those of this file under 'novelty/')",
    )

    @field_validator("training", mode="before")
    @classmethod
    def _known_settings(cls, value: object) -> object:
        # Recorded settings of this version: a setting the trainer no longer has is ignored
        # (the training settings' own model refuses unknown names, for users' input).
        if isinstance(value, dict):
            return {k: v for k, v in value.items() if k in TrainerConfig.model_fields}
        return value

    @model_validator(mode="after")
    def _per_channel(self) -> Manifest:
        if self.window_frames * len(self.channels) > MAX_WINDOW_VALUES:
            raise ValueError(
                f"window_frames x channels = {self.window_frames} x {len(self.channels)} exceeds {MAX_WINDOW_VALUES}"
            )
        speeds = self.max_speed_degrees
        if speeds is not None and (len(speeds) != len(self.channels) or min(speeds, default=0.0) < 0):
            raise ValueError(
                f"max_speed_degrees must hold one non-negative speed per channel ({len(self.channels)}), "
                f"got {len(speeds)}"
            )
        return self

    @model_validator(mode="after")
    def _skeleton_fits(self) -> Manifest:
        if self.skeleton is not None:
            if self.skeleton.euler != self.euler:
                raise ValueError(f"skeleton poses {self.skeleton.euler!r} angles, the channels are {self.euler!r}")
            try:
                self.skeleton.tree().check_channels(tuple(self.channels))
            except ValueError as error:
                raise ValueError(f"skeleton: {error}") from None
        return self

    @model_validator(mode="after")
    def _novelty_source_fits(self) -> Manifest:
        source = self.novelty_source
        if source is None:
            return self
        if source.novelty_source is not None:
            raise ValueError("novelty_source may not have a novelty_source of its own")
        same = (source.channels, source.fps, source.window_frames) == (self.channels, self.fps, self.window_frames)
        if not same:
            raise ValueError("novelty_source must have this vocabulary's channels, fps and window_frames")
        return self
