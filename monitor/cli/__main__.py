"""``python -m monitor.cli``: the same as the ``gearwatch`` console script."""

import sys

try:
    from . import main
except KeyboardInterrupt:  # Ctrl-C while the command line itself loads
    print("interrupted", file=sys.stderr)
    sys.exit(130)

sys.exit(main())
