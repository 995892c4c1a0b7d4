"""``python -m launch`` is the ``bcsr`` command."""

import sys

from launch.cli import main

sys.exit(main())
