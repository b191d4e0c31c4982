"""The depth model zoo: LapDepth variants by name, and the weights shipped for them.

A name fixes the architecture; ``pretrained`` picks shipped weights by tag, which differ only in
what the network saw in training (``depth/weights/NAME.TAG.pt`` with its card ``NAME.TAG.json``:
training config, steps, held-out history and metrics, SHA-256 checked on every load):

- ``"clean"`` (``pretrained=True``): trained on clean LaneScenes;
- ``"rain"``: fine-tuned from the clean weights on RCFLane rain (central fog);
- ``"depth_fog"``: the same, with the fog following the scene's depth;
- ``"kpn"`` / ``"dlkpn"``: the same rain, behind the frozen shipped ``kpn_t`` / ``dlkpn_t``
  (the paper's KPNDepth(S) / (D) protocol): use them behind that restorer
  (``KPNDepth(create_model("dlkpn_t", pretrained=True), ...)``, `depth.KPNDepth`).

The zoo is `kpn.hub.Zoo`, the one behind `kpn.create_model` too.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from torch import nn

from kpn.hub.zoo import Zoo

DEFAULT_TAG = "clean"
MODELS = Zoo("depth", Path(__file__).with_name("weights"), default_tag=DEFAULT_TAG)
WEIGHTS_DIR = MODELS.weights_dir
register_model = MODELS.register_model


def create_model(
    name: str, pretrained: bool | str = False, checkpoint: str | Path | None = None, **kwargs: Any
) -> nn.Module:
    """Build a registered depth model (see `list_models`).

    Args:
        name: a registered variant (``lapdepth_r18``, ...); it fixes the architecture.
        pretrained: ``True`` (the ``"clean"`` weights) or a tag (``"rain"``, ``"depth_fog"``,
            ``"kpn"``, ``"dlkpn"``; `pretrained_tags` lists them): the shipped weights. The tag
            may also come in the name, as timm writes it: ``"lapdepth_r18.rain"``.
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
        >>> create_model("lapdepth_r18.rain", pretrained=True).training
        False
    """
    return MODELS.create_model(name, pretrained, checkpoint, **kwargs)


def pretrained_tags(name: str) -> list[str]:
    """Tags of the weights shipped for ``name`` (empty when there are none).

    Examples:
        >>> pretrained_tags("lapdepth_rx101"), "rain" in pretrained_tags("lapdepth_r18")
        ([], True)
    """
    return MODELS.tags(name)


def weight_card(name: str, tag: str = DEFAULT_TAG) -> dict[str, Any]:
    """The card of ``name``'s shipped ``tag`` weights (config, steps, metrics, SHA-256)."""
    return MODELS.weight_card(name, tag)


def list_models(pretrained: bool = False) -> list[str]:
    """Names of the registered depth models; ``pretrained=True``: the shipped weights, by tag.

    Examples:
        >>> list_models()[0], list_models(pretrained=True)[0]
        ('lapdepth_r18', 'lapdepth_r18.clean')
    """
    return MODELS.list_models(pretrained)
