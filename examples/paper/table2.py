"""Table 2 with intervals: every depth pipeline on the same held-out scenes and fixed rain.

Each row's Eigen metrics are per-image means with a 95 % bootstrap interval (`paper.stats`:
scenes resampled, the same draws for every row; a row trained in several seeds resamples its
seeds too), and the paper's questions are answered by paired differences of those draws.
"""

from __future__ import annotations

from typing import Any

import torch
from torch import Tensor, nn

from depth.framework import KPNDepth
from depth.metrics import METRIC_NAMES, per_image_metrics
from paper.stats import bootstrap_means, compare, interval, resample_indices

INTERVAL_METRICS = ("abs_rel", "rmse", "a1")
# (row key, label, what stands in front, test input). A key names one run or its seeds
# ("KEY_s0", "KEY_s1", ...); "own" is the restorer fine-tuned with the depth run.
ROWS = [
    ("lapdepth_clean", "LapDepth (trained clean) on rainy input", None, "rainy"),
    ("lapdepth_rain", "LapDepth trained with RCFLaneAug rain", None, "rainy"),
    ("lapdepth_depth_fog", "LapDepth trained with depth-guided fog rain", None, "rainy"),
    ("lapdepth_clean", "KPNDepth(S): KPN + clean LapDepth", "kpn", "rainy"),
    ("lapdepth_clean", "KPNDepth(D): DLKPN + clean LapDepth", "dlkpn", "rainy"),
    ("kpndepth_s", "KPNDepth(S): LapDepth trained behind KPN", "kpn", "rainy"),
    ("kpndepth_d", "KPNDepth(D): LapDepth trained behind DLKPN", "dlkpn", "rainy"),
    ("kpndepth_d_control", "KPNDepth(D) + the same steps, restorer frozen", "dlkpn", "rainy"),
    ("kpndepth_d_joint", "KPNDepth(D), jointly fine-tuned", "own", "rainy"),
    ("lapdepth_clean", "LapDepth on clean input (upper bound)", None, "clean"),
]
# The paper's questions: (question, row A, row B, test rain), "A beats B" = lower Abs Rel.
QUESTIONS = [
    ("a KPN in front of a clean-trained LapDepth", 3, 0, "central"),
    ("a DLKPN in front of a clean-trained LapDepth", 4, 0, "central"),
    ("training behind KPN vs training on rain directly", 5, 1, "central"),
    ("training behind DLKPN vs training on rain directly", 6, 1, "central"),
    ("DLKPN vs KPN as the front end (LapDepth trained behind each)", 6, 5, "central"),
    ("DLKPN vs KPN in front of the clean-trained LapDepth", 4, 3, "central"),
    ("joint fine-tuning vs the same steps with the restorer frozen", 8, 7, "central"),
    ("depth-guided fog training vs central fog training, central-fog test rain", 2, 1, "central"),
    ("depth-guided fog training vs central fog training, depth-fog test rain", 2, 1, "depth_fog"),
]


def run_keys(key: str, runs: dict[str, Any]) -> list[str]:
    """The runs behind a row key: the run itself, or its seeds ``KEY_s0``, ``KEY_s1``, ..."""
    if key in runs:
        return [key]
    return sorted(n for n in runs if n.startswith(f"{key}_s") and n[len(key) + 2 :].isdigit())


@torch.no_grad()
def row_metrics(pipelines: list[nn.Module], images: Tensor, gt: Tensor, batch: int = 16) -> Tensor:
    """Per-image metrics of each pipeline (one per seed): ``(S, N, 8)`` float64."""
    per_seed = []
    for pipeline in pipelines:
        parts = []
        for i in range(0, images.shape[0], batch):
            values, valid = per_image_metrics(pipeline(images[i : i + batch]), gt[i : i + batch])
            if not bool(valid.all()):
                raise ValueError("depth: a held-out scene has no valid ground-truth pixel")
            parts.append(values)
        per_seed.append(torch.cat(parts))
    return torch.stack(per_seed)


def summarise(values: Tensor, draws: tuple[Tensor, Tensor]) -> tuple[dict[str, Any], dict]:
    """A row's means (every metric), 95 % intervals (`INTERVAL_METRICS`) and its draws."""
    row: dict[str, Any] = {}
    boot = {}
    for j, name in enumerate(METRIC_NAMES):
        row[name] = float(values[..., j].mean())
        if name in INTERVAL_METRICS:
            boot[name] = bootstrap_means(values[..., j], *draws)
            row[f"{name}_ci"] = list(interval(boot[name]))
    return row, boot


def depth_table(
    runs: dict[str, Any],
    data: dict[str, Tensor],
    restorers: dict[str, nn.Module],
    load,
    seed: int = 0,
) -> tuple[list[dict[str, Any]], list[dict[str, Any]], list[Tensor]]:
    """Table 2's rows, the answers to `QUESTIONS`, and each row's first predictions.

    ``load(run_name)`` gives a run's depth model, or for ``"own"`` rows its whole fine-tuned
    `KPNDepth`. Rows whose runs are absent (no depth-guided fog on KITTI) are left out.
    """
    seeds = max(len(run_keys(key, runs)) for key, *_ in ROWS)
    draws = resample_indices(data["depth"].shape[0], seeds, seed=seed)
    table, boots, predictions = [], {}, []
    for index, (key, label, front, source) in enumerate(ROWS):
        names = run_keys(key, runs)
        if not names:
            continue
        if front == "own":
            pipelines = [load(name, own=True) for name in names]
        else:
            pipelines = [KPNDepth(load(n), restorers.get(front)).eval() for n in names]
        row, boots[(index, "central")] = summarise(
            row_metrics(pipelines, data[source], data["depth"]), draws
        )
        row = {"method": label, "run": key, "seeds": len(names)} | row
        if source == "rainy" and "rainy_depth_fog" in data:
            fog, boots[(index, "depth_fog")] = summarise(
                row_metrics(pipelines, data["rainy_depth_fog"], data["depth"]), draws
            )
            row |= {f"fog_{k}": v for k, v in fog.items() if k.split("_ci")[0] in INTERVAL_METRICS}
        predictions.append(pipelines[0](data[source][:4]))
        table.append(row)
    return table, answers(boots), predictions


def answers(boots: dict[tuple[int, str], dict[str, Tensor]]) -> list[dict[str, Any]]:
    """Each question of `QUESTIONS` whose rows exist: the paired Abs Rel difference."""
    found = []
    for question, a, b, rain in QUESTIONS:
        if (a, rain) in boots and (b, rain) in boots:
            result = compare(boots[(a, rain)]["abs_rel"], boots[(b, rain)]["abs_rel"])
            found.append({"question": question, "a": ROWS[a][1], "b": ROWS[b][1], "rain": rain})
            found[-1] |= result
    return found
