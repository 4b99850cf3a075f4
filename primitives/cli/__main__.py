"""``python -m primitives.cli``: the ``primitives`` command."""

import sys

from primitives.cli.main import main

sys.exit(main())
