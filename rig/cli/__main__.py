"""``python -m rig.cli``: the ``rig`` command."""

import sys

from ._main import main

__all__: list[str] = []

sys.exit(main())
