"""``python -m quadlab.cli``: the same as the ``quadlab`` command."""

import sys

from quadlab.cli import main

sys.exit(main())
