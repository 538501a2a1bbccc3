"""``python -m catapult_twin`` is the ``catapult-twin`` command."""

import sys

from .cli import main

sys.exit(main())
