"""Find the installed model extensions and the measured-trial model of their target.

Generic: a target named ``X`` is the ``motorlab.targets`` entry point ``X``;
its measured-trial model is the object ``MODEL`` of the module
``<target's top-level package>.measured`` (for the Death Star:
``deathstar.measured.MODEL``). The target class itself is not imported, so a
diagnosis does not pull in rendering code.
"""

from __future__ import annotations

import importlib
from typing import Any

from motorlab import registry
from motorlab.api import MeasuredModel, missing_members
from motorlab.errors import PluginError


def load_extensions(names: list[str] | None = None) -> list[Any]:
    """Installed model extensions (by entry-point name), ``none`` first."""
    installed = registry.available("model_extension")
    wanted = sorted(installed) if names is None else list(names)
    exts = [registry.load("model_extension", n) for n in wanted]
    for n, e in zip(wanted, exts):
        for attr in ("name", "target", "parameters", "apply"):
            if not hasattr(e, attr):
                raise PluginError(f"model extension plugin {n!r} has no attribute {attr!r}; it must be a motorlab.api.ModelExtension")
    return sorted(exts, key=lambda e: (len(e.parameters) > 0, e.name))


def measured_model(target: str) -> Any:
    """The measured-trial model of an installed target."""
    targets = registry.available("target")
    if target in targets:
        package = targets[target].value.split(":")[0].split(".")[0]
    else:
        package = target  # a target that ships extensions but no real-time plugin
    module_name = f"{package}.measured"
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise PluginError(
            f"target {target!r} has no measured-trial model: cannot import {module_name} ({exc}); "
            f"installed targets: {', '.join(sorted(targets)) or '(none)'}"
        ) from None
    if not hasattr(module, "MODEL"):
        raise PluginError(f"{module_name} defines no MODEL object (the measured-trial model of target {target!r})")
    missing = missing_members(module.MODEL, MeasuredModel)
    if missing:
        raise PluginError(f"{module_name}.MODEL (the measured-trial model of target {target!r}) lacks {', '.join(missing)}; "
                          "it must implement motorlab.api.MeasuredModel")
    return module.MODEL
