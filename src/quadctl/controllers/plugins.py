"""Load user controllers from a Python file (``quadctl simulate --plugin my_law.py``).

Every module-level :class:`quadctl.controllers.Controller` in the file is registered, so
the CLI and campaigns can fly it by its ``name`` (see ``examples/custom_controller.py``).
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

from quadctl.controllers import Controller, register_controller
from quadctl.core.errors import QuadctlError


def load_plugin(path: str | Path) -> list[str]:
    """Import ``path`` and register its controllers; returns their names.

    Raises
    ------
    QuadctlError
        If the file is missing, fails to import, or defines no controller.
    """
    p = Path(path)
    if not p.is_file():
        raise QuadctlError(f"plugin file '{p}' not found")
    name = f"quadctl_plugin_{p.stem}"
    spec = importlib.util.spec_from_file_location(name, p)
    if spec is None or spec.loader is None:
        raise QuadctlError(f"plugin file '{p}' is not a Python module")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except Exception as exc:  # a user's file: report it in one line
        raise QuadctlError(f"plugin '{p}' failed to import: {type(exc).__name__}: {exc}") from None
    found = [v for v in vars(module).values() if isinstance(v, Controller)]
    if not found:
        raise QuadctlError(f"plugin '{p}' defines no quadctl.controllers.Controller at module level")
    for c in found:
        register_controller(c)
    return [c.name for c in found]
