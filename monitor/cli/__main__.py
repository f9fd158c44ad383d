"""``python -m monitor.cli``: the same as the ``gearwatch`` console script."""

import sys

from . import main

sys.exit(main())
