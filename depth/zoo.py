"""The depth model zoo: LapDepth variants by name, and the weights shipped for them.

A name fixes the architecture; ``pretrained`` picks shipped weights by tag, which differ only in
what the network saw in training (``depth/weights/NAME.TAG.pt`` with its card ``NAME.TAG.json``:
training config, steps, held-out history and metrics, SHA-256 checked on every load):

- ``"clean"`` (``pretrained=True``): trained on clean LaneScenes;
- ``"rain"``: fine-tuned from the clean weights on RCFLane rain (central fog);
- ``"depth_fog"``: the same, with the fog following the scene's depth;
- ``"kpn"`` / ``"dlkpn"``: the same rain, behind the frozen shipped ``kpn_t`` / ``dlkpn_t``
  (the paper's KPNDepth(S) / (D) protocol): use them behind that restorer
  (`depth.KPNDepth.pretrained`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from torch import nn

from kpn.engine import load_checkpoint
from kpn.engine.checkpoint import load_weights
from kpn.engine.registry import Registry
from kpn.pretrained import available, card, load_pretrained

MODELS = Registry("depth")
WEIGHTS_DIR = Path(__file__).with_name("weights")
DEFAULT_TAG = "clean"


def create_model(
    name: str, pretrained: bool | str = False, checkpoint: str | Path | None = None, **kwargs: Any
) -> nn.Module:
    """Build a registered depth model (see `list_models`).

    Args:
        name: a registered variant (``lapdepth_r18``, ...); it fixes the architecture.
        pretrained: ``True`` or a tag (``"clean"``, ``"rain"``, ``"depth_fog"``, ``"kpn"``,
            ``"dlkpn"``; `pretrained_tags` lists them): the shipped weights.
        checkpoint: a depth trainer checkpoint of ``name`` to load instead.
        **kwargs: the variant's settings (``max_depth``; ``encoder_pretrained=True`` starts the
            encoder from ImageNet weights through timm).

    Returns:
        The model; in eval mode when weights were loaded.

    Raises:
        ValueError: an unknown name or tag, or both weight sources.
        CheckpointError: another model's weights, weights that do not fit, a failed SHA-256.

    Examples:
        >>> create_model("lapdepth_r18").max_depth
        80.0
    """
    if pretrained and checkpoint is not None:
        raise ValueError("pretrained, checkpoint: give one source of weights, not both")
    model = MODELS.create(name, **kwargs)
    if pretrained:
        tag = DEFAULT_TAG if pretrained is True else str(pretrained)
        load_pretrained(model, _stem(name, tag), WEIGHTS_DIR)
    elif checkpoint is not None:
        load_weights(model, load_checkpoint(checkpoint), name, checkpoint)
    else:
        return model
    return model.eval()


def pretrained_tags(name: str) -> list[str]:
    """Tags of the weights shipped for ``name`` (empty when there are none).

    Examples:
        >>> pretrained_tags("lapdepth_rx101")
        []
    """
    prefix = f"{name}."
    return [s.removeprefix(prefix) for s in available(WEIGHTS_DIR) if s.startswith(prefix)]


def weight_card(name: str, tag: str = DEFAULT_TAG) -> dict[str, Any]:
    """The card of ``name``'s shipped ``tag`` weights (config, steps, metrics, SHA-256)."""
    return card(_stem(name, tag), WEIGHTS_DIR)


def _stem(name: str, tag: str) -> str:
    if tag not in pretrained_tags(name):
        raise ValueError(
            f"pretrained: no shipped {tag!r} weights for {name!r}; shipped tags: "
            f"{pretrained_tags(name)}"
        )
    return f"{name}.{tag}"


def list_models() -> list[str]:
    """Names of the registered depth models.

    Examples:
        >>> list_models()[0]
        'lapdepth_r18'
    """
    return MODELS.names()
