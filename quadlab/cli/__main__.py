"""``python -m quadlab.cli``: the same as the ``quadlab`` command."""

import sys

from . import main

sys.exit(main())
