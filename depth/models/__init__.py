"""Depth model registry: ``create_model("lapdepth_r18")``."""

from depth.models.lapdepth import LapDepth
from kpn.engine import Registry

MODELS = Registry("depth")

# name: (encoder, norm). lapdepth_rx101 is the paper's backbone.
_VARIANTS = {
    "lapdepth_r18": ("resnet18", "bn"),
    "lapdepth_r34": ("resnet34", "bn"),
    "lapdepth_r50": ("resnet50", "bn"),
    "lapdepth_r50_gn": ("resnet50", "gn"),
    "lapdepth_rx50": ("resnext50", "bn"),
    "lapdepth_rx101": ("resnext101", "bn"),
}


def _register(name: str, encoder: str, norm: str) -> None:
    @MODELS.register(name)
    def factory(max_depth: float = 80.0, pretrained: bool = False) -> LapDepth:
        return LapDepth(encoder, norm=norm, max_depth=max_depth, pretrained=pretrained)


for _name, (_encoder, _norm) in _VARIANTS.items():
    _register(_name, _encoder, _norm)


def create_model(name: str, **kwargs) -> LapDepth:
    """Build a registered depth model (see :func:`list_models`).

    Example:
        >>> create_model("lapdepth_r18").max_depth
        80.0
    """
    return MODELS.create(name, **kwargs)


def list_models() -> list[str]:
    """Names of the registered depth models."""
    return MODELS.names()


__all__ = ["MODELS", "LapDepth", "create_model", "list_models"]
