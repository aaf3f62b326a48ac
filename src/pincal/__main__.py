"""``python -m pincal``: the command line, as the ``pincal`` script runs it."""

from pincal.cli import run

run()
