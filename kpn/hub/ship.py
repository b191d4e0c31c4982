"""Ship a trainer checkpoint as fp16 weights with their card.

The command line is ``kpn ship CKPT NAME [--tag TAG] [--metrics FILE] [--threshold T]``
(restorers, into ``kpn/weights``); depth weights go through `ship_weights` with
`depth.create_model`.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch
from torch import nn

from kpn.engine import load_checkpoint
from kpn.hub.cards import WEIGHTS_DIR, sha256, steps_before


def ship_weights(
    checkpoint: str | Path,
    name: str,
    metrics: dict,
    folder: Path = WEIGHTS_DIR,
    calibration: dict | None = None,
    *,
    create: Callable[[str], nn.Module],
    stem: str | None = None,
) -> Path:
    """Write a trainer checkpoint's weights as fp16 ``folder/STEM.pt`` and its card ``STEM.json``.

    The card records the training config, the step, the run's held-out evaluations up to that
    step (``history``, from ``OUT/log.jsonl``), the given ``metrics`` and the SHA-256 of the
    weight file. ``calibration`` holds settings fitted after training that loading applies
    (DLKPN's adaptive ``threshold``). The checkpoint's weights must fit ``name`` as registered:
    a name fixes the architecture (``create(name)`` builds it: `kpn.create_model` or
    `depth.create_model`). ``stem`` names the files (default
    ``name``; depth weights add a tag, ``lapdepth_r18.clean``). Both files are written
    atomically.
    """
    state = load_checkpoint(checkpoint)
    if state.get("model") != name:
        raise ValueError(f"name: the checkpoint holds {state.get('model')!r}, not {name!r}")
    _check_fits_registered(state, name, create)
    folder, stem = Path(folder), stem or name
    folder.mkdir(parents=True, exist_ok=True)
    half = {k: v.half() if v.is_floating_point() else v for k, v in state["state_dict"].items()}
    path = folder / f"{stem}.pt"
    _atomic(path, lambda tmp: torch.save(half, tmp))
    log = Path(checkpoint).parent.parent / "log.jsonl"  # the trainer's layout: OUT/checkpoints/
    history = [r for r in _jsonl(log) if _is_evaluation(r) and r["step"] <= state["step"]]
    record = {
        "model": name,
        "steps_before": steps_before(state.get("config", {})),
        "history": history,
        "trained_model_kwargs": state.get("model_kwargs", {}),
        "calibration": calibration or {},
        "step": int(state["step"]),
        "config": state.get("config", {}),
        "metrics": metrics,
        "dtype": "float16",
        "sha256": sha256(path),
    }
    text = json.dumps(record, indent=2, sort_keys=True) + "\n"
    _atomic(folder / f"{stem}.json", lambda tmp: Path(tmp).write_text(text))
    return path


def _is_evaluation(record: dict[str, Any]) -> bool:
    """A log record of a held-out evaluation (its keys start with ``eval_``)."""
    return any(key.startswith("eval_") for key in record)


def _check_fits_registered(state: dict[str, Any], name: str, create) -> None:
    """Refuse weights that ``create(name)`` could not load strictly."""
    expected = set(create(name).state_dict())
    if set(state["state_dict"]) != expected:
        raise ValueError(
            f"name: the checkpoint's weights do not fit {name} as registered (trained with "
            f"model_kwargs {state.get('model_kwargs', {})}); ship them under their own name"
        )


def _jsonl(path: Path) -> list[dict[str, Any]]:
    if not path.is_file():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def _atomic(path: Path, write) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    write(tmp)
    os.replace(tmp, path)
