"""Registration of our names with LeRobot (draccus choice registries, the processor-step registry)
and Gymnasium, deferred until the registry they belong to is imported.

Importing ``lerobot_equicontact`` costs nothing beyond this module: each entry of
:data:`REGISTRATIONS` pairs a *trigger* (the LeRobot or Gymnasium module that defines the registry
and that every user of that registry imports first) with *our* module that registers into it.
If the trigger is already imported, ours is imported at once; otherwise a post-import hook imports
ours right after the trigger finishes loading. So ``lerobot-train --policy.type=gcompact`` (which
imports ``lerobot.policies`` before LeRobot's plugin discovery runs) finds ``gcompact``, while
``lerobot-calibrate`` or ``lerobot-equicontact --help``, which never import the policies, never pay
for them. :func:`register_all` imports everything now (``lerobot-equicontact info``, tests).

A component adds its line here once it works end to end; the modules named must stay light beyond
their trigger (MuJoCo scenes, vision backbones, HID backends load inside the registered classes).
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys
import threading
from collections.abc import Callable

#: (trigger module, our module that registers into the trigger's registry)
REGISTRATIONS: list[tuple[str, str]] = [
    ("lerobot.policies", "lerobot_equicontact.policies.gcompact.configuration_gcompact"),
    ("lerobot.envs.configs", "lerobot_equicontact.envs.configs"),
    ("gymnasium", "lerobot_equicontact.envs.registration"),
    ("lerobot.processor", "lerobot_equicontact.processors.steps"),
    ("lerobot.processor", "lerobot_equicontact.processors.robot_processors"),
    ("lerobot.teleoperators", "lerobot_equicontact.teleop.config_keyboard"),
    ("lerobot.teleoperators", "lerobot_equicontact.teleop.config_spacemouse"),
    ("lerobot.robots", "lerobot_equicontact.robots.config_equicontact_sim"),
]

REGISTRATION_MODULES: list[str] = [module for _, module in REGISTRATIONS]


def register_all() -> None:
    """Import every registration module now (and so their triggers)."""
    for name in REGISTRATION_MODULES:
        importlib.import_module(name)


def register_when_needed() -> None:
    """Import each registration module now if its trigger is loaded, else when it is.

    A registration module that fails to import while its trigger is being imported later is
    reported loudly on stderr, and LeRobot's own module still loads (the type is then missing:
    LeRobot says "invalid choice").
    """
    for trigger, module in REGISTRATIONS:
        when_imported(trigger, lambda _mod, module=module, trigger=trigger: _import_loudly(module, trigger))


def _import_loudly(module: str, trigger: str) -> None:
    if trigger not in _deferred_triggers:  # trigger already loaded: let the importer see the error
        importlib.import_module(module)
        return
    try:
        importlib.import_module(module)
    except Exception:
        import traceback

        sys.stderr.write(
            f"\n{'=' * 78}\nlerobot_equicontact: {module} failed to import after {trigger}, so its LeRobot "
            f"types are NOT registered. The error:\n\n{traceback.format_exc()}{'=' * 78}\n"
        )


# Post-import hooks: a meta-path finder that wraps the loader of a watched module so that the
# callbacks run right after the module's own code. Callbacks for an already-imported module run
# at once. Errors in a callback propagate to the importer (a broken plugin is loud, not silent).
_hooks: dict[str, list[Callable]] = {}
_deferred_triggers: set[str] = set()  # triggers that were not imported yet when their hook was added
_lock = threading.RLock()


def when_imported(name: str, callback: Callable) -> None:
    """Call ``callback(module)`` once ``name`` is imported (now, if it already is)."""
    with _lock:
        module = sys.modules.get(name)
        if module is None:
            _hooks.setdefault(name, []).append(callback)
            _deferred_triggers.add(name)
            if _FINDER not in sys.meta_path:
                sys.meta_path.insert(0, _FINDER)
            return
    callback(module)


def _run_hooks(name: str, module) -> None:
    with _lock:
        callbacks = _hooks.pop(name, [])
    for callback in callbacks:
        callback(module)


class _HookLoader(importlib.abc.Loader):
    def __init__(self, loader: importlib.abc.Loader, name: str):
        self._loader, self._name = loader, name

    def create_module(self, spec):
        return self._loader.create_module(spec)

    def exec_module(self, module) -> None:
        # The module sees its real loader (importlib.resources etc.), then the hooks run.
        module.__loader__ = self._loader
        if module.__spec__ is not None:
            module.__spec__.loader = self._loader
        self._loader.exec_module(module)
        _run_hooks(self._name, module)


class _PostImportFinder(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname, path, target=None):
        if fullname not in _hooks:
            return None
        spec = importlib.machinery.PathFinder.find_spec(fullname, path, target)
        if spec is None or spec.loader is None or not hasattr(spec.loader, "exec_module"):
            for finder in sys.meta_path:
                if finder is self or not hasattr(finder, "find_spec"):
                    continue
                spec = finder.find_spec(fullname, path, target)
                if spec is not None:
                    break
        if spec is None or spec.loader is None or not hasattr(spec.loader, "exec_module"):
            return None
        spec.loader = _HookLoader(spec.loader, fullname)
        return spec


_FINDER = _PostImportFinder()
