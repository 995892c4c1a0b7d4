"""Shared test settings.

Under CI (``CI`` set, as the CI runner does) hypothesis runs derandomized, so a
submission's CI result does not depend on which random examples it happened to draw;
locally every run draws new examples.
"""

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, deadline=None)
settings.register_profile("dev", deadline=None)
settings.load_profile("ci" if os.environ.get("CI") else "dev")
