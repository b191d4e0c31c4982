"""Shipped restorer weights: fp16 state dicts in ``kpn/weights`` with their provenance.

Beside each ``NAME.pt`` lies ``NAME.json``: the training config and command, the step count,
the held-out metrics and the file's SHA-256, which is checked on every load.

    python -m kpn.pretrained RUN/checkpoints/ckpt_00002500.pt dlkpn_t --metrics M.json \
        [--threshold T]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
from pathlib import Path
from typing import Any

import torch
from torch import nn

from kpn.engine import CheckpointError, load_checkpoint

WEIGHTS_DIR = Path(__file__).with_name("weights")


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
    return json.loads(path.read_text())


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
    return torch.load(path, map_location="cpu", weights_only=True)


def export(
    checkpoint: str | Path,
    name: str,
    metrics: dict,
    folder: Path = WEIGHTS_DIR,
    model_kwargs: dict | None = None,
) -> Path:
    """Write a trainer checkpoint's weights as fp16 ``folder/name.pt`` and its card ``name.json``.

    The card records the training config, the step, the run's held-out evaluations up to that
    step (``history``, from ``OUT/log.jsonl``), the given ``metrics`` and the SHA-256 of the
    weight file. ``model_kwargs`` are added to the checkpoint's (e.g. a calibrated adaptive
    ``threshold``). Both files are written atomically.
    """
    state = load_checkpoint(checkpoint)
    if state.get("model") != name:
        raise ValueError(f"name: the checkpoint holds {state.get('model')!r}, not {name!r}")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    half = {k: v.half() if v.is_floating_point() else v for k, v in state["state_dict"].items()}
    path = folder / f"{name}.pt"
    _atomic(path, lambda tmp: torch.save(half, tmp))
    log = Path(checkpoint).parent.parent / "log.jsonl"  # the trainer's layout: OUT/checkpoints/
    history = [r for r in _jsonl(log) if "eval_psnr_of" in r and r["step"] <= state["step"]]
    record = {
        "model": name,
        "steps_before": _steps_before(state.get("config", {})),
        "history": history,
        "model_kwargs": state.get("model_kwargs", {}) | (model_kwargs or {}),
        "step": int(state["step"]),
        "config": state.get("config", {}),
        "metrics": metrics,
        "dtype": "float16",
        "sha256": sha256(path),
    }
    text = json.dumps(record, indent=2, sort_keys=True) + "\n"
    _atomic(folder / f"{name}.json", lambda tmp: Path(tmp).write_text(text))
    return path


def _steps_before(config: dict) -> int:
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
    before = _steps_before(parent.get("config", {}))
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


def _jsonl(path: Path) -> list[dict[str, Any]]:
    if not path.is_file():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def _atomic(path: Path, write) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    write(tmp)
    os.replace(tmp, path)


def main() -> None:
    """``python -m kpn.pretrained CKPT NAME [--metrics FILE]``."""
    parser = argparse.ArgumentParser(description="Ship a restorer checkpoint's weights.")
    parser.add_argument("checkpoint")
    parser.add_argument("name")
    parser.add_argument("--metrics", help="a JSON file of held-out metrics for the card")
    parser.add_argument("--threshold", type=float, help="DLKPN's calibrated adaptive threshold")
    args = parser.parse_args()
    metrics = json.loads(Path(args.metrics).read_text()) if args.metrics else {}
    extra = {} if args.threshold is None else {"threshold": args.threshold}
    print(export(args.checkpoint, args.name, metrics, model_kwargs=extra))


if __name__ == "__main__":
    main()
