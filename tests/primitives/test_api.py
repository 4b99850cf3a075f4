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
