"""``python -m launch`` is the ``bcsr`` command."""

import sys

from bcsr.launch.cli import main

sys.exit(main())
