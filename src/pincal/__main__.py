"""``python -m pincal``: the command line, as the ``pincal`` script runs it."""

import sys

from pincal.cli import main

sys.exit(main())
