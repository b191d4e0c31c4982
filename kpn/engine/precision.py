"""Mixed precision, memory layout, compile and fused optimisers for the training step."""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import torch
from torch import Tensor, nn
from torch.nn.parallel import DistributedDataParallel

from kpn.engine.distributed import Distributed


def fused_optimizer_options(device: torch.device) -> dict[str, bool]:
    """``fused=True`` where torch has fused Adam/AdamW kernels (CPU, CUDA).

    Besides being faster, the fused step keeps its step counter on the device: the default
    implementation reads it on the host for the bias correction every step.
    """
    return {"fused": True} if torch.device(device).type in ("cpu", "cuda") else {}


def cpu_has_bf16() -> bool:
    """Whether this CPU computes bf16 natively (oneDNN's check: AVX-512-BF16 or AMX)."""
    check = getattr(torch.ops.mkldnn, "_is_mkldnn_bf16_supported", None)
    return bool(check()) if check is not None else True  # unknown: assume yes, do not warn


AMP_MODES = {"off": None, "bf16": torch.bfloat16, "fp16": torch.float16}


@dataclass
class Precision:
    """Mixed precision for a training run: autocast around the forward and the loss.

    ``"bf16"`` and ``"fp16"`` autocast the model; ``"fp16"`` also scales the loss with a
    ``GradScaler`` (whose skipped-step check reads one flag per step: the price of fp16).
    RCFLane always computes in float32, autocast or not.
    """

    amp: str = "off"
    device_type: str = "cpu"

    def __post_init__(self) -> None:
        if self.amp not in AMP_MODES:
            raise ValueError(f"amp: expected one of {sorted(AMP_MODES)}, got {self.amp!r}")
        fp16 = self.amp == "fp16"
        self.scaler = torch.amp.GradScaler(self.device_type) if fp16 else None
        if self.amp == "bf16" and self.device_type == "cpu" and not cpu_has_bf16():
            warnings.warn(
                "amp: bf16 autocast on a CPU without bf16 units (no AVX-512-BF16 or AMX) is "
                "emulated and runs many times slower than float32 (15x measured on an AVX2 "
                "EPYC); use --amp off here",
                stacklevel=3,  # the caller of Precision(...), past the dataclass's __init__
            )

    def autocast(self):
        """The autocast context of this run (a no-op for ``"off"``)."""
        dtype = AMP_MODES[self.amp]
        return torch.autocast(self.device_type, dtype=dtype, enabled=dtype is not None)

    def backward_and_step(self, loss: Tensor, optimizer: torch.optim.Optimizer) -> None:
        """``loss.backward(); optimizer.step()``, through the scaler for fp16."""
        if self.scaler is None:
            loss.backward()
            optimizer.step()
            return
        self.scaler.scale(loss).backward()
        self.scaler.step(optimizer)
        self.scaler.update()


def prepare_model(model: nn.Module, channels_last: bool) -> nn.Module:
    """Move ``model`` to the channels-last memory layout when asked (in place)."""
    return model.to(memory_format=torch.channels_last) if channels_last else model


def wrap_for_training(model: nn.Module, dist: Distributed, compile: bool = False) -> nn.Module:
    """What the training step calls: ``model`` under DDP when distributed, then compiled if asked.

    Checkpoints keep saving ``model`` itself, so their keys never carry ``module.`` or
    ``_orig_mod.`` prefixes; evaluation calls ``model`` too (eager: no recompiles for other
    shapes).
    """
    wrapped = DistributedDataParallel(model) if dist.world_size > 1 else model
    return torch.compile(wrapped) if compile else wrapped


def unwrapped(model: nn.Module) -> nn.Module:
    """The module inside a ``torch.compile`` and/or DDP wrapper."""
    model = getattr(model, "_orig_mod", model)  # torch.compile's OptimizedModule
    return model.module if isinstance(model, DistributedDataParallel) else model
