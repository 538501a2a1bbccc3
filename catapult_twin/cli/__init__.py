"""The ``catapult-twin`` command (also ``python -m catapult_twin``): one module per subcommand.

The top of the import graph: may import every other part; each subcommand is imported only when
used, so ``simulate`` never loads ROS.

- ``app``: the parser, the subcommand table, one-line errors with exit status 2.
- ``common``: the shared ``[CONFIG.yaml] [--set key=value]`` arguments.
- ``prints``: text tables of results.
- the subcommands: ``simulate``, ``design``, ``reproduce``, ``sweep``, ``montecarlo``,
  ``calibrate``, ``report``, ``salvage``, ``replay``, ``scenario`` (``sim`` is ``node.main``).
"""

from .app import main

__all__ = ["main"]
