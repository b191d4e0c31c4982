"""Weight cards: shipped fp16 state dicts and the record beside each, SHA-256 checked on load.

Beside each ``STEM.pt`` lies ``STEM.json``: the training config, the step count, the held-out
metrics, any calibration (DLKPN's adaptive threshold) and the file's SHA-256, which is checked
on every load. Both zoos (`kpn.create_model`, `depth.create_model`) load through these
functions; `kpn.hub.ship` writes them. ``folder`` defaults to the restorers' ``kpn/weights``.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import torch
from torch import nn

from kpn.engine import CheckpointError, load_checkpoint
from kpn.engine.checkpoint import check_finite_weights

WEIGHTS_DIR = Path(__file__).parents[1] / "weights"  # the restorers' shipped weights


def available(folder: Path = WEIGHTS_DIR) -> list[str]:
    """Names of the variants that have shipped weights."""
    return sorted(p.stem for p in folder.glob("*.json"))


def sha256(path: Path) -> str:
    """Hex SHA-256 of a file."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def card(name: str, folder: Path = WEIGHTS_DIR) -> dict[str, Any]:
    """The provenance record of ``name``'s shipped weights (config, steps, metrics, SHA-256)."""
    path = Path(folder) / f"{name}.json"
    if not path.is_file():
        raise ValueError(
            f"pretrained: no shipped weights for {name!r}; variants with weights: "
            f"{available(Path(folder))}"
        )
    try:
        record = json.loads(path.read_text())
    except json.JSONDecodeError as error:
        raise CheckpointError(f"pretrained: the weight card {path} is not JSON ({error})") from None
    missing = [key for key in ("model", "sha256") if key not in record]
    if missing:
        raise CheckpointError(f"pretrained: the weight card {path} has no {missing}")
    return record


def load_pretrained(model: nn.Module, name: str, folder: Path = WEIGHTS_DIR) -> nn.Module:
    """Load ``name``'s shipped weights into ``model`` after checking their SHA-256.

    Raises:
        ValueError: no weights are shipped for ``name``.
        CheckpointError: the file's hash differs from its card, or the weights do not fit.

    A model built without a rain gate (``gate=False``) takes shipped weights that have one and
    leaves the gate out: the restorer alone, unblended.
    """
    state = without_absent_gate(model, pretrained_state(name, folder))
    reference = model.state_dict()
    try:
        model.load_state_dict({k: v.to(reference[k].dtype) for k, v in state.items()})
    except (KeyError, RuntimeError) as error:
        raise CheckpointError(f"pretrained: weights do not fit {name}: {error}") from error
    return model


def without_absent_gate(model: nn.Module, state: dict[str, torch.Tensor]) -> dict:
    """``state`` without its rain-gate weights when ``model`` has no gate (else unchanged)."""
    if getattr(model, "gate", None) is not None:
        return state
    return {k: v for k, v in state.items() if not k.startswith("gate.")}


def apply_calibration(model: nn.Module, record: dict[str, Any], overrides: dict) -> None:
    """Set the card's calibrated settings on ``model`` (a DLKPN's adaptive ``threshold``).

    Calibration is a setting, not an architecture: ``overrides`` the caller gave win.
    """
    for key, value in record.get("calibration", {}).items():
        if key not in overrides:
            setattr(model, key, value)


def card_source(spec: str | Path) -> tuple[str, Path] | None:
    """``(name, folder)`` of weights named by their card, or None (a trainer checkpoint).

    ``pretrained:NAME`` names the shipped weights, ``FOLDER/NAME.json`` any card (a candidate's).
    """
    spec = str(spec)
    if spec.startswith("pretrained:"):
        return spec.removeprefix("pretrained:"), WEIGHTS_DIR
    if spec.endswith(".json"):
        return Path(spec).stem, Path(spec).parent
    return None


def pretrained_state(name: str, folder: Path = WEIGHTS_DIR) -> dict[str, torch.Tensor]:
    """``name``'s shipped state dict (fp16 on the CPU), after checking its SHA-256."""
    record = card(name, folder)
    path = Path(folder) / f"{name}.pt"
    if not path.is_file() or sha256(path) != record["sha256"]:
        got = sha256(path) if path.is_file() else "no file"
        raise CheckpointError(
            f"pretrained: {path} does not match its card (SHA-256 expected {record['sha256']}, "
            f"got {got})"
        )
    state = torch.load(path, map_location="cpu", weights_only=True)
    check_finite_weights(state, path)
    return state


def steps_before(config: dict) -> int:
    """Restorer steps behind a fine-tune's starting weights (``init``), recursively.

    0 for a fresh run; gate-only runs along the way add none. ``init`` is a trainer checkpoint,
    ``pretrained:NAME`` or a weight card (``FOLDER/NAME.json``).

    Unknown (-1) when the starting checkpoint is no longer on disk.
    """
    init = config.get("init")
    if not init:
        return 0
    source = card_source(init)
    if source is not None:  # started from shipped weights or another card
        name, folder = source
        return total_steps(name, folder) if (Path(folder) / f"{name}.json").is_file() else -1
    if not Path(init).is_file():
        return -1
    parent = load_checkpoint(init)
    before = steps_before(parent.get("config", {}))
    own = 0 if parent.get("config", {}).get("gate_only") else int(parent["step"])
    return own + before if before >= 0 else -1


def total_steps(name: str, folder: Path = WEIGHTS_DIR) -> int:
    """All training steps behind ``name``'s shipped weights (fine-tunes count their start).

    A fine-tune whose starting checkpoint was gone at export (``steps_before`` -1) counts only
    its own steps: a lower bound. A ``gate_only`` run trained DLKPN's rain gate alone and adds no
    restorer steps.
    """
    record = card(name, folder)
    own = 0 if record.get("config", {}).get("gate_only") else int(record["step"])
    return own + max(int(record.get("steps_before", 0)), 0)
