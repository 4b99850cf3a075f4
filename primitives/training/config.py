"""The trainer's settings: one pydantic model, from which the CLI flags are made.

Every default is the project's documented choice (README, "Method and defaults"). The
recognizer's run-time settings are not here: they are :class:`~primitives.vocab.manifest.RecognizerSettings`.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

__all__ = ["ATOMIC_SECONDS", "SEGMENTS_C_ATN", "WINDOWS_C_ATN", "TrainerConfig"]

#: Longest median segment duration, seconds, that ``segmentation="auto"`` takes as atomic
#: actions (used as given); longer labelled ranges are runs of repetitions and are windowed.
ATOMIC_SECONDS = 2.5
#: Default division of edges between consecutive points (adjacent temporal neighbours). For
#: overlapping windows, nested cross-validation on the CMU training trials chose 10
#: (``bench/tune.py``). For segments, 1 (Jenkins' setting for segmented data): consecutive
#: segments are different actions, and pulling them together merged an action into the one
#: performed before it (on the synthetic performance, assume-posture into the preceding wave).
WINDOWS_C_ATN = 10.0
SEGMENTS_C_ATN = 1.0


class TrainerConfig(BaseModel):
    """Settings of :func:`train`; every default is the project's documented choice.

    See the README ("Method and defaults") for how each default was chosen.
    """

    model_config = ConfigDict(extra="forbid")

    substructures: str | None = Field(
        default=None, description="preset name or 'name=bone,...;name=...'; default: by skeleton"
    )
    features: Literal["rotations", "positions", "auto"] = Field(
        default="rotations",
        description="what motions are compared by: per-bone rotations, or joint positions in the heading-free body "
        "frame on the canonical skeleton (ASF/AMC skeletons only); auto: the one that recognizes held-out groups "
        "of the training data best",
    )
    segmentation: Literal["auto", "labels", "windows", "velocity"] = Field(
        default="auto",
        description="auto: the given segments when they are whole files or atomic (median <= 2.5 s), else windows",
    )
    window_seconds: float = Field(default=0.5, gt=0, description="window length (windows mode)")
    hop_seconds: float = Field(default=0.1, gt=0, description="window spacing (windows mode)")
    max_points: int = Field(default=6000, ge=10, description="the hop grows to stay below this")
    descriptor_samples: int = Field(default=8, ge=2)
    descriptor_spread: float = Field(default=8.0, ge=0)
    descriptor_velocity: float = Field(
        default=0.0, ge=0, description="weight of each window's sample-to-sample changes in its descriptor (0: none)"
    )
    pca_components: int = Field(default=40, ge=1)
    pca_variance: float = Field(default=0.99, gt=0, le=1)
    n_components: int = Field(default=5, ge=1)
    n_neighbors: int = Field(default=3, ge=1)
    nontrivial_window: int | None = Field(
        default=None, ge=0, description="points; default: the windows a window overlaps, else 0"
    )
    c_ctn: float = Field(default=10.0, gt=0)
    c_atn: float | None = Field(
        default=None,
        gt=0,
        description="default: 10 for windows (nested CV on CMU), 1 for segments (Jenkins' segmented setting)",
    )
    phase_velocity_weight: float | None = Field(default=None, gt=0)
    n_landmarks: int | None = Field(default=None, ge=2)
    n_projection_landmarks: int = Field(default=1000, ge=2)
    units: Literal["derived", "labels"] = Field(
        default="derived",
        description="derived: action units found without the labels (the paper's method); "
        "labels: one unit per training label (a supervised vocabulary)",
    )
    label_split: Literal["off", "on", "auto"] = Field(
        default="auto",
        description="on: split each derived unit where its members' labels disagree, one unit per label among "
        "them (parts smaller than the smallest unit join the nearest unit of their label); auto: with "
        "clustering auto, each derivation is tried both ways and the same leave-one-group-out chooses "
        "(off with a named clustering)",
    )
    clustering: Literal["sweep-prune", "kmeans", "ward", "auto"] = Field(
        default="auto",
        description="sweep-prune: the paper's bounding boxes; kmeans: told a count; ward: Ward agglomeration, "
        "the count chosen by silhouette unless given; auto: sweep-prune or ward, whichever recognizes the "
        "labelled training data better by leave-one-group-out (sweep-prune without labels or groups to hold out)",
    )
    selection_folds: int = Field(
        default=5,
        ge=2,
        le=1000,
        description="auto: most folds; with more groups, every k-th group in order of appearance is held out together",
    )
    n_clusters: int | None = Field(
        default=None, ge=1, description="k-means (default: the label count) and ward (default: by silhouette)"
    )
    group_merge: float | None = Field(
        default=None,
        gt=0,
        description="merge derived units of different groups (performers) that are mutual nearest and closer "
        "than this many times their summed mean radii; default: no merging",
    )
    cluster_radius: float | None = Field(default=None, gt=0)
    cluster_min_core: int | None = Field(default=None, ge=1)
    cluster_min_share: float = Field(
        default=0.02,
        gt=0,
        lt=1,
        description="smallest unit, as a share of the training points (smaller core groups join a unit)",
    )
    unknown_quantile: float = Field(default=0.95, gt=0, le=1)
    false_unknown: float | None = Field(
        default=None,
        gt=0,
        lt=1,
        description="target share of known motion reported unknown: the threshold becomes the "
        "split-conformal quantile of the other-group distances (instead of unknown_quantile)",
    )
    unknown_calibration: Literal["pooled", "groups"] = Field(
        default="pooled",
        description="how the unknown threshold is set from the training points' scores against other groups: "
        "pooled (one quantile over all points); groups (with several groups: each group's own quantile, then the "
        "largest, so that no training group held out is called unknown more often than stated)",
    )
    unknown_factor: float = Field(default=1.0, gt=0)
    novelty: Literal["distance", "relative", "auto"] = Field(
        default="distance",
        description="what makes a window unknown: distance (farther from every training point than the "
        "threshold); relative (its nearest label hardly nearer than the labels on average, a score "
        "that a new performer's larger distances leave unchanged); auto: the one that recognizes "
        "held-out groups of the training data best",
    )
    novelty_features: Literal["same", "rotations", "positions"] = Field(
        default="same",
        description="the representation whose novelty decides unknown: same (the recognition features'); "
        "rotations or positions: a second reference of those features, trained on the same data, decides "
        "it (with the novelty rule), while the recognition features name the action",
    )
    primitive_samples: int = Field(default=32, ge=2, description="frames of a time-normalized primitive instance")
    primitive_instances: int = Field(default=24, ge=1, description="instances kept per primitive")
    behavior_iterations: int = Field(default=4, ge=0, description="further embeddings for behaviors; 0: none")
    behavior_join_share: float = Field(
        default=0.5,
        gt=0.0,
        le=1.0,
        description="behavior groups are joined when this share of one's crossings goes to the other",
    )
    seed: int = 0
