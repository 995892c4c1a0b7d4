"""Shared test settings.

Under CI (``CI`` set, as the CI runner does) hypothesis runs derandomized, so a
submission's CI result does not depend on which random examples it happened to draw;
locally every run draws new examples.

The repository's folders ``agents/``, ``world/`` and ``launch/`` sit on ``sys.path``
while the tests run (``python -m pytest`` puts the working folder there), so an import
of ``launch.x`` instead of ``bcsr.launch.x`` would quietly load a second copy of the
code. ``RefuseFolderImports`` makes any such import fail in the tests, as it would for
a lab whose own ``launch`` comes first.
"""

import importlib.abc
import os
import sys

from hypothesis import settings


class RefuseFolderImports(importlib.abc.MetaPathFinder):
    """Refuse the folder names as top-level packages: the code is ``bcsr.*``."""

    NAMES = frozenset({"agents", "world", "launch"})

    def find_spec(self, name, path=None, target=None):
        if name.partition(".")[0] in self.NAMES:
            raise ImportError(
                f"import bcsr.{name}, not {name}: the folder is not a package"
            )
        return None


sys.meta_path.insert(0, RefuseFolderImports())

settings.register_profile("ci", derandomize=True, deadline=None)
settings.register_profile("dev", deadline=None)
settings.load_profile("ci" if os.environ.get("CI") else "dev")
