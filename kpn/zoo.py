"""The model zoo: every restorer registered by name, and the one way to build one.

A name fixes the architecture (its class and settings are registered beside the class, in
`kpn.models` and `kpn.baselines`); ``pretrained`` or ``checkpoint`` only fill the
weights, so ``create_model(name)`` and ``create_model(name, pretrained=True)`` have the same
``state_dict`` keys, timm's way.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch
from torch import nn

from kpn.engine import CheckpointError, load_checkpoint
from kpn.engine.checkpoint import load_weights
from kpn.engine.registry import Registry
from kpn.pretrained import apply_calibration, available, card, card_source, load_pretrained

MODELS = Registry("kpn")


def register_model(name: str, factory: Callable[..., nn.Module], recipe: Any) -> None:
    """Register ``factory(**kwargs)`` as ``name`` with its training ``recipe``."""
    MODELS.register(name, recipe=recipe)(factory)


def create_model(
    name: str, pretrained: bool | str = False, checkpoint: str | Path | None = None, **kwargs: Any
) -> nn.Module:
    """Build a registered restorer by name (see `list_models`).

    Args:
        name: a registered variant; it fixes the architecture.
        pretrained: load the weights shipped in the repository (``kpn/weights``, SHA-256
            checked; `kpn.pretrained.available` lists them): ``True`` the default weights, a
            tag such as ``"heavy"`` another set (``NAME.TAG.pt``). The tag may also come in the
            name, as timm writes it: ``create_model("dlkpn_t.heavy", pretrained=True)``.
        checkpoint: load these weights instead: a trainer checkpoint (``ckpt_*.pt``) or a
            weight card (``FOLDER/NAME.json``); they must be ``name``'s.
        **kwargs: override the variant's settings (``gate=False`` takes the shipped DLKPN
            without its rain gate; ``mode``, ``threshold``).

    Returns:
        The model; in eval mode when weights were loaded.

    Raises:
        ValueError: an unknown name, both weight sources, or no shipped weights for ``name``.
        CheckpointError: the weights are another model's, do not fit, or fail their SHA-256.

    Examples:
        >>> type(create_model("kpn_s")).__name__
        'KPN'
        >>> shipped = create_model("dlkpn_t", pretrained=True)
        >>> fresh = create_model("dlkpn_t")
        >>> shipped.training, shipped.state_dict().keys() == fresh.state_dict().keys()
        (False, True)
    """
    if pretrained and checkpoint is not None:
        raise ValueError("pretrained, checkpoint: give one source of weights, not both")
    name, tag = _name_and_tag(name, pretrained)
    model = MODELS.create(name, **kwargs)
    if pretrained:
        stem = _shipped_stem(name, tag)
        load_pretrained(model, stem)
        apply_calibration(model, card(stem), kwargs)
    elif checkpoint is not None:
        _load_checkpoint_weights(model, name, checkpoint, kwargs)
    else:
        return model
    return model.eval()


def _name_and_tag(name: str, pretrained: bool | str) -> tuple[str, str | None]:
    """``"dlkpn_t.heavy"`` -> ``("dlkpn_t", "heavy")``; a string ``pretrained`` is the tag."""
    base, sep, named_tag = name.partition(".")
    tag = pretrained if isinstance(pretrained, str) else None
    if sep and base in MODELS.names():
        if tag is not None and tag != named_tag:
            raise ValueError(f"pretrained: the name says {named_tag!r}, pretrained {tag!r}")
        return base, named_tag
    return name, tag


def _shipped_stem(name: str, tag: str | None) -> str:
    """The weight files' stem of ``name``'s ``tag`` (None: its default weights)."""
    stem = name if tag is None else f"{name}.{tag}"
    if stem in available():
        return stem
    if name not in available():
        return name  # card() then names the variants that have weights
    tags = [s.removeprefix(f"{name}.") for s in available() if s.startswith(f"{name}.")]
    raise ValueError(
        f"pretrained: no shipped {stem!r} weights; {name!r} ships its default weights"
        + (f" and the tags {tags}" if tags else " only")
    )


def _load_checkpoint_weights(model: nn.Module, name: str, path: str | Path, kwargs: dict) -> None:
    """``path``'s weights (a card or a trainer checkpoint) into ``model``, built as ``name``."""
    source = card_source(path)
    if source is not None:
        card_name, folder = source
        record = card(card_name, folder)
        if record["model"] != name:
            raise CheckpointError(f"checkpoint: {path} holds {record['model']!r}, not {name!r}")
        load_pretrained(model, card_name, folder)
        apply_calibration(model, record, kwargs)
        return
    state = load_checkpoint(path)
    trained = state.get("model_kwargs", {})
    hint = f" built with {kwargs or 'its defaults'}; it was trained with model_kwargs {trained}"
    load_weights(model, state, name, path, hint + ": pass those")


def load_restorer(spec: str | Path, device: torch.device | str = "cpu") -> nn.Module:
    """A restorer in eval mode from a command line's spec, through `create_model`.

    ``pretrained:NAME`` (or a registered ``NAME`` alone) is the shipped weights of ``NAME``;
    ``FOLDER/NAME.json`` a weight card; anything else a trainer checkpoint, rebuilt with the
    settings it was trained with.

    Examples:
        >>> load_restorer("pretrained:kpn_t").training
        False
    """
    spec = str(spec)
    if spec.startswith("pretrained:") or spec in MODELS.names():
        return create_model(spec.removeprefix("pretrained:"), pretrained=True).to(device)
    if card_source(spec) is not None:
        name, folder = card_source(spec)
        return create_model(card(name, folder)["model"], checkpoint=spec).to(device)
    state = load_checkpoint(spec)
    if state.get("model") not in MODELS.names():
        raise CheckpointError(
            f"checkpoint: {spec} holds a {state.get('model')!r} model, not a kpn model "
            f"({', '.join(MODELS.names())})"
        )
    kwargs = state.get("model_kwargs", {})
    return create_model(state["model"], checkpoint=spec, **kwargs).to(device)


def list_models() -> list[str]:
    """Names of the registered restorers.

    Examples:
        >>> "dlkpn_t" in list_models()
        True
    """
    return MODELS.names()


def recipe(name: str):
    """How ``name`` is trained: its authors' loss, optimiser and learning rate.

    Examples:
        >>> recipe("prenet").lr
        0.001
    """
    return MODELS.info(name)["recipe"]
