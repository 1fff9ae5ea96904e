"""``python -m quadlab.cli``: the same as the ``quadlab`` command."""

import sys

from quadlab.cli import main

if __name__ == "__main__":  # importing this module (pytest's doctest collection) runs nothing
    sys.exit(main())
