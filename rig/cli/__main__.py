"""``python -m rig.cli``: the ``rig`` command."""

import sys

from ._main import main

sys.exit(main())
