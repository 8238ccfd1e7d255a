"""Scene registry: every module here lists its scenes in ``SCENES``."""
from __future__ import annotations

import importlib
import pkgutil


def registry() -> dict:
    out = {}
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        mod = importlib.import_module(f"{__name__}.{info.name}")
        for scene in getattr(mod, "SCENES", []):
            if scene.name in out:
                raise RuntimeError(f"scene name '{scene.name}' is defined twice")
            out[scene.name] = scene
    return out


def get(name: str):
    reg = registry()
    if name not in reg:
        raise KeyError(f"no scene '{name}'; known scenes: {', '.join(sorted(reg))}")
    return reg[name]
