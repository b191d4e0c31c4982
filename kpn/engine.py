"""Training machinery shared by the restorer and depth trainers.

Model registries, atomic checkpoints that resume exactly, RNG capture, torchrun/DDP set-up,
rank-0 logging, step-addressed data sources, the training loop itself and the shared command
line. It lives in ``kpn`` because the dependency direction is ``rainaug <- kpn <- depth``: the
depth trainer reuses it, the restorer trainer owns it.
"""

from __future__ import annotations

import json
import os
import random
import signal
import time
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
import torch.distributed as dist
from torch import Tensor, nn
from torch.nn.parallel import DistributedDataParallel

__all__ = [
    "AMP_MODES",
    "CheckpointError",
    "Distributed",
    "JsonlLogger",
    "LoopSettings",
    "Precision",
    "Registry",
    "StepLoader",
    "StepScenes",
    "StopRequest",
    "add_training_arguments",
    "capture_rng",
    "config_from_args",
    "fused_optimizer_options",
    "latest_checkpoint",
    "load_checkpoint",
    "load_model",
    "model_state",
    "parse_size",
    "prepare_model",
    "restore_rng",
    "restore_training",
    "resume_state",
    "run_loop",
    "save_checkpoint",
    "setup_distributed",
    "training_state",
]


class Registry:
    """A timm-style registry of named model variants: ``name -> factory(**kwargs)``.

    Example:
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


class CheckpointError(RuntimeError):
    """A checkpoint that cannot be read or does not fit the model."""


def save_checkpoint(folder: str | Path, state: Mapping[str, Any], keep: int = 3) -> Path:
    """Write ``folder/ckpt_{step:08d}.pt`` atomically and keep only the newest ``keep`` of them.

    The file is written under a temporary name and renamed (``os.replace``), so a crash leaves
    either the previous checkpoint or the new one, never half of one. Older files are removed
    only after the new one is in place.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"ckpt_{int(state.get('step', 0)):08d}.pt"
    tmp = folder / f".{path.name}.tmp"
    torch.save(dict(state), tmp)
    os.replace(tmp, path)
    for old in sorted(folder.glob("ckpt_*.pt"))[:-keep] if keep > 0 else []:
        old.unlink(missing_ok=True)
    return path


def load_checkpoint(path: str | Path, map_location: str | torch.device = "cpu") -> dict[str, Any]:
    """Load with ``weights_only=True``; a missing or corrupt file raises ``CheckpointError``."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint: no file at {path}")
    try:
        state = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as error:  # truncated zip, pickle garbage, wrong format
        raise CheckpointError(f"checkpoint: {path} is corrupt or truncated ({error})") from error
    if not isinstance(state, dict):
        raise CheckpointError(f"checkpoint: {path} holds a {type(state).__name__}, expected a dict")
    return state


def latest_checkpoint(folder: str | Path) -> Path | None:
    """The newest readable ``ckpt_*.pt`` in ``folder`` (a corrupt newest one falls back)."""
    for path in sorted(Path(folder).glob("ckpt_*.pt"), reverse=True):
        try:
            load_checkpoint(path)
        except CheckpointError as error:
            warnings.warn(f"skipping an unreadable checkpoint: {error}", stacklevel=2)
            continue
        return path
    return None


def model_state(model: nn.Module) -> dict[str, Any]:
    """What a checkpoint needs to rebuild ``model``: registry name, kwargs and weights."""
    model = model.module if hasattr(model, "module") else model
    return {
        "model": getattr(model, "registry_name", type(model).__name__),
        "model_kwargs": getattr(model, "registry_kwargs", {}),
        "state_dict": model.state_dict(),
    }


def load_model(state: Mapping[str, Any], registry: Registry) -> nn.Module:
    """Rebuild a model from :func:`model_state`'s dict; a mismatched architecture raises."""
    for key in ("model", "state_dict"):
        if key not in state:
            raise CheckpointError(
                f"checkpoint: missing {key!r}; is this a {registry.family} checkpoint?"
            )
    if state["model"] not in registry.names():
        raise CheckpointError(
            f"checkpoint: holds a {state['model']!r} model, not a {registry.family} model "
            f"({', '.join(registry.names())})"
        )
    model = registry.create(state["model"], **state.get("model_kwargs", {}))
    try:
        model.load_state_dict(state["state_dict"])
    except RuntimeError as error:
        raise CheckpointError(
            f"checkpoint: weights do not fit {state['model']}: {error}"
        ) from error
    return model


def capture_rng() -> dict[str, Any]:
    """Every RNG state our training steps draw from (python, torch CPU and CUDA)."""
    state = {"python": random.getstate(), "torch": torch.get_rng_state()}
    if torch.cuda.is_available():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def restore_rng(state: Mapping[str, Any]) -> None:
    """Inverse of :func:`capture_rng`."""
    random.setstate(_as_python_state(state["python"]))
    torch.set_rng_state(state["torch"])
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


def _as_python_state(state: Any) -> tuple:
    # torch.save turns the nested tuples into lists; random.setstate wants tuples back
    version, internal, gauss = state
    return (version, tuple(internal), gauss)


@dataclass(frozen=True)
class Distributed:
    """Where this process stands: rank, world size and device."""

    rank: int
    world_size: int
    local_rank: int
    device: torch.device

    @property
    def is_main(self) -> bool:
        """True on rank 0, the one that logs and saves."""
        return self.rank == 0

    def mean(self, value: Tensor) -> Tensor:
        """All-reduce average across ranks (identity in a single process)."""
        if self.world_size == 1:
            return value
        value = value.detach().clone()
        dist.all_reduce(value, op=dist.ReduceOp.SUM)
        return value / self.world_size


def setup_distributed(device: str = "auto") -> Distributed:
    """Single process, or DDP when launched by torchrun (nccl on GPU, gloo on CPU).

    Args:
        device: ``"auto"`` (cuda when available), ``"cpu"``, ``"cuda"``.
    """
    if device == "auto":
        device = "cuda" if torch.cuda.is_available() else "cpu"
    world_size = int(os.environ.get("WORLD_SIZE", "1"))
    rank, local_rank = int(os.environ.get("RANK", "0")), int(os.environ.get("LOCAL_RANK", "0"))
    if world_size > 1 and not dist.is_initialized():
        dist.init_process_group(backend="nccl" if device.startswith("cuda") else "gloo")
    if device.startswith("cuda"):
        torch.cuda.set_device(local_rank)
        return Distributed(rank, world_size, local_rank, torch.device("cuda", local_rank))
    return Distributed(rank, world_size, local_rank, torch.device(device))


class JsonlLogger:
    """Append one JSON object per line (rank 0 only); flushed so a crash loses nothing logged."""

    def __init__(self, path: str | Path, enabled: bool = True) -> None:
        self.path = Path(path)
        self.enabled = enabled
        if enabled:
            self.path.parent.mkdir(parents=True, exist_ok=True)

    def log(self, **record: Any) -> None:
        """Write ``record`` (numbers and strings)."""
        if not self.enabled:
            return
        with self.path.open("a") as f:
            f.write(json.dumps(record, sort_keys=True) + "\n")

    def read(self) -> list[dict[str, Any]]:
        """Every record logged so far."""
        if not self.path.exists():
            return []
        return [json.loads(line) for line in self.path.read_text().splitlines() if line.strip()]


def plain(value: Any) -> Any:
    """Checkpoint-safe values: tuples become lists (``weights_only`` loading takes plain types)."""
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, tuple | list):
        return [plain(v) for v in value]
    return value


def progress_bar(total: int, initial: int, enabled: bool, desc: str):
    """A tqdm bar on rank 0 when tqdm is installed (the [examples] extra), else None."""
    if not enabled:
        return None
    try:
        from tqdm import tqdm
    except ImportError:
        return None
    return tqdm(total=total, initial=initial, desc=desc, unit="step")


def fused_optimizer_options(device: torch.device) -> dict[str, bool]:
    """``fused=True`` where torch has fused Adam/AdamW kernels (CPU, CUDA).

    Besides being faster, the fused step keeps its step counter on the device: the default
    implementation reads it on the host for the bias correction every step.
    """
    return {"fused": True} if torch.device(device).type in ("cpu", "cuda") else {}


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


def resume_state(
    resume: str | None, out: str | Path, device: torch.device
) -> dict[str, Any] | None:
    """The checkpoint to resume from: a path, ``"auto"`` (newest in ``out/checkpoints``) or None."""
    if resume is None:
        return None
    path = latest_checkpoint(Path(out) / "checkpoints") if resume == "auto" else Path(resume)
    return None if path is None else load_checkpoint(path, map_location=device)


def restore_training(
    state: Mapping[str, Any],
    model: nn.Module,
    optimizer,
    scheduler,
    seed: int,
    rank: int,
    scaler=None,
) -> int:
    """Load weights, optimiser, scheduler and RNG from ``state``; returns the step to continue at.

    The saved RNG state is rank 0's; other ranks reseed from (seed, rank, step), so each keeps a
    distinct and reproducible stream.
    """
    model.load_state_dict(state["state_dict"])
    optimizer.load_state_dict(state["optimizer"])
    scheduler.load_state_dict(state["scheduler"])
    if scaler is not None and state.get("scaler"):
        scaler.load_state_dict(state["scaler"])
    restore_rng(state["rng"])
    step = int(state["step"])
    if rank:
        torch.manual_seed(seed + rank + 7919 * step)
    return step


def training_state(
    model: nn.Module,
    optimizer,
    scheduler,
    step: int,
    config: Mapping[str, Any],
    scaler=None,
) -> dict[str, Any]:
    """Everything needed to resume exactly, as plain data (fp16's loss scale included)."""
    return model_state(model) | {
        "optimizer": optimizer.state_dict(),
        "scheduler": scheduler.state_dict(),
        "scaler": scaler.state_dict() if scaler is not None else None,
        "step": step,
        "rng": capture_rng(),
        "config": plain(dict(config)),
    }


class StepLoader:
    """Batches of a map-style dataset addressed by step, resumable at the exact batch.

    Each epoch is a seeded permutation, sharded per rank. Every item's random draws (crops,
    flips, jitter) are seeded by (seed, epoch, position in the epoch), so a resumed run sees the
    same augmented batches as an uninterrupted one, whatever the number of workers.
    """

    def __init__(self, dataset, batch: int, seed: int, dist: Distributed, workers: int = 2) -> None:
        self.dataset, self.batch, self.seed, self.dist, self.workers = (
            dataset,
            batch,
            seed,
            dist,
            workers,
        )
        self.per_epoch = len(dataset) // (batch * dist.world_size)
        if self.per_epoch == 0:
            raise ValueError(
                f"dataset: {len(dataset)} samples cannot fill a batch of {batch} "
                f"on {dist.world_size} ranks"
            )
        self._epoch: int | None = None
        self._iterator = None

    def _loader(self, epoch: int, skip: int):
        order = torch.randperm(
            len(self.dataset), generator=torch.Generator().manual_seed(self.seed + epoch)
        )
        per_step = self.batch * self.dist.world_size
        positions = torch.arange(skip * per_step, self.per_epoch * per_step).view(-1, per_step)
        mine = positions[:, self.dist.rank :: self.dist.world_size].flatten()
        items = _SeededItems(
            self.dataset,
            order[mine].tolist(),
            (self.seed * 1_000_003 + epoch) * 100_003,
            mine.tolist(),
        )
        return iter(torch.utils.data.DataLoader(items, self.batch, num_workers=self.workers))

    def get(self, step: int):
        """The batch of this rank at ``step``, moved to the rank's device."""
        epoch, position = divmod(step, self.per_epoch)
        if self._epoch != epoch or self._iterator is None:
            self._iterator, self._epoch = self._loader(epoch, position), epoch
        return tuple(
            t.to(self.dist.device, non_blocking=True) for t in _as_tuple(next(self._iterator))
        )


class StepScenes:
    """Procedural scenes rendered on the device, batch by step, each rank its own shard.

    The position is the step, so a resumed run renders exactly what an uninterrupted one would.

    ``scenes`` has ``len()`` and ``batch(indices, device) -> tuple of tensors`` (LaneScenes).
    """

    def __init__(self, scenes, batch: int, dist: Distributed) -> None:
        self.scenes, self.batch, self.dist = scenes, batch, dist

    def get(self, step: int) -> tuple:
        """The batch of this rank at ``step``, rendered on its device."""
        start = (step * self.dist.world_size + self.dist.rank) * self.batch
        indices = [(start + i) % len(self.scenes) for i in range(self.batch)]
        return tuple(self.scenes.batch(indices, self.dist.device))


class _SeededItems(torch.utils.data.Dataset):
    """``dataset[indices[i]]``, the torch RNG seeded by ``base + positions[i]`` (then restored)."""

    def __init__(self, dataset, indices: list[int], base: int, positions: list[int]) -> None:
        self.dataset, self.indices, self.base, self.positions = dataset, indices, base, positions

    def __len__(self) -> int:
        return len(self.indices)

    def __getitem__(self, i: int):
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed((self.base + self.positions[i]) % 2**63)
            return self.dataset[self.indices[i]]


def _as_tuple(batch: Any) -> tuple:
    return tuple(batch) if isinstance(batch, list | tuple) else (batch,)


class StopRequest:
    """Turn SIGINT (Ctrl-C) into a request the loop honours between steps.

    The first Ctrl-C lets the current step finish, so the checkpoint written on the way out
    holds a consistent state; a second one interrupts at once.
    """

    def __init__(self) -> None:
        self.requested = False
        self._previous = None

    def _handle(self, signum, frame) -> None:
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True

    def __enter__(self) -> StopRequest:
        try:
            self._previous = signal.signal(signal.SIGINT, self._handle)
        except ValueError:  # not the main thread: no handler, Ctrl-C behaves as usual
            self._previous = None
        return self

    def __exit__(self, *exc) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)


@dataclass
class LoopSettings:
    """The schedule of a training loop."""

    steps: int
    log_every: int
    eval_every: int
    ckpt_every: int
    skip_nonfinite: bool = False  # skip (and count) NaN/inf steps instead of stopping
    rank_logs: bool = False  # each rank logs its loss (log_rank{r}.jsonl): a DDP diagnostic

    @classmethod
    def of(cls, config: Any) -> LoopSettings:
        """The loop settings of a trainer config (fields of the same names)."""
        return cls(**{name: getattr(config, name) for name in cls.__dataclass_fields__})


def run_loop(
    step: int,
    settings: LoopSettings,
    compute_loss: Callable[[int], Tensor],
    optimizer: torch.optim.Optimizer,
    scheduler,
    dist: Distributed,
    logger: JsonlLogger,
    evaluate: Callable[[int], None],
    save: Callable[[int], None],
    progress=None,
    model: nn.Module | None = None,
    precision: Precision | None = None,
) -> int:
    """The training loop both trainers share; returns the step it stopped at.

    Per step: loss, backward, optimiser and scheduler step; then rank-0 logging, evaluation and
    checkpoints on their schedules. Ctrl-C saves and stops after the current step.

    The per-step path never waits for the device: losses are read only at logging, evaluation
    and checkpoint steps. A non-finite loss is flagged on the device and acted on at the next
    such step, before anything is saved: the run stops naming the first bad step, and the last
    checkpoint is still the last good one. ``skip_nonfinite`` must decide before each update,
    so it reads the loss every step (one host sync per step).
    """
    precision = precision or Precision()
    skipped = 0
    rank_log = JsonlLogger(logger.path.with_name(f"log_rank{dist.rank}.jsonl"), settings.rank_logs)
    first_bad = torch.full((), -1, dtype=torch.long, device=dist.device)  # first non-finite step
    with StopRequest() as stop:
        while step < settings.steps:
            loss = compute_loss(step)
            optimizer.zero_grad(set_to_none=True)
            if not settings.skip_nonfinite:
                precision.backward_and_step(loss, optimizer)
                bad = ~torch.isfinite(loss.detach()) & (first_bad < 0)
                first_bad = torch.where(bad, step, first_bad)
            elif _finite_on_all_ranks(loss, dist):
                precision.backward_and_step(loss, optimizer)
            else:
                skipped += 1
            with warnings.catch_warnings():  # a skipped step steps the schedule, not the optimiser
                warnings.filterwarnings("ignore", "Detected call of `lr_scheduler")
                scheduler.step()
            step += 1
            if progress is not None:
                progress.update(1)
            scheduled = _due(step, settings)  # the same on every rank; a Ctrl-C may not be
            due = scheduled | ({"save"} if stop.requested else set())
            if not due:
                continue
            _stop_if_nonfinite(first_bad, dist, agree=bool(scheduled))
            if "log" in due:
                _log(step, loss, skipped, dist, logger, rank_log, scheduler, progress)
            if dist.is_main and "eval" in due:
                evaluate(step)
            if dist.is_main and "save" in due:
                save(step)
            if stop.requested:
                break
    if progress is not None:
        progress.close()
    if model is not None:
        rank_log.log(step=step, rank=dist.rank, **weight_fingerprint(model))
    return step


def _due(step: int, settings: LoopSettings) -> set[str]:
    """What the schedule asks of this step besides training: a subset of {log, eval, save}."""
    last = step == settings.steps
    every = {"log": settings.log_every, "eval": settings.eval_every, "save": settings.ckpt_every}
    return {name for name, period in every.items() if step % period == 0 or last}


def _finite_on_all_ranks(loss: Tensor, dist: Distributed) -> bool:
    """True when every rank's loss is finite (one host sync)."""
    return float(dist.mean(torch.isfinite(loss.detach()).float())) == 1.0


def _stop_if_nonfinite(first_bad: Tensor, dist: Distributed, agree: bool = True) -> None:
    """Raise if a non-finite loss was seen since the start (one host sync).

    ``agree``: all ranks are at this check together (a scheduled step), so the flag is reduced
    across them; a Ctrl-C save checks this rank's own flag, with no collective to hang on.
    """
    if agree and dist.world_size > 1:
        first_bad = first_bad.clone()
        torch.distributed.all_reduce(first_bad, op=torch.distributed.ReduceOp.MAX)
    bad_step = int(first_bad)
    if bad_step >= 0:
        raise FloatingPointError(
            f"step {bad_step}: the loss is not finite on some rank; stopping before the weights "
            "are saved, so the last checkpoint is the last good one (--skip-nonfinite skips "
            "such steps instead)"
        )


def weight_fingerprint(model: nn.Module) -> dict[str, float]:
    """Sum and sum of squares of all weights (float64): equal on every rank of a healthy DDP run."""
    values = [p.detach().double() for p in model.parameters()]
    return {
        "weight_sum": float(sum(v.sum() for v in values)),
        "weight_sq": float(sum((v * v).sum() for v in values)),
    }


def _log(step, loss, skipped, dist, logger, rank_log, scheduler, progress) -> None:
    own = float(loss.detach())
    mean_loss = float(dist.mean(loss.detach()))
    if progress is not None:
        progress.set_postfix(loss=f"{mean_loss:.4f}")
    lr = scheduler.get_last_lr()[0]
    logger.log(step=step, loss=mean_loss, lr=lr, skipped=skipped, time=time.time())
    rank_log.log(step=step, loss=own, rank=dist.rank)


def parse_size(text: str) -> tuple[int, int]:
    """``"HxW"`` -> ``(H, W)`` for command lines."""
    try:
        height, width = (int(v) for v in text.lower().split("x"))
    except ValueError as error:
        raise ValueError(f"size: expected HxW such as 352x704, got {text!r}") from error
    return height, width


def config_from_args(cls: type, args: Mapping[str, Any], quick: bool) -> Any:
    """A trainer config: the given (non-None) arguments over the defaults (or ``cls.quick()``)."""
    names = set(cls.__dataclass_fields__)
    given = {k: v for k, v in args.items() if k in names and v is not None}
    return cls.quick(**given) if quick else cls(**given)


def add_training_arguments(parser, defaults: Any) -> None:
    """The command-line options both trainers share (None = the config's default)."""
    parser.add_argument(
        "--quick", action="store_true", help="a short CPU run (see the config's quick())"
    )
    integers = (
        "steps",
        "batch",
        "eval_every",
        "eval_size",
        "ckpt_every",
        "keep",
        "seed",
        "workers",
    )
    for name in (*integers, "log_every"):
        parser.add_argument(f"--{name.replace('_', '-')}", type=int)
    parser.add_argument("--lr", type=float)
    parser.add_argument("--out", default=defaults.out)
    parser.add_argument("--device", default=defaults.device, help="auto, cpu, cuda")
    parser.add_argument(
        "--resume", help="a checkpoint, or 'auto' for the newest in OUT/checkpoints"
    )
    parser.add_argument(
        "--skip-nonfinite", action="store_true", default=None, help="skip NaN/inf steps"
    )
    parser.add_argument(
        "--rank-logs", action="store_true", default=None, help="per-rank logs (DDP)"
    )
    parser.add_argument("--amp", choices=sorted(AMP_MODES), help="autocast the model (off)")
    parser.add_argument(
        "--channels-last", action="store_true", default=None, help="channels-last memory layout"
    )
    parser.add_argument(
        "--compile", action="store_true", default=None, help="torch.compile the training step"
    )
