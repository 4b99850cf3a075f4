"""The public API of ``primitives``: every name resolves, and importing a submodule stays light."""

from __future__ import annotations

import subprocess
import sys

import primitives


def test_every_public_name_resolves_to_its_object() -> None:
    from primitives.training.trainer import train
    from primitives.vocab.vocabulary import Vocabulary

    assert primitives.train is train and primitives.Vocabulary is Vocabulary
    for name in primitives.__all__:
        assert getattr(primitives, name) is not None
    assert set(primitives.__all__) <= set(dir(primitives))


def test_importing_one_submodule_does_not_load_the_trainer() -> None:
    code = "import sys, primitives.errors; print('primitives.training.trainer' in sys.modules, 'scipy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "False"]


def test_isomap_names_resolve_and_projecting_does_not_load_the_compiler() -> None:
    import pytest

    import primitives.isomap as isomap
    from primitives.isomap.estimator import STIsomap

    assert isomap.STIsomap is STIsomap and set(isomap.__all__) <= set(dir(isomap))
    for name in isomap.__all__:
        assert getattr(isomap, name) is not None
    with pytest.raises(AttributeError, match=r"module 'primitives\.isomap' has no attribute 'nope'"):
        isomap.nope  # noqa: B018
    # What the service loads to project: not the estimator, nor Numba (loaded when a kernel is first called).
    code = (
        "import sys, primitives.isomap.projection, primitives.isomap.graph; "
        "print('primitives.isomap.estimator' in sys.modules, 'numba' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "False"]
