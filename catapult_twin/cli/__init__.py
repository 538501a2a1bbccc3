"""The ``catapult-twin`` command (also ``python -m catapult_twin``): one module per subcommand.

The top of the import graph: may import every other part; each subcommand is imported only when
used, so ``simulate`` never loads ROS.
"""

from .app import main

__all__ = ["main"]
