"""The ``pincal`` command line: one module per command or group, over the Python API. Nothing imports it.

- ``main``: the entry point (``run`` for a process of its own) and the parser's top (import-ur, import-bag, identify, demo).
- ``calibrate``, ``models``: ``pincal calibrate`` and its joint error options.
- ``campaigns``: ``simulate`` and ``plan``; ``use``: ``compensate``, ``dh``, ``validate``; ``demo``.
- ``arguments``, ``options``, ``resources``: shared arguments, every option's range, sizes refused early.
"""

from pincal.cli.arguments import EXIT_NOT_CONVERGED, EXIT_OK, EXIT_USER_ERROR
from pincal.cli.main import main, run

__all__ = ["EXIT_NOT_CONVERGED", "EXIT_OK", "EXIT_USER_ERROR", "main", "run"]
