"""The paper end to end: train KPN, DLKPN and LapDepth (clean and rained), then its three tables.

``examples/reproduce_paper.py`` is the command line. Every run trains with ``resume="auto"``, so
an interrupted reproduction picks up where it stopped, and a finished one only re-evaluates.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from torch import Tensor, nn

import depth.train as depth_train
import kpn.pretrained as kpn_pretrained
import kpn.train as kpn_train
from depth.data import KITTIDepth, LaneScenes
from depth.framework import KPNDepth
from depth.metrics import eigen_metrics
from depth.models import MODELS as DEPTH_MODELS
from depth.viz import depth_figure
from kpn import MODELS as KPN_MODELS
from kpn import create_model as kpn_create
from kpn.engine import JsonlLogger, latest_checkpoint, load_checkpoint, load_model
from kpn.evaluation import KITTI_EVAL_SIZE, TABLE_HEADER, format_table, ms_per_image, quality
from kpn.viz import write_grid
from rainaug import sample_preset
from rainaug.functional import rcflane

CALIBRATION_SEED_OFFSET = 2000  # scenes that set DLKPN's adaptive threshold (not the test scenes)
DEPTH_METRICS = ("abs_rel", "sq_rel", "rmse", "rmse_log", "a1", "a2", "a3")
PAPER_TABLE1 = [  # the paper's Table 1/3, on its own RainKITTI (not reproducible here)
    ("DRSformer", 0.708, 22.381, 754.72),
    ("PReNet", 0.685, 16.491, 95.35),
    ("PRN", 0.684, 16.440, 33.05),
    ("EfDeRain (KPN)", 0.699, 21.999, 68.54),
    ("DLKPN", 0.941, 30.601, 152.89),
]
# The paper's other Table 1 rows, trained here by the same trainer with their authors' recipes.
BASELINES = {
    "quick": ("prn_r", "drsformer_t"),
    "full": ("prenet", "prn", "prenet_r", "prn_r", "drsformer"),
}
BASELINE_LABELS = {
    "prenet": "PReNet",
    "prn": "PRN",
    "prenet_r": "PReNet_r",
    "prn_r": "PRN_r",
    "drsformer": "DRSformer",
    "drsformer_t": "DRSformer",
}
QUICK_BASELINE_RUNS = {  # brief runs on small crops: about 2 and 3 minutes on the 2-core CPU
    "prn_r": {"crop": (48, 128), "steps": 150, "eval_every": 75},
    "drsformer_t": {"crop": (48, 128), "steps": 60, "eval_every": 60},
}
PAPER_TABLE2 = [  # the paper's Table 2: LapDepth (ResNeXt-101) on RainKITTI
    ("LapDepth", 0.172, 1.383, 6.304, 0.298, 0.708, 0.846, 0.921),
    ("KPNDepth(S)", 0.110, 0.715, 4.276, 0.202, 0.838, 0.930, 0.981),
    ("KPNDepth(D)", 0.066, 0.447, 2.897, 0.136, 0.941, 0.977, 0.988),
]


@dataclass
class ShippedRestorer:
    """A restorer taken from the weights shipped in the repository instead of trained here."""

    model: str

    @property
    def steps(self) -> int:
        """Training steps of the shipped weights (from their card)."""
        return kpn_pretrained.total_steps(self.model)


@dataclass
class ReproduceConfig:
    """What to reproduce, where, and at which size."""

    out: str = "results"
    quick: bool = False
    device: str = "auto"
    seed: int = 0
    kitti_raw: str | None = None
    kitti_gt: str | None = None
    split: str | None = None
    eval_split: str | None = None
    eval_images: int = 8  # held-out images behind every row of the tables
    time_restorers: bool = True  # the ms / 1238x374 column (slow for the baselines on a CPU)


def plan(config: ReproduceConfig) -> dict[str, Any]:
    """The four training runs: restorers (KPN, DLKPN) and LapDepth trained clean and rained."""
    out = Path(config.out) / "runs"  # checkpoints and logs; the report lives in config.out
    common = {"seed": config.seed, "device": config.device, "resume": "auto"}
    if config.quick:  # CPU: tiny networks, 96 x 320 scenes, a few minutes each
        size, steps = (96, 320), {"restorer": 250, "depth": 300}
        restorers, depth_model, batch = ("kpn_t", "dlkpn_t"), "lapdepth_r18", 4
        eval_every = {"restorer": 125, "depth": 100}
    else:  # GPU: the paper's networks at KITTI-like size
        size, steps = (352, 704), {"restorer": 20000, "depth": 40000}
        restorers, depth_model, batch = ("kpn_efderain", "dlkpn_base"), "lapdepth_rx101", 8
        eval_every = {"restorer": 1000, "depth": 2000}
    data = {"data": "scenes"}
    restorer_data = {"data": "scenes"}
    if config.kitti_raw:
        data = {"data": "kitti", "raw_root": config.kitti_raw, "gt_root": config.kitti_gt}
        data |= {"split": config.split, "eval_split": config.eval_split}
        restorer_data = {"data": f"folder:{config.kitti_raw}"}
    runs: dict[str, Any] = {}
    for name, model in zip(("kpn", "dlkpn"), restorers, strict=True):
        if config.quick and not config.kitti_raw:  # the shipped weights: trained on LaneScenes
            runs[name] = ShippedRestorer(model)
            continue
        runs[name] = kpn_train.RestorerTrainConfig(
            model=model,
            crop=size,
            steps=steps["restorer"],
            batch=batch,
            out=str(out / name),
            eval_every=eval_every["restorer"],
            ckpt_every=eval_every["restorer"],
            **restorer_data,
            **common,
        )
    for model in BASELINES["quick" if config.quick else "full"]:
        schedule = {"crop": size, "steps": steps["restorer"], "eval_every": eval_every["restorer"]}
        schedule = QUICK_BASELINE_RUNS[model] if config.quick else schedule
        runs[f"baseline_{model}"] = kpn_train.RestorerTrainConfig(
            model=model,
            batch=batch,
            out=str(out / f"baseline_{model}"),
            ckpt_every=schedule["eval_every"],
            **schedule,
            **restorer_data,
            **common,
        )
    for name, rain in (("lapdepth_clean", "none"), ("lapdepth_rain", "rainkitti")):
        runs[name] = depth_train.DepthTrainConfig(
            model=depth_model,
            size=size,
            steps=steps["depth"],
            batch=batch,
            rain=rain,
            out=str(out / name),
            eval_every=eval_every["depth"],
            ckpt_every=eval_every["depth"],
            **data,
            **common,
        )
    return runs


def train_all(runs: dict[str, Any]) -> None:
    """Train (or resume, or skip when finished) every run."""
    for name, run in runs.items():
        if isinstance(run, ShippedRestorer):
            print(f"== {name}: {run.model}, shipped weights (kpn/weights)", flush=True)
            continue
        print(f"== {name}: {run.model}, {run.steps} steps -> {run.out}", flush=True)
        if isinstance(run, kpn_train.RestorerTrainConfig):
            kpn_train.train(run, scene_factory=LaneScenes)
        else:
            depth_train.train(run)


def _final_model(run, registry) -> nn.Module:
    if isinstance(run, ShippedRestorer):
        return kpn_create(run.model, pretrained=True)
    path = latest_checkpoint(Path(run.out) / "checkpoints")
    if path is None:
        raise FileNotFoundError(f"{run.out}: no checkpoint; train it first")
    return load_model(load_checkpoint(path), registry).eval()


def test_set(config: ReproduceConfig, runs: dict[str, Any], device) -> dict[str, Tensor]:
    """Held-out clean images and depth, with fixed rain: the same for every row of every table."""
    size, count = tuple(runs["lapdepth_clean"].size), config.eval_images
    if config.kitti_raw and config.eval_split:
        dataset = KITTIDepth(config.kitti_raw, config.kitti_gt, config.eval_split, "eval")
        clean, gt = (
            torch.stack(x).to(device) for x in zip(*[dataset[i] for i in range(count)], strict=True)
        )
    else:
        scenes = LaneScenes(count, size, config.seed + kpn_train.HELD_OUT_SEED_OFFSET)
        clean, gt = scenes.batch(range(count), device)
    generator = torch.Generator().manual_seed(kpn_train.HELD_OUT_RAIN_SEED)
    params = sample_preset("rainkitti", count, *clean.shape[-2:], generator=generator)
    return {"clean": clean, "depth": gt, "rainy": rcflane(clean, params)}


@torch.no_grad()
def calibrate_adaptive(dlkpn: nn.Module, size: tuple[int, int], seed: int, device) -> float:
    """Threshold halfway between DLKPN's severity on clean and on rained calibration scenes."""
    clean = LaneScenes(8, size, seed + CALIBRATION_SEED_OFFSET).batch(range(8), device)[0]
    generator = torch.Generator().manual_seed(seed + CALIBRATION_SEED_OFFSET)
    rainy = rcflane(clean, sample_preset("rainkitti", 8, *size, generator=generator))
    clean_severity = dlkpn(clean, mode="full", return_stages=True)["severity"].mean()
    rainy_severity = dlkpn(rainy, mode="full", return_stages=True)["severity"].mean()
    return float((clean_severity + rainy_severity) / 2)


def _rainy_kitti_sized_image(seed: int, device) -> Tensor:
    """One rained 374 x 1238 scene: restorers are timed on the paper's image size and content."""
    clean = LaneScenes(1, KITTI_EVAL_SIZE, seed + kpn_train.HELD_OUT_SEED_OFFSET).batch(
        [0], device
    )[0]
    generator = torch.Generator().manual_seed(kpn_train.HELD_OUT_RAIN_SEED)
    return rcflane(clean, sample_preset("rainkitti", 1, *KITTI_EVAL_SIZE, generator=generator))


@torch.no_grad()
def evaluate_all(config: ReproduceConfig, runs: dict[str, Any]) -> dict[str, Any]:
    """Tables 1/3 and 2, and the figures, from the trained runs."""
    device = torch.device(
        "cuda"
        if config.device == "auto" and torch.cuda.is_available()
        else ("cpu" if config.device == "auto" else config.device)
    )
    data = test_set(config, runs, device)
    restorer = {name: _final_model(runs[name], KPN_MODELS).to(device) for name in ("kpn", "dlkpn")}
    depth = {
        name: _final_model(runs[name], DEPTH_MODELS).to(device)
        for name in ("lapdepth_clean", "lapdepth_rain")
    }
    dlkpn = restorer["dlkpn"]
    dlkpn.threshold = calibrate_adaptive(
        dlkpn, tuple(runs["lapdepth_clean"].size), config.seed, device
    )

    timing_image = _rainy_kitti_sized_image(config.seed, device)
    table1 = [{"method": "rainy input"} | quality(None, data["rainy"], data["clean"])]
    for name in (n for n in runs if n.startswith("baseline_")):
        model = _final_model(runs[name], KPN_MODELS).to(device)
        label = f"{BASELINE_LABELS[model.registry_name]} [{model.registry_name}]"
        row = {"method": label} | quality(model, data["rainy"], data["clean"])
        if config.time_restorers:  # one timed call: the baselines are slow on a CPU
            row["ms"] = ms_per_image(model, device=device, image=timing_image, repeats=1)
        table1.append(row)
    for label, model, mode in (
        ("KPN", restorer["kpn"], None),
        ("DLKPN", dlkpn, "full"),
        ("DLKPN (adaptive)", dlkpn, "adaptive"),
    ):
        if mode:
            model.mode = mode
        row = {"method": f"{label} [{model.registry_name}]"} | quality(
            model, data["rainy"], data["clean"]
        )
        if config.time_restorers:
            row["ms"] = ms_per_image(model, device=device, image=timing_image)
        table1.append(row)
    dlkpn.mode = "full"

    pipelines = {
        "LapDepth (trained clean) on rainy input": (depth["lapdepth_clean"], None, "rainy"),
        "LapDepth trained with RCFLaneAug rain": (depth["lapdepth_rain"], None, "rainy"),
        "KPNDepth(S): KPN + clean LapDepth": (depth["lapdepth_clean"], restorer["kpn"], "rainy"),
        "KPNDepth(D): DLKPN + clean LapDepth": (depth["lapdepth_clean"], dlkpn, "rainy"),
        "LapDepth on clean input (upper bound)": (depth["lapdepth_clean"], None, "clean"),
    }
    table2, predictions = [], []
    for label, (depth_model, restorer_model, source) in pipelines.items():
        pred = KPNDepth(depth_model, restorer_model).eval()(data[source])
        predictions.append(pred)
        table2.append({"method": label} | eigen_metrics(pred, data["depth"]))

    out = Path(config.out)
    restored = [restorer["kpn"](data["rainy"]), dlkpn(data["rainy"])]
    write_grid(
        out / "restoration.png", [data["rainy"][:4], *(r[:4] for r in restored), data["clean"][:4]]
    )
    depth_figure(
        out / "depth_maps.png",
        [data["rainy"][:4], *(p[:4] for p in predictions), data["depth"][:4]],
        ["rainy", *pipelines, "ground truth"],
    )
    curves = plot_curves(runs, out / "training_curves.png")
    results = {
        "table1": table1,
        "table2": table2,
        "adaptive_threshold": dlkpn.threshold,
        "curves": curves,
    }
    (out / "results.json").write_text(json.dumps(results, indent=2))
    return results


def plot_curves(runs: dict[str, Any], path: Path) -> bool:
    """Held-out PSNR of the restorers and training SILog of LapDepth vs step (needs matplotlib)."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    figure, (left, right) = plt.subplots(1, 2, figsize=(10, 3.5))
    for name in ("kpn", "dlkpn"):
        records = _restorer_history(runs[name])
        left.plot(
            [r["step"] for r in records],
            [r["eval_psnr_of"] for r in records],
            "o-",
            label=runs[name].model,
        )
    left.set(xlabel="step", ylabel="held-out PSNR (dB)", title="restorers")
    for name in ("lapdepth_clean", "lapdepth_rain"):
        records = [r for r in JsonlLogger(Path(runs[name].out) / "log.jsonl").read() if "loss" in r]
        right.plot([r["step"] for r in records], [r["loss"] for r in records], label=name)
    right.set(xlabel="step", ylabel="training SILog", title="LapDepth")
    for axes in (left, right):
        axes.legend()
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)
    return True


def _restorer_history(run) -> list[dict[str, Any]]:
    """Held-out evaluations of a restorer run (shipped weights keep theirs in the card)."""
    if isinstance(run, ShippedRestorer):
        records = kpn_pretrained.card(run.model).get("history", [])
    else:
        records = JsonlLogger(Path(run.out) / "log.jsonl").read()
    return [r for r in records if "eval_psnr_of" in r]


def _fmt(value: float, digits: int = 3) -> str:
    return f"{value:.{digits}f}"


DEPTH_HEADER = (
    "| method | Abs Rel | Sq Rel | RMSE | RMSE log | δ<1.25 | δ<1.25² | δ<1.25³ |\n"
    + "|---"
    + "|---:" * 7
    + "|"
)


def _table1(results: dict[str, Any]) -> list[str]:
    lines = [
        "## Table 1/3 — restoration (held-out scenes, fixed rain)",
        "",
        format_table(results["table1"]),
    ]
    threshold = results["adaptive_threshold"]
    lines += [
        "",
        f"DLKPN's adaptive threshold, calibrated on separate scenes: {threshold:.4f}.",
        "",
    ]
    lines += ["The paper's Table 1/3, on its RainKITTI with an RTX 4090 (not comparable):", ""]
    lines += [TABLE_HEADER] + [
        f"| {m} (paper) | {a:.3f} | {b:.3f} | {t:.2f} |" for m, a, b, t in PAPER_TABLE1
    ]
    return lines


def _table2(results: dict[str, Any]) -> list[str]:
    lines = ["## Table 2 — depth in the rain (the same held-out scenes)", "", DEPTH_HEADER]
    for row in results["table2"]:
        lines.append(
            f"| {row['method']} | " + " | ".join(_fmt(row[k]) for k in DEPTH_METRICS) + " |"
        )
    lines += ["", "The paper's Table 2 (LapDepth ResNeXt-101 on its RainKITTI):", "", DEPTH_HEADER]
    lines += [
        f"| {r[0]} (paper) | " + " | ".join(_fmt(v) for v in r[1:]) + " |" for r in PAPER_TABLE2
    ]
    return lines


def _findings(results: dict[str, Any]) -> list[str]:
    """What the tables say, computed from them (so the text can never disagree with the numbers)."""
    psnr = {row["method"].split(" [")[0]: row["psnr"] for row in results["table1"]}
    depth = {row["method"].split(":")[0]: row for row in results["table2"]}
    rainy = depth["LapDepth (trained clean) on rainy input"]["abs_rel"]
    best = min(results["table2"], key=lambda row: row["abs_rel"])["method"]
    dl_vs_kpn = psnr["DLKPN"] - psnr["KPN"]
    lines = ["## What the numbers say", ""]
    lines.append(
        f"- Restoration gains {psnr['KPN'] - psnr['rainy input']:+.2f} dB (KPN) and "
        f"{psnr['DLKPN'] - psnr['rainy input']:+.2f} dB (DLKPN) over the rainy input; DLKPN "
        + (
            f"beats KPN by {dl_vs_kpn:.2f} dB."
            if dl_vs_kpn > 0
            else f"does not beat KPN here ({dl_vs_kpn:+.2f} dB)."
        )
    )
    for name in ("KPNDepth(S)", "KPNDepth(D)"):
        change = depth[name]["abs_rel"] - rainy
        verdict = "improves on" if change < 0 else "does not improve on"
        lines.append(f"- {name} {verdict} LapDepth on rainy input (Abs Rel {change:+.3f}).")
    lines.append(f"- Lowest Abs Rel: {best}.")
    return lines


def report(
    config: ReproduceConfig, runs: dict[str, Any], results: dict[str, Any], command: str
) -> Path:
    """Write ``out/README.md``: our tables and figures, the command, the paper's numbers beside."""
    data = (
        "KITTI (the given split)" if config.kitti_raw else "procedural LaneScenes, `rainkitti` rain"
    )
    trained = ", ".join(
        f"{name} = `{run.model}` ({run.steps} steps"
        + (", shipped weights)" if isinstance(run, ShippedRestorer) else ")")
        for name, run in runs.items()
    )
    lines = [f"# KPNDepth reproduction{' (quick CPU run)' if config.quick else ''}", ""]
    lines += [f"Made by `{command}` (seed {config.seed}); data: {data}; runs: {trained}.", ""]
    lines += [
        *_table1(results),
        "",
        *_table2(results),
        "",
        *_findings(results),
        "",
        "## Figures",
        "",
    ]
    lines += ["Rainy | KPN | DLKPN | clean:", "", "![restoration](restoration.png)", ""]
    columns = " | ".join(r["method"] for r in results["table2"])
    lines += [f"Rainy image | {columns} | ground truth:", "", "![depth maps](depth_maps.png)", ""]
    if results["curves"]:
        lines += ["Training curves:", "", "![curves](training_curves.png)", ""]
    path = Path(config.out) / "README.md"
    path.write_text("\n".join(lines) + "\n")
    return path
