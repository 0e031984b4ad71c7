"""ManiSkill tasks; importing this package registers their env ids with gymnasium.

Every module of the package is imported here, so a task module (a ``HandObjectEnv`` subclass under
``@register_env``, e.g. ``grasp.py``) registers its env id by being in this folder: adding a task
touches no list (docs/architecture.md).
"""

import importlib
import pkgutil

for _module in pkgutil.iter_modules(__path__):
    importlib.import_module(f"{__name__}.{_module.name}")
