"""Deprecated aliases for names that moved: ``__getattr__ = moved_names(__name__, {...})``."""

from __future__ import annotations

import importlib
import warnings
from collections.abc import Callable


def moved_names(module: str, moved: dict[str, str]) -> Callable[[str], object]:
    """A module ``__getattr__`` that serves ``moved`` (old name -> ``new.module.name``).

    Each access warns with a ``DeprecationWarning`` naming the new home; the aliases last one
    release.
    """

    def __getattr__(name: str) -> object:
        if name not in moved:
            raise AttributeError(f"module {module!r} has no attribute {name!r}")
        home, new = moved[name].rsplit(".", 1)
        warnings.warn(
            f"{module}.{name} moved to {moved[name]}; the old name goes in the next release",
            DeprecationWarning,
            stacklevel=2,
        )
        return getattr(importlib.import_module(home), new)

    return __getattr__
