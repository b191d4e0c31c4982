"""Named model variants (a timm-style registry), one per model family."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from torch import nn


class Registry:
    """A timm-style registry of named model variants: ``name -> factory(**kwargs)``.

    Examples:
        >>> models = Registry("toy")
        >>> @models.register("toy_linear")
        ... def toy_linear(width: int = 4) -> nn.Module:
        ...     return nn.Linear(width, width)
        >>> models.create("toy_linear", width=2).weight.shape
        torch.Size([2, 2])
    """

    def __init__(self, family: str) -> None:
        self.family = family
        self._factories: dict[str, Callable[..., nn.Module]] = {}
        self._info: dict[str, dict[str, Any]] = {}

    def register(
        self, name: str, **info: Any
    ) -> Callable[[Callable[..., nn.Module]], Callable[..., nn.Module]]:
        """Decorator that registers a factory under ``name``, with optional ``info`` (a recipe)."""

        def decorator(factory: Callable[..., nn.Module]) -> Callable[..., nn.Module]:
            if name in self._factories:
                raise ValueError(f"name: {self.family} model {name!r} is already registered")
            self._factories[name] = factory
            self._info[name] = info
            return factory

        return decorator

    def unregister(self, name: str) -> None:
        """Remove ``name`` (e.g. a variant a test registered for its own use)."""
        if name not in self._factories:
            raise ValueError(f"name: unknown {self.family} model {name!r}; known: {self.names()}")
        del self._factories[name], self._info[name]

    def info(self, name: str) -> dict[str, Any]:
        """What ``name`` was registered with besides its factory (e.g. ``{"recipe": ...}``)."""
        if name not in self._factories:
            raise ValueError(f"name: unknown {self.family} model {name!r}; known: {self.names()}")
        return self._info[name]

    def names(self) -> list[str]:
        """Registered names, sorted."""
        return sorted(self._factories)

    def create(self, name: str, **kwargs: Any) -> nn.Module:
        """Build the model registered as ``name``; unknown names list the known ones."""
        if name not in self._factories:
            raise ValueError(f"name: unknown {self.family} model {name!r}; known: {self.names()}")
        model = self._factories[name](**kwargs)
        model.registry_name = name  # lets checkpoints record what to rebuild
        model.registry_kwargs = dict(kwargs)
        return model
