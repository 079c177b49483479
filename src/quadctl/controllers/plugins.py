"""Load user controllers from a Python file (``quadctl simulate --plugin my_law.py``).

Every module-level :class:`quadctl.controllers.Controller` in the file is registered, so
the CLI and campaigns can fly it by its ``name`` (see ``examples/custom_controller.py``).
"""

from __future__ import annotations

import importlib.util
import sys
from collections.abc import Iterable
from pathlib import Path

from quadctl.controllers import Controller, register_controller
from quadctl.core.errors import QuadctlError
from quadctl.core.schema import display_path, quote, read_text


def load_plugin(path: str | Path) -> list[str]:
    """Import ``path`` and register its controllers; returns their names.

    Parameters
    ----------
    path
        A Python file defining :class:`quadctl.Controller` records at module level.

    Returns
    -------
    list of str
        The names registered.

    Raises
    ------
    QuadctlError
        If the file is missing, fails to import, or defines no controller.
    """
    read_text(path, QuadctlError, "plugin")  # a readable UTF-8 regular file, or one clear line
    p = Path(path)
    if p.suffix != ".py":
        raise QuadctlError(f"plugin file {display_path(p)}: must be a Python file ending in .py")
    name = f"quadctl_plugin_{p.stem}"
    spec = importlib.util.spec_from_file_location(name, p)
    if spec is None or spec.loader is None:
        raise QuadctlError(f"plugin file '{p}' is not a Python module")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except SystemExit as exc:  # sys.exit() in a user's file must not end quadctl silently
        sys.modules.pop(name, None)
        raise QuadctlError(
            f"plugin {display_path(p)} called sys.exit({quote(exc.code)}) while importing"
        ) from None
    except Exception as exc:  # a user's file: report it in one line
        sys.modules.pop(name, None)
        first = (str(exc).strip().splitlines() or [""])[0][:200]
        raise QuadctlError(
            f"plugin {display_path(p)} failed to import: {type(exc).__name__}: {first}"
        ) from None
    found = [v for v in vars(module).values() if isinstance(v, Controller)]
    if not found:
        raise QuadctlError(
            f"plugin {display_path(p)} defines no quadctl.controllers.Controller at module level"
        )
    for c in found:
        register_controller(c)
    return [c.name for c in found]


def load_plugins(paths: Iterable[str | Path]) -> list[str]:
    """Load every plugin file of ``paths`` in order (the CLI's repeatable ``--plugin``).

    Returns
    -------
    list of str
        The names registered, in file order.
    """
    return [name for path in paths for name in load_plugin(path)]
