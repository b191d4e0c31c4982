"""kpn: per-pixel kernel prediction networks (KPN, DLKPN) that restore rainy images.

The networks arrive with the kpn issue; this package already holds the registry that names them
and the training machinery (:mod:`kpn.engine`) both trainers share.
"""

from kpn.engine import Registry

MODELS = Registry("kpn")


def create_model(name: str, **kwargs) -> "torch.nn.Module":  # noqa: F821
    """Build a registered restorer by name (see :func:`list_models`)."""
    return MODELS.create(name, **kwargs)


def list_models() -> list[str]:
    """Names of the registered restorers."""
    return MODELS.names()


__all__ = ["MODELS", "create_model", "list_models"]
