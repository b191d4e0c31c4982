"""The reproduction pipeline end to end, shrunk to two steps per run."""

import json

from depth.report import report
from depth.reproduce import (
    ReproduceConfig,
    ShippedRestorer,
    evaluate_all,
    plan,
    train_all,
)


def shrink(runs, steps, **overrides):
    """Every trained run: ``steps`` steps, 32 x 96 images, evaluated and saved once."""
    for run in runs.values():
        if isinstance(run, ShippedRestorer):
            continue
        run.steps, run.eval_every, run.ckpt_every, run.eval_size = steps, steps, steps, 2
        setattr(run, "crop" if hasattr(run, "crop") else "size", (32, 96))
        for name, value in overrides.items():
            setattr(run, name, value)


def test_reproduce_writes_tables_figures_and_report(tmp_path):
    # timing is left to the real run: the baselines at 1238 x 374 are slow on a CPU
    config = ReproduceConfig(out=str(tmp_path), quick=True, device="cpu", time_restorers=False)
    runs = plan(config)
    assert set(runs) == {
        "kpn",
        "dlkpn",
        "baseline_prn_r",
        "baseline_drsformer_t",
        "lapdepth_clean",
        "lapdepth_rain",
        "lapdepth_depth_fog",
        "kpndepth_s",
        "kpndepth_d",
        "kpndepth_d_joint",
    }
    assert runs["baseline_prn_r"].lr is None  # the trainer takes PReNet's own recipe
    assert runs["lapdepth_clean"].rain == "none" and runs["lapdepth_rain"].rain == "rainkitti"
    assert runs["kpn"] == ShippedRestorer("kpn_t") and runs["dlkpn"] == ShippedRestorer("dlkpn_t")
    joint = runs["kpndepth_d_joint"]
    assert joint.finetune_restorer and joint.init == "run:kpndepth_d"
    assert runs["kpndepth_s"].restorer == "run:kpn" and runs["lapdepth_depth_fog"].depth_fog
    shrink(runs, steps=2)
    train_all(runs)
    results = evaluate_all(config, runs)
    assert [r["method"].split(" [")[0] for r in results["table1"]] == [
        "rainy input",
        "PRN_r",
        "DRSformer",
        "KPN",
        "DLKPN",
        "DLKPN (adaptive)",
    ]
    table2 = results["table2"]
    assert len(table2) == 9 and all(r["n_images"] == 8 for r in table2)
    assert all("fog_abs_rel" in r for r in table2[:-1]) and "fog_abs_rel" not in table2[-1]
    path = report(config, runs, results, "python examples/reproduce_paper.py --quick")
    text = path.read_text()
    assert "KPNDepth(D)" in text and "(paper)" in text and "--quick" in text
    assert "The paper's order" in text and "Joint fine-tuning" in text and "depth-guided" in text
    for figure in ("restoration.png", "depth_maps.png"):
        assert (tmp_path / figure).stat().st_size > 0
    assert json.loads((tmp_path / "results.json").read_text())["table2"][0]["abs_rel"] > 0
    train_all(runs)  # a rerun resumes finished runs: nothing left to train, nothing breaks


def test_reproduce_on_a_kitti_layout(tmp_path):
    from tests.depth.test_kitti import make_tree

    raw, gt, split = make_tree(tmp_path / "kitti", samples=8)
    config = ReproduceConfig(
        out=str(tmp_path / "out"),
        quick=True,
        device="cpu",
        kitti_raw=str(raw),
        kitti_gt=str(gt),
        split=str(split),
        eval_split=str(split),
        eval_images=2,
        time_restorers=False,
    )
    runs = plan(config)
    assert runs["lapdepth_clean"].data == "kitti" and runs["kpn"].data == f"folder:{raw}"
    assert "lapdepth_depth_fog" not in runs  # sparse LiDAR depth: no depth-guided fog
    keep = ("kpn", "dlkpn", "lapdepth_clean", "lapdepth_rain")  # the rest is covered above
    runs = {k: v for k, v in runs.items() if k in keep}
    shrink(runs, steps=1, workers=0, batch=2)
    train_all(runs)
    results = evaluate_all(config, runs)
    assert len(results["table2"]) == 5
    assert "KITTI" in report(config, runs, results, "kitti smoke").read_text()
